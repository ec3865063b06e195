"""The agent protocol (docs/agents.md): invariants every registered agent keeps, an agent with no
telemetry through run / suite / replay, agents chosen by name and entry point, and an AgentSpec
that carries no truth."""
from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
from distributions import installed

import wcnav
from wcnav import cli, paths
from wcnav.agent import registry
from wcnav.agent.protocol import AgentSpec, Telemetry, telemetry
from wcnav.config import ConfigError, load_scenario
from wcnav.engines import ENGINES
from wcnav.execution import replay

BLIND = "agent_fixtures:blind"
AGENTS = sorted(registry.names()) + [BLIND]
SCENARIOS = paths.shipped_names("scenario")
SECONDS = 0.6


def _short(name, kind, engine="kinematic"):
    return load_scenario(name, {"agent.kind": kind, "time_limit": SECONDS}, seed=0)


def _actions(kind, steps=8, seed=0):
    sc = _short("paper-fig5", kind)
    env = wcnav.load(sc, engine="kinematic", seed=seed)
    agent = registry.build(AgentSpec.from_scenario(sc), seed)
    agent.reset()
    ts = env.reset()
    out = []
    for _ in range(steps):
        a = np.asarray(agent(ts), float)
        out.append((a.copy(), telemetry(agent)))
        if ts.last():
            break
        ts = env.step(a)
    return env, out


@pytest.mark.parametrize("kind", AGENTS)
def test_same_seed_same_actions(kind):
    _, a = _actions(kind)
    _, b = _actions(kind)
    assert len(a) == len(b) > 1
    for (x, _), (y, _) in zip(a, b):
        assert x.tobytes() == y.tobytes()


@pytest.mark.parametrize("kind", AGENTS)
def test_actions_within_the_action_spec_and_telemetry_typed(kind):
    env, steps = _actions(kind)
    spec = env.action_spec()
    for action, tel in steps:
        assert action.shape == spec.shape and np.all(np.isfinite(action))
        assert np.all(action >= spec.minimum) and np.all(action <= spec.maximum)
        assert isinstance(tel, Telemetry)
        for name, shape in (("estimate", (3,)), ("odometry", (3,)), ("estimate_cov", (3, 3))):
            v = getattr(tel, name)
            assert v is None or (np.asarray(v).shape == shape and np.all(np.isfinite(v)))
        if tel.particles is not None:
            assert tel.particles.ndim == 2 and tel.particles.shape[1] == 3
            if tel.weights is not None:
                assert tel.weights.shape == (len(tel.particles),) and math.isclose(tel.weights.sum(), 1.0)
        assert tel.zone is None or (tel.zone.ndim == 2 and tel.zone.shape[1] == 2)
        assert tel.mode is None or isinstance(tel.mode, str)
        assert isinstance(tel.events, tuple) and all(isinstance(e, str) for e in tel.events)
        assert all(isinstance(k, str) and math.isfinite(v) for k, v in tel.scalars.items())
        assert tel.arrived in (None, True, False)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("kind", AGENTS)
def test_first_seconds_of_every_shipped_scenario(kind, engine):
    for name in SCENARIOS:
        r = wcnav.run(name, seed=0, engine=engine, log=False, plot=False,
                      overrides={"agent.kind": kind, "time_limit": SECONDS})
        assert r["agent"]["kind"] == kind and r["metrics"]["sim_time_s"] > 0, name
        assert set(r["unavailable"]).isdisjoint(r["metrics"])


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("kind", AGENTS)
def test_logs_and_replays_exactly(kind, engine, tmp_path):
    out = tmp_path / "run"
    r = wcnav.run("paper-fig3", seed=1, engine=engine, out=out, plot=False,
                  overrides={"agent.kind": kind, "time_limit": 1.5})
    rp = replay.run(out / "run.mcap", trust=True)          # our own log (BLIND is a module:factory)
    assert rp.identical and rp.steps == round(r["metrics"]["sim_time_s"] / 0.1) + 1
    assert rp.agent["kind"] == kind


