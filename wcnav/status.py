"""Exit status of every ``wcnav`` command (one definition; docs/cli.md)."""
PASS = 0            # ran and passed (or: did what was asked)
FAIL = 1            # ran, and failed its criteria (or a replay differs from its log)
USAGE = 2           # bad input or usage: one line on stderr naming the file and the problem
INTERNAL = 3        # an internal error: one line (the traceback with --debug)
ERRORS = 4          # wcnav suite: no verdict failed, but runs could not be carried out (docs/suites.md)
INTERRUPTED = 130   # Ctrl-C: what was finished is kept (a run's log is closed, complete)
