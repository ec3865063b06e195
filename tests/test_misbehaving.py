"""A stack that misbehaves gets a verdict that names what it did (issue 28, the first table);
wcnav itself never hangs, crashes or exits with the agent's status.

The agents are ``misbehaving_agents:faulty`` with ``[agent.params]`` saying how it misbehaves.
Each test was run against the code before the boundary existed and failed there (the bug it
catches is in its docstring)."""
from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pytest
from distributions import installed

from wcnav import Telemetry, cli
from wcnav.agent import registry
from wcnav.agent.fault import AgentFault, check_action, check_attachments, check_telemetry
from wcnav.execution.runner import run_episode

FAULTY = "misbehaving_agents:faulty"


def run(tmp_path, params, process="in", time_limit=3.0, **kw):
    """One kinematic run of the faulty agent; result.json read back from its folder."""
    out = tmp_path / "run"
    run_episode("paper-fig3", engine="kinematic", out=out, plot=False, agent_process=process,
                overrides={"agent.kind": FAULTY, "agent.params": params, "time_limit": time_limit,
                           **kw.pop("overrides", {})}, **kw)
    return json.loads((out / "result.json").read_text())


def cause(result) -> dict:
    assert not result["passed"]
    return result["failures"][0]


# -- the action, checked at the boundary (rows 1-3 of the table) -------------------------------

@pytest.mark.parametrize("action, needle", [
    (np.array([np.nan, 1.0]), "is not finite"), (np.array([np.inf, -np.inf]), "is not finite"),
    (np.ones(3), "has shape (3,), expected (2,)"), (1.0, "has shape (), expected (2,)"),
    ("fast", "'fast' is not two numbers"), (None, "None has shape ()"), ([[1, 2]], "has shape (1, 2)")])
def test_an_action_that_is_not_two_finite_numbers_is_the_agents_error(action, needle):
    """Before: NaN was "the simulation diverged" (exit 3), a reshape ValueError (exit 3), or
    (±inf) a failed reach_target that did not mention the action."""
    with pytest.raises(AgentFault) as e:
        check_action(action, 3.0, step=7)
    f = e.value.failure()
    assert f["criterion"] == "agent_error" and f["field"] == "action" and f["step"] == 7
    assert needle in f["value"], f["value"]


def test_an_action_beyond_the_wheels_limit_is_clipped_and_counted():
    a, clipped = check_action([5.0, -1.0], 3.0, 0)
    assert clipped and a.tolist() == [3.0, -1.0]
    a, clipped = check_action([3.0, -3.0], 3.0, 0)
    assert not clipped and a.tolist() == [3.0, -3.0]


@pytest.mark.parametrize("action, needle", [("give_nan", "array([nan,  1.]) is not finite"),
                                            ("three", "has shape (3,)"), ("none", "None has shape ()"),
                                            ("give_inf", "array([ inf, -inf]) is not finite")])
def test_a_bad_action_ends_the_run_with_a_verdict_naming_it(action, needle, tmp_path):
    """Before: exit 3 "the simulation diverged" / ValueError and no result.json."""
    r = run(tmp_path, {"action": action, "at": 5})
    f = cause(r)
    assert r["stop"] == "agent_error" and f["field"] == "action" and f["step"] == 5
    assert needle in f["value"] and "at step 5" in f["value"]
    assert (tmp_path / "run" / "run.mcap").stat().st_size > 0          # the log is written too


# -- telemetry (rows 4-5) ----------------------------------------------------------------------

GOOD = dict(estimate=np.zeros(3), estimate_cov=np.eye(3), particles=np.zeros((10, 3)),
            weights=np.full(10, 0.1), mode="goal", scalars={"s": 1.0})


@pytest.mark.parametrize("field, value, needle", [
    ("estimate", np.zeros(2), "shape (2,), expected (3,)"), ("estimate", np.zeros(4), "shape (4,), expected (3,)"),
    ("estimate", "abc", "'abc' is not an array"), ("estimate_cov", np.eye(2), "shape (2, 2), expected (3, 3)"),
    ("particles", np.zeros((10, 2)), "shape (10, 2), expected (N, 3)"),
    ("weights", np.zeros(9), "shape (9,), expected (N,) with N = 10"),
    ("scalars", {"a": "x"}, "'a': 'x' is not name -> number"), ("scalars", {"a": float("nan")}, "nan is not finite"),
    ("scalars", [1.0], "[1.0] is not a dict"),
    ("estimate", np.array([0.0, np.nan, 0.0]), "is not finite"),
    ("estimate_cov", np.full((3, 3), np.inf), "is not finite"), ("mode", 7, "7 is not a str"),
    ("arrived", "yes", "'yes' is not a bool"), ("zone", np.zeros((4, 3)), "shape (4, 3), expected (M, 2)")])