def test_an_agent_without_telemetry_through_run_suite_and_replay(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(out),
                     "--set", f"agent.kind={BLIND}", "--set", "time_limit=3"])
    assert code in (0, 1)
    res = json.loads((out / "result.json").read_text())
    assert res["agent"] == {"kind": BLIND, "entry_point": BLIND, "source": "module:factory", "version": "unknown"}
    from wcnav.metrics.run import NEEDS  # with the evo metrics of each track
    assert set(res["unavailable"]) == set(NEEDS) >= {"est_rmse_m", "est_final_error_m", "odom_rmse_m",
                                                     "odom_final_error_m", "mode_switches", "est_anees",
                                                     "est_nees_in_95_frac", "est_consistency",
                                                     "est_ape_rot_rmse_deg", "odom_drift_pct_5m"}
    assert not set(res["unavailable"]) & set(res["metrics"])
    assert "not available" in capsys.readouterr().out
    # a log without estimate, odometry, particles or zone topics, which replays exactly
    log = wcnav.logs.reader.read(out / "run.mcap")
    assert {"/chair/estimate", "/chair/odometry", "/pf/particles", "/dvz/zone"}.isdisjoint(log.topics)
    assert cli.main(["replay", str(out / "run.mcap"), "--trust-log"]) == 0
    # what-if: the paper agent on the blind agent's observations, and the other way round
    assert cli.main(["replay", str(out / "run.mcap"), "--set", "agent.kind=paper", "--out", str(tmp_path / "w")]) == 0
    w = json.loads((tmp_path / "w" / "result.json").read_text())
    assert w["agent"]["kind"] == "paper" and "est_rmse_m" in w["metrics"]["replayed"]
    assert "est_rmse_m" not in w["metrics"]["logged"]
    # a suite sweeping agent.kind
    suite = tmp_path / "agents.toml"
    suite.write_text(textwrap.dedent(f"""\
        name = "agents"
        scenarios = ["paper-fig3"]
        engine = "kinematic"
        [matrix]
        "agent.kind" = ["paper", "{BLIND}"]
        time_limit = [2.0]
        """))
    code = cli.main(["suite", str(suite), "--jobs", "1", "--out", str(tmp_path / "suite"), "--no-log"])
    assert code in (0, 1)
    lines = [json.loads(x) for x in (tmp_path / "suite" / "results.jsonl").read_text().splitlines()]
    kinds = {r["agent"]["kind"]: r for r in lines}
    assert set(kinds) == {"paper", BLIND}
    assert kinds["paper"]["unavailable"] == [] and "est_rmse_m" in kinds["paper"]["metrics"]
    assert "est_rmse_m" in kinds[BLIND]["unavailable"] and "est_rmse_m" not in kinds[BLIND]["metrics"]


def test_a_criterion_on_an_unavailable_metric_fails_with_a_reason():
    r = wcnav.run("paper-fig3", engine="kinematic", log=False, plot=False,
                  overrides={"agent.kind": BLIND, "time_limit": 1, "pass.max_est_rmse": 0.5,
                             "pass.reach_target": False})
    assert [f["criterion"] for f in r["failures"]] == ["max_est_rmse"]
    assert r["failures"][0]["value"] is None and "est_rmse_m not available" in r["failures"][0]["reason"]


@pytest.mark.parametrize("setting, needle", [
    ("agent.kind=nosuchagent", "agent.kind: no agent 'nosuchagent'"),
    ("agent.kind=no_such_module:factory", "cannot import no_such_module"),
    ("agent.kind=agent_fixtures:nothing", "has no nothing"),
    ("agent.params.speed=7", "agent.params.speed"),
    ("agent.params.sped=0.5", "agent.params.sped: unknown key"),
])
def test_a_bad_agent_is_one_line_and_exit_2(setting, needle, tmp_path, capsys):
    extra = ["--set", "agent.kind=agent_fixtures:with_params"] if setting.startswith("agent.params") else []
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(tmp_path), *extra, "--set", setting])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1, err


def test_the_paper_agent_takes_no_params():
    with pytest.raises(ConfigError, match="agent.params.x: unknown key"):
        wcnav.make_agent("paper-fig3", overrides={"agent.params.x": 1})


def test_agent_params_reach_the_agent():
    a = wcnav.make_agent("paper-fig3", overrides={"agent.kind": "agent_fixtures:with_params",
                                                  "agent.params.speed": 0.5})
    assert a.w == 0.5 * load_scenario("paper-fig3").chair.max_wheel_speed


def test_entry_point_agents_are_discovered(tmp_path, monkeypatch, capsys):
    installed(tmp_path, "wcnav-test-agents", "[wcnav.agents]\nblind-ep = agent_fixtures:blind\n", version="1.2.3")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert registry.names()["blind-ep"] == "agent_fixtures:blind"
    assert registry.info("blind-ep").as_dict() == {"kind": "blind-ep", "entry_point": "agent_fixtures:blind",
                                                   "source": "entry point", "version": "1.2.3"}
    r = wcnav.run("paper-fig3", engine="kinematic", log=False, plot=False,
                  overrides={"agent.kind": "blind-ep", "time_limit": 0.5})
    assert r["agent"]["version"] == "1.2.3"
    assert cli.main(["agents"]) == 0 and "blind-ep" in capsys.readouterr().out


# -- what an agent may know: no truth

