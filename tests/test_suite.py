"""Batch suites: identical results on every backend, resume after a kill, isolation, JUnit."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from sessions import HANG_GUARD, communicate, default_sigint, session_processes

from wcnav import config
from wcnav.execution import suite as suite_mod
from wcnav.execution.plan import expand
from wcnav.metrics.result import read_results

SUITE = textwrap.dedent("""
    name = "tiny"
    scenarios = ["paper-fig3"]
    seeds = [0, 1]
    engine = "kinematic"
    [matrix]
    "agent.localization.particles" = [200, 500]
""")


def run_suite(*args, **kw) -> list[dict]:
    """The suite's results as their JSON objects (what results.jsonl holds)."""
    return [r.to_json() for r in suite_mod.run_suite(*args, **kw)]


def read(path) -> list[dict]:
    return [r.to_json() for r in read_results(path)]

def write(tmp_path, text, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def comparable(path):
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    for r in lines:
        for k in ("wall_time_s", "real_time_factor"):
            r["metrics"].pop(k, None)
    return sorted(json.dumps(r, sort_keys=True) for r in lines)


def test_same_results_with_1_and_2_jobs_and_dask(tmp_path, undisturbed, victims):
    pytest.importorskip("dask.distributed")
    s = write(tmp_path, killable(victims))
    outs = {"j2": undisturbed}
    for name, kw in {"j1": dict(jobs=1), "dask": dict(jobs=2, backend="dask")}.items():
        run_suite(s, tmp_path / name, log=False, **kw)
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
    # no wall budget (issue 29): wait for the event, the 2nd result on disk, however long a busy
    # machine takes; a suite that ended first fails the count below
    while proc.poll() is None and not (results.exists() and len(results.read_text().splitlines()) >= 2):
        time.sleep(0.01)        # killed within ~10 ms of the 2nd result, 6 runs before the end
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read(results)
    assert 2 <= len(before) < 8
    seen = []
    run_suite(s, out, jobs=1, resume=True, log=False, on_result=lambda r, n, t: seen.append(r.run_id))
    after = read(results)
    assert len(seen) == 8 - len(before)
    assert not set(seen) & {r["run_id"] for r in before}
    assert sorted(r["run_id"] for r in after) == sorted({r["run_id"] for r in after}) and len(after) == 8


def test_a_raising_run_and_an_over_budget_run_fail_with_reasons(tmp_path):
    raising = SUITE.replace('"agent.localization.particles" = [200, 500]',
                            '"agent.rules" = ["default", "/no/such/rules.toml"]')
    out = tmp_path / "a"
    rs = run_suite(write(tmp_path, raising), out, jobs=2, log=False)
    bad = [r for r in rs if r["overrides"]["agent.rules"] != "default"]
    good = [r for r in rs if r["overrides"]["agent.rules"] == "default"]
    # a run that raised is a verdict on the navigator (it failed), not an infrastructure error
    assert len(bad) == 2 and all(r["status"] == "failed" and r["stop"] == "exception" for r in bad)
    assert all(not r["passed"] and "rules.toml" in r["failures"][0]["value"] for r in bad)
    assert all(r["passed"] and r["status"] == "passed" for r in good)

    # a run cut off by the wall clock was not judged: an infrastructure error, not a verdict.
    # Over budget by construction on any machine: no CPU runs a control step (1000 particles x
    # 28 sonar rays cast) in a microsecond, so every run exceeds it after its first step
    slow = SUITE.replace('scenarios = ["paper-fig3"]', 'scenarios = ["paper-fig3"]\ntime_budget = 1e-6')
    rs = run_suite(write(tmp_path, slow, "slow.toml"), tmp_path / "b", jobs=2, log=False)
    assert len(rs) == 4 and all(r["status"] == "error" for r in rs)
    assert all(r["error"]["kind"] == "wall-budget" and "budget of 1e-06 s" in r["error"]["reason"] for r in rs)
    assert all(not r["passed"] and r["failures"] == [] for r in rs)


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
    rs = run_suite(write(tmp_path, SUITE), tmp_path / "o", jobs=1, log=False)  # 2 threads
    assert len(rs) == 4 and all(r["passed"] for r in rs), [r["failures"] for r in rs]


# ----------------------------------------------------------------------------- lost workers
# A run kills its own worker with SIGKILL by construction (a test agent, agent_fixtures.paper_killing:
# the paper's navigator, whose factory kills its process when the run is named in a folder), so
# that these tests depend on nothing timed: what the OOM killer or a preempted node does. The
# executors are the real ones; nothing of the fault is in wcnav.

@pytest.fixture(scope="module")
def victims(tmp_path_factory):
    """The folder naming the runs to kill (empty between tests)."""
    return tmp_path_factory.mktemp("victims")


def killable(victims) -> str:
    """SUITE run by the killable paper navigator (the same navigator, the same results)."""
    # in the run's own process (not an agent process of its own, the default for a module:factory
    # agent): the kill must take the suite's worker, as the OOM killer would
    return SUITE + (f'"agent.kind" = ["agent_fixtures:paper_killing"]\n'
                    f'"agent.params.victims" = [{json.dumps(str(victims))}]\n'
                    '"agent.process" = ["in"]\n')


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory, victims):
    out = tmp_path_factory.mktemp("undisturbed")
    s = write(out, killable(victims))
    run_suite(s, out / "o", jobs=2, log=False)
    return comparable(out / "o" / "results.jsonl")