def test_telemetry_of_the_wrong_shape_or_type_is_the_agents_error(field, value, needle):
    """Before: IndexError / ValueError (exit 3) without the field's name, or (NaN, mode = 7) exit 0
    with NaN in result.json."""
    with pytest.raises(AgentFault) as e:
        check_telemetry(Telemetry(**{**GOOD, field: value}), 3, None)
    assert e.value.field.startswith(f"telemetry.{field}") and e.value.step == 3
    assert needle in e.value.value, e.value.value


def test_a_track_given_on_the_first_step_only_is_the_agents_error():
    """Before: exit 0 with est_rmse_m NaN in result.json."""
    first = check_telemetry(Telemetry(**GOOD), 0, None).given()
    with pytest.raises(AgentFault, match=r"telemetry.estimate at step 1: None, but the first step's"):
        check_telemetry(Telemetry(**{**GOOD, "estimate": None}), 1, first)
    check_telemetry(Telemetry(**{**GOOD, "zone": np.zeros((3, 2))}), 1, first)       # not a track: optional
    with pytest.raises(AgentFault, match="not a wcnav.Telemetry"):
        check_telemetry({"estimate": [0, 0, 0]}, 1, first)


@pytest.mark.parametrize("field, value, process", [("estimate", "np.zeros(2)", "in"), ("mode", "7", "in"),
                                                   ("estimate", "absent", "in"),
                                                   ("particles", "np.zeros((10, 2))", "own")])
def test_bad_telemetry_ends_the_run_with_a_verdict_naming_the_field(field, value, process, tmp_path):
    r = run(tmp_path, {"tel": [field, value], "at": 4}, process)
    f = cause(r)
    assert r["stop"] == "agent_error" and f["field"] == f"telemetry.{field}" and f["step"] == 4, f


@pytest.mark.parametrize("files, needle", [({"a.txt": 3}, "3 is not a str"),
                                           ({"../../evil": "x"}, "'../../evil' is not a plain file name"),
                                           ({".hidden": "x"}, "is not a plain file name"), ([1], "not a dict")])
def test_bad_attachments_are_the_agents_error(files, needle):
    """Before: AttributeError (exit 3)."""
    with pytest.raises(AgentFault, match="attachments") as e:
        check_attachments(files)
    assert needle in e.value.value


def test_bad_attachments_end_the_run_at_its_first_step(tmp_path):
    r = run(tmp_path, {"attachments": {"../../x": "y"}})
    assert r["stop"] == "agent_error" and cause(r)["field"] == "attachments()" and r["metrics"]["sim_time_s"] == 0


# -- a stack in its own process: crashes, hangs, exits (rows 6-8) -------------------------------

@pytest.mark.parametrize("where", ["call", "reset", "factory"])
def test_a_crashing_agent_gets_agent_crashed_with_its_status_and_stderr(where, tmp_path):
    """Before: wcnav itself exited 7 and said nothing."""
    r = run(tmp_path, {"action": "hard_exit", "where": where, "at": 2}, process="own")
    f = cause(r)
    assert r["stop"] == "agent_crashed" and "exited with status 7" in f["value"]
    assert "about to exit hard" in f["value"]                     # the last lines of its stderr
    assert f["step"] == {"call": 2, "reset": 0, "factory": 0}[where]


@pytest.mark.parametrize("process", ["own", "in"])
@pytest.mark.parametrize("what, needle", [("exit", "SystemExit(5)"),
                                          ("raise", "ZeroDivisionError: the agent's own bug")])
def test_an_agent_that_exits_or_raises_gets_agent_crashed_naming_it(what, needle, process, tmp_path, capsys):
    """Before: `wcnav run` exited 5 (cli.main returned SystemExit.code) or 3 (ZeroDivisionError)."""
    out = tmp_path / "r"
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(out), "--agent-process", process,
                     "--set", f"agent.kind={FAULTY}", "--set", f'agent.params={{action="{what}", at=2}}',
                     "--set", "time_limit=3"])
    r = json.loads((out / "result.json").read_text())
    assert code == 1 and r["stop"] == "agent_crashed" and needle in cause(r)["value"]
    assert "agent_crashed" in capsys.readouterr().out


def test_a_blocking_agent_gets_agent_timeout(tmp_path):
    """Before: `wcnav run` hung for ever (a blocking factory). The factory is the first stage the
    step timeout bounds (the child's own start has STARTUP), and it blocks: the 2 s run out
    whatever the machine's load, so the verdict cannot depend on it (issue 29)."""
    r = run(tmp_path, {"action": "block", "where": "factory", "at": 2}, process="own",
            overrides={"agent.step_timeout": 2.0})
    f = cause(r)
    assert r["stop"] == "agent_timeout" and "no answer within 2 s" in f["value"] and f["step"] == 0


