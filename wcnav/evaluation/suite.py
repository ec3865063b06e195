"""Batch suites: scenarios x engines x matrix x seeds, run through any ``concurrent.futures``
executor — a ``ProcessPoolExecutor`` (``--jobs N``) or Dask (``--backend dask``, through
``Client.get_executor()``) — with every result appended to ``results.jsonl`` as it finishes.

Each run is isolated: an exception, a diverging simulation or a run over its wall-time budget
becomes a failed result with its reason, and the others go on. A line is written whole (one
``write`` of a complete line, flushed and synced), so an interrupted suite loses nothing it
finished, and ``--resume`` runs only what is missing.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import hashlib
import itertools
import json
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from wcnav import config


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    scenario: str            # shipped name or absolute path
    engine: str
    seed: int
    overrides: dict = field(default_factory=dict)


def _scenario_ref(name: str, suite_path: Path) -> str:
    p = Path(name)
    if p.suffix == ".toml" or "/" in name:
        return str(p if p.is_absolute() else (suite_path.parent / p).resolve())
    return name


def expand(suite: config.Suite, suite_path: Path) -> list[RunSpec]:
    """Every run of the suite, each resolved and validated now (bad input fails before any run)."""
    engines = suite.engine if isinstance(suite.engine, list) else [suite.engine]
    keys = list(suite.matrix)
    combos = list(itertools.product(*(suite.matrix[k] for k in keys))) or [()]
    specs = []
    for name in suite.scenarios:
        ref = _scenario_ref(name, suite_path)
        for combo in combos:
            overrides = dict(zip(keys, combo))
            tag = hashlib.sha256(json.dumps(overrides, sort_keys=True).encode()).hexdigest()[:8] if overrides else "base"
            for engine in engines:
                for seed in suite.seeds:
                    sc = config.load_scenario(ref, overrides, seed=seed)        # raises ConfigError
                    specs.append(RunSpec(f"{sc.name}-{engine}-{tag}-s{seed}", ref, engine, seed, overrides))
    return specs


def run_one(spec: RunSpec, out_dir: str, log: bool, criteria: dict | None, budget: float,
            threads: int = 1) -> dict:
    """Run one spec in a worker; never raises — a failure is a result with its reason.
    ``threads`` caps the ray caster's threads so that parallel workers do not oversubscribe."""
    import numba

    from wcnav.evaluation.runner import run_episode
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    run_out = Path(out_dir) / "runs" / spec.run_id
    crit = config.PassCriteria.model_validate(criteria) if criteria else None
    t0 = time.perf_counter()
    try:
        result = run_episode(spec.scenario, seed=spec.seed, engine=spec.engine, out=run_out,
                             overrides=spec.overrides, log=log, criteria=crit, wall_budget=budget)
        result["log"] = f"runs/{spec.run_id}/run.mcap" if result.get("log") else None
    except Exception as e:  # noqa: BLE001 - isolation is the point
        kind = type(e).__name__
        result = {"scenario": Path(spec.scenario).stem, "seed": spec.seed, "engine": spec.engine,
                  "passed": False, "failures": [{"criterion": "error", "value": f"{kind}: {e}", "bound": None}],
                  "metrics": {"wall_time_s": time.perf_counter() - t0}, "stop": "error", "termination": "error",
                  "config_sha256": None, "log": None,
                  "traceback": "".join(traceback.format_exception_only(type(e), e)).strip()}
    result["run_id"] = spec.run_id
    result["overrides"] = spec.overrides
    return result