def victim(tmp_path, victims, once: bool = False):
    """The run id of the fourth run of the suite (particles = 500, seed 1), named to be killed
    (every time, or ``once``)."""
    ids = [s.run_id for s in expand(*config.load_suite(write(tmp_path, killable(victims), "ids.toml")))]
    (victims / ("1-500.once" if once else "1-500")).touch()
    return ids[3]


@pytest.fixture
def no_victim(victims):
    yield
    for f in victims.iterdir():
        f.unlink()


def test_a_worker_killed_mid_suite_loses_nothing(tmp_path, undisturbed, victims, no_victim):
    s = write(tmp_path, killable(victims))
    victim(tmp_path, victims, once=True)
    rs = run_suite(s, tmp_path / "o", jobs=2, log=False)
    assert not (victims / "1-500.once").exists()              # the worker was killed
    assert [r["status"] for r in rs] == ["passed"] * 4
    assert comparable(tmp_path / "o" / "results.jsonl") == undisturbed


def test_a_run_that_kills_its_worker_every_time_is_an_error_then_resume_runs_it(tmp_path, undisturbed, victims,
                                                                                 no_victim):
    from wcnav.report import summary as report
    s = write(tmp_path, killable(victims))
    out = tmp_path / "o"
    bad = victim(tmp_path, victims)
    typed = suite_mod.run_suite(s, out, jobs=2, log=False, retries=1)
    (victims / "1-500").unlink()
    rs = [r.to_json() for r in typed]
    by_id = {r["run_id"]: r for r in rs}
    e = by_id[bad]
    assert e["status"] == "error" and e["passed"] is False and e["failures"] == []
    assert e["error"]["kind"] == "worker-lost" and e["error"]["attempts"] == 2
    assert "signal 9 (SIGKILL)" in e["error"]["reason"]
    assert all(r["status"] == "passed" for i, r in by_id.items() if i != bad)
    assert suite_mod.exit_status(typed) == suite_mod.EXIT_ERRORS
    import psutil  # every run's process was reaped: no zombie
    assert [c for c in psutil.Process().children(recursive=True) if c.status() == psutil.STATUS_ZOMBIE] == []
    # counted apart: the pass rate is over the 3 verdicts, JUnit has one <error> and no <failure>
    row, = report.summary_rows(rs)
    assert (row.runs, row.passed, row.errors) == (3, 3, 1)
    assert "| kinematic | 3 | 100% | 1 |" in report.summary_md(rs, config.load_suite(s)[0])
    root = ET.fromstring(report.junit_xml(rs, config.load_suite(s)[0]))
    ts = root.find("testsuite")
    assert (ts.get("tests"), ts.get("failures"), ts.get("errors")) == ("4", "0", "1")
    assert [tc.get("name") for tc in root.iter("testcase") if tc.find("error") is not None] == [bad]
    # --resume runs the error again (and only it); the file then holds one line per run
    seen = []
    run_suite(s, out, jobs=2, log=False, resume=True, on_result=lambda r, n, t: seen.append(r.run_id))
    assert seen == [bad]
    assert comparable(out / "results.jsonl") == undisturbed


