"""The bench's log figures are fair (bench/run.py ``log_pair``, docs/performance.md "Round 4
(2026-12-24): the log and memory"): after its warm-up, neither timed run, with the log or without, is the first to use
a compiled kernel, so the log's ratio is not the cost of loading (or, with a cold numba cache,
compiling) a kernel the warm-up did not reach."""
from __future__ import annotations

from numba.core.dispatcher import Dispatcher

import wcnav
from bench import run as bench
from wcnav.config import load_scenario


def _signatures() -> dict[str, int]:
    import sys
    return {f"{m}.{k}": len(v.signatures) for m, mod in list(sys.modules.items()) if m.startswith("wcnav")
            for k, v in vars(mod).items() if isinstance(v, Dispatcher)}


def test_the_timed_runs_use_no_compiled_kernel_for_the_first_time(tmp_path, monkeypatch):
    """A clutter room (the physics_overhead_monitor figure). Seen to fail with the warm-up of
    before (the same run cut at 0.5 s): its first timed run, the log's, was the first to read the
    four sensors at once (a second signature of ``geometry.kernels.cone_echo``, a C-contiguous
    output, and of ``agent.particle_filter._weigh_beam``), 2.5 s of compiling with a cold cache:
    ``physics_overhead_monitor`` 9.73 against 2.36 without the log. (Alone, this test also sees
    what the warm-up loads; after other tests in one process, the kernels may be loaded already.)"""
    new: list[dict] = []
    real = wcnav.run

    def run(*a, **k):
        before = _signatures()
        r = real(*a, **k)
        after = _signatures()
        new.append({name: n for name, n in after.items() if n > before.get(name, 0)})
        return r
    monkeypatch.setattr(wcnav, "run", run)
    walls, result = bench.log_pair(load_scenario("clutter", seed=0), 0, tmp_path)
    assert len(new) == 5
    assert new[1:] == [{}] * 4, new      # (alone, new[0] is what the warm-up loaded)
    assert set(walls) == {True, False} and result["metrics"]["sim_time_s"] > 30
