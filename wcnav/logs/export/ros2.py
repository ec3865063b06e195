"""A run log as a rosbag2 folder: MCAP storage, ROS 2 message types (docs/ros2.md).

Written with ``rosbags`` (pure Python, no ROS installation). Per control step, stamped with the
step's simulation time (header stamp = the bag's record time, integer ns):

==============================  ===============================  ==========================================
 topic                           type                             content
==============================  ===============================  ==========================================
 /clock                          rosgraph_msgs/msg/Clock          the simulation time
 /tf                             tf2_msgs/msg/TFMessage           world->chair (truth), world->chair_odom,
                                                                  world->chair_estimate (those the agent gives)
 /tf_static                      tf2_msgs/msg/TFMessage           chair->sonar/<name>, once (transient local)
 /sonar/<name>                   sensor_msgs/msg/Range            ULTRASOUND; field of view 2 x cone half angle;
                                                                  min/max range; no echo = +inf (REP 117)
 /joint_states                   sensor_msgs/msg/JointState       left/right_wheel_joint: position (rad) =
                                                                  ticks x 2 pi / ticks_per_rev
 /wheel_commands                 sensor_msgs/msg/JointState       the same joints: velocity = the commanded
                                                                  wheel speeds (rad/s)
 /odom                           nav_msgs/msg/Odometry            the agent's odometry (Telemetry.odometry)
 /estimate                       nav_msgs/msg/Odometry            the agent's estimate, with its covariance
                                                                  (x, y, yaw) when it gives one
 /particles                      geometry_msgs/msg/PoseArray      Telemetry.particles as logged
 /ground_truth/chair_pose        geometry_msgs/msg/PoseStamped    the world's true pose (simulation only)
 /ground_truth/people            geometry_msgs/msg/PoseArray      each person's position, yaw along their
                                                                  velocity (scenarios with people only)
==============================  ===============================  ==========================================

Beside ``metadata.yaml`` and the ``.mcap`` file the folder holds ``scenario.toml`` (the run's
scenario, its `[sensors] model` the run's world's sonar) and ``topics.toml`` (the MAP.toml that reads this bag back: ``wcnav replay DIR
--topics DIR/topics.toml --scenario DIR/scenario.toml``).
"""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np

from wcnav import logs as L
from wcnav.config import ConfigError, to_toml
from wcnav.engines import ENGINES, sonar_model
from wcnav.logs import reader

TOPICS = [L.OBSERVATION, L.AGENT_STATE, L.GROUND_TRUTH, L.PARTICLES]

CLOCK, TF, TF_STATIC = "/clock", "/tf", "/tf_static"
SONAR_PREFIX = "/sonar/"
JOINTS, COMMANDS = "/joint_states", "/wheel_commands"
ODOM, ESTIMATE, PARTICLES = "/odom", "/estimate", "/particles"
GROUND_TRUTH = "/ground_truth/chair_pose"
PEOPLE = "/ground_truth/people"
WORLD, CHAIR = "world", "chair"
WHEELS = ("left_wheel_joint", "right_wheel_joint")
STORE = "ROS2_JAZZY"          # the typestore of the message definitions written into the bag
BAG_VERSION = 9               # rosbag2 metadata version (Jazzy)

TYPES = {CLOCK: "rosgraph_msgs/msg/Clock", TF: "tf2_msgs/msg/TFMessage", TF_STATIC: "tf2_msgs/msg/TFMessage",
         JOINTS: "sensor_msgs/msg/JointState", COMMANDS: "sensor_msgs/msg/JointState",
         ODOM: "nav_msgs/msg/Odometry", ESTIMATE: "nav_msgs/msg/Odometry",
         PARTICLES: "geometry_msgs/msg/PoseArray", GROUND_TRUTH: "geometry_msgs/msg/PoseStamped",
         PEOPLE: "geometry_msgs/msg/PoseArray"}
RANGE = "sensor_msgs/msg/Range"


def typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(getattr(Stores, STORE))


