"""Executors a suite's runs go through (``concurrent.futures``): a process per run forked from a
warm server (:class:`Processes`), or Dask (a ``LocalCluster`` or a scheduler, TLS); the memory
limit a run's process sets itself; a lost worker as :class:`WorkerLost`."""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing
import multiprocessing.connection
import multiprocessing.forkserver
import os
import signal
import sys
import threading
import time
from pathlib import Path

from wcnav import config

WARM_RUNS = "WCNAV_WARM_RUNS"   # the environment variable naming the family runs the warm server also runs (JSON)
WARM_MIN_RUNS = 10              # a family and engine a suite runs this often is warmed (10 s of its first room)


class WorkerLost(RuntimeError):
    """The process that was carrying out a run died before it sent its result."""


class OverTime(RuntimeError):
    """The process carrying out a run went past its wall time and was killed (a run that blocks
    in wcnav's own process: an agent run with ``process = "in"`` that never returns)."""


def grace(budget: float) -> float:
    """s a run's process gets beyond its budget (its own checks come first) before it is killed."""
    return max(10.0, 0.1 * budget)


@contextlib.contextmanager
def memory_limit(mb: float | None):
    """At most ``mb`` MiB more address space for this process while the run lasts
    (``RLIMIT_AS``: an allocation past it raises ``MemoryError`` instead of waking the OOM killer)."""
    if not mb:
        yield
        return
    import resource
    old = resource.getrlimit(resource.RLIMIT_AS)
    try:                                             # the address space the process has now
        with open("/proc/self/statm") as f:
            now = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        now = 0
    soft = now + int(mb * 2**20)
    if old[1] != resource.RLIM_INFINITY:
        soft = min(soft, old[1])
    resource.setrlimit(resource.RLIMIT_AS, (soft, old[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, old)


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "?"
        return f"the worker process was killed by signal {-exitcode} ({name})"
    return f"the worker process exited with status {exitcode} before sending its result"


HEARING = "hearing"     # what a run's process sends first: its SIGINT handler is installed
RESIGNAL_S = 1.0        # s between a shutdown's SIGINTs to a run that has not ended yet


def _heard(signum, frame):
    """A run's SIGINT after its first: it only ends a blocking call (the run is already stopping)."""


def _interrupted(signum, frame):
    """A run's first SIGINT: KeyboardInterrupt (the run closes its log); the next ones are
    :func:`_heard`, so that the shutdown's reminders do not interrupt that."""
    signal.signal(signal.SIGINT, _heard)
    raise KeyboardInterrupt


def _child(conn, fn, args):
    # numba guards the start of its thread pool with an inter-process lock when the start
    # method has "fork" in its name: a named semaphore that a run killed by a signal would leave
    # to the resource tracker ("leaked semaphore"). This process starts its own pool, alone, as
    # it would under spawn: a lock local to it does.
    try:
        from numba.np.ufunc import parallel
        if parallel._backend_init_process_lock is None:
            parallel._backend_init_process_lock = parallel._nop()
    except (ImportError, AttributeError):
        pass
    try:
        # A SIGINT before this point is lost (the forkserver's own is ignored, and a process
        # forked from it keeps that until multiprocessing restores the handlers) or raised where
        # nothing catches it: the pool signals a run only once it has said it hears.
        signal.signal(signal.SIGINT, _interrupted)
        conn.send(HEARING)
        conn.send(fn(*args))
    except KeyboardInterrupt:            # the suite is stopping: the run has closed its log
        sys.exit(130)
    finally:
        conn.close()


def family_warm_runs(specs) -> list:
    """``[scenario, engine, seed, overrides]`` of the first run of each scenario family (a
    ``[generator]`` scenario) and engine that ``specs`` run at least :data:`WARM_MIN_RUNS` times
    with a shipped agent: what the warm server also runs (``wcnav.execution.warm``), so that their
    runs load no kernel themselves. A suite of fixed scenarios, or of a few family runs, names none."""
    groups: dict = {}
    for s in specs:
        groups.setdefault((s.scenario, s.engine, json.dumps(s.overrides, sort_keys=True)), []).append(s)
    runs = []
    for (scenario, engine, _), group in groups.items():
        first = group[0]
        if (len(group) >= WARM_MIN_RUNS and first.agent.get("source") == "shipped"
                and config.load_scenario(scenario, first.overrides).generator is not None):
            runs.append([scenario, engine, first.seed, first.overrides])
    return runs


@contextlib.contextmanager
def _warm_runs(runs: list):
    """:data:`WARM_RUNS` set to ``runs`` while the warm server starts (it inherits the environment)."""
    old = os.environ.get(WARM_RUNS)
    os.environ[WARM_RUNS] = json.dumps(runs)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(WARM_RUNS, None)
        else:
            os.environ[WARM_RUNS] = old


def warm_server(first: tuple[str, ...] = ()):
    """The ``forkserver`` context whose server (started at its first process, one per suite's
    process) imports ``first`` and then ``wcnav.execution.warm``: a process forked from it starts
    with the world, the agent and their compiled kernels loaded."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([*first, "wcnav.execution.warm"])
    return ctx


class Processes(cf.Executor):
    """A process per run, forked from a warm server, at most ``jobs`` at once.

    Processes fork from a forkserver (never from a parent whose OpenMP threads are running, which
    GNU OpenMP does not survive) that has already imported the world and the agent. A process
    that dies takes only its own run with it: that run's future raises :class:`WorkerLost` with
    the signal or exit status, and the other runs go on."""

    def __init__(self, jobs: int, timeout: float | None = None, warm_runs: list | None = None,
                 stop_grace: float = 10.0):
        self._timeout = timeout
        self._stop_grace = stop_grace    # s a run has to end after its SIGINT at a shutdown, then killed
        self._ctx = warm_server()
        if warm_runs:                    # the server starts now, told what to warm (if not running yet)
            with _warm_runs(warm_runs):
                multiprocessing.forkserver.ensure_running()
        self._threads = cf.ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="wcnav-run")
        self._live: set = set()            # processes started and not yet being reaped by their thread
        self._hearing: set = set()         # those of them whose SIGINT handler is installed
        self._lock = threading.Lock()
        self._reaped = threading.Condition(self._lock)
        self._closing = False

    def submit(self, fn, /, *args, **kwargs):
        return self._threads.submit(self._carry_out, fn, args)

    def _carry_out(self, fn, args):
        # The thread that starts a run's process is the only one that joins and closes it: a
        # forkserver process's exit status is read once from its sentinel, and a second thread
        # joining it (a shutdown's join did) could read that descriptor after the owner closed
        # it and another pipe took its number, and wait on that pipe forever (seen in CI: an
        # interrupted suite that never exited). :meth:`shutdown` only signals and waits.
        with self._lock:
            if self._closing:
                raise cf.CancelledError()
            recv, send = self._ctx.Pipe(duplex=False)
            proc = self._ctx.Process(target=_child, args=(send, fn, args), daemon=True)
            try:
                proc.start()
            except BaseException:
                recv.close()
                send.close()
                raise
            self._live.add(proc)
        send.close()
        end = None if self._timeout is None else time.monotonic() + self._timeout
        try:
            try:
                self._receive(recv, proc, end)                   # HEARING: it can be signalled now
                with self._lock:
                    self._hearing.add(proc)
                    if self._closing:                            # a shutdown it started too late to hear
                        with contextlib.suppress(OSError):
                            os.kill(proc.pid, signal.SIGINT)
                return self._receive(recv, proc, end)
            except EOFError:
                self._reap(proc)
                raise WorkerLost(_death(proc.exitcode)) from None
        finally:
            self._reap(proc)
            recv.close()
            proc.close()

    def _receive(self, recv, proc, end):
        if end is not None and not recv.poll(max(0.0, end - time.monotonic())):
            proc.kill()
            raise OverTime(f"the run's process was still going {self._timeout:g} s after it started "
                           "(its time_budget and a grace): killed")
        return recv.recv()

    def _reap(self, proc):
        """Out of the live set (no signal reaches it from now on), then joined: by its own thread only."""
        with self._lock:
            self._live.discard(proc)
            self._hearing.discard(proc)
            self._reaped.notify_all()
        proc.join()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        """Stop: runs still going are interrupted (SIGINT: each closes its log), then killed after
        ``stop_grace`` s; their threads reap them (this one joins none of them). A run is signalled
        once it hears (a run that says so later is signalled by its thread), and again every
        :data:`RESIGNAL_S` s while it lasts: a SIGINT that arrives just before a blocking call
        (a ``sleep``, a wait on a pipe) is only acted on when the call returns, and the next one
        ends the call."""
        self._threads.shutdown(wait=False, cancel_futures=True)
        now = time.monotonic()
        deadline, again = now + self._stop_grace, now
        with self._lock:
            self._closing = True
            while self._live:
                if now >= deadline:
                    for p in self._live:
                        p.kill()
                    break
                if now >= again:
                    for p in self._hearing:
                        with contextlib.suppress(OSError):
                            os.kill(p.pid, signal.SIGINT)
                    again = now + RESIGNAL_S
                self._reaped.wait(min(again, deadline) - now)      # a run reaped, or the next SIGINT
                now = time.monotonic()
        self._threads.shutdown(wait=True)


def lost_types() -> tuple:
    types: list[type[BaseException]] = [WorkerLost]
    with contextlib.suppress(ImportError):
        from distributed import KilledWorker
        types.append(KilledWorker)
    return tuple(types)


def dask_security(tls: dict | None, scheduler: str | None):
    """``distributed.security.Security`` from ``{ca, cert, key}`` file paths (mutual TLS, encryption
    required); for a ``tls://`` scheduler without them, the one Dask's own configuration gives."""
    from distributed.security import Security
    if tls:
        files = {k: tls.get(k) for k in ("ca", "cert", "key")}
        for k, f in files.items():
            if not f:
                raise config.ConfigError(f"--tls-{k}: required with the other TLS options")
            if not Path(f).is_file():
                raise config.ConfigError(f"{f}: no such file (--tls-{k})")
        return Security(tls_ca_file=files["ca"], tls_client_cert=files["cert"], tls_client_key=files["key"],
                        require_encryption=True)
    if scheduler and scheduler.startswith("tls://"):
        return Security()
    return None


def make_executor(backend: str, jobs: int, scheduler: str | None, tls: dict | None = None,
                  timeout: float | None = None, warm_runs: list | None = None):
    if backend == "dask":
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise config.ConfigError("--backend dask: dask.distributed is not installed "
                                     "(pip install 'wcnav[dask]')") from None
        if scheduler:
            security = dask_security(tls, scheduler)
            try:
                client = Client(scheduler, security=security, timeout="30s")
            except (OSError, TimeoutError, ValueError, TypeError) as e:
                raise config.ConfigError(f"--scheduler {scheduler}: cannot connect "
                                         f"({type(e).__name__}: {e})") from None
            return client.get_executor(pure=False), client.close
        # a lost worker is a KilledWorker at once (our retries count the attempts), and a worker
        # holds only the run it carries out (so that a death takes no other run with it); workers
        # fork from the warm server, as the local backend's runs do, instead of each spawning an
        # interpreter that imports Dask, then the world and the agent, and loads every compiled
        # kernel again at its first run (docs/history/performance-rounds.md, round 4). A worker's statistical
        # profiler (a stack sample every 10 ms) and the event loop's 20 ms tick are off/slowed: on
        # the run's cores they took CPU from the runs (docs/history/performance-rounds.md, round 6)
        with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                              "distributed.scheduler.worker-saturation": 1.0,
                              "distributed.worker.multiprocessing-method": "forkserver",
                              "distributed.worker.profile.enabled": False,
                              "distributed.admin.tick.interval": "1s"}):
            from distributed.utils import get_mp_context
            get_mp_context()                             # Dask's own preload first, then the warm one
            warm_server(("distributed",))
            with _warm_runs(warm_runs or []):            # the workers' server starts with the cluster
                cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
        client = Client(cluster)

        def close():
            client.close()
            cluster.close()
        return client.get_executor(pure=False), close     # a resubmitted run is a new task
    pool = Processes(jobs, timeout, warm_runs)
    return pool, pool.shutdown

