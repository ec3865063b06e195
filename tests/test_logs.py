"""MCAP run logs (docs/logs.md): real runs of the kinematic engine, real files, no mocks."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
import psutil
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from sessions import communicate, default_sigint

import wcnav
from wcnav import cli
from wcnav import logs as L
from wcnav.config import config_hash, load_scenario, scenario_from_dict
from wcnav.logs import reader
from wcnav.logs.sink import SinkError
from wcnav.logs.writer import RunLogWriter

SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/chair/truth": "foxglove.PoseInFrame", "/chair/odometry": "foxglove.PoseInFrame",
    "/chair/estimate": "foxglove.PoseInFrame",
    "/pf/particles": "foxglove.PosesInFrame",
    "/dvz/zone": "foxglove.SceneUpdate", "/map": "foxglove.SceneUpdate",
    "/log": "foxglove.Log",
    "/encoders": "wcnav.Observation", "/agent/state": "wcnav.AgentState",
    "/world/ground_truth": "wcnav.GroundTruth",
}


def _run(tmp_path, name="run", **kw):
    out = tmp_path / name
    res = wcnav.run("paper-fig3", engine="kinematic", out=out, overrides={"time_limit": 8}, seed=kw.pop("seed", 0),
                    plot=False, **kw)
    return out / "run.mcap", res


@pytest.fixture(scope="module")
def fig3(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("logs"))


def _raw_messages(path):
    """topic -> [(log_time, publish_time, bytes)] with the plain mcap reader."""
    out = defaultdict(list)
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out[ch.topic].append((m.log_time, m.publish_time, bytes(m.data)))
    return out


def test_every_topic_decodes_with_foxglove_schemas(fig3):
    path, res = fig3
    steps = round(res["metrics"]["sim_time_s"] / 0.1) + 1
    sc = load_scenario("paper-fig3")
    sonar = [s.name for s in sc.sensors.layout]
    seen = defaultdict(list)
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = r.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        for schema, ch, m, msg in r.iter_decoded_messages(
                topics=[t for t in summary_topics(summary) if t not in JSON_TOPICS]):
            assert schema.name == SCHEMAS.get(ch.topic, "foxglove.LaserScan"), ch.topic
            seen[ch.topic].append((m.log_time, msg))
        for schema, ch, m in r.iter_messages(topics=list(JSON_TOPICS)):
            assert schema.encoding == "jsonschema" and ch.message_encoding == "json"
            assert schema.name == SCHEMAS[ch.topic]
            seen[ch.topic].append((m.log_time, json.loads(m.data)))
    assert set(seen) == set(SCHEMAS) | {f"/sonar/{n}" for n in sonar}
    for topic in set(seen) - {"/map", "/log"}:
        assert len(seen[topic]) == steps, topic
    assert len(seen["/map"]) == 1
    # log time = simulation time in integer nanoseconds, the same on every per-step topic
    times = [t for t, _ in seen["/encoders"]]
    assert times == [round(i * 0.1 * 1e9) for i in range(steps)]
    for topic in ("/chair/truth", "/tf", "/pf/particles", "/agent/state"):
        assert [t for t, _ in seen[topic]] == times
    # contents agree across topics, and the Foxglove stamps match the log times
    for (t, est), (_, st), (_, tf), (_, gt), (_, pts), (_, obs) in zip(
            seen["/chair/estimate"], seen["/agent/state"], seen["/tf"], seen["/world/ground_truth"],
            seen["/pf/particles"], seen["/encoders"]):
        assert est.timestamp.ToNanoseconds() == t and est.frame_id == "world"
        assert (est.pose.position.x, est.pose.position.y) == tuple(st["estimate"][:2])
        assert math.isclose(2 * math.atan2(est.pose.orientation.z, est.pose.orientation.w),
                            st["estimate"][2], abs_tol=1e-12)
        frames = {(x.parent_frame_id, x.child_frame_id): x for x in tf.transforms}
        assert {("world", "chair"), ("world", "odom"), ("world", "estimate")} <= set(frames)
        assert {("chair", f"sonar/{n}") for n in sonar} <= set(frames)
        assert frames["world", "chair"].translation.x == gt["x"]
        assert len(pts.poses) == 1000
        assert all(k in st for k in ("mode", "intrusion", "u", "r", "V_L", "V_R", "N_eff", "action", "estimate"))
        assert len(obs["ranges"]) == len(sonar) and len(obs["encoders"]) == 2
    scan = seen[f"/sonar/{sonar[0]}"][10][1]
    assert scan.frame_id == f"sonar/{sonar[0]}" and len(scan.ranges) == sc.sensors.rays_per_cone
    assert scan.ranges[0] == seen["/encoders"][10][1]["ranges"][0]
    scene = seen["/map"][0][1]
    assert len([e for e in scene.entities if e.id.startswith("obstacle/")]) == len(sc.obstacles)
    zone = seen["/dvz/zone"][5][1].entities[0]
    assert zone.frame_id == "chair" and len(zone.lines) == 1 and len(zone.lines[0].points) > 10
    assert [s["step_type"] for _, s in seen["/encoders"]][:2] == [0, 1]
    assert seen["/encoders"][-1][1]["step_type"] == 2
    assert any("episode ended" in m.message for _, m in seen["/log"])


JSON_TOPICS = ("/encoders", "/agent/state", "/world/ground_truth")


def summary_topics(summary):
    return [c.topic for c in summary.channels.values()]


def test_particles_match_the_filter(tmp_path):
    """The hand-encoded PosesInFrame decode to the filter's particles (float32 precision)."""
    sc = wcnav.config.load_scenario("paper-fig3", {"time_limit": 2})
    env, agent = wcnav.load(sc, engine="kinematic"), wcnav.make_agent(sc)
    w = None
    kept = []
    try:
        ts = env.reset()
        for _ in range(5):
            a = agent(ts)
            tel = agent.telemetry()
            if w is None:
                w = RunLogWriter(tmp_path / "p.mcap", sc, 0, "kinematic", env, tel, "50")
            w.step(ts, a, tel, env.ground_truth())
            kept.append(agent.particles.copy())
            ts = env.step(a)
    finally:
        w.close()
    log = reader.read(tmp_path / "p.mcap", topics=["/pf/particles"])
    assert log.topics["/pf/particles"].metadata["subsample"].startswith("50 of 1000")
    idx = np.unique(np.linspace(0, 999, 50).round().astype(int))
    for (_, msg), p in zip(log.series("/pf/particles"), kept):
        got = np.array([[q.position.x, q.position.y, 2 * math.atan2(q.orientation.z, q.orientation.w)]
                        for q in msg.poses])
        want = p[idx].astype(np.float32).astype(float)
        assert np.array_equal(got[:, :2], want[:, :2])
        assert np.allclose(np.angle(np.exp(1j * (got[:, 2] - p[idx, 2]))), 0, atol=1e-6)


