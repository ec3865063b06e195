"""One mutant's test run: ``python -m mutation.runtest KEY [--map OUT] [--select FILE]`` (called by
``python -m mutation``).

Runs the module's fast selection in the private tree, with Numba's cache in ``.mutation/numba``
and the entries of the mutated module and of its dependent kernels deleted first: Numba checks a
cached kernel against its own file's time stamp only, so a kernel that inlines another file's
kernel would otherwise run the unmutated code (and a mutant's compilation would outlive it).
``--map OUT`` (the baseline) also records which tests call which functions (``mutation/callmap.py``);
``--select FILE`` runs only the test ids listed in FILE, and none if it is empty: the mutant
survives (no test calls its code), said on stdout.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from mutation.callmap import FILES, OUT
from mutation.modules import MODULES

ROOT = Path(__file__).resolve().parent.parent
NO_TEST = "no test calls the mutated code"
GROUP_NICE = "MUTATION_GROUP_NICE"


def group_nice() -> int:
    """This process's scheduler group's niceness (0 without autogroup scheduling)."""
    try:
        return int(Path("/proc/self/autogroup").read_text().split()[-1])
    except (OSError, ValueError, IndexError):
        return 0


def keep_niceness() -> None:
    """Give this process's scheduler group its niceness. Cosmic Ray starts each test run in a new
    session, and on Linux with autogroup scheduling a new session is a new group at nice 0 whose
    members' own nice values weigh only against each other: ``nice -n 19 python -m mutation`` then
    took a full share of the CPU beside other jobs (measured: 3.97 s of CPU in 6 s beside CI and a
    suite, 0.28 s with the group's nice set). Only a session leader sets it (the group is its own).
    The audit's own group niceness counts too (``echo 19 > /proc/self/autogroup`` without ``nice``:
    ``python -m mutation`` passes it on in ``MUTATION_GROUP_NICE``)."""
    n = max(os.nice(0), int(os.environ.get(GROUP_NICE, "0")))
    group = Path("/proc/self/autogroup")
    if n > 0 and group.exists() and os.getsid(0) == os.getpid():
        try:
            group.write_text(str(n))
        except OSError:
            pass


def clear_numba_cache(cache: Path, spec: dict) -> None:
    """Delete the cached kernels of the module's files and of the modules whose kernels depend on them."""
    for stem in spec["numba"] + [Path(p).stem for p in spec["paths"]]:
        for f in cache.rglob(f"{stem}.*"):
            f.unlink()


def pytest_args(tests: list[str], plugin: list[str]) -> list[str]:
    """pytest's arguments for a selection: stop at the first failure, never the golden test, and no
    pytest-timeout (the hang guard's 1200 s of wall time per test, pyproject.toml): the tool times a
    mutant's run itself (the module's timeout) and not its baseline, and at group niceness 19 on a
    loaded machine one test's wall time can pass 1200 s, which failed whole baselines (docs/testing.md,
    round 12)."""
    return ["-x", "-q", "-p", "no:cacheprovider", "--timeout=0", *plugin, "--ignore=tests/test_golden.py", *tests]


def main(argv: list[str] | None = None) -> int:
    keep_niceness()
    ap = argparse.ArgumentParser(prog="python -m mutation.runtest")
    ap.add_argument("key")
    ap.add_argument("--map", help="write the call map here (runs the whole selection)")
    ap.add_argument("--select", help="a file of test ids to run instead of the selection")
    args = ap.parse_args(argv)
    spec = MODULES[args.key]
    cache = ROOT / ".mutation" / "numba"          # ROOT is the private tree here
    cache.mkdir(parents=True, exist_ok=True)
    clear_numba_cache(cache, spec)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    tests = spec["tests"]
    if args.select is not None:
        tests = Path(args.select).read_text().split("\n")
        tests = [t for t in tests if t]
        if not tests:
            print(NO_TEST)
            return 0
    plugin = []
    if args.map:
        plugin = ["-p", "mutation.callmap"]
        env.update({OUT: str(Path(args.map).resolve()), FILES: os.pathsep.join(spec["paths"])})
    cmd = [sys.executable, "-m", "pytest", *pytest_args(tests, plugin)]
    return subprocess.call(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    sys.exit(main())
