"""Batch suites: scenarios x engines x matrix x seeds, run on this machine (``--jobs N``: each run
in its own process, at most N at once) or on Dask (``--backend dask``), with every result appended
to ``results.jsonl`` as it finishes.

A result's ``status`` is ``passed`` or ``failed`` — a *verdict*: the run was carried out and
judged (criteria, collision, divergence, time limit, or it raised: the navigator's exception, a
``MemoryError`` — what fails the same way every time it is run) — or ``error``: the run could not
be carried out (its worker died or was lost, it went over its wall-time budget, it had no room for
its files, it could not be sent to a worker), with ``error: {kind, reason, attempts}``.
A run whose worker was lost is retried up to ``retries`` times, the others go on meanwhile, and
only then is it recorded as an error; ``--resume`` runs what is missing and what ended in error.

A line is written whole (one ``write`` of a complete line, flushed and synced), so an interrupted
suite loses nothing it finished. One suite writes to a folder at a time (:func:`writing`), and
results already there are kept (``--resume``) or replaced (``--overwrite``) only when asked.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import errno
import fcntl
import os
import time
import traceback
from pathlib import Path

from wcnav import config, status
from wcnav.execution.executors import (
    OverTime,
    WorkerLost,
    family_warm_runs,
    grace,
    lost_types,
    make_executor,
    memory_limit,
)
from wcnav.execution.plan import RunSpec, expand
from wcnav.execution.rollout import Diverged, OverBudget
from wcnav.execution.runner import make_output_dir, run_episode
from wcnav.logs.sink import SinkError
from wcnav.metrics.result import ERROR, FAILED, RunError, RunResult, append_result, read_results, rewrite_results
from wcnav.stops import StopReason

_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO}   # the run's files: infrastructure
EXIT_ERRORS = status.ERRORS     # `wcnav suite`: no verdict failed, but infrastructure errors remain
LOCK = ".wcnav-suite.lock"      # in --out while a suite writes there (holds the writer's pid)


def _result(spec: RunSpec, stop: StopReason, failures: list, wall: float | None, st, error: RunError | None = None,
            **extra) -> RunResult:
    return RunResult(scenario=spec.name or Path(spec.scenario).stem, seed=spec.seed, engine=spec.engine,
                     agent=spec.agent, status=st, failures=failures,
                     metrics={} if wall is None else {"wall_time_s": wall}, unavailable=[], stop=stop,
                     run_id=spec.run_id, overrides=spec.overrides, error=error, extra=extra)


def error_result(spec: RunSpec, kind: str, reason: str, attempts: int = 1, wall: float | None = None) -> RunResult:
    """The result of a run that could not be carried out: no verdict, no metrics but wall time."""
    return _result(spec, "error", [], wall, ERROR, RunError(kind, reason, attempts))


def _raised(spec: RunSpec, e: Exception, memory_mb: float | None, wall: float) -> RunResult:
    """The result of a run that raised. The machine stopping it is an infrastructure error (its
    wall-time budget, no room for its files); anything else fails the same way every time it is
    run — the navigator's exception, a divergence, an allocation past the run's memory limit or
    the machine's (the SPL grid of a far target) — so it is a failed verdict, never retried."""
    if isinstance(e, OverBudget):
        return error_result(spec, "wall-budget", str(e), wall=wall)
    if isinstance(e, SinkError) or (isinstance(e, OSError) and e.errno in _NO_ROOM):
        return error_result(spec, "output", f"{type(e).__name__}: {e}", wall=wall)
    if isinstance(e, MemoryError):
        stop: StopReason = "exception"
        what = "memory"
        text = (f"over the run's memory limit of {memory_mb:g} MiB" if memory_mb
                else "out of memory") + f" (MemoryError: {e})"
    else:
        stop = "diverged" if isinstance(e, Diverged) else "exception"
        what = stop
        text = f"{type(e).__name__}: {e}"
    return _result(spec, stop, [{"criterion": what, "value": text, "bound": None, "reason": text}], wall, FAILED,
                   traceback="".join(traceback.format_exception_only(type(e), e)).strip())


def run_one(spec: RunSpec, out_dir: str, log: bool, criteria: dict | None, budget: float,
            threads: int = 1, memory_mb: float | None = None) -> RunResult:
    """Run one spec in a worker; never raises — a failure is a result with its reason.
    ``threads`` caps the ray caster's threads so that parallel workers do not oversubscribe."""
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    run_out = Path(out_dir) / "runs" / spec.run_id
    crit = config.PassCriteria.model_validate(criteria) if criteria else None
    t0 = time.perf_counter()
    try:
        with memory_limit(memory_mb):
            result = run_episode(spec.scenario, seed=spec.seed, engine=spec.engine, out=run_out,
                                 overrides=spec.overrides, log=log, criteria=crit, wall_budget=budget,
                                 run_id=spec.run_id)
        return dataclasses.replace(result, log=f"runs/{spec.run_id}/run.mcap" if result.log else None)
    except Exception as e:  # noqa: BLE001 - isolation is the point
        return _raised(spec, e, memory_mb, time.perf_counter() - t0)


