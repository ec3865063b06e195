"""The ``wcnav`` command line (DESIGN section 5, a contract).

Exit status: 0 passed, 1 ran but failed its criteria, 2 bad input or usage (one line on stderr,
no traceback unless --debug), 3 internal error.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_PASS, EXIT_FAIL, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


class UsageError(Exception):
    """Bad input or usage: reported as one line, exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wcnav", description="Physics-based validation of electric-wheelchair navigation.")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sub.add_parser("scenarios", help="list shipped scenarios and suites")

    c = sub.add_parser("check", help="validate a scenario or suite file")
    c.add_argument("file")

    r = sub.add_parser("run", help="run one scenario closed loop")
    r.add_argument("scenario", help="shipped name or path")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--engine", choices=("physics", "kinematic"), default="physics")
    r.add_argument("--out", default=None, help="output folder (default runs/SCENARIO-ENGINE-sSEED)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario field")
    r.add_argument("--log-particles", default="every", metavar="every|N|none",
                   help="log all particles, a subsample of N, or none")
    r.add_argument("--no-log", action="store_true", help="write no run.mcap")

    s = sub.add_parser("suite", help="run a batch suite")
    s.add_argument("suite")
    s.add_argument("--jobs", type=int, default=None)
    s.add_argument("--backend", choices=("local", "dask"), default="local")
    s.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    s.add_argument("--out", default=None)
    s.add_argument("--junit", default=None, metavar="FILE")
    s.add_argument("--resume", action="store_true")
    s.add_argument("--no-log", action="store_true", help="write no per-run MCAP logs")

    for name, hlp in (("info", "summarize a log"), ("plot", "plot a log"), ("replay", "re-run the agent on a log"),
                      ("render", "render a physics log to video")):
        q = sub.add_parser(name, help=hlp)
        q.add_argument("log")
        if name in ("plot", "replay", "render"):
            q.add_argument("--out", default=None, required=(name == "render"))
        if name == "replay":
            q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")

    o = sub.add_parser("odometry", help="validate odometry error models against physics")
    o.add_argument("--config", default=None)
    o.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    o.add_argument("--out", default=None)

    n = sub.add_parser("sensors", help="fit the filter's beam sonar model to physics (EM)")
    n.add_argument("scenarios", nargs="*", default=["paper-fig3", "paper-fig4", "paper-fig5", "hallway"])
    n.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    n.add_argument("--engine", choices=("physics", "kinematic"), default="physics")
    n.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    n.add_argument("--jobs", type=int, default=1)
    n.add_argument("--out", default=None, help="output folder (default ./sensors)")
    return p


def _cmd_scenarios(args) -> int:
    from wcnav import config, paths
    print("scenarios:")
    for name in paths.shipped_names("scenario"):
        try:
            desc = config.load_scenario(name).description
        except config.ConfigError as e:
            desc = f"(invalid: {e})"
        print(f"  {name:16s} {desc}")
    print("suites:")
    for name in paths.shipped_names("suite"):
        data = config.read_toml(paths.shipped("suite", name))
        print(f"  {name:16s} {data.get('description', '')}")
    return EXIT_PASS


def _cmd_check(args) -> int:
    from wcnav import config
    path = Path(args.file)
    data = config.read_toml(path)
    if "scenarios" in data:
        from wcnav.evaluation.suite import expand
        suite, _ = config.load_suite(path)
        runs = expand(suite, path)               # resolves and validates every run
        print(f"{path}: a valid suite ({len(runs)} runs: {len(suite.scenarios)} scenarios x "
              f"{len(suite.seeds)} seeds x the matrix and engines)")
    else:
        sc = config.load_scenario(path, seed=0)
        print(f"{path}: a valid scenario ({sc.name}, config {config.config_hash(sc)[:12]})")
    return EXIT_PASS


def _cmd_run(args) -> int:
    from wcnav import config
    from wcnav.evaluation.runner import run_episode
    overrides = config.parse_set_args(args.set)
    lp = args.log_particles
    if lp not in ("every", "none") and not lp.isdigit():
        raise UsageError(f"--log-particles: expected every, none or a number (got {lp!r})")
    out = Path(args.out) if args.out else Path("runs") / f"{Path(args.scenario).stem}-{args.engine}-s{args.seed}"
    interactive = sys.stderr.isatty() and not os.environ.get("CI")
    progress = None
    bar = None
    if interactive:
        from rich.progress import Progress
        bar = Progress(transient=True)
        task = bar.add_task(f"{Path(args.scenario).stem} ({args.engine})", total=1.0)
        progress = lambda t, total: bar.update(task, completed=min(t / total, 1.0))  # noqa: E731
        bar.start()
    try:
        result = run_episode(args.scenario, seed=args.seed, engine=args.engine, out=out, overrides=overrides,
                             log=not args.no_log, log_particles=lp, progress=progress)
    finally:
        if bar is not None:
            bar.stop()
    _print_result(result, out)
    return EXIT_PASS if result["passed"] else EXIT_FAIL


def _print_result(result: dict, out: Path):
    m = result["metrics"]
    verdict = "PASSED" if result["passed"] else "FAILED"
    print(f"{result['scenario']} · {result['engine']} · seed {result['seed']}: {verdict} ({result['termination']})")
    keys = ("reached_target", "final_distance_m", "time_to_target_s", "collisions", "min_clearance_m",
            "odom_rmse_m", "pf_rmse_m", "pf_final_error_m", "max_wheel_slip", "real_time_factor")
    for k in keys:
        v = m[k]
        print(f"  {k:18s} {v:.3f}" if isinstance(v, float) else f"  {k:18s} {v}")
    for f in result["failures"]:
        print(f"  failed: {f['criterion']} (value {f['value']}, bound {f['bound']})")
    print(f"  wrote {out}/result.json" + (f", {out}/{result['log']}" if result.get("log") else "")
          + f", {out}/trajectory.png")


def _cmd_suite(args) -> int:
    from wcnav.evaluation import suite
    return suite.main(args)


def _cmd_logs(args) -> int:
    from wcnav.logs import commands
    return getattr(commands, args.command)(args)


def _cmd_odometry(args) -> int:
    from wcnav.evaluation import odometry_check
    return odometry_check.main(args)


def _cmd_sensors(args) -> int:
    from wcnav.evaluation import sensor_fit
    return sensor_fit.main(args)


COMMANDS = {"scenarios": _cmd_scenarios, "check": _cmd_check, "run": _cmd_run, "suite": _cmd_suite,
            "info": _cmd_logs, "plot": _cmd_logs, "replay": _cmd_logs, "render": _cmd_logs,
            "odometry": _cmd_odometry, "sensors": _cmd_sensors}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    from wcnav.config import ConfigError
    try:
        args = _parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except SystemExit as e:              # --help
        return int(e.code or 0)
    except (UsageError, ConfigError) as e:
        if debug:
            raise
        print(f"wcnav: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:              # `wcnav info LOG | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_PASS
    except KeyboardInterrupt:
        print("wcnav: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the contract: one line, exit 3
        if debug:
            raise
        print(f"wcnav: internal error: {type(e).__name__}: {e} (run with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
