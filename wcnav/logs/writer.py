"""``RunLogWriter``: one run to one MCAP file, as DESIGN section 6 specifies (see ``wcnav.logs``).

Cheap on purpose, because it sits in the control loop: everything static (schemas, the map, the
sensor frames, the wire-format prefixes of the per-step messages) is encoded once in the
constructor; per step, the Foxglove messages are written straight in protobuf wire format from
numpy (the particle cloud is one structured array turned into bytes), and the JSON topics are one
``json.dumps`` each. Decoding them with the official Foxglove classes gives the same messages
(tests/test_logs.py checks it).

Durability: the mcap ``Writer`` keeps the open chunk in memory and writes it only when it is
finalized. We make chunks large enough never to close by size, and close and flush one explicitly
about once per simulated second (``flush_period``), so a killed process leaves a file that holds
every message up to the last flush; ``close()`` writes the rest, the ``end`` metadata, the summary
and the footer. (Flushing does not fsync: a power cut may lose more than the OS has written.)
By default the ``Writer`` runs in a child process (:mod:`wcnav.logs.sink`): this process only
encodes; ``background=False`` writes in-process, to the same messages.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import platform
import struct
import time
from importlib import metadata as _im
from pathlib import Path

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

import wcnav
from wcnav import environment
from wcnav import logs as L
from wcnav.config import config_hash, to_toml
from wcnav.logs.sink import Sink, compression_type, dumps

# --------------------------------------------------------------------------- protobuf wire format
# Only what the Foxglove messages below need: varints, doubles, length-delimited fields.
_F64 = struct.Struct("<Bd")


_SMALL = [bytes([i]) for i in range(128)]


def _varint(n: int) -> bytes:
    if n < 128:
        return _SMALL[n]
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _ld(field: int, payload: bytes) -> bytes:
    """A length-delimited field (sub-message, string, packed array)."""
    return _varint(field << 3 | 2) + _varint(len(payload)) + payload


def _f64(field: int, value: float) -> bytes:
    return _F64.pack(field << 3 | 1, value)


def _uint(field: int, value: int) -> bytes:
    return _varint(field << 3) + _varint(value)


def _str(field: int, s: str) -> bytes:
    return _ld(field, s.encode())


def _timestamp(field: int, t_ns: int) -> bytes:
    """google.protobuf.Timestamp (seconds 1, nanos 2); zero fields are omitted, as protobuf does."""
    sec, nanos = divmod(int(t_ns), 1_000_000_000)
    return _ld(field, (_uint(1, sec) if sec else b"") + (_uint(2, nanos) if nanos else b""))


def _vec3(field: int, x: float, y: float, z: float = 0.0) -> bytes:
    return _ld(field, _f64(1, x) + _f64(2, y) + _f64(3, z))


def _yaw_quat(field: int, yaw: float) -> bytes:
    """foxglove.Quaternion of a rotation about z (x = y = 0)."""
    return _ld(field, _f64(3, math.sin(0.5 * yaw)) + _f64(4, math.cos(0.5 * yaw)))


def _pose(field: int, x: float, y: float, z: float, yaw: float) -> bytes:
    return _ld(field, _vec3(1, x, y, z) + _yaw_quat(2, yaw))


def _color(field: int, r: float, g: float, b: float, a: float) -> bytes:
    return _ld(field, _f64(1, r) + _f64(2, g) + _f64(3, b) + _f64(4, a))


# foxglove.Pose as a fixed 42-byte record: position {x, y} and orientation {z, w}, as field 3
# (``poses``) of foxglove.PosesInFrame. z and the quaternion's x, y are 0 and omitted.
_POSE_REC = np.dtype([("k", "u1"), ("n", "u1"), ("kp", "u1"), ("np", "u1"), ("kx", "u1"), ("x", "<f8"),
                      ("ky", "u1"), ("y", "<f8"), ("ko", "u1"), ("no", "u1"), ("kz", "u1"), ("qz", "<f8"),
                      ("kw", "u1"), ("qw", "<f8")])
# foxglove.Point3 {x, y} as field 5 (``points``) of foxglove.LinePrimitive: 20 bytes
_POINT_REC = np.dtype([("k", "u1"), ("n", "u1"), ("kx", "u1"), ("x", "<f8"), ("ky", "u1"), ("y", "<f8")])


def _pose_records(n: int) -> np.ndarray:
    a = np.zeros(n, _POSE_REC)
    a["k"], a["n"] = 3 << 3 | 2, 40
    a["kp"], a["np"], a["kx"], a["ky"] = 1 << 3 | 2, 18, 1 << 3 | 1, 2 << 3 | 1
    a["ko"], a["no"], a["kz"], a["kw"] = 2 << 3 | 2, 18, 3 << 3 | 1, 4 << 3 | 1
    return a


def _point_records(n: int) -> np.ndarray:
    a = np.zeros(n, _POINT_REC)
    a["k"], a["n"], a["kx"], a["ky"] = 5 << 3 | 2, 18, 1 << 3 | 1, 2 << 3 | 1
    return a


def _line(kind: int, points: np.ndarray, rec: np.ndarray, color: bytes, thickness: float, z: float) -> bytes:
    """foxglove.LinePrimitive (type 1, pose 2, thickness 3 in m, points 5, color 6) as field 11 of an entity."""
    rec["x"], rec["y"] = points[:, 0], points[:, 1]
    body = (_uint(1, kind) if kind else b"") + _pose(2, 0.0, 0.0, z, 0.0) + _f64(3, thickness) \
        + rec.tobytes() + color
    return _ld(11, body)


# --------------------------------------------------------------------------- JSON schemas
def _jsonschema(title: str, props: dict, required=()) -> bytes:
    return json.dumps({"title": title, "type": "object", "properties": props,
                       "required": list(required)}).encode()


_NUM, _ARR = {"type": "number"}, {"type": "array", "items": {"type": "number"}}
_NULLNUM = {"type": ["number", "null"]}
OBSERVATION_SCHEMA = _jsonschema("wcnav.Observation", {
    "encoders": {"type": "array", "items": {"type": "integer"}, "description": "cumulative ticks [left, right]"},
    "ranges": {**_ARR, "description": "m, one per sensor (max range: no echo), float64 at repr precision"},
    "time": {**_NUM, "description": "s, the observation's time"},
    "step_type": {"type": "integer", "description": "dm_env.StepType: 0 FIRST, 1 MID, 2 LAST"},
    "reward": _NULLNUM, "discount": _NULLNUM}, ("encoders", "ranges", "time", "step_type"))
AGENT_SCHEMA = _jsonschema("wcnav.AgentState", {
    "mode": {"type": "string", "enum": ["goal", "avoid", "stopped"]},
    "intrusion": {**_NUM, "description": "I, eq. 10"},
    "u": {**_NUM, "description": "m/s, commanded linear speed"},
    "r": {**_NUM, "description": "rad/s, commanded yaw rate"},
    "V_L": {**_NUM, "description": "m/s, commanded left rim speed"},
    "V_R": {**_NUM, "description": "m/s, commanded right rim speed"},
    "N_eff": {**_NUM, "description": "effective particle count 1/sum w^2"},
    "action": {**_ARR, "description": "rad/s, the command [left, right] returned to the world"},
    "estimate": {**_ARR, "description": "[x, y, theta] the agent's pose estimate"},
    "odometry": {**_ARR, "description": "[x, y, theta] dead reckoning"},
    "zone": {**_ARR, "description": "[c_x, c_y, a_x] of the undeformed DVZ (eq. 5)"},
    "events": {"type": "array", "items": {"type": "string"}},
    "done": {"type": "boolean"}}, ("mode", "intrusion", "u", "r", "V_L", "V_R", "N_eff", "action", "estimate"))
TRUTH_SCHEMA = _jsonschema("wcnav.GroundTruth", {
    "x": _NUM, "y": _NUM, "theta": _NUM, "v": _NUM, "omega": _NUM, "clearance": _NUM,
    "collisions": {"type": "integer"}, "in_contact": {"type": "boolean"},
    "termination": {"type": ["string", "null"]}}, ("x", "y", "theta"))
PHYSICS_SCHEMA = _jsonschema("wcnav.PhysicsState", {
    "time": {**_NUM, "description": "s, MuJoCo data.time"},
    "qpos": _ARR, "qvel": _ARR}, ("time", "qpos", "qvel"))


class _InProcess(Writer):
    """The mcap Writer with the two calls :class:`wcnav.logs.sink.Sink` adds."""

    def add_json(self, channel_id, log_time, obj, publish_time, sequence=0):
        self.add_message(channel_id, log_time, dumps(obj), publish_time, sequence)

    def abandon(self):
        pass


def _version(dist: str) -> str:
    try:
        return _im.version(dist)
    except _im.PackageNotFoundError:
        return "not installed"


def _particle_subsample(spec, n: int):
    """None (log nothing), or the indices to log (None inside a tuple: all)."""
    spec = str(spec).strip().lower()
    if spec == "none":
        return None, "none"
    if spec in ("every", "all"):
        return (slice(None),), f"all {n}"
    if not spec.isdigit() or int(spec) < 1:
        raise ValueError(f"log_particles: expected every, none or a positive count (got {spec!r})")
    k = int(spec)
    if k >= n:
        return (slice(None),), f"all {n}"
    return (np.unique(np.linspace(0, n - 1, k).round().astype(np.int64)),), f"{k} of {n}, evenly spaced by index"


def compiled_model(env) -> tuple[str | None, bytes | None, str | None]:
    """(MJCF text, MJB bytes, problem) of a dm_control environment's compiled model, if any."""
    physics = getattr(env, "physics", None)
    if physics is None:
        return None, None, None
    try:
        import os
        import tempfile

        import mujoco
        model = getattr(physics, "model", None)
        model = getattr(model, "ptr", model)
        xml = mjb = None
        problems = []
        try:
            with tempfile.TemporaryDirectory() as d:
                p = os.path.join(d, "model.xml")
                mujoco.mj_saveLastXML(p, model)
                xml = Path(p).read_text()
        except Exception as e:  # noqa: BLE001 - attachments are best effort
            problems.append(f"MJCF: {e}")
        try:
            buf = np.empty(mujoco.mj_sizeModel(model), np.uint8)
            mujoco.mj_saveModel(model, None, buf)
            mjb = buf.tobytes()
        except Exception as e:  # noqa: BLE001
            problems.append(f"MJB: {e}")
        return xml, mjb, "; ".join(problems) or None
    except Exception as e:  # noqa: BLE001
        return None, None, f"{type(e).__name__}: {e}"