def test_dask_a_lost_worker_is_retried_and_then_an_error(tmp_path, undisturbed, victims, no_victim):
    """On a real LocalCluster: one run kills its worker process once (it is run again and its
    result is the undisturbed one), another every time (an error after 1 + retries attempts,
    the others unharmed); --resume runs it again."""
    pytest.importorskip("dask.distributed")
    s = write(tmp_path, killable(victims))
    ids = [sp.run_id for sp in expand(*config.load_suite(s))]
    bad = ids[3]                                  # seed 1, 500 particles; ids[1] (seed 1, 200) dies once
    (victims / "1-200.once").touch()
    (victims / "1-500").touch()
    rs = run_suite(s, tmp_path / "o", jobs=2, backend="dask", log=False, retries=1)
    (victims / "1-500").unlink()
    assert not (victims / "1-200.once").exists()
    by_id = {r["run_id"]: r for r in rs}
    e = by_id.pop(bad)
    assert e["status"] == "error" and e["error"]["kind"] == "worker-lost" and e["error"]["attempts"] == 2
    assert "KilledWorker" in e["error"]["reason"]
    assert [r["status"] for r in by_id.values()] == ["passed"] * 3
    others = [x for x in comparable(tmp_path / "o" / "results.jsonl") if f'"run_id": "{bad}"' not in x]
    assert others == [x for x in undisturbed if f'"run_id": "{bad}"' not in x]
    run_suite(s, tmp_path / "o", jobs=2, backend="dask", log=False, resume=True)
    assert comparable(tmp_path / "o" / "results.jsonl") == undisturbed


def memory_suite(victims) -> str:
    return killable(victims).replace('name = "tiny"', f'name = "memory"\nmemory_limit_mb = {MEMORY_MB}').replace(
        "[200, 500]", "[200, 200000]")


MEMORY_MB = 72
# 200 000 particles. The limit lets the filter be made (its arrays of predicted ranges and rays, 43 MiB and
# 24 MiB: below about 62 MiB the fixture's factory itself fails, an agent_crashed) but not its reset and
# first update (from about 84 MiB on the run passes): with a warm Numba cache the MemoryError is numpy's, an
# array of the run's own (Unable to allocate ... (200000, 3)); a cold cache only adds the kernels' compilation
# (a MemoryError with no message). At 100 MiB the run went past its limit only while compiling cone_parallel:
# with a warm cache it passed and the suite exited 4 (the lost worker alone).


def test_memory_limit_and_a_lost_worker_leave_no_process_and_no_semaphore(tmp_path):
    """A run over its memory limit fails its verdict (a MemoryError, not the OOM killer: it fails
    the same way every time, so it is not an infrastructure error and not run again); with a
    worker killed as well, the suite's process exits leaving no process and no semaphore.
    Seen to fail before issue 33: the MemoryError was a ``memory`` infrastructure error (exit 4)."""
    victims = tmp_path / "victims"
    victims.mkdir()
    s = write(tmp_path, memory_suite(victims))
    ids = [sp.run_id for sp in expand(*config.load_suite(s))]
    small = [i for i, sp in zip(ids, expand(*config.load_suite(s)))
             if sp.overrides["agent.localization.particles"] == 200]
    (victims / "0-200").touch()                               # small[0]: seed 0, 200 particles
    script = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from wcnav.execution import suite
        rs = suite.run_suite(Path({str(s)!r}), Path({str(tmp_path / 'o')!r}), jobs=2, log=False, retries=0)
        sys.exit(suite.exit_status(rs))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    sid = proc.pid
    _, err = communicate(proc, "the suite")   # it ends by itself: no wall budget, a hang guard
    assert proc.returncode == 1, err                 # a failed verdict wins over the lost worker
    assert "leaked" not in err and "Traceback" not in err, err
    def left():                               # anything of the suite's session, zombies too
        return session_processes(sid)
    # the forkserver and the resource tracker see their pipe close and exit on their own (within
    # milliseconds, also on a busy machine); the deadline only turns a leak into a failure, not a hang
    deadline = time.monotonic() + HANG_GUARD
    while left() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert left() == []
    rs = {r["run_id"]: r for r in read(tmp_path / "o" / "results.jsonl")}
    assert rs[small[0]]["error"]["kind"] == "worker-lost" and f"memory limit was {MEMORY_MB} MiB" in rs[small[0]]["error"]["reason"]
    assert rs[small[1]]["status"] == "passed"
    big = [rs[i] for i in ids if i not in small]
    assert [(r["status"], r["stop"], [f["criterion"] for f in r["failures"]]) for r in big] == \
        [("failed", "exception", ["memory"])] * 2
    assert all(f"memory limit of {MEMORY_MB} MiB" in r["failures"][0]["reason"] and "MemoryError" in r["failures"][0]["reason"]
               for r in big)


