"""The estimator agents closed loop (paper-ekf, paper-ukf, odometry), their consistency metrics,
the estimators suite's comparison, and a what-if replay with another agent kind."""
import json

import numpy as np
import pytest

import wcnav
from wcnav.agent import registry
from wcnav.config import load_scenario
from wcnav.execution import replay, suite
from wcnav.report import estimators


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("kind", ["paper-ekf", "paper-ukf"])
def test_kalman_agents_on_paper_fig5_end_within_04_m_and_beat_odometry(kind, seed):
    r = wcnav.run("paper-fig5", seed=seed, engine="kinematic", overrides={"agent.kind": kind}, log=False, plot=False)
    m = r["metrics"]
    assert r["agent"]["kind"] == kind
    assert m["est_final_error_m"] < 0.4
    assert m["est_rmse_m"] < m["odom_rmse_m"]
    assert m["collisions"] == 0 and m["reached_target"]
    assert 0.0 <= m["est_nees_in_95_frac"] <= 1.0 and m["est_anees"] > 0.0 and "est_consistency" in m


def run_offset(kind, dx, seed=0):
    """The hallway with the agent believing a start ``dx`` m along the corridor from the true one."""
    # measured on the paper navigator's path (agent.dvz.perception = "paper", no collision monitor):
    # with the median perception (issue 18) or the monitor (issue 23) the chair takes another path,
    # on which the 1 m short filter ends 1.2-1.4 m off without reporting itself lost (docs/estimators.md);
    # and with the paper's motion noise: with the measured one (the default since 2026-12-24, narrower
    # Q) the +1 m recovery is slower, 0.151 m (EKF) and 0.107 m (UKF) off at the end (docs/estimators.md)
    true_sc = load_scenario("hallway", {"agent.kind": kind, "agent.dvz.perception": "paper",
                                        "agent.safety.enabled": False,
                                        "agent.localization.motion_noise_from": "paper"}, seed=seed)
    believed = load_scenario(true_sc, {"start.x": true_sc.start.x + dx})
    env = wcnav.load(true_sc, engine="kinematic", seed=seed)
    agent = wcnav.make_agent(believed, seed=seed)
    agent.reset()
    ts, events, err = env.reset(), [], []
    while True:
        a = agent(ts)
        tel, gt = agent.telemetry(), env.ground_truth()
        events += [(float(ts.observation["time"]), e) for e in tel.events if e.startswith("localization")]
        err.append(np.hypot(tel.estimate[0] - gt.x, tel.estimate[1] - gt.y))
        if ts.last() or tel.arrived:
            return np.array(err), events
        ts = env.step(a)


@pytest.mark.parametrize("kind", ["paper-ekf", "paper-ukf"])
def test_hallway_started_1_m_off(kind):
    """Measured: believing itself 1 m further down the corridor, the filter recovers (the door
    jamb's echoes pull it back: under 0.1 m at the end, never lost); believing itself 1 m short,
    it does not recover — the side walls say nothing along the corridor and the jamb and end wall
    are gated — and reports itself lost, with the estimate then more than 1 m off."""
    err, events = run_offset(kind, +1.0)
    assert err[0] == pytest.approx(1.0, abs=0.05) and err[-1] < 0.1 and not events
    err, events = run_offset(kind, -1.0)
    assert err[-1] > 1.0
    assert events and events[0][1] == "localization lost"
    lost_at = int(round(events[0][0] / 0.1))
    assert err[lost_at] > 1.0                     # the report is right


def test_odometry_agent_is_dead_reckoning_with_a_covariance():
    r = wcnav.run("paper-fig3", seed=0, engine="kinematic", overrides={"agent.kind": "odometry"}, log=False, plot=False)
    m = r["metrics"]
    # the same dead reckoning computed twice (agent and evaluator): equal up to the last bits
    assert m["est_rmse_m"] == pytest.approx(m["odom_rmse_m"], rel=1e-12)
    assert m["est_final_error_m"] == pytest.approx(m["odom_final_error_m"], rel=1e-12)
    assert "est_anees" in m


def test_particle_filter_reports_its_covariance_and_consistency():
    r = wcnav.run("paper-fig3", seed=0, engine="kinematic", log=False, plot=False)
    assert {"est_anees", "est_nees_in_95_frac", "est_consistency"} <= set(r["metrics"])


def test_shipped_estimator_kinds_and_their_params():
    assert {"paper-ekf", "paper-ukf", "odometry"} <= set(registry.names())
    sc = load_scenario("paper-fig3", {"agent.kind": "paper-ekf", "agent.params.gate_probability": 0.95})
    agent = wcnav.make_agent(sc)
    assert agent.localizer.gate == pytest.approx(3.841, abs=1e-3)      # chi-square(1) 95 % quantile
    with pytest.raises(registry.AgentError, match="agent.params.gate: unknown key"):
        wcnav.make_agent(load_scenario("paper-fig3", {"agent.kind": "paper-ukf", "agent.params.gate": 3}))
    with pytest.raises(registry.AgentError, match="agent.params.x: unknown key"):
        wcnav.make_agent(load_scenario("paper-fig3", {"agent.kind": "odometry", "agent.params.x": 1}))


def test_estimators_summary_compares_the_kinds(tmp_path):
    spec = tmp_path / "mini.toml"
    spec.write_text('name = "mini"\nscenarios = ["paper-fig3"]\nseeds = [0]\nengine = "kinematic"\n'
                    '[matrix]\n"agent.kind" = ["paper", "paper-ekf", "odometry"]\n')
    out = tmp_path / "out"
    results = [r.to_json() for r in suite.run_suite(spec, out, jobs=1, log=False)]
    assert estimators.applies(results)
    rows = {r["kind"]: r for r in estimators.rows(results, out)}
    assert list(rows) == ["paper", "paper-ekf", "odometry"]
    for kind, row in rows.items():
        want = next(r for r in results if estimators.kind_of(r) == kind)["metrics"]
        assert row["rmse"] == (want["est_rmse_m"], want["est_rmse_m"]) and row["reached"] == 1
        assert row["anees"] == want["est_anees"]
    text = estimators.write(results, out)
    assert "| paper-ekf | 1 |" in text
    for kind in rows:
        assert (out / f"estimator_{kind}.png").stat().st_size > 0


def test_what_if_replay_with_another_agent_kind(tmp_path):
    wcnav.run("paper-fig3", seed=1, engine="kinematic", out=tmp_path / "run", log_particles="none", plot=False)
    rp = replay.run(tmp_path / "run" / "run.mcap", {"agent.kind": "paper-ukf"})
    assert rp.agent["kind"] == "paper-ukf" and rp.steps > 100 and not rp.identical
    res = replay.what_if(rp, tmp_path / "whatif")
    assert res["metrics"]["replayed"]["est_rmse_m"] < 0.2
    assert json.loads((tmp_path / "whatif" / "result.json").read_text())["agent"]["kind"] == "paper-ukf"
    assert (tmp_path / "whatif" / "whatif.png").exists()