TRUTH = {                 # each a change of the world's truth, with the agent's knowledge unchanged
    "chair.errors.left_radius_scale": 1.02, "chair.errors.right_radius_scale": 0.97,
    "chair.errors.track_scale": 1.05, "chair.errors.initial_pose_std": [0.1, 0.1, 0.02],
    "chair.errors.wheel_slip_std": 0.05, "physics.timestep": 0.001,
    "physics.disturbances.roughness_height": 0.01, "physics.disturbances.random_patches": 3,
    "physics.disturbances.caster_swivel": 1.0, "physics.disturbances.occupant_mass": 120.0,
    "physics.disturbances.occupant_com": [0.1, 0.05, 0.6], "physics.disturbances.occupant_mass_std": 5.0,
    "floor.friction": 0.4, "floor.patches": [{"center": [1.0, 1.0], "size": [1.0, 1.0], "friction": 0.2}],
    "kinematic_substep": 0.005, "pass.min_clearance": 0.1,
}


def _spec(overrides=None):
    return AgentSpec.from_scenario(load_scenario("paper-fig5", overrides))


@pytest.mark.parametrize("key", sorted(TRUTH))
def test_changing_a_truth_field_leaves_the_agent_spec_unchanged(key):
    assert _spec({key: TRUTH[key]}) == _spec()


def test_unknown_obstacles_are_not_in_the_agent_spec():
    sc = load_scenario("paper-fig5")
    data = sc.model_dump(by_alias=True, mode="json")
    data["obstacles"].append({"kind": "cylinder", "center": [9.0, 9.0], "radius": 0.2, "known": False})
    from wcnav.config import scenario_from_dict
    assert AgentSpec.from_scenario(scenario_from_dict(data)) == AgentSpec.from_scenario(sc)
    moved = [dict(o, center=[o["center"][0] + 0.1, o["center"][1]]) if not o.get("known", True) and "center" in o
             else o for o in data["obstacles"]]
    assert AgentSpec.from_scenario(scenario_from_dict({**data, "obstacles": moved})) == AgentSpec.from_scenario(sc)
    assert _spec().chair.errors is None


@pytest.mark.parametrize("key, value", [("target.x", 7.5), ("chair.track", 0.6), ("sensors.max_range", 3.0),
                                        ("agent.stop_radius", 0.2), ("start.theta", 0.1),
                                        ("chair.errors.encoder_ticks_per_rev", 1024)])
def test_what_the_chair_knows_is_in_the_agent_spec(key, value):
    assert _spec({key: value}) != _spec()


def test_the_example_in_docs_agents_md_is_the_example_package_and_runs_and_replays(tmp_path, monkeypatch):
    root = Path(__file__).parents[1]
    text = (root / "docs" / "agents.md").read_text()
    code = text.split("## A complete example")[1].split("```python\n")[1].split("```")[0]
    assert code == (root / "examples" / "custom_agent" / "wcnav_pursuit" / "agent.py").read_text()
    pkg = tmp_path / "my_pkg"              # as a module:factory kind, installed or not
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "nav.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "run"
    r = wcnav.run("paper-fig3", engine="kinematic", out=out, plot=False,
                  overrides={"agent.kind": "my_pkg.nav:make_agent", "agent.params.speed": 0.3})
    assert set(r["unavailable"]) == {"est_anees", "est_nees_in_95_frac", "est_consistency"}   # no estimate_cov
    assert r["metrics"]["est_rmse_m"] == r["metrics"]["odom_rmse_m"]
    assert not any(k.startswith("pf_") for k in r["metrics"])
    assert r["stop"] in ("collision", "reached_target", "stopped")   # no obstacle avoidance: it goes straight
    assert r["metrics"]["path_length_m"] > 1.0
    assert replay.run(out / "run.mcap", trust=True).identical


@pytest.mark.parametrize("kind", ["paper", BLIND])
@pytest.mark.parametrize("engine", ENGINES)
def test_every_json_message_validates_against_the_schema_in_its_log(kind, engine, tmp_path):
    """The schemas are generated from Telemetry and GroundTruth; jsonschema checks the messages."""
    jsonschema = pytest.importorskip("jsonschema")
    from mcap.reader import make_reader
    wcnav.run("paper-fig3", engine=engine, out=tmp_path, plot=False, overrides={"agent.kind": kind, "time_limit": 1})
    with open(tmp_path / "run.mcap", "rb") as f:
        seen = set()
        for schema, channel, msg in make_reader(f).iter_messages():
            if channel.message_encoding != "json":
                continue
            jsonschema.validate(json.loads(msg.data), json.loads(schema.data))
            seen.add(schema.name)
    assert {"wcnav.Observation", "wcnav.AgentState", "wcnav.GroundTruth"} <= seen