def test_a_steps_record_is_a_copy_of_the_agents_arrays(tmp_path):
    """The background writer encodes a step in its child process at the next flush, from the record
    the step made: arrays the agent changes in place afterwards (its particle cloud, zone,
    estimate) are logged as they were at that step. Bugs caught: the record holding the particles
    as a view of the agent's array (``np.asarray(tel.particles)[pidx]``, the float32 copy left to
    the encoder), and the zone as the agent's array (``np.asarray(tel.zone, float)`` without its
    bytes copy)."""
    import dataclasses
    sc = wcnav.config.load_scenario("paper-fig3", {"time_limit": 2})
    env, agent = wcnav.load(sc, engine="kinematic"), wcnav.make_agent(sc)
    ts = env.reset()
    a = agent(ts)
    t0 = agent.telemetry()
    tel = dataclasses.replace(t0, particles=np.array(t0.particles, float), zone=np.array(t0.zone, float),
                              estimate=np.array(t0.estimate, float))
    want = [(tel.particles.astype(np.float32).astype(float), tel.zone.copy(), tel.estimate.copy())]
    w = RunLogWriter(tmp_path / "c.mcap", sc, 0, "kinematic", env, tel)
    try:
        w.step(ts, a, tel, env.ground_truth())          # queued: the first flush is 1 s of simulated time away
        for arr in (tel.particles, tel.zone, tel.estimate):
            arr += 0.25                                  # in place, as an agent may
        want.append((tel.particles.astype(np.float32).astype(float), tel.zone.copy(), tel.estimate.copy()))
        ts = env.step(a)
        w.step(ts, a, tel, env.ground_truth())
    finally:
        w.close()
    log = reader.read(tmp_path / "c.mcap", topics=["/pf/particles", "/dvz/zone", "/chair/estimate"])
    parts, zones, ests = (list(log.series(t)) for t in ("/pf/particles", "/dvz/zone", "/chair/estimate"))
    assert len(parts) == len(zones) == len(ests) == 2
    for (_, p), (_, z), (_, e), (wp, wz, we) in zip(parts, zones, ests, want):
        assert np.array_equal([[q.position.x, q.position.y] for q in p.poses], wp[:, :2])
        assert np.array_equal([[q.x, q.y] for q in z.entities[0].lines[0].points], wz)
        assert [e.pose.position.x, e.pose.position.y] == list(we[:2])


