"""ROS 2 bags in and out (docs/ros2.md): export read back by rosbags, re-import and replay, a
recording with jitter, a gap, duplicates and a 7 Hz sensor, bad bags."""
from __future__ import annotations

import json
import math
from collections import defaultdict

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings
from hypothesis import strategies as hs
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

import wcnav
from wcnav import cli
from wcnav.config import load_scenario
from wcnav.execution import bag, replay
from wcnav.execution.rollout import rollout
from wcnav.logs import reader
from wcnav.logs.resample import resample

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
EXPECTED_TYPES = {
    "/clock": "rosgraph_msgs/msg/Clock", "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
    "/joint_states": "sensor_msgs/msg/JointState", "/wheel_commands": "sensor_msgs/msg/JointState",
    "/odom": "nav_msgs/msg/Odometry", "/estimate": "nav_msgs/msg/Odometry",
    "/particles": "geometry_msgs/msg/PoseArray", "/ground_truth/chair_pose": "geometry_msgs/msg/PoseStamped",
    **{f"/sonar/s{i}": "sensor_msgs/msg/Range" for i in range(1, 5)},
}


def _yaw(q):
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))


def _stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A short physics run, exported to ROS 2."""
    d = tmp_path_factory.mktemp("ros2")
    wcnav.run("paper-fig3", engine="physics", out=d / "run", overrides={"time_limit": 2.0}, seed=3, plot=False)
    assert cli.main(["export", str(d / "run" / "run.mcap"), "--format", "ros2", "--out", str(d / "bag")]) == 0
    return d / "run" / "run.mcap", d / "bag"


def test_export_read_back_by_rosbags(exported):
    log_path, bag_dir = exported
    log = reader.read(log_path, topics=[wcnav.logs.OBSERVATION, wcnav.logs.AGENT_STATE, wcnav.logs.GROUND_TRUTH,
                                        wcnav.logs.PARTICLES])
    sc = log.scenario()
    obs, states = log.series(wcnav.logs.OBSERVATION), dict(log.series(wcnav.logs.AGENT_STATE))
    truth, parts = dict(log.series(wcnav.logs.GROUND_TRUTH)), dict(log.series(wcnav.logs.PARTICLES))
    steps = [t for t, _ in obs]
    msgs = defaultdict(list)
    assert "storage_identifier: mcap" in (bag_dir / "metadata.yaml").read_text()
    from mcap.reader import make_reader  # what Foxglove sees: a ROS 2 profile MCAP
    with open(bag_dir / "bag.mcap", "rb") as f:
        mr = make_reader(f)
        summary = mr.get_summary()
        assert mr.get_header().profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    with Reader(bag_dir) as r:
        types = {c.topic: c.msgtype for c in r.connections}
        for c, t, raw in r.messages():
            m = TS.deserialize_cdr(raw, c.msgtype)
            msgs[c.topic].append((t, m))
    assert types == EXPECTED_TYPES
    for topic, ms in msgs.items():
        want = [steps[0]] if topic == "/tf_static" else steps
        assert [t for t, _ in ms] == want, topic                           # one per step, at its time
        if topic != "/clock" and topic != "/tf" and topic != "/tf_static":
            assert [_stamp(m.header) for _, m in ms] == want, topic
    assert [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in msgs["/clock"]] == steps
    tpr = sc.chair.errors.encoder_ticks_per_rev
    s = sc.sensors
    for (t, o), (_, js), (_, cmd) in zip(obs, msgs["/joint_states"], msgs["/wheel_commands"]):
        assert list(js.name) == ["left_wheel_joint", "right_wheel_joint"]
        np.testing.assert_allclose(js.position, np.asarray(o["encoders"]) * 2 * math.pi / tpr, rtol=1e-15)
        assert list(cmd.velocity) == states[t]["action"]
    for j, sensor in enumerate(s.layout):
        for (_t, o), (_, m) in zip(obs, msgs[f"/sonar/{sensor.name}"]):
            assert m.radiation_type == T["sensor_msgs/msg/Range"].ULTRASOUND
            assert m.header.frame_id == f"sonar/{sensor.name}"
            assert m.field_of_view == pytest.approx(2 * s.cone_half_angle, rel=1e-6)
            assert m.max_range == pytest.approx(s.max_range) and m.min_range == 0.0
            r = o["ranges"][j]
            assert (m.range == math.inf) if r >= s.max_range else m.range == np.float32(r)
    for (t, _), (_, od), (_, es), (_, gt) in zip(obs, msgs["/odom"], msgs["/estimate"], msgs["/ground_truth/chair_pose"]):
        for m, want in ((od.pose.pose, states[t]["odometry"]), (es.pose.pose, states[t]["estimate"]),
                        (gt.pose, [truth[t][k] for k in ("x", "y", "theta")])):
            assert [m.position.x, m.position.y] == want[:2]
            assert math.remainder(_yaw(m.orientation) - want[2], 2 * math.pi) == pytest.approx(0, abs=1e-12)
        cov = np.asarray(es.pose.covariance).reshape(6, 6)          # (x, y, yaw) at rows/columns 0, 1, 5
        assert cov[np.ix_([0, 1, 5], [0, 1, 5])].tolist() == states[t]["estimate_cov"]
        assert not np.any(np.delete(np.delete(cov, [0, 1, 5], 0), [0, 1, 5], 1))
        assert not np.any(od.pose.covariance)                       # the odometry gives none
    for t, m in msgs["/particles"]:
        assert len(m.poses) == len(parts[t].poses) == 1000
        assert [p.position.x for p in m.poses[:5]] == [p.position.x for p in parts[t].poses[:5]]
    frames = {tf.child_frame_id for _, m in msgs["/tf"] for tf in m.transforms}
    assert frames == {"chair", "chair_odom", "chair_estimate"}
    static = msgs["/tf_static"][0][1].transforms
    assert [(tf.header.frame_id, tf.child_frame_id) for tf in static] == [("chair", f"sonar/{x.name}") for x in s.layout]
    assert [tf.transform.translation.x for tf in static] == [x.x for x in s.layout]


def test_reimported_export_replays_to_the_log_replays_estimates(exported):
    log_path, bag_dir = exported
    rp = replay.run(log_path)                              # wcnav replay on the original log
    assert rp.identical
    b = bag.run(bag_dir, bag_dir / "topics.toml", bag_dir / "scenario.toml", seed=rp.seed)
    assert b.steps == rp.steps
    assert all(st.counts.fresh == rp.steps and st.counts.late == st.counts.missing == 0 for st in b.streams.values())
    # the encoders travel exactly (ticks -> rad -> ticks): the odometry is bit for bit the same
    assert b.record.odometry == rp.odometry
    # a Range is float32: the estimates agree to the rounding of the ranges (< 0.5 um at 4 m)...
    np.testing.assert_allclose(b.record.estimate, rp.estimate, rtol=0, atol=1e-6)
    # ...and exactly with the log's observations rounded as the bag carries them
    world = replay.LogWorld(reader.read(log_path, topics=replay.TOPICS))
    for _, ts, _, _ in world.steps:
        ts.observation["ranges"] = ts.observation["ranges"].astype(np.float32).astype(float)
    est = []
    agent = wcnav.agent.registry.build(wcnav.AgentSpec.from_scenario(rp.scenario, rp.log.run.get("engine")), rp.seed)

    class Keep:
        def step(self, ts, action, tel, gt):
            est.append(tel.estimate.tolist())
            return world.exhausted
    rollout(world, agent, [Keep()])
    assert b.record.estimate == est
    # with the bag's ground truth: the same error metrics as the log's
    m = b.metrics()
    log_m = wcnav.metrics.run.localization(rp.estimate, rp.odometry, rp.truth)
    assert m["odom_rmse_m"] == log_m["odom_rmse_m"]
    assert m["est_rmse_m"] == pytest.approx(log_m["est_rmse_m"], abs=1e-6)


# --------------------------------------------------------------------------- a recording of our own
NS = 1_000_000_000
DT = NS // 10                  # the scenario's control period, 0.1 s
END = 6 * NS


def _header(t, frame=""):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t // NS, nanosec=t % NS), frame_id=frame)


def _range(t, r, name):
    return T["sensor_msgs/msg/Range"](header=_header(t, name), radiation_type=0, field_of_view=np.float32(0.78),
                                      min_range=np.float32(0.02), max_range=np.float32(4.0), range=np.float32(r),
                                      variance=np.float32(0))


def _write_bag(path, sonar_type="sensor_msgs/msg/Range", with_truth=True):
    """A straight drive at 0.3 m/s. Encoders 20 Hz; s1 10 Hz with jittered stamps (+20 ms +- 9 ms);
    s2 10 Hz at +30 ms with no reading from 1 s to 3 s; s3 at 7 Hz; s4 10 Hz at +50 ms with 3
    duplicated messages and 2 pairs recorded out of order; truth 10 Hz at the ticks."""
    rng = np.random.default_rng(7)
    sc = load_scenario("paper-fig3")
    r, tpr = sc.chair.wheel_radius, sc.chair.errors.encoder_ticks_per_rev
    sx, sy, sth = sc.start.x, sc.start.y, sc.start.theta
    records = []                                   # (topic, record time, message)
    for k in range(0, END // (NS // 20) + 1):
        t = k * NS // 20
        ticks = math.floor(0.3 * t / NS / r * tpr / (2 * math.pi))
        pos = ticks * 2 * math.pi / tpr
        records.append(("/wheels", t, T["sensor_msgs/msg/JointState"](
            header=_header(t), name=["right_wheel_joint", "left_wheel_joint"], position=np.array([pos, pos]),
            velocity=np.zeros(0), effort=np.zeros(0))))
        if with_truth and t % DT == 0:
            d = 0.3 * t / NS
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=sx + d * math.cos(sth), y=sy + d * math.sin(sth), z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(sth / 2), w=math.cos(sth / 2)))
            records.append(("/mocap/chair", t, T["geometry_msgs/msg/PoseStamped"](header=_header(t, "world"), pose=pose)))
    s1 = [k * DT + 20_000_000 + int(rng.integers(-9_000_000, 9_000_001)) for k in range(60)]
    s2 = [k * DT + 30_000_000 for k in range(60) if not (NS <= k * DT < 3 * NS)]
    s3 = [k * NS // 7 for k in range(43)]
    s4 = [k * DT + 50_000_000 for k in range(60)]
    for name, stamps in (("s1", s1), ("s2", s2), ("s3", s3)):
        records += [(f"/range/{name}", t, _range(t, 2.5 if name != "s3" else math.inf, name)) for t in stamps]
    s4_records = [("/range/s4", t, _range(t, 1.5, "s4")) for t in s4]
    for i in (10, 20, 30):                # duplicates: the same message recorded again 1 ms later
        s4_records.append(("/range/s4", s4[i] + 1_000_000, s4_records[i][2]))
    records += s4_records
    records.sort(key=lambda x: x[1])
    # two pairs of s4 recorded in swapped order (record time keeps the order of the file)
    idx4 = [i for i, x in enumerate(records) if x[0] == "/range/s4"]
    for a in (40, 50):
        i, j = idx4[a], idx4[a + 1]
        (ta, ma), (tb, mb) = (records[i][1], records[i][2]), (records[j][1], records[j][2])
        records[i], records[j] = ("/range/s4", ta, mb), ("/range/s4", tb, ma)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        types = {"/wheels": "sensor_msgs/msg/JointState", "/mocap/chair": "geometry_msgs/msg/PoseStamped",
                 **{f"/range/s{i}": "sensor_msgs/msg/Range" for i in range(1, 5)}}
        if sonar_type != "sensor_msgs/msg/Range":
            types["/range/s2"] = sonar_type
        conns = {topic: w.add_connection(topic, ty, typestore=TS) for topic, ty in types.items()
                 if with_truth or topic != "/mocap/chair"}
        for topic, t, m in records:
            if topic == "/range/s2" and sonar_type != "sensor_msgs/msg/Range":
                m = T[sonar_type](data=np.float32(m.range))
            w.write(conns[topic], t, TS.serialize_cdr(m, conns[topic].msgtype))
    return sc, {"s1": s1, "s2": s2, "s3": s3, "s4": s4}


def _map(path, with_truth=True, **extra):
    sc = load_scenario("paper-fig3")
    m = {"max_age": 0.15, "encoders": {"topic": "/wheels", "kind": "joint_state"},
         "sonar": [{"name": s.name, "topic": f"/range/{s.name}", "x": s.x, "y": s.y, "bearing": s.bearing}
                   for s in sc.sensors.layout], **extra}
    if with_truth:
        m["ground_truth"] = {"topic": "/mocap/chair"}
    path.write_text(tomli_w.dumps(m))
    return path


def _naive(stamps, ticks, max_age):
    """Per tick: the latest stamp at or before it (a plain loop), or None; and whether it is fresh."""
    out = []
    for t in ticks:
        before = [s for s in stamps if s <= t]
        out.append(None if not before else (max(before), t - max(before) <= max_age))
    return out


def test_recording_with_jitter_gap_duplicates_and_7hz_replays_with_counts(tmp_path, capsys):
    _write_bag(tmp_path / "rec")
    code = cli.main(["replay", str(tmp_path / "rec"), "--topics", str(_map(tmp_path / "map.toml")),
                     "--scenario", "paper-fig3", "--out", str(tmp_path / "out")])
    printed = capsys.readouterr().out
    assert code == 0, printed
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    c = res["streams"]
    ticks = END // DT + 1                                 # the encoders span 0 .. 6 s
    assert res["steps"] == ticks and res["ground_truth"]
    # encoders at 20 Hz on the ticks: every other reading is used
    assert c["/wheels"] | {} == {**c["/wheels"], "messages": 121, "used": 61, "unused": 60, "fresh": ticks,
                                 "late": 0, "missing": 0, "duplicated": 0, "out_of_order": 0}
    # s1, jittered +11..+29 ms after each tick: used at the next tick; the first tick has none yet
    assert (c["/range/s1"]["missing"], c["/range/s1"]["fresh"], c["/range/s1"]["late"]) == (1, ticks - 1, 0)
    # s2: no reading from 1 s to 3 s; with max_age 0.15 s the ticks 1.1 .. 3.0 s have none
    assert (c["/range/s2"]["messages"], c["/range/s2"]["late"], c["/range/s2"]["missing"]) == (40, 20, 1)
    # s3 at 7 Hz: every reading used, the extra ticks reuse one
    assert (c["/range/s3"]["used"], c["/range/s3"]["reused"], c["/range/s3"]["late"]) == (43, ticks - 43, 0)
    # s4: 3 duplicates dropped, 2 readings out of order kept
    assert (c["/range/s4"]["messages"], c["/range/s4"]["duplicated"], c["/range/s4"]["out_of_order"]) == (63, 3, 2)
    assert (c["/range/s4"]["fresh"], c["/range/s4"]["missing"], c["/range/s4"]["late"]) == (ticks - 1, 1, 0)
    # each against a plain loop over the stamps the test wrote
    _, stamps = _write_bag(tmp_path / "again")
    tick_ns = [k * DT for k in range(ticks)]
    for name, st in stamps.items():
        naive = _naive(st, tick_ns, int(0.15 * NS))
        got = c[f"/range/{name}"]
        assert got["fresh"] == sum(1 for x in naive if x and x[1])
        assert got["late"] == sum(1 for x in naive if x and not x[1])
        assert got["missing"] == sum(1 for x in naive if x is None)
    # the printed table has the counts
    line = next(ln for ln in printed.splitlines() if ln.strip().startswith("/range/s4"))
    assert line.split()[3:7] == ["63", "0", "3", "2"]          # topic, role (2 words), msgs, ...
    assert "against the bag's ground truth" in printed
    # truth: a straight line; the agent's own odometry follows it within the encoder quantization
    assert res["metrics"]["odom_rmse_m"] < 0.01 and math.isfinite(res["metrics"]["est_rmse_m"])


def test_recording_without_ground_truth_reports_the_agents_outputs(tmp_path, capsys):
    _write_bag(tmp_path / "rec", with_truth=False)
    code = cli.main(["replay", str(tmp_path / "rec"), "--topics", str(_map(tmp_path / "map.toml", with_truth=False)),
                     "--scenario", "paper-fig3", "--out", str(tmp_path / "out")])
    assert code == 0
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert not res["ground_truth"]
    assert sorted(res["unavailable"]) == ["est_final_error_m", "est_rmse_m", "odom_final_error_m", "odom_rmse_m"]
    assert res["metrics"]["odometry_path_length_m"] == pytest.approx(1.8, abs=0.01)      # 0.3 m/s for 6 s
    assert "no ground truth" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["missing topic", "wrong type", "bad map key", "not a bag"])
def test_bad_bags_exit_2_with_one_line_naming_the_topic(tmp_path, capsys, case):
    _write_bag(tmp_path / "rec", sonar_type="std_msgs/msg/Float32" if case == "wrong type" else "sensor_msgs/msg/Range")
    extra = {"stamp": "header"} if case == "bad map key" else {}
    m = _map(tmp_path / "map.toml", **extra)
    if case == "missing topic":
        m.write_text(m.read_text().replace("/range/s3", "/range/s9"))
    target = tmp_path / "rec"
    if case == "not a bag":
        target = tmp_path / "nothing"
        target.mkdir()
    code = cli.main(["replay", str(target), "--topics", str(m), "--scenario", "paper-fig3"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    want = {"missing topic": "topic /range/s9: not in the bag", "wrong type": "topic /range/s2: has type std_msgs/msg/Float32",
            "bad map key": "map.toml: stamp: unknown key", "not a bag": "not a readable ROS 2 bag"}[case]
    assert want in err


@settings(max_examples=60, deadline=None)
@given(hs.lists(hs.integers(0, 3000), max_size=40), hs.integers(1, 400))
def test_resample_is_the_latest_reading_not_older_than_max_age(stamps, max_age):
    ticks = list(range(0, 3001, 100))
    idx, c = resample(stamps, ticks, max_age)
    naive = _naive(sorted(set(stamps)), ticks, max_age)
    for _i, got, want in zip(ticks, idx, naive):
        if want is None or not want[1]:
            assert got == -1
        else:
            assert stamps[got] == want[0] and stamps.index(want[0]) == got     # the first of duplicates
    assert c.duplicated == len(stamps) - len(set(stamps))
    firsts = [s for i, s in enumerate(stamps) if s not in stamps[:i]]
    assert c.out_of_order == sum(1 for i, s in enumerate(firsts) if any(p > s for p in firsts[:i]))
    assert c.fresh + c.late + c.missing == len(ticks)
    assert c.used + c.unused == len(set(stamps))


def test_run_log_format_ros2_writes_the_bag_beside_the_log(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "paper-fig3", "--engine", "kinematic", "--set", "time_limit=1", "--out", str(out), "--log-format", "ros2"]
    assert cli.main(args) in (0, 1)
    assert cli.main(args) in (0, 1)                        # a second run replaces its bag
    with Reader(out / "rosbag2") as r:
        assert {c.topic: c.msgtype for c in r.connections} == EXPECTED_TYPES
        assert {c.topic: c.msgcount for c in r.connections}["/clock"] == 11       # t = 0 .. 1 s
    assert cli.main(["run", "paper-fig3", "--no-log", "--log-format", "ros2"]) == 2


def test_encoder_ticks_receive_stamps_and_odometry_truth(tmp_path):
    """kind = "ticks" (a MultiArray, one wheel mirrored), stamps = "receive", truth as nav_msgs/Odometry."""
    sc = load_scenario("paper-fig3")
    r, tpr = sc.chair.wheel_radius, sc.chair.errors.encoder_ticks_per_rev
    with Writer(tmp_path / "rec", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_enc = w.add_connection("/ticks", "std_msgs/msg/Int64MultiArray", typestore=TS)
        c_s = w.add_connection("/us", "sensor_msgs/msg/Range", typestore=TS)
        c_gt = w.add_connection("/gt", "nav_msgs/msg/Odometry", typestore=TS)
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        for k in range(31):
            t = 5 * NS + k * DT + 3_000_000            # received 3 ms after each tick of a clock starting at 5 s
            n = math.floor(0.2 * k * 0.1 / r * tpr / (2 * math.pi))
            w.write(c_enc, t, TS.serialize_cdr(T["std_msgs/msg/Int64MultiArray"](
                layout=layout, data=np.array([7, -n, n], np.int64)), c_enc.msgtype))   # [other, left (mirrored), right]
            # header stamps lie (0): only the record time is right
            w.write(c_s, t, TS.serialize_cdr(_range(0, math.nan if k == 12 else 3.0, "us"), c_s.msgtype))
            odo = T["nav_msgs/msg/Odometry"](
                header=_header(t, "world"), child_frame_id="chair",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=sc.start.x + 0.02 * k, y=sc.start.y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)))
            w.write(c_gt, t, TS.serialize_cdr(odo, c_gt.msgtype))
    m = tmp_path / "map.toml"
    m.write_text(tomli_w.dumps({
        "stamps": "receive", "max_age": 0.05, "encoders": {"topic": "/ticks", "kind": "ticks", "left": 1, "right": 2, "left_sign": -1},
        "sonar": [{"name": "front", "topic": "/us", "x": 0.7, "y": 0.0, "bearing": 0.0}],
        "ground_truth": {"topic": "/gt"}}))
    m.write_text(m.read_text().replace('"receive"', '"header"'))
    with pytest.raises(wcnav.config.ConfigError, match=r"topic /ticks: std_msgs/msg/Int64MultiArray has no header"):
        bag.run(tmp_path / "rec", m, "paper-fig3")
    m.write_text(m.read_text().replace('"header"', '"receive"'))
    b = bag.run(tmp_path / "rec", m, load_scenario("paper-fig3", {"start.theta": 0.0}))
    assert b.steps == 31 and b.world.ticks[0] == 5 * NS + 3_000_000
    assert b.world.encoders[-1].tolist() == [math.floor(0.2 * 3.0 / r * tpr / (2 * math.pi))] * 2
    c = b.streams["sonar front"].counts
    assert (c.messages, c.invalid, c.late, c.fresh) == (31, 1, 1, 30)      # the NaN reading: its tick has none
    assert b.world.ranges[12, 0] == sc.sensors.max_range and b.world.ranges[11, 0] == pytest.approx(3.0)
    assert [s.name for s in b.scenario.sensors.layout] == ["front"]
    m_ = b.metrics()
    assert m_["truth_ticks"] == 31 and m_["odom_rmse_m"] < 0.01      # 0.2 m/s straight along x, as the truth
    # start and end (bag time): ticks 6.0 .. 7.0 s; the first holds the latest reading before it (5.903 s)
    m.write_text("start = 6.0\nend = 7.0\n" + m.read_text())
    b = bag.run(tmp_path / "rec", m, "paper-fig3")
    assert b.steps == 11 and b.world.ticks[0] == 6 * NS
    assert b.world.encoders[0].tolist() == [math.floor(0.2 * 9 * 0.1 / r * tpr / (2 * math.pi))] * 2
    assert b.streams["encoders"].counts.late == 11        # every tick's reading is 97 ms old > max_age 50 ms


def test_evo_reads_the_exported_bag(exported):
    """evo (its own rosbags-based bag reader, its own APE) on the bag: the logged estimate's RMSE."""
    pytest.importorskip("evo")
    from evo.core import metrics as evo_metrics
    from evo.core import sync
    from evo.tools import file_interface
    log_path, bag_dir = exported
    with Reader(bag_dir) as r:
        ref = file_interface.read_bag_trajectory(r, "/ground_truth/chair_pose")
        est = file_interface.read_bag_trajectory(r, "/estimate")
    ref, est = sync.associate_trajectories(ref, est)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    tr = reader.read(log_path, topics=[wcnav.logs.AGENT_STATE, wcnav.logs.GROUND_TRUTH, wcnav.logs.OBSERVATION]).trace()
    want = wcnav.metrics.run.localization(tr.estimate, tr.odom, tr.truth)["est_rmse_m"]
    assert ape.get_statistic(evo_metrics.StatisticsType.rmse) == pytest.approx(want, rel=1e-9)


