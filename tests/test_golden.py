"""Performance work must not change results: the same seed gives the same result objects as
before it (``tests/data/golden-results.jsonl``, written by ``python tests/test_golden.py --write``
from the commit before an optimization). This is a regression guard, not an oracle: when a
change is *meant* to change behaviour, regenerate the file in that change and say so."""
import json
import sys
from pathlib import Path

import mujoco
import pytest

import wcnav

GOLDEN = Path(__file__).parent / "data" / "golden-results.jsonl"
RUNS = [(sc, seed, "kinematic") for sc in ("paper-fig3", "paper-fig4", "paper-fig5", "hallway") for seed in (0, 1)]
RUNS.append(("paper-fig3", 0, "physics"))


def compute(scenario, seed, engine):
    r = wcnav.run(scenario, seed=seed, engine=engine, log=False, plot=False)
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
    assert got == want


if __name__ == "__main__" and "--write" in sys.argv:
    GOLDEN.write_text("".join(json.dumps(compute(*r), sort_keys=True) + "\n" for r in RUNS))