class RunLogWriter:
    """Write one run to ``path`` (see ``wcnav.logs`` for the topics).

    Call :meth:`step` once per control step, after the agent produced ``action`` for ``ts``, and
    :meth:`close` in a ``finally``.
    """

    def __init__(self, path, scenario, seed: int, engine: str, env, agent, log_particles="every",
                 flush_period: float = 1.0, compression: str = "zstd", background: bool = True):
        self.path = Path(path)
        self.scenario = scenario
        self._closed = False
        self._file = open(self.path, "wb")
        self._w = None
        try:
            self._open(scenario, seed, engine, env, agent, log_particles, flush_period, compression, background)
        except BaseException:
            if self._w is not None:
                self._w.abandon()
            self._file.close()
            raise

    def _open(self, sc, seed, engine, env, agent, log_particles, flush_period, compression, background):
        # chunks close only when we flush (every flush_period simulated seconds) or at 256 MB;
        # in the background, a child process does the writing (wcnav.logs.sink)
        if background:
            self._w = w = Sink(self._file, chunk_size=256 << 20, compression=compression)
        else:
            self._w = w = _InProcess(self._file, chunk_size=256 << 20, compression=compression_type(compression))
        w.start(profile="", library=f"wcnav/{wcnav.__version__}")
        self._env, self._physics = env, getattr(env, "physics", None)
        self._flush_ns = max(1, int(round(flush_period * 1e9)))
        self._next_flush = self._flush_ns
        self.steps = 0
        self.last_time_ns = None
        self.step_seconds = 0.0         # time spent in step(): the logging overhead
        self._collisions = 0
        self._termination = None

        n_particles = int(np.asarray(agent.particles).shape[0]) if getattr(agent, "particles", None) is not None else 0
        self._pidx, subsample = _particle_subsample(log_particles, n_particles)
        obs_spec = env.observation_spec() if hasattr(env, "observation_spec") else {}
        self._obs_keys = list(obs_spec.keys()) or ["encoders", "ranges", "time"]
        dtypes = {k: np.dtype(s.dtype).str for k, s in obs_spec.items()}
        self.started = _dt.datetime.now(_dt.timezone.utc)

        # -- metadata and attachments, outside chunks: written first, so even a run killed at
        # once leaves a file that says what it was
        w.add_metadata("run", {
            "format": L.FORMAT, "scenario": sc.name, "seed": str(seed), "engine": engine,
            "config_sha256": config_hash(sc), "start_time": self.started.isoformat(timespec="milliseconds"),
            "wcnav_version": wcnav.__version__, "mujoco_version": _version("mujoco"),
            "numpy_version": np.__version__, "dm_control_version": _version("dm-control"),
            "mcap_version": _version("mcap"), "python_version": platform.python_version(),
            "control_period": repr(float(sc.agent.control_period)), "time_limit": repr(float(sc.time_limit)),
            "particles": str(n_particles), "log_particles": subsample,
            "observation_keys": json.dumps(self._obs_keys), "observation_dtypes": json.dumps(dtypes),
            "flush_period_s": repr(float(flush_period)), "environment": environment.as_json(),
        })
        w.add_attachment(0, 0, L.SCENARIO_ATTACHMENT, "application/toml", to_toml(sc).encode())
        rules = getattr(getattr(agent, "rules", None), "text", None)
        if rules:
            w.add_attachment(0, 0, L.RULES_ATTACHMENT, "application/toml", rules.encode())
        xml, mjb, model_problem = compiled_model(env)
        if xml is not None:
            w.add_attachment(0, 0, L.MJCF_ATTACHMENT, "application/xml", xml.encode())
        if mjb is not None:
            w.add_attachment(0, 0, L.MJB_ATTACHMENT, "application/x-mujoco-mjb", mjb)

        # -- schemas and channels
        from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
        from foxglove_schemas_protobuf.Log_pb2 import Log
        from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
        from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
        from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
        from mcap_protobuf.schema import build_file_descriptor_set

        schemas = {}

        def proto(cls):
            name = cls.DESCRIPTOR.full_name
            if name not in schemas:
                schemas[name] = w.register_schema(name, SchemaEncoding.Protobuf,
                                                  build_file_descriptor_set(cls).SerializeToString())
            return schemas[name]

        def js(name, data):
            if name not in schemas:
                schemas[name] = w.register_schema(name, SchemaEncoding.JSONSchema, data)
            return schemas[name]

        def channel(topic, schema_id, enc=MessageEncoding.Protobuf, **meta):
            return w.register_channel(topic, enc, schema_id, {k: str(v) for k, v in meta.items()})

        self._ch_tf = channel(L.TF, proto(FrameTransforms))
        self._ch_truth = channel(L.TRUTH, proto(PoseInFrame), frame="world")
        self._ch_odom = channel(L.ODOMETRY, proto(PoseInFrame), frame="world")
        self._ch_est = channel(L.ESTIMATE, proto(PoseInFrame), frame="world")
        self._ch_particles = (channel(L.PARTICLES, proto(PosesInFrame), subsample=subsample,
                                       precision="float32 (positions and yaw rounded; the filter keeps float64)")
                              if self._pidx is not None else None)
        sonar = agent.sonar
        self._sonar_names = list(sonar.names)
        self._ch_sonar = [channel(L.SONAR_PREFIX + n, proto(LaserScan)) for n in self._sonar_names]
        self._ch_obs = channel(L.OBSERVATION, js("wcnav.Observation", OBSERVATION_SCHEMA), MessageEncoding.JSON,
                               observation_keys=json.dumps(self._obs_keys), dtypes=json.dumps(dtypes))
        self._ch_agent = channel(L.AGENT_STATE, js("wcnav.AgentState", AGENT_SCHEMA), MessageEncoding.JSON)
        self._ch_gt = channel(L.GROUND_TRUTH, js("wcnav.GroundTruth", TRUTH_SCHEMA), MessageEncoding.JSON)
        self._ch_zone = channel(L.ZONE, proto(SceneUpdate), frame="chair")
        self._ch_map = channel(L.MAP, proto(SceneUpdate), frame="world")
        self._ch_log = channel(L.LOG, proto(Log))
        self._Log = Log
        self._ch_phys = (channel(L.PHYSICS_STATE, js("wcnav.PhysicsState", PHYSICS_SCHEMA), MessageEncoding.JSON)
                         if self._physics is not None and hasattr(self._physics, "data") else None)

        # -- static parts of the per-step messages, encoded once
        self._world = _str(2, "world")                                    # frame_id of Pose(s)InFrame
        z_s = float(getattr(sc.sensors, "height", 0.0))
        self._tf_static = [  # (parent, child, translation, rotation) of chair -> sonar/<name>
            _str(2, "chair") + _str(3, f"sonar/{n}") + _vec3(4, float(x), float(y), z_s) + _yaw_quat(5, float(b))
            for n, x, y, b in zip(self._sonar_names, sonar.x, sonar.y, sonar.bearing)]
        self._tf_heads = [_str(2, "world") + _str(3, c) for c in ("chair", "odom", "estimate")]
        cone = float(sc.sensors.cone_half_angle)
        self._rays = max(2, int(sc.sensors.rays_per_cone)) if cone > 0 else 1
        self._max_range = float(sonar.max_range)
        self._scan_static = [_str(2, f"sonar/{n}") + _pose(3, 0.0, 0.0, 0.0, 0.0)
                             + _f64(4, -cone) + _f64(5, cone) for n in self._sonar_names]
        self._scan_len = _varint(6 << 3 | 2) + _varint(8 * self._rays)
        self._int_len = _varint(7 << 3 | 2) + _varint(8 * self._rays)
        self._ones = np.ones(self._rays).tobytes()
        self._zeros = np.zeros(self._rays).tobytes()
        if self._pidx is not None:
            k = len(np.arange(n_particles)[self._pidx[0]])
            self._precs = _pose_records(k)
        self._phi = np.linspace(0.0, 2.0 * math.pi, 49)[:-1]
        self._ellipse_recs = _point_records(len(self._phi))
        self._zone_recs = None
        self._zone_head = _str(2, "chair") + _str(3, "dvz") + _uint(5, 1)     # frame_id, id, frame_locked
        self._c_zone = _color(6, 1.0, 0.6, 0.0, 0.9)
        self._c_deformed = _color(6, 0.9, 0.1, 0.1, 1.0)

        # -- the static scene, once at t = 0
        w.add_message(self._ch_map, 0, self._map_scene(sc).SerializeToString(), 0)
        if model_problem:
            self._log(0, 3, "world", f"compiled model not attached: {model_problem}")
        w.flush()

    # ------------------------------------------------------------------ static scene
    def _map_scene(self, sc):
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
        up = SceneUpdate()

        def entity(eid, frame="world", locked=False):
            e = up.entities.add(frame_id=frame, id=eid, frame_locked=locked)
            return e

        def rgba(msg, r, g, b, a):
            msg.r, msg.g, msg.b, msg.a = r, g, b, a

        def place(prim, x, y, z, yaw):
            prim.pose.position.x, prim.pose.position.y, prim.pose.position.z = x, y, z
            prim.pose.orientation.z, prim.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)

        for i, ob in enumerate(sc.obstacles):
            e = entity(f"obstacle/{i}")
            e.metadata.add(key="kind", value=ob.kind)
            e.metadata.add(key="known", value=str(ob.known).lower())
            h = float(getattr(ob, "height", 1.0))
            col = (0.55, 0.55, 0.6, 1.0) if ob.known else (1.0, 0.55, 0.1, 0.7)
            if ob.kind == "cylinder":
                c = e.cylinders.add()
                place(c, ob.center[0], ob.center[1], h / 2, 0.0)
                c.size.x = c.size.y = 2 * ob.radius
                c.size.z = h
                c.bottom_scale = c.top_scale = 1.0
                rgba(c.color, *col)
            else:
                if ob.kind == "wall":
                    (x0, y0), (x1, y1) = ob.start, ob.end
                    cx, cy, yaw = (x0 + x1) / 2, (y0 + y1) / 2, math.atan2(y1 - y0, x1 - x0)
                    sx, sy = math.dist(ob.start, ob.end), ob.thickness
                else:
                    (cx, cy), (sx, sy), yaw = ob.center, ob.size, ob.yaw
                c = e.cubes.add()
                place(c, cx, cy, h / 2, yaw)
                c.size.x, c.size.y, c.size.z = sx, sy, h
                rgba(c.color, *col)
        for i, p in enumerate(sc.floor.patches):
            e = entity(f"floor/{i}")
            e.metadata.add(key="friction", value=repr(p.friction))
            c = e.cubes.add()
            place(c, p.center[0], p.center[1], 0.001, 0.0)
            c.size.x, c.size.y, c.size.z = p.size[0], p.size[1], 0.002
            rgba(c.color, 0.2, 0.8, 0.9, 0.3)
        e = entity("target")
        c = e.cylinders.add()
        place(c, sc.target.x, sc.target.y, 0.005, 0.0)
        c.size.x = c.size.y = 2 * sc.target.tolerance
        c.size.z = 0.01
        c.bottom_scale = c.top_scale = 1.0
        rgba(c.color, 0.1, 0.4, 1.0, 0.5)
        t = e.texts.add(text="target", billboard=True, font_size=14, scale_invariant=True)
        place(t, sc.target.x, sc.target.y, 0.5, 0.0)
        rgba(t.color, 1, 1, 1, 1)
        e = entity("start")
        a = e.arrows.add(shaft_length=0.4, shaft_diameter=0.04, head_length=0.15, head_diameter=0.1)
        place(a, sc.start.x, sc.start.y, 0.02, sc.start.theta)
        rgba(a.color, 0.1, 0.4, 1.0, 1.0)
        # the chair body, locked to the true chair frame
        x0, x1, y0, y1 = sc.chair.footprint
        e = entity("chair/body", frame="chair", locked=True)
        c = e.cubes.add()
        place(c, (x0 + x1) / 2, (y0 + y1) / 2, 0.4, 0.0)
        c.size.x, c.size.y, c.size.z = x1 - x0, y1 - y0, 0.8
        rgba(c.color, 0.2, 0.2, 0.25, 0.5)
        return up

    # ------------------------------------------------------------------ per step
    def _log(self, t_ns: int, level: int, name: str, text: str):
        m = self._Log(level=level, message=text, name=name)
        m.timestamp.FromNanoseconds(int(t_ns))
        self._w.add_message(self._ch_log, t_ns, m.SerializeToString(), t_ns)

    def step(self, ts, action, agent, gt: dict) -> None:
        """Log one control step: the observation ``ts`` the agent saw, its ``action``, its state."""
        c0 = time.perf_counter()
        w = self._w
        obs = ts.observation
        t_ns = int(round(float(obs["time"]) * 1e9))
        seq = self.steps
        add = w.add_message

        # the observation, exactly (repr floats; dtypes in the channel metadata)
        o = {k: np.asarray(obs[k]).tolist() for k in self._obs_keys}
        o["step_type"] = int(ts.step_type)
        o["reward"] = None if ts.reward is None else float(ts.reward)
        o["discount"] = None if ts.discount is None else float(ts.discount)
        w.add_json(self._ch_obs, t_ns, o, t_ns, seq)

        # the agent
        st = dict(agent.state())
        if "n_eff" in st:
            st["N_eff"] = st.pop("n_eff")
        est = np.asarray(agent.estimate, float)
        odo = np.asarray(agent.odometry_pose, float)
        st["action"] = np.asarray(action, float).tolist()
        st["estimate"] = est.tolist()
        st["odometry"] = odo.tolist()
        df = getattr(agent, "deformation", None)
        if df is not None:
            st["zone"] = [float(df.zone.cx), float(df.zone.cy), float(df.zone.ax)]
        events = list(getattr(agent, "events", []) or [])
        st["events"] = events
        st["done"] = bool(getattr(agent, "done", False))
        w.add_json(self._ch_agent, t_ns, st, t_ns, seq)
        w.add_json(self._ch_gt, t_ns, dict(gt), t_ns, seq)

        # poses and transforms
        stamp = _timestamp(1, t_ns)
        x, y, th = float(gt["x"]), float(gt["y"]), float(gt["theta"])
        truth = _pose(3, x, y, 0.0, th)
        odom = _pose(3, odo[0], odo[1], 0.0, odo[2])
        estp = _pose(3, est[0], est[1], 0.0, est[2])
        add(self._ch_truth, t_ns, stamp + self._world + truth, t_ns, seq)
        add(self._ch_odom, t_ns, stamp + self._world + odom, t_ns, seq)
        add(self._ch_est, t_ns, stamp + self._world + estp, t_ns, seq)
        tf = [_ld(1, stamp + self._tf_heads[0] + _vec3(4, x, y) + _yaw_quat(5, th)),
              _ld(1, stamp + self._tf_heads[1] + _vec3(4, odo[0], odo[1]) + _yaw_quat(5, odo[2])),
              _ld(1, stamp + self._tf_heads[2] + _vec3(4, est[0], est[1]) + _yaw_quat(5, est[2]))]
        tf += [_ld(1, stamp + s) for s in self._tf_static]
        add(self._ch_tf, t_ns, b"".join(tf), t_ns, seq)

        # particles, one structured array
        if self._ch_particles is not None:
            p = np.asarray(agent.particles)[self._pidx[0]]
            rec = self._precs
            if len(rec) != len(p):
                rec = self._precs = _pose_records(len(p))
            # float32 precision (~1 um at 10 m): half the bytes after compression
            p32 = p.astype(np.float32)
            half = np.float32(0.5) * p32[:, 2]
            rec["x"], rec["y"], rec["qz"], rec["qw"] = p32[:, 0], p32[:, 1], np.sin(half), np.cos(half)
            add(self._ch_particles, t_ns, stamp + self._world + rec.tobytes(), t_ns, seq)

        # sonar: the reading across the cone
        ranges = np.asarray(obs["ranges"], float)
        for ch, static, r in zip(self._ch_sonar, self._scan_static, ranges.tolist()):
            echo = r < self._max_range
            body = stamp + static + self._scan_len + struct.pack(f"<{self._rays}d", *([r] * self._rays)) \
                + self._int_len + (self._ones if echo else self._zeros)
            add(ch, t_ns, body, t_ns, seq)

        # the zone: undeformed ellipse (eq. 5) and deformed boundary d = min(rho, d_h) (eq. 9)
        if df is not None:
            z = df.zone
            ell = np.column_stack([-z.ax + z.cx * np.cos(self._phi), z.cy * np.sin(self._phi)])
            beta, d = np.asarray(df.beta, float), np.asarray(df.d, float)
            if self._zone_recs is None or len(self._zone_recs) != len(beta):
                self._zone_recs = _point_records(len(beta))
            deformed = np.column_stack([d * np.cos(beta), d * np.sin(beta)])
            ent = stamp + self._zone_head + _line(1, ell, self._ellipse_recs, self._c_zone, 0.02, 0.03) \
                + _line(0, deformed, self._zone_recs, self._c_deformed, 0.03, 0.04)
            add(self._ch_zone, t_ns, _ld(2, ent), t_ns, seq)

        # events
        for ev in events:
            self._log(t_ns, 2, "agent", ev)
        n_col = int(gt.get("collisions", 0) or 0)
        if n_col > self._collisions:
            self._log(t_ns, 3, "world", f"collision #{n_col} at ({x:.3f}, {y:.3f})")
            self._collisions = n_col
        term = gt.get("termination")
        if term and term != self._termination:
            self._termination = term
            level = 4 if term == "diverged" else 2
            self._log(t_ns, level, "world", f"episode ended: {term}"
                      + (f" ({gt['reason']})" if gt.get("reason") else ""))

        # the physics state at the control rate
        if self._ch_phys is not None:
            data = self._physics.data
            w.add_json(self._ch_phys, t_ns, {"time": float(data.time), "qpos": np.asarray(data.qpos).tolist(),
                                             "qvel": np.asarray(data.qvel).tolist()}, t_ns, seq)

        self.steps += 1
        self.last_time_ns = t_ns
        if t_ns >= self._next_flush:
            w.flush()
            self._next_flush = t_ns + self._flush_ns
        self.step_seconds += time.perf_counter() - c0

    # ------------------------------------------------------------------ end
    def close(self) -> None:
        """Write what is left, the ``end`` metadata, the summary and the footer. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._w.flush()
            self._w.add_metadata("end", {
                "steps": str(self.steps),
                "last_time_s": repr(self.last_time_ns / 1e9) if self.last_time_ns is not None else "",
                "termination": str(self._termination or ""),
                "collisions": str(self._collisions),
                "end_time": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds"),
                "log_overhead_s": f"{self.step_seconds:.6f}",
            })
            self._w.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