def _static_qos():
    """Transient local, keep last 1: what tf2's static broadcaster offers (so a player latches it)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    inf = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
    return [Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, inf, inf,
                QosLiveliness.AUTOMATIC, inf, False)]


class _Msgs:
    """Builders of the ROS 2 messages, from one typestore's classes."""

    def __init__(self, ts):
        T = ts.types
        self.ts = ts
        self.Time, self.Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
        self.Point, self.Quat, self.Pose = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Pose"]
        self.Vec, self.Tf, self.TfS = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
        self.T = T

    def header(self, t_ns: int, frame: str):
        return self.Header(stamp=self.Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000), frame_id=frame)

    def quat(self, yaw: float):
        return self.Quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def pose(self, x, y, yaw):
        return self.Pose(position=self.Point(x=float(x), y=float(y), z=0.0), orientation=self.quat(float(yaw)))

    def transform(self, t_ns, parent, child, x, y, yaw, z=0.0):
        return self.TfS(header=self.header(t_ns, parent), child_frame_id=child,
                        transform=self.Tf(translation=self.Vec(x=float(x), y=float(y), z=float(z)),
                                          rotation=self.quat(float(yaw))))

    def odometry(self, t_ns, child, p, cov=None):
        T = self.T
        c = np.zeros(36)
        if cov is not None:                        # (x, y, theta) -> rows/cols 0, 1, 5 of the 6x6
            idx = (0, 1, 5)
            cov = np.asarray(cov, float).reshape(3, 3)
            for i, a in enumerate(idx):
                for j, b in enumerate(idx):
                    c[6 * a + b] = cov[i, j]
        twist = T["geometry_msgs/msg/Twist"](linear=self.Vec(x=0.0, y=0.0, z=0.0), angular=self.Vec(x=0.0, y=0.0, z=0.0))
        return T["nav_msgs/msg/Odometry"](
            header=self.header(t_ns, WORLD), child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(*p), covariance=c),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))

    def joints(self, t_ns, position=(), velocity=()):
        return self.T["sensor_msgs/msg/JointState"](
            header=self.header(t_ns, ""), name=list(WHEELS), position=np.asarray(position, float),
            velocity=np.asarray(velocity, float), effort=np.zeros(0))


def mapping(scenario) -> dict:
    """The MAP.toml (as a dict) that reads a bag written by :func:`write` back."""
    return {"stamps": "header", "max_age": round(0.5 * float(scenario.agent.control_period), 9),
            "encoders": {"topic": JOINTS, "kind": "joint_state", "left": WHEELS[0], "right": WHEELS[1]},
            "sonar": [{"name": s.name, "topic": SONAR_PREFIX + s.name, "x": s.x, "y": s.y, "bearing": s.bearing}
                      for s in scenario.sensors.layout],
            "ground_truth": {"topic": GROUND_TRUTH}}


def write(log, out: Path) -> list[Path]:
    """Write ``log`` (a :class:`wcnav.logs.reader.RunLog` read with :data:`TOPICS`) as a rosbag2
    folder ``out``; return the files written."""
    import tomli_w

    sc = log.scenario()
    obs = log.series(L.OBSERVATION)
    if not obs:
        raise ConfigError(f"{log.path}: no control steps in the log: nothing to export")
    if out.exists():
        raise ConfigError(f"{out}: already exists (a rosbag2 folder is written new: remove it or choose another --out)")
    if not out.parent.exists():
        raise ConfigError(f"{out.parent}: no such folder")
    states = dict(log.series(L.AGENT_STATE))
    truth = dict(log.series(L.GROUND_TRUTH))
    particles = dict(log.series(L.PARTICLES))
    given = set(json.loads(log.run.get("telemetry", "[]")))
    m = _Msgs(typestore())
    try:
        _write_bag(out, m, sc, obs, states, truth, particles, given)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)          # no half-written bag left behind
        raise
    engine = log.run.get("engine")
    if engine in ENGINES:                                       # the bag's sonar is the run's world's
        sc = sc.model_copy(update={"sensors": sc.sensors.model_copy(update={"model": sonar_model(sc.sensors, engine)})})
    (out / "scenario.toml").write_text(to_toml(sc))
    (out / "topics.toml").write_text(
        f"# MAP.toml for this bag (docs/ros2.md); the run's seed was {log.run.get('seed', 0)}:\n"
        f"# wcnav replay DIR --topics DIR/topics.toml --scenario DIR/scenario.toml --seed {log.run.get('seed', 0)}\n"
        + tomli_w.dumps(mapping(sc)))
    return sorted(p for p in out.iterdir() if p.is_file())