# ----------------------------------------------------------------------------- Dask over TLS

def _certificates(folder):
    """A CA and one certificate it signs (for scheduler, workers and client), as PEM files."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)

    def cert(subject, issuer, key, sign_key, ca):
        b = (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer).public_key(key.public_key())
             .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
             .not_valid_after(now + datetime.timedelta(days=1))
             .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
        if not ca:
            b = b.add_extension(x509.SubjectAlternativeName(
                [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False)
        return b.sign(sign_key, hashes.SHA256())

    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "wcnav test CA")])
    ca = cert(ca_name, ca_name, ca_key, ca_key, True)
    leaf = cert(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]), ca_name, key, ca_key, False)
    files = {"ca": folder / "ca.pem", "cert": folder / "cert.pem", "key": folder / "key.pem"}
    files["ca"].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    files["cert"].write_bytes(leaf.public_bytes(serialization.Encoding.PEM))
    files["key"].write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    return {k: str(v) for k, v in files.items()}


def test_dask_over_tls_runs_the_suite_and_refuses_a_client_without_certificates(tmp_path, undisturbed, victims):
    pytest.importorskip("cryptography")
    from distributed import LocalCluster
    from distributed.security import Security

    from wcnav import cli, config
    tls = _certificates(tmp_path)
    sec = Security(tls_ca_file=tls["ca"], tls_scheduler_cert=tls["cert"], tls_scheduler_key=tls["key"],
                   tls_worker_cert=tls["cert"], tls_worker_key=tls["key"], tls_client_cert=tls["cert"],
                   tls_client_key=tls["key"], require_encryption=True)
    s = write(tmp_path, killable(victims))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tls://", security=sec,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        code = cli.main(["suite", str(s), "--backend", "dask", "--scheduler", address, "--no-log",
                         "--out", str(tmp_path / "o"), "--tls-ca", tls["ca"], "--tls-cert", tls["cert"],
                         "--tls-key", tls["key"]])
        assert code == 0
        assert comparable(tmp_path / "o" / "results.jsonl") == undisturbed
        with pytest.raises(config.ConfigError, match="cannot connect"):       # no certificate: refused
            run_suite(s, tmp_path / "p", backend="dask", scheduler=address, log=False)
        assert cli.main(["suite", str(s), "--backend", "dask", "--scheduler", address, "--out", str(tmp_path / "q"),
                         "--tls-ca", tls["ca"], "--tls-cert", str(tmp_path / "none.pem"), "--tls-key", tls["key"]]) == 2


def test_ctrl_c_stops_the_suite_keeps_what_finished_and_leaves_no_process(tmp_path):
    s = write(tmp_path, SUITE.replace("seeds = [0, 1]", "seeds = [0, 1, 2, 3]"))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "wcnav.cli", "suite", str(s), "--jobs", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=default_sigint)
    results = out / "results.jsonl"
    while proc.poll() is None and not (results.exists() and results.read_text().count("\n") >= 1):
        time.sleep(0.1)                                # the event: a first result on disk
    assert proc.poll() is None, "the suite ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)                 # what a terminal's Ctrl-C sends
    _, err = communicate(proc, "the interrupted suite")    # it ends by itself: no wall budget, a hang guard
    assert proc.returncode == 130 and "interrupted" in err, err
    kept = read(results)
    assert 1 <= len(kept) < 8 and len(results.read_text().splitlines()) == len(kept)
    assert all(r["status"] == "passed" for r in kept)
    deadline = time.monotonic() + HANG_GUARD        # a leak fails, it does not hang (see above)
    while (left := session_processes(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert left == []


STOP_WHILE_RUNS_END = textwrap.dedent("""
    import concurrent.futures as cf, os, sys, time
    from pathlib import Path
    from wcnav.execution.executors import Processes

    def nap(here):
        Path(here, str(os.getpid())).touch()    # running
        time.sleep(3600)                        # it ends when it hears its SIGINT, or in an hour

    def outcome(f):
        e = None if f.cancelled() else f.exception()
        if f.cancelled() or isinstance(e, cf.CancelledError):      # queued, or started after the stop
            return "cancelled"
        return "heard" if e is not None and "exited with status 130" in str(e) else repr(e)

    if __name__ == "__main__":
        sys.setswitchinterval(1e-6)             # threads interleave at every few bytecodes
        for i in range(int(sys.argv[2])):
            here = Path(sys.argv[1], str(i))
            here.mkdir()
            pool = Processes(2, timeout=3600, stop_grace=3600)   # its own kill only after an hour
            futures = [pool.submit(nap, here) for _ in range(6)]    # two running, four queued
            if i % 2:                           # the stop in the instant a process has started
                while not pool._live:
                    pass
            else:                               # the stop once both run (just before their sleep)
                while len(list(here.iterdir())) < 2:
                    time.sleep(0.01)
            pool.shutdown()                     # SIGINT: the runs end now, their threads reap them
            assert not pool._live and all(f.done() for f in futures)
            got = [outcome(f) for f in futures]
            assert set(got) <= {"heard", "cancelled"} and "heard" in got, (i, got)
        print("stopped", i + 1)
