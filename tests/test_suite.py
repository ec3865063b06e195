"""Batch suites: identical results on every backend, resume after a kill, isolation, JUnit."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import pytest

from wcnav.evaluation import suite as suite_mod

SUITE = textwrap.dedent("""
    name = "tiny"
    scenarios = ["paper-fig3"]
    seeds = [0, 1]
    engine = "kinematic"
    [matrix]
    "agent.localization.particles" = [200, 500]
""")


def write(tmp_path, text, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def comparable(path):
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    for r in lines:
        for k in ("wall_time_s", "real_time_factor"):
            r["metrics"].pop(k, None)
    return sorted((json.dumps(r, sort_keys=True) for r in lines))


def test_same_results_with_1_and_2_jobs_and_dask(tmp_path):
    pytest.importorskip("dask.distributed")
    s = write(tmp_path, SUITE)
    outs = {}
    for name, kw in {"j1": dict(jobs=1), "j2": dict(jobs=2), "dask": dict(jobs=2, backend="dask")}.items():
        suite_mod.run_suite(s, tmp_path / name, log=False, **kw)
        outs[name] = comparable(tmp_path / name / "results.jsonl")
    assert len(outs["j1"]) == 4
    assert outs["j1"] == outs["j2"] == outs["dask"]


def test_kill_and_resume_runs_only_the_missing(tmp_path):
    text = SUITE.replace("seeds = [0, 1]", "seeds = [0, 1, 2, 3]")
    s = write(tmp_path, text)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "wcnav.cli", "suite", str(s), "--jobs", "1", "--no-log",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    results = out / "results.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline:
        if results.exists() and len(results.read_text().splitlines()) >= 2:
            break
        time.sleep(0.01)        # killed within ~10 ms of the 2nd result, 6 runs before the end
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = suite_mod.read_results(results)
    assert 2 <= len(before) < 8
    seen = []
    suite_mod.run_suite(s, out, jobs=1, resume=True, log=False, on_result=lambda r, n, t: seen.append(r["run_id"]))
    after = suite_mod.read_results(results)
    assert len(seen) == 8 - len(before)
    assert not set(seen) & {r["run_id"] for r in before}
    assert sorted(r["run_id"] for r in after) == sorted({r["run_id"] for r in after}) and len(after) == 8


def test_a_raising_run_and_an_over_budget_run_fail_with_reasons(tmp_path):
    raising = SUITE.replace('"agent.localization.particles" = [200, 500]',
                            '"agent.rules" = ["default", "/no/such/rules.toml"]')
    out = tmp_path / "a"
    rs = suite_mod.run_suite(write(tmp_path, raising), out, jobs=2, log=False)
    bad = [r for r in rs if r["overrides"]["agent.rules"] != "default"]
    good = [r for r in rs if r["overrides"]["agent.rules"] == "default"]
    assert len(bad) == 2 and all(not r["passed"] and r["termination"] == "error" for r in bad)
    assert all("rules.toml" in r["failures"][0]["value"] for r in bad)
    assert all(r["passed"] for r in good)

    # over budget by construction on any machine: no CPU runs a control step (1000 particles x
    # 28 sonar rays cast) in a microsecond, so every run exceeds it after its first step
    slow = SUITE.replace('scenarios = ["paper-fig3"]', 'scenarios = ["paper-fig3"]\ntime_budget = 1e-6')
    rs = suite_mod.run_suite(write(tmp_path, slow, "slow.toml"), tmp_path / "b", jobs=2, log=False)
    assert len(rs) == 4
    assert all(not r["passed"] and r["termination"] == "error" for r in rs)
    assert all("over its wall-time budget of 1e-06 s" in r["failures"][0]["value"] for r in rs)


def test_junit_file_parses_with_the_right_counts(tmp_path):
    from wcnav import cli
    text = SUITE.replace("[matrix]", "[pass]\nmax_time_to_target = 10.0\n[matrix]")
    s = write(tmp_path, text)
    junit = tmp_path / "junit.xml"
    code = cli.main(["suite", str(s), "--jobs", "2", "--no-log", "--out", str(tmp_path / "o"), "--junit", str(junit)])
    root = ET.parse(junit).getroot()
    cases = root.findall(".//testcase")
    failures = root.findall(".//testcase/failure")
    assert len(cases) == 4
    assert len(failures) == 4 and code == 1          # fig3 takes ~19 s: every run misses a 10 s bound
    assert all("max_time_to_target" in f.get("message") for f in failures)
    assert (tmp_path / "o" / "summary.md").read_text().count("paper-fig3") >= 1
    for png in ("pass_fail.png", "localization_errors.png", "trajectories_paper-fig3.png"):
        assert (tmp_path / "o" / png).stat().st_size > 5000


def test_bad_suite_file_is_exit_2(tmp_path, capsys):
    from wcnav import cli
    s = write(tmp_path, SUITE.replace('"paper-fig3"', '"no-such-scenario"'))
    assert cli.main(["suite", str(s), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no-such-scenario" in err and err.count("\n") == 1


def test_a_suite_runs_after_the_parallel_ray_caster_was_used_in_this_process(tmp_path):
    """GNU OpenMP does not survive fork(): the pool must not fork from a process whose ray-caster
    threads have run (it once killed every worker: 'fork() called from a process already using
    GNU OpenMP')."""
    import numpy as np

    from wcnav import config, geometry
    sc = config.load_scenario("paper-fig5")
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles)
    sonar.read(world, np.zeros((500, 3)))                    # >= 64 poses: the threaded kernel
    rs = suite_mod.run_suite(write(tmp_path, SUITE), tmp_path / "o", jobs=1, log=False)  # 2 threads
    assert len(rs) == 4 and all(r["passed"] for r in rs), [r["failures"] for r in rs]
