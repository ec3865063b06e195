"""Replay's comparison and what-if summary (wcnav.execution.replay) from their docstrings, on a
scripted log world: the first step that differs (estimate, command or mode) and the first whose
command differs, what is recorded when the agent or the log gives no estimate, the open-loop
world's exhaustion, and the what-if result's command, mode and metric fields worked by hand.
Written against the mutation audit of ``replay`` (docs/testing.md); each test names the mutants
it was seen to kill."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from wcnav.agent.protocol import Telemetry
from wcnav.config import load_scenario
from wcnav.execution import replay
from wcnav.world.truth import GroundTruth


class ScriptedLog:
    """A LogWorld's interface over a list of (t_ns, logged state, truth)."""

    def __init__(self, states):
        self.steps = [(t, None, st, GroundTruth.at_pose(*g)) for t, st, g in states]
        self.i = 0

    @property
    def current(self):
        return self.steps[self.i]

    @property
    def exhausted(self):
        return self.i >= len(self.steps) - 1


def drive(logged, replayed):
    """Feed _Compare the replayed (action, telemetry) against the logged states; the Replay and
    what each step returned."""
    world = ScriptedLog(logged)
    rp = replay.Replay(log=None, scenario=None, seed=0, overrides={})
    cmp_ = replay._Compare(rp, world)
    ends = []
    for k, (action, tel) in enumerate(replayed):
        world.i = k
        ends.append(cmp_.step(None, action, tel, None))
    return rp, ends


def state(action, estimate=None, mode="goal", odometry=None):
    st = {"action": list(action), "mode": mode}
    if estimate is not None:
        st["estimate"] = list(estimate)
    if odometry is not None:
        st["odometry"] = list(odometry)
    return st


def test_the_first_difference_and_the_first_command_difference_are_kept_apart():
    """Step 2's mode differs, step 3's estimate, step 4's command: the mismatch is step 2 (mode only),
    the command mismatch step 4; later differences change neither. Kills the ``is None`` guards
    (``or`` -> ``and``), the step index (``len - 1``) and each field's comparison."""
    n = 7
    logged = [(k * 100_000_000, state([1.0, 2.0], [k, 0.0, 0.1]), (k, 0.0, 0.0)) for k in range(n)]
    replayed = []
    for k in range(n):
        action = [1.0, 2.0] if k < 4 else [1.0, 2.5]
        est = [k, 0.0, 0.1] if k != 3 else [k, 1e-9, 0.1]
        replayed.append((np.array(action), Telemetry(estimate=np.array(est), mode="avoid" if k == 2 else "goal")))
    rp, ends = drive(logged, replayed)
    assert rp.mismatch == {"step": 2, "t": 0.2, "mode": ("goal", "avoid")}
    assert rp.command_mismatch == {"step": 4, "t": 0.4, "action": ([1.0, 2.0], [1.0, 2.5])}
    assert not rp.identical and rp.steps == n
    assert ends == [False] * (n - 1) + [True]
    assert rp.t == pytest.approx([k / 10 for k in range(n)])
    assert rp.truth == [(float(k), 0.0, 0.0) for k in range(n)]
    # the estimate alone
    replayed[2] = (replayed[2][0], Telemetry(estimate=replayed[2][1].estimate, mode="goal"))
    rp, _ = drive(logged, replayed)
    assert rp.mismatch == {"step": 3, "t": pytest.approx(0.3), "estimate": ([3, 0.0, 0.1], [3, 1e-9, 0.1])}
    # the command first: both at once
    replayed[3] = (np.array([0.0, 2.0]), Telemetry(estimate=np.array([3, 0.0, 0.1]), mode="goal"))
    rp, _ = drive(logged, replayed)
    assert rp.mismatch["step"] == rp.command_mismatch["step"] == 3 and set(rp.mismatch) == {"step", "t", "action"}


def test_the_same_run_is_identical_and_an_estimate_either_side_does_not_give_is_not_compared():
    """Equal commands, modes and estimates: identical (no steps: not identical). An agent without an
    estimate records NaN and is not compared; a logged state without one is not compared either, and
    its logged odometry falls back to the logged estimate, then NaN."""
    logged = [(k, state([0.5, 0.5], [0.0, 0.0, 0.0] if k < 2 else None, odometry=[9, 9, 9] if k == 0 else None),
               (0.0, 0.0, 0.0)) for k in range(4)]
    replayed = [(np.array([0.5, 0.5]), Telemetry(estimate=np.zeros(3) if k % 2 == 0 else None, mode="goal"))
                for k in range(4)]
    rp, _ = drive(logged, replayed)
    assert rp.identical and rp.mismatch is None and rp.command_mismatch is None
    assert [math.isnan(e[0]) for e in rp.estimate] == [False, True, False, True]
    assert rp.logged_odometry[0] == [9, 9, 9] and rp.logged_odometry[1] == [0.0, 0.0, 0.0]
    assert all(math.isnan(v) for v in rp.logged_odometry[2]) and all(math.isnan(v) for v in rp.logged_estimate[3])
    assert not replay.Replay(log=None, scenario=None, seed=0, overrides={}).identical
    assert replay._same([1.0, -0.0], [1.0, 0.0]) and not replay._same([1.0], [1.0, 2.0])
    assert not replay._same([1.0, 2.0], [1.0, 2.0 + 1e-15])


