"""The agent API's contracts from their docstrings (wcnav.agent.protocol, registry, stacks; docs/agents.md),
each checked in-process and fast: which Telemetry fields count as given, the telemetry and attachments
an agent without them has, what an AgentSpec takes from a scenario, how a kind resolves, the one-line
errors of a bad kind or factory, and which localizer each shipped stack puts under the paper's
controllers. Written against the mutation audit of ``agent_api`` (docs/testing.md); each test names
the mutants it was seen to kill."""
import sys
import types

import numpy as np
import pytest
from distributions import installed

from wcnav import config
from wcnav.agent import protocol, registry, stacks
from wcnav.agent.fault import AGENT_CRASHED, AgentFault
from wcnav.agent.localizers.dead_reckoning import DeadReckoning
from wcnav.agent.localizers.kalman import EKFLocalizer, UKFLocalizer
from wcnav.agent.localizers.particle import ParticleLocalizer
from wcnav.agent.protocol import AgentSpec, Telemetry
from wcnav.config import ConfigError, load_scenario


def test_telemetry_gives_exactly_its_fields_that_are_set():
    """given(): the KINDS fields that are not None, less events and scalars when empty (every field,
    one at a time). Kills ``is not None`` -> ``is None`` and the discards' ``not``."""
    assert Telemetry().given() == set()
    values = {"estimate": np.zeros(3), "estimate_cov": np.eye(3), "odometry": np.zeros(3),
              "particles": np.zeros((2, 3)), "weights": np.ones(2) / 2, "mode": "goal", "events": ("x",),
              "zone": np.zeros((3, 2)), "scalars": {"u": 0.0}, "arrived": False}
    assert set(values) == set(Telemetry.KINDS)
    for name, value in values.items():
        assert Telemetry(**{name: value}).given() == {name}
    assert Telemetry(**values).given() == set(values)
    assert Telemetry(events=(), scalars={}, arrived=True).given() == {"arrived"}


def test_an_agent_without_telemetry_or_attachments_gives_none_and_a_wrong_type_is_named():
    """telemetry(agent): the agent's own, an empty Telemetry without the method, TypeError naming the
    class and the type otherwise; attachments(agent): a copy of its dict, {} without the method."""
    class Bare:
        def reset(self):
            pass

        def __call__(self, ts):
            return np.zeros(2)

    class Full(Bare):
        files = {"a.txt": "x"}

        def telemetry(self):
            return Telemetry(mode="goal")

        def attachments(self):
            return self.files

    class Wrong(Bare):
        def telemetry(self):
            return {"mode": "goal"}

    assert protocol.telemetry(Bare()) == Telemetry() and protocol.telemetry(Bare()).given() == set()
    assert protocol.telemetry(Full()).mode == "goal"
    with pytest.raises(TypeError, match=r"Wrong.telemetry\(\) returned dict, not wcnav.Telemetry"):
        protocol.telemetry(Wrong())
    full = Full()
    got = protocol.attachments(full)
    assert got == {"a.txt": "x"} and got is not full.files
    assert protocol.attachments(Bare()) == {}
    assert isinstance(Full(), protocol.Agent) and not isinstance(object(), protocol.Agent)


def test_an_agent_spec_is_what_the_chair_knows():
    """from_scenario: the chair without its errors, the known obstacles only (in order), the encoders'
    ticks from the errors, start / target / waypoints copied, the control period a float, the
    [agent] table; with an engine, that world's sonar model (wcnav.engines.sonar_model)."""
    over = {"obstacles": [{"kind": "cylinder", "center": [1, 1], "radius": 0.2},
                          {"kind": "box", "center": [2, 0], "size": [0.5, 0.5], "known": False},
                          {"kind": "wall", "start": [0, 3], "end": [3, 3], "thickness": 0.1}],
            "waypoints": [[1.0, 2.0], [3.0, 1.0]], "agent.params.k": 3}
    sc = load_scenario("paper-fig3", over)
    spec = AgentSpec.from_scenario(sc)
    assert spec.scenario == sc.name and spec.chair.errors is None and sc.chair.errors is not None
    assert spec.encoder_ticks_per_rev == sc.chair.errors.encoder_ticks_per_rev
    assert [o.kind for o in spec.known_map] == ["cylinder", "wall"]
    assert spec.waypoints == ((1.0, 2.0), (3.0, 1.0))
    assert spec.start == sc.start and spec.target == sc.target
    assert isinstance(spec.control_period, float) and spec.control_period == sc.agent.control_period
    assert spec.params == {"k": 3} and spec.params is not spec.agent.params
    assert spec.sensors.model == sc.sensors.model
    from wcnav.engines import sonar_model
    for engine in ("kinematic", "physics"):
        assert AgentSpec.from_scenario(sc, engine).sensors.model == sonar_model(sc.sensors, engine)