def _write_bag(out, m, sc, obs, states, truth, particles, given):
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = m.ts
    s = sc.sensors
    rad_per_tick = 2 * math.pi / sc.chair.errors.encoder_ticks_per_rev
    RangeT = ts.types[RANGE]
    Clock = ts.types[TYPES[CLOCK]]
    TFMessage = ts.types[TYPES[TF]]
    PoseArray, PoseStamped = ts.types[TYPES[PARTICLES]], ts.types[TYPES[GROUND_TRUTH]]
    with Writer(out, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as w:
        def conn(topic, msgtype=None, **kw):
            return w.add_connection(topic, msgtype or TYPES[topic], typestore=ts, **kw)

        def put(c, t_ns, msg):
            w.write(c, t_ns, ts.serialize_cdr(msg, c.msgtype))

        c_clock, c_tf, c_joints, c_cmd = conn(CLOCK), conn(TF), conn(JOINTS), conn(COMMANDS)
        c_static = conn(TF_STATIC, offered_qos_profiles=_static_qos())
        c_sonar = [conn(SONAR_PREFIX + x.name, RANGE) for x in s.layout]
        c_odom = conn(ODOM) if "odometry" in given else None
        c_est = conn(ESTIMATE) if "estimate" in given else None
        c_part = conn(PARTICLES) if particles else None
        c_gt = conn(GROUND_TRUTH) if truth else None
        c_people = conn(PEOPLE) if truth and sc.people else None

        t0 = obs[0][0]
        put(c_static, t0, TFMessage(transforms=[m.transform(t0, CHAIR, f"sonar/{x.name}", x.x, x.y, x.bearing, s.height)
                                                for x in s.layout]))
        fov, rmax = np.float32(2 * s.cone_half_angle), np.float32(s.max_range)
        var = np.float32(s.range_noise_std ** 2)
        for t_ns, o in obs:
            put(c_clock, t_ns, Clock(clock=m.header(t_ns, "").stamp))
            put(c_joints, t_ns, m.joints(t_ns, position=np.asarray(o["encoders"], float) * rad_per_tick))
            for c, x, r in zip(c_sonar, s.layout, o["ranges"]):
                echo = r < s.max_range
                put(c, t_ns, RangeT(header=m.header(t_ns, f"sonar/{x.name}"), radiation_type=RangeT.ULTRASOUND,
                                    field_of_view=fov, min_range=np.float32(0.0), max_range=rmax,
                                    range=np.float32(r if echo else math.inf), variance=var))
            tfs = []
            g = truth.get(t_ns)
            if g is not None:
                tfs.append(m.transform(t_ns, WORLD, CHAIR, g["x"], g["y"], g["theta"]))
                put(c_gt, t_ns, PoseStamped(header=m.header(t_ns, WORLD), pose=m.pose(g["x"], g["y"], g["theta"])))
                if c_people is not None:
                    put(c_people, t_ns, PoseArray(header=m.header(t_ns, WORLD), poses=[
                        m.pose(px, py, math.atan2(vy, vx)) for px, py, vx, vy in g.get("people", ())]))
            st = states.get(t_ns)
            if st is not None:
                put(c_cmd, t_ns, m.joints(t_ns, velocity=st["action"]))
                if c_odom is not None and st.get("odometry") is not None:
                    put(c_odom, t_ns, m.odometry(t_ns, "chair_odom", st["odometry"]))
                    tfs.append(m.transform(t_ns, WORLD, "chair_odom", *st["odometry"]))
                if c_est is not None and st.get("estimate") is not None:
                    put(c_est, t_ns, m.odometry(t_ns, "chair_estimate", st["estimate"], st.get("estimate_cov")))
                    tfs.append(m.transform(t_ns, WORLD, "chair_estimate", *st["estimate"]))
            if tfs:
                put(c_tf, t_ns, TFMessage(transforms=tfs))
            p = particles.get(t_ns)
            if p is not None:
                put(c_part, t_ns, PoseArray(header=m.header(t_ns, WORLD), poses=[
                    m.Pose(position=m.Point(x=q.position.x, y=q.position.y, z=0.0),
                           orientation=m.Quat(x=0.0, y=0.0, z=q.orientation.z, w=q.orientation.w)) for q in p.poses]))


def export_run(log_path, out: Path) -> Path:
    """``wcnav run --log-format ros2``: the run's log as the bag ``out`` (a bag left there by an
    earlier run is replaced; anything else is refused)."""
    out = Path(out)
    if (out / "metadata.yaml").exists():
        shutil.rmtree(out)
    write(reader.read(log_path, topics=TOPICS), out)
    return out

