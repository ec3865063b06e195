"""Performance work must not change results: the same seed gives the same result objects as
before it (``tests/data/golden-results.jsonl``, written by ``python tests/test_golden.py --write``
from the commit before an optimization), down to a hash of every step of the trajectory trace
(the hashes in the file were computed at 8371b03, before the issue-8 optimizations). This is a
regression guard, not an oracle: when a change is *meant* to change behaviour, regenerate the
file in that change and say so."""
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pytest

import wcnav

GOLDEN = Path(__file__).parent / "data" / "golden-results.jsonl"
RUNS = [(sc, seed, "kinematic") for sc in ("paper-fig3", "paper-fig4", "paper-fig5", "hallway") for seed in (0, 1)]
RUNS.append(("paper-fig3", 0, "physics"))


def trace_sha256(trace_npz) -> str:
    """sha256 of every array of a run's trace.npz (truth, odometry, estimate, mode, t): bit for bit."""
    z = np.load(trace_npz)
    h = hashlib.sha256()
    for k in sorted(z.files):
        h.update(k.encode())
        h.update(np.ascontiguousarray(z[k]).tobytes())
    return h.hexdigest()


def compute(scenario, seed, engine):
    with tempfile.TemporaryDirectory() as out:
        r = wcnav.run(scenario, seed=seed, engine=engine, out=out, log=False, plot=False)
        r["_trace_sha256"] = trace_sha256(Path(out) / "trace.npz")
    r["metrics"].pop("wall_time_s")
    r["metrics"].pop("real_time_factor")
    r["_mujoco"] = mujoco.__version__
    return json.loads(json.dumps(r, sort_keys=True))


def golden():
    return [json.loads(line) for line in GOLDEN.read_text().splitlines()]


@pytest.mark.parametrize("index", range(len(RUNS)))
def test_same_seed_same_result_as_before_the_optimizations(index):
    want = golden()[index]
    scenario, seed, engine = RUNS[index]
    assert (want["scenario"], want["seed"], want["engine"]) == (scenario, seed, engine)
    if engine == "physics" and want["_mujoco"] != mujoco.__version__:
        pytest.skip(f"golden physics result is for MuJoCo {want['_mujoco']}, this is {mujoco.__version__}")
    got = compute(scenario, seed, engine)
    for k in set(got["metrics"]) - set(want["metrics"]):      # metrics added since: not compared
        got["metrics"].pop(k)
    for k in set(got) - set(want):                            # result fields added since (agent, unavailable)
        got.pop(k)
    assert got == want


if __name__ == "__main__" and "--write" in sys.argv:
    GOLDEN.write_text("".join(json.dumps(compute(*r), sort_keys=True) + "\n" for r in RUNS))
