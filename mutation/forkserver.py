"""The fast runner (``python -m mutation --fork``): one process imports the third-party stack and
pytest once; each mutant's selection then runs in a forked child, in process (``pytest.main``).

The baseline runs first in a child like every mutant; it records the modules it loaded from
outside the private tree (numpy, numba, mujoco, shapely, scipy, hypothesis, pytest's plugins …,
in their import order), and the server imports them before the mutants' children fork. wcnav is
never imported by the server: each child imports it from the private tree, with the mutated file
on disk, exactly as the old runner's fresh process does. What the old runner's ``runtest`` does
before a run is done here too, before each fork: the Numba cache entries of the mutated module
and of its dependants are deleted (the same function), and so is the mutated file's bytecode, so
a mutant's kernels and module are compiled from its source. A child's exit status is its
verdict (0 survived, anything else killed); a child that has spent the module's timeout in CPU
seconds (or ten times it in wall time: one that blocks) is killed with its process group and the
mutant counted as **killed**, as Cosmic Ray counts a timeout — CPU, not wall time, so that a run
starved by a loaded machine is not a kill.
"""
from __future__ import annotations

import ctypes
import importlib
import os
import select
import signal
import sys
import threading
import time
from pathlib import Path

from mutation.callmap import FILES, OUT
from mutation.runtest import NO_TEST, clear_numba_cache, pytest_args

_PR_SET_PDEATHSIG = 1
_LOCAL = ("wcnav", "tests", "mutation", "conftest", "bench", "__main__", "__mp_main__")


class ForkServer:
    """Runs one module's pytest selections in forked children of a process that holds the stack."""

    def __init__(self, tree: Path, key: str, spec: dict):
        self.tree, self.key, self.spec = tree.resolve(), key, spec
        self.cache = self.tree / ".mutation" / "numba"
        self.cache.mkdir(parents=True, exist_ok=True)
        self.work = self.tree / ".mutation" / "fork"
        self.work.mkdir(parents=True, exist_ok=True)
        if "numba" in sys.modules and os.environ.get("NUMBA_CACHE_DIR") != str(self.cache):
            raise RuntimeError("numba was imported before the fork server set its cache directory")
        os.environ["NUMBA_CACHE_DIR"] = str(self.cache)
        os.environ["PYTHONPATH"] = str(self.tree)    # a test's own subprocess imports the tree too

    def baseline(self, callmap: Path | None = None) -> int:
        """The unmutated selection (recording the call map if asked); then import what it loaded."""
        loaded = self.work / f"loaded-{self.key}.txt"
        env = {OUT: str(callmap.resolve()), FILES: os.pathsep.join(self.spec["paths"])} if callmap else {}
        plugin = ["-p", "mutation.callmap"] if callmap else []
        code, _ = self._run(pytest_args(self.spec["tests"], plugin), timeout=None, env=env, loaded=loaded)
        if code == 0:
            self._preload(loaded.read_text().split())
        return code

    def run(self, tests: list[str], timeout: float) -> tuple[bool, str]:
        """(killed, output) of one mutant's selection (the file on disk is the mutant)."""
        if not tests:
            return False, NO_TEST
        code, output = self._run(pytest_args(tests, []), timeout=timeout)
        return code != 0, output

    def _preload(self, names: list[str]) -> None:
        if any(n.split(".")[0] == "wcnav" for n in sys.modules):
            raise RuntimeError("the fork server imported wcnav: its children would not import the mutant")
        for name in names:
            try:
                importlib.import_module(name)
            except Exception:       # a module that only imports in its own context: the child imports it
                pass
        if threading.active_count() > 1:
            raise RuntimeError("a preloaded module started a thread: forking would copy a locked state")

    def _run(self, args: list[str], timeout: float | None, env: dict | None = None,
             loaded: Path | None = None) -> tuple[int, str]:
        """Fork, run pytest in the child, wait up to ``timeout`` s; (exit status, the output's tail)."""
        clear_numba_cache(self.cache, self.spec)
        for p in self.spec["paths"]:
            src = self.tree / p
            for pyc in (src.parent / "__pycache__").glob(f"{src.stem}.*.pyc"):
                pyc.unlink()
        log = self.work / f"out-{self.key}.txt"
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:                                                   # the child: never returns
            status = 3
            try:
                os.setpgid(0, 0)
                ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)   # dies with the server
                fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
                os.dup2(fd, 1)
                os.dup2(fd, 2)
                os.environ.update(env or {})
                os.chdir(self.tree)
                sys.path.insert(0, str(self.tree))
                import pytest
                status = int(pytest.main(args))
                if loaded is not None:
                    outside = [n for n, m in list(sys.modules.items()) if n.split(".")[0] not in _LOCAL
                               and not str(getattr(m, "__file__", None) or "").startswith(str(self.tree))]
                    loaded.write_text("\n".join(outside))
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(status)
        try:
            os.setpgid(pid, pid)                      # also here: a timeout may come before the child's own
        except OSError:
            pass
        pidfd = os.pidfd_open(pid)
        try:
            ready = _wait(pidfd, pid, timeout)
            if not ready:
                os.killpg(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
        finally:
            os.close(pidfd)
        output = log.read_text(errors="replace")[-4000:]
        if not ready:
            return -signal.SIGKILL, "timeout"
        return os.waitstatus_to_exitcode(status), output


WALL_FACTOR = 10.0   # a child's wall time past this many times its timeout: killed even if it spends no CPU
POLL_S = 1.0


def _cpu_s(pid: int) -> float:
    """CPU seconds of process ``pid`` and of its children it has waited for (/proc/PID/stat: utime,
    stime, cutime, cstime); 0 if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return sum(int(v) for v in fields[11:15]) / os.sysconf("SC_CLK_TCK")


def _wait(pidfd: int, pid: int, timeout: float | None) -> bool:
    """Wait for the child; False once it has spent ``timeout`` s of CPU, or ``WALL_FACTOR`` times that of
    wall time (a child that blocks). The timeout is CPU time so that a loaded machine, where a child at
    group niceness 19 gets 1-2 % of a core, does not turn a slow survivor into a timed-out kill."""
    if timeout is None:
        select.select([pidfd], [], [])
        return True
    wall_end = time.monotonic() + WALL_FACTOR * timeout
    while True:
        ready, _, _ = select.select([pidfd], [], [], POLL_S)
        if ready:
            return True
        if _cpu_s(pid) >= timeout or time.monotonic() >= wall_end:
            return False