@pytest.mark.parametrize("where, step", [("call", 2), ("reset", 0)])
def test_a_blocking_reset_or_step_is_timed_out_at_its_own_step(where, step):
    """Before: `wcnav run` hung for ever (a blocking __call__ or reset()). The stages that answer
    (import and factory, reset, the steps before the block) wait under a hang guard, only the one
    that blocks under a 2 s step timeout (AgentProcess reads it per stage): the fault names that
    stage and its step on any machine. Before (issue 29) the whole run had a 2 s step timeout,
    which also bounded the stages that answer — on a busy two-core machine a test process at
    nice 10 gets ~1 % of a core, and a 20 ms stage then takes more than 2 s, timed out at the
    wrong stage."""
    from sessions import HANG_GUARD

    from wcnav import config
    from wcnav.agent.fault import AGENT_TIMEOUT
    from wcnav.agent.protocol import AgentSpec
    from wcnav.execution.isolation import AgentProcess
    from wcnav.world.kinematic import KinematicWorld
    sc = config.load_scenario("paper-fig3", {"agent.kind": FAULTY, "agent.params": {"action": "block",
                                                                                    "where": where, "at": 2}})
    proc = AgentProcess(HANG_GUARD, None, "run")
    try:
        proc.build(AgentSpec.from_scenario(sc), 0)
        ts = KinematicWorld(sc, seed=0).reset()
        if where == "call":
            proc.reset()
            for k in range(step):                                  # steps 0 and 1 answer
                proc.act_and_report(ts, k)
        proc.step_timeout = 2.0
        with pytest.raises(AgentFault) as e:
            proc.reset() if where == "reset" else proc.act_and_report(ts, step)
        f = e.value
        assert f.stop == AGENT_TIMEOUT and "no answer within 2 s" in f.value and f.step == step
    finally:
        proc.close()


def test_the_agents_process_leaves_ctrl_c_to_the_run():
    """Ctrl-C reaches the run's whole process group, the agent's process too; the run's process
    decides what it means (it ends the run, closes its log, exits 130: test_logs). The agent's
    process ignores it and still answers. Before: it died of the KeyboardInterrupt in its socket's
    recv, and a run that saw the dead socket before its own interrupt ended as an agent crash,
    exit 1 (CI, tests/test_logs.py::test_ctrl_c_ends_the_run_with_a_complete_log)."""
    import os
    import signal

    from sessions import HANG_GUARD

    from wcnav import config
    from wcnav.agent.protocol import AgentSpec
    from wcnav.execution.isolation import AgentProcess
    from wcnav.world.kinematic import KinematicWorld
    sc = config.load_scenario("paper-fig3", {"agent.kind": "agent_fixtures:blind"})
    proc = AgentProcess(HANG_GUARD, None, "run")
    try:
        proc.build(AgentSpec.from_scenario(sc), 0)
        proc.reset()
        ts = KinematicWorld(sc, seed=0).reset()
        proc.act_and_report(ts, 0)
        os.kill(proc.proc.pid, signal.SIGINT)
        action, _ = proc.act_and_report(ts, 1)                 # still there, still answering
        assert np.all(np.isfinite(action)) and proc.proc.poll() is None
    finally:
        proc.close()


@pytest.mark.parametrize("hard", ["", "1"])
@pytest.mark.parametrize("process", ["own", "in"])
def test_a_module_that_exits_at_import_gets_a_verdict(process, hard, tmp_path, monkeypatch, capsys):
    """Before: wcnav exited 5 (sys.exit at import) or 7 (os._exit) and said nothing."""
    if hard and process == "in":
        pytest.skip("os._exit in wcnav's own process cannot be survived: that is what process = own is for")
    monkeypatch.setenv("WCNAV_TEST_EXIT_AT_IMPORT", "7" if hard else "5")
    monkeypatch.setenv("WCNAV_TEST_HARD", hard)
    monkeypatch.delitem(sys.modules, "misbehaving_agents", raising=False)      # imported anew
    out = tmp_path / "r"
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(out), "--agent-process", process,
                     "--set", f"agent.kind={FAULTY}", "--set", "time_limit=2"])
    r = json.loads((out / "result.json").read_text())
    assert code == 1 and r["stop"] == "agent_crashed", capsys.readouterr()
    assert ("status 7" if hard else "SystemExit(5)") in cause(r)["value"]