def test_the_what_if_summary_counts_commands_modes_and_deltas(tmp_path):
    """what_if: commands identical iff no command mismatch, the first divergence's time, the
    fraction of steps whose mode agrees, the replayed metrics minus the logged ones, the steps and the
    last time; result.json holds the same. Kills the mean's comparison (``==`` -> ``!=``), the delta's
    sign and the sim time's index."""
    sc = load_scenario("paper-fig3")
    n = 10
    truth = [(0.1 * k, 0.0, 0.0) for k in range(n)]
    logged_est = [(0.1 * k, 0.05, 0.0) for k in range(n)]
    replayed_est = [(0.1 * k, 0.02, 0.0) for k in range(n)]
    odo = [(0.1 * k, 0.1, 0.0) for k in range(n)]
    rp = replay.Replay(log=SimpleNamespace(path=tmp_path / "run.mcap", run={"engine": "kinematic"}), scenario=sc,
                       seed=3, overrides={"agent.localization.particles": 200})
    rp.t = [0.1 * k for k in range(n)]
    rp.truth, rp.logged_estimate, rp.estimate = truth, logged_est, replayed_est
    rp.odometry = rp.logged_odometry = odo
    rp.mode = ["goal"] * 7 + ["avoid"] * 3
    rp.logged_mode = ["goal"] * n
    rp.command_mismatch = {"step": 4, "t": 0.4, "action": ([0, 0], [1, 1])}
    res = replay.what_if(rp, tmp_path / "out")
    assert res["commands_identical"] is False and res["first_command_divergence_s"] == 0.4
    assert res["mode_agreement"] == pytest.approx(0.7)
    assert res["steps"] == n and res["sim_time_s"] == pytest.approx(0.9)
    assert res["metrics"]["logged"]["est_rmse_m"] == pytest.approx(0.05)
    assert res["metrics"]["replayed"]["est_rmse_m"] == pytest.approx(0.02)
    assert res["metrics"]["delta"]["est_rmse_m"] == pytest.approx(-0.03)
    assert res["overrides"] == {"agent.localization.particles": "200"} and res["open_loop"] is True
    assert json.loads((tmp_path / "out" / "result.json").read_text())["mode_agreement"] == pytest.approx(0.7)
    assert (tmp_path / "out" / "whatif.png").stat().st_size > 0
    rp.command_mismatch, rp.mode = None, [None] * n
    res = replay.what_if(rp, tmp_path / "out2")
    assert res["commands_identical"] is True and res["first_command_divergence_s"] is None
    assert res["mode_agreement"] is None


def test_the_what_if_plot_draws_each_track_where_it_is(tmp_path, monkeypatch):
    """plot(): the logged ground truth, odometry and estimate and the replayed estimate, each drawn as
    its own x against its own y. Kills the logged odometry's ``[:, 1]`` -> ``[:, 0]`` (x against x)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.axes import Axes
    drawn = {}
    real = Axes.plot

    def record(ax, *args, **kw):
        if "label" in kw and len(args) >= 2:
            drawn[kw["label"]] = (np.asarray(args[0], float), np.asarray(args[1], float))
        return real(ax, *args, **kw)

    monkeypatch.setattr(Axes, "plot", record)
    n = 6
    tracks = {"ground truth (logged)": [(0.1 * k, 1.0 + 0.2 * k, 0.0) for k in range(n)],
              "odometry (logged)": [(0.1 * k, 2.0 - 0.3 * k, 0.0) for k in range(n)],
              "estimate (logged)": [(0.2 * k, 0.5 * k, 0.0) for k in range(n)],
              "estimate (replayed)": [(0.3 * k, -0.4 * k, 0.0) for k in range(n)]}
    rp = replay.Replay(log=None, scenario=load_scenario("paper-fig3"), seed=0, overrides={})
    rp.t = [0.1 * k for k in range(n)]
    rp.truth, rp.logged_odometry = tracks["ground truth (logged)"], tracks["odometry (logged)"]
    rp.logged_estimate, rp.estimate = tracks["estimate (logged)"], tracks["estimate (replayed)"]
    replay.plot(rp, tmp_path / "whatif.png")
    for label, track in tracks.items():
        xy = np.asarray(track)[:, :2]
        np.testing.assert_array_equal(drawn[label][0], xy[:, 0])
        np.testing.assert_array_equal(drawn[label][1], xy[:, 1])