def test_a_kind_resolves_to_its_source_and_a_bad_one_is_one_line():
    """info(): shipped kinds (wcnav's version), ``module:factory`` (both parts needed); anything else an
    AgentError listing the registered kinds."""
    for kind, ref in registry.SHIPPED.items():
        i = registry.info(kind)
        assert (i.kind, i.entry_point, i.source) == (kind, ref, "shipped")
    assert registry.info("agent_fixtures:blind").source == "module:factory"
    assert registry.info("agent_fixtures:blind").as_dict()["entry_point"] == "agent_fixtures:blind"
    for bad in ("nosuch", ":blind", "agent_fixtures:", ":"):
        with pytest.raises(registry.AgentError, match="agent.kind: no agent") as e:
            registry.info(bad)
        assert "paper, paper-ekf, paper-ukf, odometry" in str(e.value) and "\n" not in str(e.value)
    assert list(registry.names())[:4] == list(registry.SHIPPED)


def _spec(kind: str, params: dict | None = None) -> AgentSpec:
    over = {"agent.kind": kind, **({f"agent.params.{k}": v for k, v in (params or {}).items()})}
    return AgentSpec.from_scenario(load_scenario("paper-fig3", over))


@pytest.fixture
def module(monkeypatch):
    """A user's module ``wcnav_api_probe`` with factories that misbehave in each way."""
    m = types.ModuleType("wcnav_api_probe")

    class Good:
        def reset(self):
            pass

        def __call__(self, ts):
            return np.zeros(2)

    class NoReset:
        def __call__(self, ts):
            return np.zeros(2)

    def good(spec, seed):
        return Good()

    def raises(spec, seed):
        raise RuntimeError("boom")

    def exits(spec, seed):
        raise SystemExit(3)

    def bad_params(spec, seed):
        raise ConfigError("agent.params.x: bad")

    m.good, m.raises, m.exits, m.bad_params = good, raises, exits, bad_params
    m.no_reset = lambda spec, seed: NoReset()
    m.ns = types.SimpleNamespace(good=good)
    m.value = 3
    monkeypatch.setitem(sys.modules, "wcnav_api_probe", m)
    return m


def test_a_factory_is_imported_and_its_faults_are_the_agents(module):
    """factory(): a dotted attribute path; a missing module, attribute or a non-callable is an AgentError
    (bad input); build(): a user's factory that raises is agent_crashed (SystemExit too), a ConfigError
    it raises passes as it is, an agent without reset() is an AgentError."""
    assert registry.factory("wcnav_api_probe:good") is module.good
    assert registry.factory("wcnav_api_probe:ns.good") is module.good
    with pytest.raises(registry.AgentError, match="cannot import wcnav_no_such_module"):
        registry.factory("wcnav_no_such_module:f")
    with pytest.raises(registry.AgentError, match="wcnav_api_probe has no nothing"):
        registry.factory("wcnav_api_probe:nothing")
    with pytest.raises(registry.AgentError, match="is not callable"):
        registry.factory("wcnav_api_probe:value")
    agent = registry.build(_spec("wcnav_api_probe:good"), seed=4)
    assert callable(agent.reset)
    for name, text in (("raises", "RuntimeError: boom"), ("exits", "SystemExit(3)")):
        with pytest.raises(AgentFault) as e:
            registry.build(_spec(f"wcnav_api_probe:{name}"))
        assert e.value.stop == AGENT_CRASHED and e.value.field == "the factory" and e.value.value == f"raised {text}"
    with pytest.raises(ConfigError, match="agent.params.x: bad"):
        registry.build(_spec("wcnav_api_probe:bad_params"))
    with pytest.raises(registry.AgentError, match=r"the factory's agent has no reset\(\)"):
        registry.build(_spec("wcnav_api_probe:no_reset"))