def read_results(path: Path) -> list[dict]:
    """Complete lines of a results.jsonl (a torn last line from a kill is ignored)."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def append_result(path: Path, result: dict):
    line = json.dumps(result, sort_keys=True) + "\n"
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def _executor(backend: str, jobs: int, scheduler: str | None):
    if backend == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise config.ConfigError("--backend dask: dask.distributed is not installed "
                                     "(pip install 'wcnav[dask]')") from None
        if scheduler:
            client = Client(scheduler)
            return client.get_executor(), client.close
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)

        def close():
            client.close()
            cluster.close()
        return client.get_executor(), close
    # forkserver: workers fork from a clean server (never from a parent whose OpenMP threads are
    # running, which GNU OpenMP does not survive) that has already imported the world and agent
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["wcnav.evaluation.warm"])
    pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
    return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)


def run_suite(suite_ref, out: Path, jobs: int = 1, backend: str = "local", scheduler: str | None = None,
              resume: bool = False, log: bool = True, on_result=None, threads: int | None = None) -> list[dict]:
    """Run a suite; ``threads`` per run defaults to cores // jobs (the ray caster's threads)."""
    suite, path = config.load_suite(suite_ref)
    specs = expand(suite, path)
    from wcnav.evaluation.runner import make_output_dir
    make_output_dir(out)
    results_path = out / "results.jsonl"
    done = {r["run_id"]: r for r in read_results(results_path)} if resume else {}
    if not resume and results_path.exists():
        results_path.unlink()
    todo = [s for s in specs if s.run_id not in done]
    criteria = suite.pass_.model_dump() if suite.pass_ is not None else None
    results = [done[s.run_id] for s in specs if s.run_id in done]
    if todo:
        executor, close = _executor(backend, jobs, scheduler)
        try:
            if threads is None:
                threads = max(1, (os.cpu_count() or 1) // jobs) if backend == "local" else 1
            futures = {executor.submit(run_one, s, str(out), log, criteria, suite.time_budget, threads): s
                       for s in todo}
            for fut in cf.as_completed(futures):
                spec = futures[fut]
                try:
                    r = fut.result()
                except Exception as e:  # noqa: BLE001 - a worker that died
                    r = {"scenario": Path(spec.scenario).stem, "seed": spec.seed, "engine": spec.engine,
                         "passed": False, "stop": "error", "termination": "error", "config_sha256": None, "log": None,
                         "failures": [{"criterion": "error", "value": f"worker lost: {type(e).__name__}: {e}",
                                       "bound": None}],
                         "metrics": {}, "run_id": spec.run_id, "overrides": spec.overrides}
                append_result(results_path, r)
                results.append(r)
                if on_result:
                    on_result(r, len(results), len(specs))
        finally:
            close()
    order = {s.run_id: i for i, s in enumerate(specs)}
    results.sort(key=lambda r: order.get(r["run_id"], len(order)))
    return results


def main(args) -> int:
    """``wcnav suite`` — run, then write summary.md, plots and (asked) JUnit XML."""
    from wcnav.evaluation import report
    name = Path(args.suite).stem
    out = Path(args.out) if args.out else Path("runs") / f"suite-{name}"
    jobs = args.jobs or (os.cpu_count() or 1)
    if jobs < 1:
        raise config.ConfigError(f"--jobs: expected a positive number (got {jobs})")
    interactive = sys.stdout.isatty() and not os.environ.get("CI")
    suite, path = config.load_suite(args.suite)
    total = len(expand(suite, path))
    progress = None
    if interactive:
        from rich.progress import Progress
        progress = Progress()
        task = progress.add_task(f"suite {suite.name}", total=total)
        progress.start()

    def on_result(r, n, total):
        line = (f"[{n}/{total}] {r['run_id']}: {'PASS' if r['passed'] else 'FAIL'}"
                + ("" if r["passed"] else " (" + ", ".join(f["criterion"] for f in r["failures"]) + ")"))
        if progress is not None:
            progress.console.print(line)
            progress.update(task, completed=n)
        else:
            print(line, flush=True)

    try:
        results = run_suite(args.suite, out, jobs=jobs, backend=args.backend, scheduler=args.scheduler,
                            resume=args.resume, log=not getattr(args, "no_log", False), on_result=on_result)
    finally:
        if progress is not None:
            progress.stop()
    report.write_all(results, suite, path, out, junit=args.junit)
    report.print_table(results, interactive)
    print(f"wrote {out}/results.jsonl, {out}/summary.md" + (f", {args.junit}" if args.junit else ""))
    return 0 if all(r["passed"] for r in results) else 1