@contextlib.contextmanager
def writing(out: Path):
    """Hold ``out`` for this suite alone while the block runs: a lock file that the operating
    system releases when the holder exits, however it exits; a second writer is bad input naming
    the folder and the holder's pid."""
    make_output_dir(out)
    path = out / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise config.ConfigError(f"{out}: cannot lock the output folder ({e.strerror or e})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise config.ConfigError(f"{out}: another wcnav suite is writing there (pid {holder}); "
                                     "wait for it to end or give another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            with contextlib.suppress(OSError):
                path.unlink()
    finally:
        os.close(fd)


def _earlier(results_path: Path, specs: list[RunSpec], resume: bool, overwrite: bool) -> dict[str, RunResult]:
    """The finished results to keep (``--resume``), by run id; what is there and not asked for
    is bad input: nothing of an earlier suite is deleted unless ``--overwrite`` says so."""
    if overwrite:
        results_path.unlink(missing_ok=True)
        return {}
    if not results_path.exists() or results_path.stat().st_size == 0:
        return {}
    out = results_path.parent
    if not resume:
        raise config.ConfigError(f"{out}: holds the results of an earlier suite ({results_path.name}): "
                                 "--resume to finish it, --overwrite to replace them, or another --out")
    earlier = read_results(results_path)
    if not results_path.read_bytes().endswith(b"\n"):     # a torn last line: the next append starts clean
        rewrite_results(results_path, earlier)
    ids = {s.run_id for s in specs}
    foreign = sorted({r.run_id or "(no run id)" for r in earlier} - ids)
    if foreign:
        raise config.ConfigError(f"{out}: holds results of runs this suite does not have ({', '.join(foreign[:3])}"
                                 f"{', ...' if len(foreign) > 3 else ''}): another suite's folder; "
                                 "give another --out, or --overwrite to replace them")
    done = {r.run_id: r for r in earlier if r.run_id is not None}          # the last line of a run wins
    return {k: r for k, r in done.items() if r.status != ERROR}


def run_suite(suite_ref, out: Path, jobs: int = 1, backend: str = "local", scheduler: str | None = None,
              resume: bool = False, log: bool = True, on_result=None, threads: int | None = None,
              retries: int | None = None, tls: dict | None = None, overwrite: bool = False) -> list[RunResult]:
    """Run a suite into ``out`` (held alone while it runs, :func:`writing`); ``threads`` per run
    defaults to cores // jobs (the ray caster's threads); ``retries`` (default: the suite's) is
    how often a run whose worker was lost is run again; ``resume`` keeps the finished results
    there, ``overwrite`` replaces them (without either, results already there are bad input)."""
    suite, path = config.load_suite(suite_ref)
    specs = expand(suite, path)
    retries = suite.retries if retries is None else retries
    if retries < 0:
        raise config.ConfigError(f"--retries: expected 0 or more (got {retries})")
    if jobs < 1:
        raise config.ConfigError(f"--jobs: expected 1 or more (got {jobs})")
    if resume and overwrite:
        raise config.ConfigError("--resume and --overwrite: give one (keep the finished results, or replace them)")
    with writing(out):
        return _run(suite, specs, out, jobs, backend, scheduler, resume, overwrite, log, on_result, threads,
                    retries, tls)


def _run(suite, specs, out, jobs, backend, scheduler, resume, overwrite, log, on_result, threads, retries,
         tls) -> list[RunResult]:
    results_path = out / "results.jsonl"
    done = _earlier(results_path, specs, resume, overwrite)
    todo = [s for s in specs if s.run_id not in done]
    criteria = suite.pass_.model_dump() if suite.pass_ is not None else None
    results = {s.run_id: done[s.run_id] for s in specs if s.run_id in done}
    if todo:
        warm = family_warm_runs(todo) if scheduler is None else None      # a remote worker is not ours
        executor, close = make_executor(backend, jobs, scheduler, tls,
                                        timeout=suite.time_budget + grace(suite.time_budget), warm_runs=warm)
        lost = lost_types()
        if threads is None:
            threads = max(1, (os.cpu_count() or 1) // jobs) if backend == "local" else 1
        args = (str(out), log, criteria, suite.time_budget, threads, suite.memory_limit_mb)
        attempts = {s.run_id: 0 for s in todo}
        pending: dict = {}

        def submit(spec):
            attempts[spec.run_id] += 1
            try:
                pending[executor.submit(run_one, spec, *args)] = spec
            except Exception as e:  # noqa: BLE001 - could not be sent: this attempt failed
                f = cf.Future()
                f.set_exception(e)
                pending[f] = spec

        try:
            for s in todo:
                submit(s)
            while pending:
                finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    spec = pending.pop(fut)
                    n = attempts[spec.run_id]
                    try:
                        r = fut.result()
                    except OverTime as e:                   # deterministic: not retried
                        r = error_result(spec, "wall-budget", str(e), n)
                    except Exception as e:  # noqa: BLE001 - the run was not carried out
                        if n <= retries:
                            submit(spec)
                            continue
                        kind = "worker-lost" if isinstance(e, lost) else "not-sent"
                        reason = str(e) if isinstance(e, WorkerLost) else f"{type(e).__name__}: {e}"
                        if suite.memory_limit_mb and isinstance(e, WorkerLost):
                            reason += f" (the run's memory limit was {suite.memory_limit_mb:g} MiB)"
                        r = error_result(spec, kind, reason, n)
                    if r.error is not None:
                        r.error.attempts = n
                    append_result(results_path, r)
                    results[spec.run_id] = r
                    if on_result:
                        on_result(r, len(results), len(specs))
        finally:
            close()
    ordered = [results[s.run_id] for s in specs if s.run_id in results]
    if resume and len(read_results(results_path, lenient=True)) != len(ordered):
        rewrite_results(results_path, ordered)
    return ordered


def exit_status(results: list[RunResult]) -> int:
    """0 every run passed; 1 a verdict failed (whatever else); 4 no verdict failed but
    infrastructure errors remain (``--resume`` runs them again)."""
    seen = {r.status for r in results}
    return status.FAIL if FAILED in seen else status.ERRORS if ERROR in seen else status.PASS