""")


def test_a_stop_while_the_runs_end_returns_as_they_end(tmp_path):
    """``Processes.shutdown`` at the moment its runs start or end (a Ctrl-C) returns once every
    started run has heard its SIGINT (exit 130 from the run's own handler) and ended: the pool's
    own kill is an hour away, so a run that misses its SIGINT, or a shutdown that waits on anything
    but the runs' end, is a hang the guard catches, not a wall budget. Caught (each planted in this
    code): (1) the shutdown joining the processes as their own threads do (round 9's code: a
    forkserver process's exit status is read from a descriptor its thread closes and its next pipe
    reuses; CI stop 40); (2) a SIGINT sent as soon as the process has a pid (round 10's code): in
    the instant after the fork the run still has its forkserver's SIGINT ignored, and the signal is
    lost (about one stop in three when it follows a start), or raised before the run's handler
    (exit 1 and a traceback); (3) one SIGINT only: one that arrives just before the run's blocking
    call is acted on when the call returns (a run in ``time.sleep``: an hour later; CI, 2026-12-24,
    one stop in several hundred)."""
    probe = tmp_path / "stop.py"
    probe.write_text(STOP_WHILE_RUNS_END)
    proc = subprocess.Popen([sys.executable, str(probe), str(tmp_path), "40"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=default_sigint)     # the runs must hear SIGINT (see sessions.py)
    out, err = communicate(proc, "the stops")
    assert proc.returncode == 0 and out.split() == ["stopped", "40"], err[-2000:]
    assert "Traceback" not in err, err[-2000:]       # no run interrupted before its handler


def test_dask_workers_fork_from_the_warm_server():
    """A LocalCluster's workers are forked from the suite's warm server, as the local backend's
    processes are (wcnav.execution.warm imported: the world, the agent and their compiled kernels
    loaded before the first run), not spawned cold to import them again at their first run. In a
    fresh process, so that no earlier suite's server is already up. Caught (each planted once): the
    warm preload set before Dask's own (Dask replaces it); Dask's default start method (spawn)."""
    pytest.importorskip("dask.distributed")
    probe = textwrap.dedent("""
        import sys
        from wcnav.execution.executors import make_executor
        if __name__ == "__main__":
            ex, close = make_executor("dask", 1, None)
            try:
                print(ex.submit(lambda: "wcnav.execution.warm" in sys.modules).result(timeout=300))
            finally:
                close()
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "True"


def _worker_timers(dask_worker):
    return "profile" in dask_worker.periodic_callbacks, dask_worker._tick_interval


def test_dask_workers_run_without_the_profiler_and_the_20_ms_tick():
    """A LocalCluster's worker carries out runs without Dask's statistical profiler (a stack
    sample every 10 ms) and with the event loop's health tick at 1 s, not 20 ms: on the runs'
    cores each took CPU from the runs (docs/history/performance-rounds.md, round 6: a worker's process used 20-36 %
    more CPU than its run's thread, 5-17 % without them). Caught (each planted once): the profiler
    left on; the tick left at Dask's 20 ms."""
    pytest.importorskip("dask.distributed")
    from wcnav.execution.executors import make_executor
    ex, close = make_executor("dask", 1, None)
    try:
        (profiled, tick), = ex._client.run(_worker_timers).values()
    finally:
        close()
    assert not profiled
    assert tick >= 1.0