def test_metadata_and_attachments(fig3):
    path, res = fig3
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        att = {a.name: a for a in r.iter_attachments()}
    run = meta["run"]
    assert run["scenario"] == "paper-fig3" and run["seed"] == "0" and run["engine"] == "kinematic"
    assert run["config_sha256"] == res["config_sha256"]
    for k in ("wcnav_version", "mujoco_version", "numpy_version", "start_time"):
        assert run[k]
    assert meta["end"]["steps"] == str(81) and meta["end"]["termination"] == "time_limit"
    sc = scenario_from_dict(tomllib.loads(att["scenario.toml"].data.decode()))
    assert config_hash(sc) == res["config_sha256"]
    assert att["fuzzy_rules.toml"].data.decode() == wcnav.make_agent(sc).rules.text
    assert att["scenario.toml"].media_type == "application/toml"
    assert "model.xml" not in att          # kinematic engine: no MJCF


def _log_both_ways(tmp_path, steps=60):
    """One kinematic episode logged by the background writer and by the in-process one."""
    sc = load_scenario("paper-fig3")
    env, agent = wcnav.load(sc, engine="kinematic", seed=0), wcnav.make_agent(sc, seed=0)
    paths = tmp_path / "bg.mcap", tmp_path / "in.mcap"
    writers = []
    ts = env.reset()
    for _ in range(steps):
        action = agent(ts)
        gt, tel = env.ground_truth(), agent.telemetry()
        if not writers:
            files = agent.attachments()
            writers = [RunLogWriter(paths[0], sc, 0, "kinematic", env, tel, agent_files=files),
                       RunLogWriter(paths[1], sc, 0, "kinematic", env, tel, agent_files=files, background=False)]
        for w in writers:
            w.step(ts, action, tel, gt)
        ts = env.step(action)
    return paths, writers


def test_background_writer_writes_what_the_in_process_writer_writes(tmp_path):
    (bg, inproc), writers = _log_both_ways(tmp_path)
    for w in writers:
        w.close()
    a, b = _raw_messages(bg), _raw_messages(inproc)
    assert a.keys() == b.keys() and len(a["/encoders"]) == 60
    for topic in a:
        assert a[topic] == b[topic], topic
    la, lb = reader.read(bg, topics="all"), reader.read(inproc, topics="all")
    assert la.complete and lb.complete and la.attachments.keys() == lb.attachments.keys()
    assert all(la.attachments[k] == lb.attachments[k] for k in la.attachments)