def test_params_are_validated_by_the_factorys_model_only_for_shipped_agents():
    """validate_params: ``agent.params.KEY: unknown key (agent 'KIND')`` on an extra key, the
    model's message on a bad value; check_params: True for a shipped kind with a model (the Kalman
    stacks' KalmanParams), False for another kind (its module is not imported)."""
    with pytest.raises(registry.AgentError, match=r"^agent.params.x: unknown key \(agent 'paper'\)$"):
        registry.validate_params(registry.NoParams, _spec("paper", {"x": 1}))
    assert registry.check_params(_spec("paper")) is True
    assert registry.check_params(_spec("paper-ekf")) is True
    with pytest.raises(registry.AgentError, match="agent.params.lost_window"):
        registry.check_params(_spec("paper-ekf", {"lost_window": "many"}))
    assert registry.check_params(_spec("wcnav_api_probe_never_imported:f")) is False
    assert "wcnav_api_probe_never_imported" not in sys.modules


@pytest.mark.parametrize("kind, localizer", [("paper", ParticleLocalizer), ("paper-ekf", EKFLocalizer),
                                             ("paper-ukf", UKFLocalizer), ("odometry", DeadReckoning)])
def test_each_shipped_stack_is_the_paper_navigator_on_its_localizer(kind, localizer):
    """stacks: the shipped factories' localizers, their params_model, and the seed handed on."""
    agent = registry.build(_spec(kind), seed=7)
    assert type(agent.localizer) is localizer and agent.seed == 7
    model = registry.factory(kind).params_model
    assert model is (stacks.KalmanParams if kind.startswith("paper-") else registry.NoParams)
    if model is registry.NoParams:
        with pytest.raises(registry.AgentError, match=f"agent.params.x: unknown key \\(agent '{kind}'\\)"):
            registry.build(_spec(kind, {"x": 1}))


def test_agent_spec_from_scenario_copies_so_the_scenario_is_left_alone():
    """The spec's parts are copies: changing them leaves the scenario's models unchanged."""
    sc = load_scenario("paper-fig3", {"obstacles": [{"kind": "cylinder", "center": [1, 1], "radius": 0.2}]})
    spec = AgentSpec.from_scenario(sc)
    assert spec.known_map[0] is not sc.obstacles[0] and spec.start is not sc.start
    assert spec.sensors is not sc.sensors and spec.agent is not sc.agent
    assert isinstance(spec.known_map[0], config.Cylinder)
    # the agent's table is copied deeply: its nested tables too (kills model_copy(deep=True) -> False,
    # under which the spec's dvz table was the scenario's own object)
    assert spec.agent.dvz is not sc.agent.dvz and spec.agent.params is not sc.agent.params
    before = spec.agent.dvz.model_dump()
    sc.agent.params["x"] = 1
    sc.agent.dvz.k_u = 2.0 * sc.agent.dvz.k_u + 1.0
    assert spec.agent.dvz.model_dump() == before and "x" not in spec.agent.params


def test_only_the_wcnav_agents_group_names_agents(tmp_path, monkeypatch):
    """An installed distribution's entry points in other groups (sorting before and after
    ``wcnav.agents``) are no agents; its ``wcnav.agents`` ones are, with the distribution's version.
    Kills ``ep.group == GROUP`` -> ``>=`` / ``<=``, and the loop over a distribution's entry points
    dropped."""
    installed(tmp_path, "wcnav-api-groups", "[aaa.plugins]\nbefore-agents = agent_fixtures:blind\n"
              "[wcnav.agents]\napi-groups = agent_fixtures:blind\n"
              "[wcnav.zzz]\nafter-agents = agent_fixtures:blind\n", version="2.0.1")
    monkeypatch.syspath_prepend(str(tmp_path))
    names = registry.names()
    assert names["api-groups"] == "agent_fixtures:blind"
    assert "before-agents" not in names and "after-agents" not in names
    assert registry.info("api-groups").as_dict() == {"kind": "api-groups", "entry_point": "agent_fixtures:blind",
                                                     "source": "entry point", "version": "2.0.1"}
    for other in ("before-agents", "after-agents"):
        with pytest.raises(registry.AgentError, match="no agent"):
            registry.info(other)