def test_an_agent_without_telemetry_exports_and_replays_without_its_topics(tmp_path, capsys):
    wcnav.run("paper-fig3", engine="kinematic", out=tmp_path / "run", seed=0, plot=False,
              overrides={"time_limit": 1.0, "agent.kind": "agent_fixtures:blind"})
    assert cli.main(["export", str(tmp_path / "run" / "run.mcap"), "--format", "ros2", "--out", str(tmp_path / "bag")]) == 0
    with Reader(tmp_path / "bag") as r:
        topics = {c.topic for c in r.connections}
    assert topics == set(EXPECTED_TYPES) - {"/odom", "/estimate", "/particles"}
    b = bag.run(tmp_path / "bag", tmp_path / "bag" / "topics.toml", tmp_path / "bag" / "scenario.toml")
    res = b.as_dict("topics.toml")
    assert res["ground_truth"] and res["agent"]["kind"] == "agent_fixtures:blind"
    assert sorted(res["unavailable"]) == ["est_final_error_m", "est_rmse_m", "odom_final_error_m", "odom_rmse_m"]
    # exporting onto an existing folder is refused, as bad input
    assert cli.main(["export", str(tmp_path / "run" / "run.mcap"), "--format", "ros2", "--out", str(tmp_path / "bag")]) == 2
    assert "already exists" in capsys.readouterr().err