def test_a_dead_log_writer_process_is_one_clear_error(tmp_path):
    (bg, _), writers = _log_both_ways(tmp_path, steps=5)
    writers[1].close()
    writers[0]._w._proc.kill()
    writers[0]._w._proc.wait()
    with pytest.raises(SinkError, match=r"bg\.mcap: the log writer process failed"):
        writers[0].close()


def test_same_seed_same_messages(tmp_path):
    a, _ = _run(tmp_path, "a")
    b, _ = _run(tmp_path, "b")
    ma, mb = _raw_messages(a), _raw_messages(b)
    assert ma.keys() == mb.keys()
    for topic in ma:
        assert ma[topic] == mb[topic], topic
    c, _ = _run(tmp_path, "c", seed=1)
    assert _raw_messages(c)["/encoders"] != ma["/encoders"]


def test_replay_without_overrides_is_exact(fig3, capsys):
    path, _ = fig3
    assert cli.main(["replay", str(path)]) == 0
    out = capsys.readouterr().out
    assert "identical" in out
    from wcnav.execution import replay
    rp = replay.run(path)
    assert rp.identical and rp.steps == 81


def test_replay_what_if(fig3, tmp_path, capsys):
    path, _ = fig3
    out = tmp_path / "whatif"
    assert cli.main(["replay", str(path), "--set", "agent.localization.particles=200", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "est_rmse_m" in text and "logged" in text
    res = json.loads((out / "result.json").read_text())
    assert res["overrides"] == {"agent.localization.particles": "200"}
    for side in ("logged", "replayed"):
        assert {"est_rmse_m", "est_final_error_m"} <= set(res["metrics"][side])
    assert (out / "whatif.png").stat().st_size > 0


def test_info_and_plot(fig3, tmp_path, capsys):
    path, _ = fig3
    assert cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "complete" in out and "/pf/particles" in out and "scenario.toml" in out and "10.00 Hz" in out
    assert cli.main(["plot", str(path), "--out", str(tmp_path)]) == 0
    for name in ("trajectory.png", "errors.png", "ranges.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_killed_run_leaves_a_readable_prefix(tmp_path, capsys):
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "wcnav.cli", "run", "paper-fig5", "--engine", "kinematic",
                             "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    mcap = out / "run.mcap"
    try:            # no wall budget (issue 29): each wait is for an event
        while proc.poll() is None and not (mcap.exists() and mcap.stat().st_size > 700_000):
            time.sleep(0.01)                # a few simulated seconds flushed
        assert proc.poll() is None, "the run ended before it could be killed: " + proc.stderr.read().decode()
        writer = psutil.Process(proc.pid).children(recursive=True)     # the log's writing process
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        # it finishes its last batch and exits when its pipe closes; the guard turns a writer that
        # never exits into a failure, not a hang
        _, alive = psutil.wait_procs(writer, timeout=300)
        assert not alive, f"the log writer did not exit: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
    log = reader.read(mcap, topics="all")
    assert not log.complete and log.problem
    assert log.metadata["run"]["scenario"] == "paper-fig5" and L.SCENARIO_ATTACHMENT in log.attachments
    t_end = log.end_ns
    assert t_end >= 1_000_000_000 and log.chunks >= 2
    # every message up to the last flush: whole control steps, identical to an uninterrupted run
    obs_times = [t for t, _ in log.series("/encoders")]
    assert obs_times == [round(i * 0.1 * 1e9) for i in range(len(obs_times))] and obs_times[-1] == t_end
    ref = tmp_path / "ref"
    wcnav.run("paper-fig5", engine="kinematic", out=ref, plot=False,
              overrides={"time_limit": math.ceil(t_end / 1e9) + 3})
    full = _raw_messages(ref / "run.mcap")
    cut = defaultdict(list)
    with open(mcap, "rb") as f:
        from mcap.records import Channel, Message
        from mcap.stream_reader import StreamReader
        channels = {}
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    cut[channels[rec.channel_id]].append((rec.log_time, rec.publish_time, bytes(rec.data)))
        except Exception:  # noqa: BLE001 - the cut tail
            pass
    assert set(cut) <= set(full)
    for topic, msgs in full.items():
        assert cut.get(topic, []) == [m for m in msgs if m[0] <= t_end], topic
    # info reads what was flushed, says so, exit 0
    assert cli.main(["info", str(mcap)]) == 0
    text = capsys.readouterr().out
    assert "INCOMPLETE" in text and f"recovered {log.message_count} messages" in text
    # and replay works on the recovered prefix
    assert cli.main(["replay", str(mcap)]) == 0


def test_ctrl_c_ends_the_run_with_a_complete_log(tmp_path):
    """Ctrl-C reaches the whole process group; the run closes its log (the writing process
    ignores the signal and finishes the file), says so and exits 130.

    No wall budget (issue 29): a chair driving straight across an empty floor for 300 simulated
    seconds cannot end its run before it is interrupted, the interrupt is sent on an event (the
    log's first flushed chunk on disk) and the test then waits for the process to exit, however
    long a busy machine takes; a run that ignored the signal would end by its time limit, exit 0
    and fail the test. Bug caught: the log's writing process not ignoring SIGINT (logs/sink.py) —
    it dies with the run and the log has no footer."""
    out = tmp_path / "interrupted"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(Path(__file__).parent),
                                                                     os.environ.get("PYTHONPATH")])))
    limit = 300.0
    proc = subprocess.Popen([sys.executable, "-m", "wcnav.cli", "run", "paper-fig5", "--engine", "kinematic",
                             "--set", "agent.kind=agent_fixtures:blind", "--set", "obstacles=[]",
                             "--set", "target.x=1000", "--set", f"time_limit={limit}", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=env, preexec_fn=default_sigint)
    mcap = out / "run.mcap"
    try:
        while proc.poll() is None and not (mcap.exists() and mcap.stat().st_size > 100_000):
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be interrupted: " + proc.stderr.read()
        os.killpg(proc.pid, signal.SIGINT)
        err = communicate(proc, "the interrupted run")[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and "interrupted" in err, err
    log = reader.read(mcap, topics="all")
    assert log.complete and log.problem is None and "end" in log.metadata
    assert 0 < int(log.metadata["end"]["steps"]) < round(limit / 0.1)


@pytest.mark.parametrize("cut", [0.3, 0.77, 0.999])
def test_truncated_or_damaged_file_recovers_a_prefix(fig3, tmp_path, capsys, cut):
    full = Path(fig3[0]).read_bytes()
    n_full = reader.read(fig3[0]).message_count
    for kind in ("truncated", "damaged"):
        path = tmp_path / f"{kind}.mcap"
        data = bytearray(full[: int(len(full) * cut)])
        if kind == "damaged":
            data = bytearray(full)
            i = int(len(full) * cut)
            data[i:i + 64] = b"\x00" * 64
        path.write_bytes(bytes(data))
        log = reader.read(path)
        if kind == "truncated":
            assert not log.complete and log.problem
        assert 0 < log.message_count <= n_full
        assert cli.main(["info", str(path)]) == 0
        capsys.readouterr()


@pytest.mark.parametrize("content", [b"", b"hello, not a log at all\n" * 10, b"\x89MCAP0\r\n" + b"\xff" * 40, None])
def test_bad_file_is_one_line_and_exit_2(tmp_path, capsys, content):
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    for cmd in ("info", "replay", "plot"):
        assert cli.main([cmd, str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"wcnav: error: {path}: "), err


def test_foreign_mcap_is_not_a_run_log(tmp_path, capsys):
    from mcap.writer import Writer
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        s = w.register_schema("x", "jsonschema", b"{}")
        c = w.register_channel("/x", "json", s)
        w.add_message(c, 5, b"{}", 5)
        w.finish()
    assert cli.main(["info", str(path)]) == 0           # a valid MCAP: summarized
    assert "not a wcnav run log" in capsys.readouterr().out
    assert cli.main(["replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a wcnav run log" in err


def test_physics_log_has_state_model_and_renders(tmp_path, capsys):
    out = tmp_path / "phys"
    wcnav.run("paper-fig3", engine="physics", out=out, overrides={"time_limit": 3.0}, plot=False)
    path = out / "run.mcap"
    log = reader.read(path, topics=[L.PHYSICS_STATE])
    states = log.series(L.PHYSICS_STATE)
    assert len(states) == log.topics[L.OBSERVATION].count == 31
    assert {"qpos", "qvel", "time"} <= set(states[0][1])
    assert L.MJCF_ATTACHMENT in log.attachments and "<mujoco" in log.text_attachment(L.MJCF_ATTACHMENT)
    assert cli.main(["replay", str(path)]) == 0
    capsys.readouterr()
    video = tmp_path / "v.mp4"
    try:
        import imageio_ffmpeg
    except ImportError:
        assert cli.main(["render", str(path), "--out", str(video)]) == 2
        assert "no MP4 encoder" in capsys.readouterr().err
        import matplotlib.pyplot as plt
        frames = [plt.imread(p) for p in sorted((tmp_path / "v_frames").glob("*.png"))]
        assert len(frames) == 31
    else:
        assert cli.main(["render", str(path), "--out", str(video)]) == 0
        assert "1280x480 (follow | top view)" in capsys.readouterr().out
        assert video.stat().st_size > 1000
        reader_ = imageio_ffmpeg.read_frames(str(video))
        meta = next(reader_)
        assert tuple(meta["size"]) == (1280, 480)
        frames = [np.frombuffer(f, np.uint8).reshape(480, 1280, 3) for f in reader_]
        assert len(frames) == 31
    for img in (frames[0], frames[-1]):
        img = np.asarray(img)[..., :3].astype(float)
        if img.max() <= 1.0:
            img *= 255.0
        left, right = img[:, : img.shape[1] // 2], img[:, img.shape[1] // 2:]
        assert np.abs(left - right).mean() > 10.0           # two different views, not one twice
        # the DVZ is drawn in both: orange (undeformed) and red (deformed) pixels
        for half in (left, right):
            r, g, b = half[..., 0], half[..., 1], half[..., 2]
            assert np.count_nonzero((r > 150) & (g < 110) & (b < 80)) > 100
    # a kinematic log has nothing to render
    kin, _ = _run(tmp_path, "kin")
    assert cli.main(["render", str(kin), "--out", str(video)]) == 2


def test_shipped_foxglove_layout_is_what_the_sdk_builds_and_names_real_topics(tmp_path):
    pytest.importorskip("foxglove.layouts")
    from wcnav.logs import layout
    shipped = layout.LAYOUT_FILE.read_text()
    assert shipped == layout.build()
    topics = set(json.loads(shipped)["content"]["items"][0]["content"]["config"]["topics"])
    log = tmp_path / "r"
    wcnav.run("paper-fig3", engine="kinematic", out=log, overrides={"time_limit": 2.0})
    from mcap.reader import make_reader
    with open(log / "run.mcap", "rb") as f:
        logged = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics - {"/world/people"} <= logged      # a run with people has it (tests/test_people_metrics.py)
    import re
    fields = set(re.findall(r'"/agent/state\.(\w+)', shipped))          # the plotted series
    state = reader.read(log / "run.mcap", topics=["/agent/state"]).series("/agent/state")[5][1]
    assert fields and fields <= set(state), fields - set(state)