def test_a_distribution_with_malformed_entry_points_is_skipped_not_fatal(tmp_path, monkeypatch):
    """An unrelated distribution whose entry_points.txt cannot be parsed (a line without ``=``:
    importlib.metadata raises TypeError) is skipped; the other distributions' agents are still found.
    Kills _entry_points' ``except Exception`` replaced by another exception type."""
    installed(tmp_path, "wcnav-api-bad-ep", "[wcnav.agents]\na line without an equals sign\n")
    installed(tmp_path, "wcnav-api-good-ep", "[wcnav.agents]\napi-good = agent_fixtures:blind\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert registry.names()["api-good"] == "agent_fixtures:blind"
    assert registry.info("paper").source == "shipped"


def test_a_bad_params_value_gets_the_models_message_and_only_an_extra_key_is_unknown():
    """validate_params: pydantic's own message for every error but ``extra_forbidden``, whose types
    sort on both sides of it (``bool_parsing`` before, ``missing`` after). Kills ``err["type"] ==
    "extra_forbidden"`` -> ``<=`` / ``>=`` / ``<`` / ``>`` (registry.py, validate_params)."""
    from agent_fixtures import ScriptParams
    with pytest.raises(registry.AgentError, match=r"^agent.params.declare: Input should be a valid boolean"):
        registry.validate_params(ScriptParams, _spec("agent_fixtures:scripted", {"distance": 1.0, "declare": "maybe"}))
    with pytest.raises(registry.AgentError, match=r"^agent.params.distance: Field required \(agent "):
        registry.validate_params(ScriptParams, _spec("agent_fixtures:scripted"))
    with pytest.raises(registry.AgentError, match=r"^agent.params.x: unknown key \(agent "):
        registry.validate_params(ScriptParams, _spec("agent_fixtures:scripted", {"distance": 1.0, "x": 1}))


def test_a_module_factorys_version_is_its_distributions_by_record(tmp_path, monkeypatch):
    """_dist_version: a distribution without top_level.txt owns the top-level names of its RECORD's
    paths — a package directory and a single ``.py`` module — and an unrelated distribution whose
    RECORD cannot be read (a row of four fields: importlib.metadata raises TypeError) is skipped.
    Kills ``f.parts[0]`` -> ``f.parts[1]`` / ``[-1]`` and ``except Exception`` replaced by another
    exception type (registry.py, _dist_version)."""
    good, bad = tmp_path / "good", tmp_path / "bad"
    good.mkdir()
    bad.mkdir()
    installed(good, "wcnav-api-rec", version="4.5.6",
              record="wcnav_api_rec_pkg/__init__.py,,\nwcnav_api_rec_single.py,,\n")
    (good / "wcnav_api_rec_pkg").mkdir()                 # the files exist (Python 3.12's files skips those that do not)
    (good / "wcnav_api_rec_pkg" / "__init__.py").write_text("")
    (good / "wcnav_api_rec_single.py").write_text("")
    installed(bad, "wcnav-api-broken-record", record="x.py,sha256=abc,3,an extra field\n")
    monkeypatch.syspath_prepend(str(good))
    monkeypatch.syspath_prepend(str(bad))                # searched first
    from importlib import metadata
    with pytest.raises(TypeError):                       # the premise: its RECORD does raise
        _ = metadata.distribution("wcnav-api-broken-record").files
    assert registry.info("wcnav_api_rec_pkg.sub:f").version == "4.5.6"
    assert registry.info("wcnav_api_rec_single:f").version == "4.5.6"
    assert registry.info("wcnav_api_rec_none:f").version == "unknown"


def test_only_an_entry_point_kind_is_named_with_its_entry_point(tmp_path, monkeypatch):
    """_named: a failing import of an entry point's module names the entry point; of a
    ``module:factory`` kind, the kind alone. Kills ``where.source == "entry point"`` -> ``!=``."""
    installed(tmp_path, "wcnav-api-missing", "[wcnav.agents]\napi-missing = wcnav_api_no_such_mod:f\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(registry.AgentError) as e:
        registry.factory("api-missing")
    assert str(e.value).startswith("agent.kind: 'api-missing' (entry point wcnav_api_no_such_mod:f): cannot import")
    with pytest.raises(registry.AgentError) as e:
        registry.factory("wcnav_api_no_such_mod:f")
    message = str(e.value)
    assert message.startswith("agent.kind: 'wcnav_api_no_such_mod:f': cannot import") and "entry point" not in message


@pytest.mark.parametrize("body, text", [("raise ValueError('boom')", "raised ValueError: boom"),
                                        ("raise SystemExit(3)", "raised SystemExit(3)")])
def test_a_module_that_raises_while_imported_is_the_agents_fault(tmp_path, monkeypatch, body, text):
    """factory(): whatever a user's module raises at import — SystemExit too — is an agent_crashed
    AgentFault saying what was raised. Kills ``isinstance(e, SystemExit)`` -> ``not isinstance``
    (the other branch: SystemExit's text as an exception's, and ``e.code`` of a ValueError)."""
    (tmp_path / "wcnav_api_import_raises.py").write_text(body + "\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "wcnav_api_import_raises", raising=False)
    with pytest.raises(AgentFault) as e:
        registry.factory("wcnav_api_import_raises:f")
    assert e.value.stop == AGENT_CRASHED and e.value.value == text
    assert e.value.field == "import of wcnav_api_import_raises"


def test_build_without_a_seed_is_seed_0():
    """build(spec)'s default seed is 0 (its signature, ``build(spec, seed=0)``). Kills the default
    0 -> 1."""
    assert registry.build(_spec("paper")).seed == 0
    assert registry.build(_spec("paper-ekf")).seed == 0


@pytest.mark.parametrize("factory", [stacks.paper, stacks.paper_ekf, stacks.paper_ukf, stacks.odometry])
def test_each_shipped_factory_without_a_seed_is_seed_0(factory):
    """The shipped factories' own default seed is 0 (``paper(spec, seed=0)``), as build's: a user who
    calls a factory directly gets the run of seed 0. Kills the default 0 -> 1 / -1 in stacks.py."""
    kind = {"paper": "paper", "paper_ekf": "paper-ekf", "paper_ukf": "paper-ukf", "odometry": "odometry"}
    assert factory(_spec(kind[factory.__name__])).seed == 0


def test_an_agent_spec_is_frozen_and_its_sensors_are_a_deep_copy():
    """AgentSpec is a frozen dataclass (the agent cannot rebind what the chair knows; kills
    ``frozen=True`` -> False), and its sensors table is the scenario's copied deeply (kills
    ``sensors.model_copy(deep=True)`` -> False: the layout list and the ultrasonic table were shared)."""
    import dataclasses
    sc = load_scenario("paper-fig3")
    spec = AgentSpec.from_scenario(sc)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.control_period = 1.0                      # type: ignore[misc]
    assert spec.sensors.layout is not sc.sensors.layout
    assert spec.sensors.ultrasonic is not sc.sensors.ultrasonic
    before = spec.sensors.model_dump()
    sc.sensors.layout.pop()
    assert spec.sensors.model_dump() == before


def test_of_two_bad_params_the_first_is_named():
    """validate_params names pydantic's first error (``e.errors()[0]``), the first field in the
    model's order; kills ``[0]`` -> ``[-1]``, which named the last."""
    with pytest.raises(registry.AgentError, match=r"agent\.params\.lost_window: ") as e:
        registry.build(_spec("paper-ekf", {"lost_window": 0, "ukf_alpha": 5.0}))
    assert "ukf_alpha" not in str(e.value)