def test_a_systemexit_that_escapes_is_an_internal_error_not_wcnavs_status(monkeypatch, capsys):
    """Before: cli.main returned SystemExit.code (0 here: a silent pass)."""
    from wcnav.cli import check

    def exits(args):
        raise SystemExit(0)
    monkeypatch.setattr(check, "main", exits)
    assert cli.main(["check", "paper-fig3"]) == 3
    assert "SystemExit(0)" in capsys.readouterr().err


def test_the_run_budget_is_enforced_whatever_the_agent_does(tmp_path, capsys):
    """Before: no --time-budget; a suite's budget was checked between steps only."""
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(tmp_path / "r"),
                     "--time-budget", "3", "--set", f"agent.kind={FAULTY}",
                     "--set", 'agent.params={action="block", at=1}', "--set", "agent.step_timeout=3600"])
    err = capsys.readouterr().err
    assert code == 4 and "over its wall-time budget" in err, err


# -- discovery (rows 9-10) ---------------------------------------------------------------------

def test_a_broken_unrelated_distribution_does_not_break_agent_lookup(tmp_path, monkeypatch):
    """Before: every lookup failed with TypeError: ... make_file() missing ... (a malformed RECORD)."""
    installed(tmp_path, "broken_unrelated", record="just-a-name-without-commas\n\"unclosed,quote\n")
    installed(tmp_path, "good_agents", "[wcnav.agents]\nfaulty-ep = misbehaving_agents:faulty\n", record="")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert registry.names()["faulty-ep"] == "misbehaving_agents:faulty"
    assert registry.info("faulty-ep").source == "entry point"
    assert registry.info("misbehaving_agents:faulty").version == "unknown"


def test_an_entry_point_that_fails_to_import_is_named(tmp_path, monkeypatch):
    """Before: exit 3 with the agent's own exception, the entry point not named."""
    (tmp_path / "explodes_on_import.py").write_text("raise RuntimeError('boom at import')\n")
    installed(tmp_path, "bad_agents", "[wcnav.agents]\nboom = explodes_on_import:make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(AgentFault) as e:
        registry.factory("boom")
    assert "RuntimeError: boom at import" in e.value.message
    assert "entry point explodes_on_import:make" in e.value.message


# -- the suite of four user agents --------------------------------------------------------------

def test_a_suite_of_a_crashing_a_hanging_a_nan_and_a_correct_agent(tmp_path, capsys):
    """Before: the hanging agent hung the suite (its budget checked between steps only), the
    NaN one was "the simulation diverged", the crashing one a lost worker, retried."""
    suite = tmp_path / "suite.toml"
    suite.write_text(textwrap.dedent(f"""\
        name = "four-agents"
        scenarios = ["paper-fig3"]
        engine = "kinematic"
        time_budget = 300
        [pass]
        reach_target = false
        [matrix]
        "agent.kind" = ["{FAULTY}"]
        "agent.params.action" = ["hard_exit", "block", "give_nan", "correct"]
        "agent.step_timeout" = [10.0]
        time_limit = [3.0]
        """))
    code = cli.main(["suite", str(suite), "--jobs", "2", "--out", str(tmp_path / "out"), "--no-log"])
    print(capsys.readouterr().out)
    lines = [json.loads(x) for x in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    by = {r["overrides"]["agent.params.action"]: r for r in lines}
    assert code == 1 and len(lines) == 4
    assert {k: r["stop"] for k, r in by.items()} == {"hard_exit": "agent_crashed", "block": "agent_timeout",
                                                     "give_nan": "agent_error", "correct": "time_limit"}
    assert by["correct"]["passed"] and by["correct"]["status"] == "passed"
    for k in ("hard_exit", "block", "give_nan"):
        assert by[k]["status"] == "failed" and by[k]["failures"][0]["criterion"] == by[k]["stop"]
    assert "status 7" in by["hard_exit"]["failures"][0]["value"]


def test_a_suites_budget_stops_an_agent_blocking_in_wcnavs_own_process(tmp_path, capsys):
    """Before: the suite hung for ever (its time_budget was checked between steps only)."""
    suite = tmp_path / "suite.toml"
    suite.write_text(textwrap.dedent(f"""\
        name = "blocking-in"
        scenarios = ["paper-fig3"]
        engine = "kinematic"
        time_budget = 3
        [matrix]
        "agent.kind" = ["{FAULTY}"]
        "agent.process" = ["in"]
        "agent.params.action" = ["block"]
        """))
    code = cli.main(["suite", str(suite), "--jobs", "1", "--out", str(tmp_path / "out"), "--no-log"])
    (r,) = [json.loads(x) for x in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert code == 4 and r["status"] == "error" and r["error"]["kind"] == "wall-budget", r
    assert r["error"]["attempts"] == 1                       # not retried: it would block again
