"""``RunLogWriter``: one run to one MCAP file (the topics: ``wcnav.logs``, docs/logs.md), and
``LogObserver``, which attaches it to the rollout loop.

What it logs of the agent is its :class:`~wcnav.Telemetry` only: a field the agent does not give
at the first step has no topic (``/chair/estimate``, ``/chair/odometry``, ``/pf/particles``,
``/dvz/zone``) and no key in ``/agent/state``.

Cheap on purpose, because it sits in the control loop: everything static (schemas, the map, the
sensor frames, the wire-format prefixes of the per-step messages) is encoded once in the
constructor; per step, this process only copies what the step's messages need into a record
(:meth:`RunLogWriter.step`), and the messages are encoded from it by
:class:`wcnav.logs.encoder.StepEncoder` in the writer's process — the Foxglove messages straight in
protobuf wire format from numpy (the particle cloud is one structured array turned into bytes),
the JSON topics one ``json.dumps`` each. Decoding them with the official Foxglove classes gives
the same messages (tests/test_logs.py checks it).

Durability: the mcap ``Writer`` keeps the open chunk in memory and writes it only when it is
finalized. We make chunks large enough never to close by size, and close and flush one explicitly
about once per simulated second (``flush_period``), so a killed process leaves a file that holds
every message up to the last flush; ``close()`` writes the rest, the ``end`` metadata, the summary
and the footer. (Flushing does not fsync: a power cut may lose more than the OS has written.)
By default the ``Writer`` and the step encoder run in a child process (:mod:`wcnav.logs.sink`):
this process only makes the records; ``background=False`` encodes and writes in-process, to the
same messages.
"""
from __future__ import annotations

import datetime as _dt
import functools
import json
import platform
import time
from importlib import metadata as _im
from pathlib import Path

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer

import wcnav
from wcnav import environment
from wcnav import logs as L
from wcnav.agent.protocol import attachments
from wcnav.config import config_hash, to_toml
from wcnav.engines import PHYSICS
from wcnav.logs import schemas
from wcnav.logs.encoder import StepEncoder
from wcnav.logs.particles import check_log_particles, subsample
from wcnav.logs.scene import compiled_model, map_scene, people_scene
from wcnav.logs.sink import Sink, compression_type
from wcnav.logs.wire import (
    color,
    f64,
    pose,
    string,
    uint,
    varint,
    vec3,
    yaw_quat,
)


class _InProcess(Writer):
    """The mcap Writer with the calls :class:`wcnav.logs.sink.Sink` adds (the step encoded here)."""

    _enc: StepEncoder

    def set_encoder(self, enc: StepEncoder) -> None:
        self._enc = enc

    def add_step(self, rec: tuple) -> None:
        self._enc.encode(self, rec)

    def abandon(self):
        pass


@functools.cache
def _version(dist: str) -> str:
    """An installed distribution's version (read once per process: 1-2 ms each, from its metadata)."""
    try:
        return _im.version(dist)
    except _im.PackageNotFoundError:
        return "not installed"


class RunLogWriter:
    """Write one run to ``path`` (see ``wcnav.logs`` for the topics).

    ``telemetry`` is the agent's first :class:`~wcnav.Telemetry` (it decides which topics the
    log has), ``agent_files`` the agent's attachments (name -> text), ``agent_info`` where the
    agent comes from (``wcnav.agent.registry.AgentInfo.as_dict()``). Call :meth:`step` once per
    control step, after the agent produced ``action`` for ``ts``, and :meth:`close` in a ``finally``.
    """

    def __init__(self, path, scenario, seed: int, engine: str, env, telemetry, log_particles="every",
                 agent_files: dict | None = None, agent_info: dict | None = None, flush_period: float = 1.0,
                 compression: str = "zstd", background: bool = True):
        self.path = Path(path)
        self.scenario = scenario
        self._closed = False
        self._file = open(self.path, "wb")
        self._w = None
        try:
            self._open(scenario, seed, engine, env, telemetry, check_log_particles(log_particles),
                       agent_files or {}, agent_info or {}, flush_period, compression, background)
        except BaseException:
            if self._w is not None:
                self._w.abandon()
            self._file.close()
            raise

    def _open(self, sc, seed, engine, env, tel, log_particles, agent_files, agent_info, flush_period,
              compression, background):
        # chunks close only when we flush (every flush_period simulated seconds) or at 256 MB;
        # in the background, a child process does the writing (wcnav.logs.sink)
        if background:
            self._w = w = Sink(self._file, chunk_size=256 << 20, compression=compression)
        else:
            self._w = w = _InProcess(self._file, chunk_size=256 << 20, compression=compression_type(compression))
        w.start(profile="", library=f"wcnav/{wcnav.__version__}")
        self._physics = env.physics if engine == PHYSICS else None
        self._flush_ns = max(1, int(round(flush_period * 1e9)))
        self._next_flush = self._flush_ns
        self.steps = 0
        self.last_time_ns = None
        self.step_seconds = 0.0         # time spent in step(): the logging overhead
        self._collisions = 0
        self._termination = None

        n_particles = 0 if tel.particles is None else int(np.asarray(tel.particles).shape[0])
        self._pidx, sub = subsample(log_particles, n_particles)
        obs_spec = env.observation_spec()
        self._obs_keys = list(obs_spec.keys())
        dtypes = {k: np.dtype(s.dtype).str for k, s in obs_spec.items()}
        self.started = _dt.datetime.now(_dt.UTC)

        # -- metadata and attachments, outside chunks: written first, so even a run killed at
        # once leaves a file that says what it was
        w.add_metadata("run", {
            "format": L.FORMAT, "scenario": sc.name, "seed": str(seed), "engine": engine,
            "config_sha256": config_hash(sc), "start_time": self.started.isoformat(timespec="milliseconds"),
            "wcnav_version": wcnav.__version__, "mujoco_version": _version("mujoco"),
            "numpy_version": np.__version__, "dm_control_version": _version("dm-control"),
            "mcap_version": _version("mcap"), "python_version": platform.python_version(),
            "control_period": repr(float(sc.agent.control_period)), "time_limit": repr(float(sc.time_limit)),
            "particles": str(n_particles), "log_particles": sub,
            "observation_keys": json.dumps(self._obs_keys), "observation_dtypes": json.dumps(dtypes),
            "flush_period_s": repr(float(flush_period)),
            "agent_kind": str(agent_info.get("kind", sc.agent.kind)),
            "agent_entry_point": str(agent_info.get("entry_point", "")),
            "agent_version": str(agent_info.get("version", "")),
            "telemetry": json.dumps(sorted(tel.given())), "environment": environment.as_json(),
        })
        w.add_attachment(0, 0, L.SCENARIO_ATTACHMENT, "application/toml", to_toml(sc).encode())
        for name, text in agent_files.items():
            w.add_attachment(0, 0, name, "application/toml" if name.endswith(".toml") else "text/plain",
                             text.encode())
        xml = mjb = model_problem = None
        if self._physics is not None:
            xml, mjb, model_problem = compiled_model(self._physics)
        if xml is not None:
            w.add_attachment(0, 0, L.MJCF_ATTACHMENT, "application/xml", xml.encode())
        if mjb is not None:
            w.add_attachment(0, 0, L.MJB_ATTACHMENT, "application/x-mujoco-mjb", mjb)

        # -- schemas and channels
        from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
        from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
        from foxglove_schemas_protobuf.Log_pb2 import Log
        from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
        from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
        from mcap_protobuf.schema import build_file_descriptor_set

        ids = {}

        def proto(cls):
            name = cls.DESCRIPTOR.full_name
            if name not in ids:
                ids[name] = w.register_schema(name, SchemaEncoding.Protobuf,
                                              build_file_descriptor_set(cls).SerializeToString())
            return ids[name]

        def js(schema):
            name = schema["title"]
            if name not in ids:
                ids[name] = w.register_schema(name, SchemaEncoding.JSONSchema, schemas.encode(schema))
            return ids[name]

        def channel(topic, schema_id, enc=MessageEncoding.Protobuf, **meta):
            return w.register_channel(topic, enc, schema_id, {k: str(v) for k, v in meta.items()})

        self._has_est, self._has_odo = tel.estimate is not None, tel.odometry is not None
        self._ch_tf = channel(L.TF, proto(FrameTransforms))
        self._ch_truth = channel(L.TRUTH, proto(PoseInFrame), frame="world")
        self._ch_odom = channel(L.ODOMETRY, proto(PoseInFrame), frame="world") if self._has_odo else None
        self._ch_est = channel(L.ESTIMATE, proto(PoseInFrame), frame="world") if self._has_est else None
        self._ch_particles = (channel(L.PARTICLES, proto(PosesInFrame), subsample=sub,
                                       precision="float32 (positions and yaw rounded; the filter keeps float64)")
                              if self._pidx is not None else None)
        layout = sc.sensors.layout
        self._sonar_names = [s.name for s in layout]
        self._ch_sonar = [channel(L.SONAR_PREFIX + n, proto(LaserScan)) for n in self._sonar_names]
        self._ch_obs = channel(L.OBSERVATION, js(schemas.OBSERVATION), MessageEncoding.JSON,
                               observation_keys=json.dumps(self._obs_keys), dtypes=json.dumps(dtypes))
        self._ch_agent = channel(L.AGENT_STATE, js(schemas.agent_state()), MessageEncoding.JSON)
        self._ch_gt = channel(L.GROUND_TRUTH, js(schemas.ground_truth()), MessageEncoding.JSON)
        self._ch_zone = channel(L.ZONE, proto(SceneUpdate), frame="chair") if tel.zone is not None else None
        self._ch_map = channel(L.MAP, proto(SceneUpdate), frame="world")
        self._ch_people = channel(L.PEOPLE, proto(SceneUpdate), frame="world") if sc.people else None
        self._collisions_people = 0
        self._ch_log = channel(L.LOG, proto(Log))
        self._Log = Log
        self._ch_phys = (channel(L.PHYSICS_STATE, js(schemas.PHYSICS), MessageEncoding.JSON)
                         if self._physics is not None else None)

        # -- static parts of the per-step messages, encoded once (the encoder: wcnav.logs.encoder)
        z_s = float(sc.sensors.height)
        cone = float(sc.sensors.cone_half_angle)
        rays = max(2, int(sc.sensors.rays_per_cone)) if cone > 0 else 1
        self._enc = StepEncoder(
            ch_obs=self._ch_obs, ch_agent=self._ch_agent, ch_gt=self._ch_gt, ch_truth=self._ch_truth,
            ch_tf=self._ch_tf, ch_sonar=self._ch_sonar, ch_log=self._ch_log, ch_odom=self._ch_odom,
            ch_est=self._ch_est, ch_particles=self._ch_particles, ch_zone=self._ch_zone,
            ch_people=self._ch_people, ch_phys=self._ch_phys,
            world=string(2, "world"),
            tf_heads=[string(2, "world") + string(3, c) for c in ("chair", "odom", "estimate")],
            tf_static=[  # (parent, child, translation, rotation) of chair -> sonar/<name>
                string(2, "chair") + string(3, f"sonar/{s.name}") + vec3(4, float(s.x), float(s.y), z_s)
                + yaw_quat(5, float(s.bearing)) for s in layout],
            scan_static=[string(2, f"sonar/{n}") + pose(3, 0.0, 0.0, 0.0, 0.0) + f64(4, -cone) + f64(5, cone)
                         for n in self._sonar_names],
            scan_len=varint(6 << 3 | 2) + varint(8 * rays), int_len=varint(7 << 3 | 2) + varint(8 * rays),
            rays=rays, max_range=float(sc.sensors.max_range), ones=np.ones(rays).tobytes(),
            zeros=np.zeros(rays).tobytes(),
            zone_head=string(2, "chair") + string(3, "zone") + uint(5, 1),     # frame_id, id, frame_locked
            zone_color=color(6, 0.9, 0.1, 0.1, 1.0))
        w.set_encoder(self._enc)

        # -- the static scene, once at t = 0
        w.add_message(self._ch_map, 0, map_scene(sc).SerializeToString(), 0)
        if model_problem:
            self._log(0, 3, "world", f"compiled model not attached: {model_problem}")
        w.flush()

    # ------------------------------------------------------------------ per step
    def _message(self, t_ns: int, level: int, name: str, text: str) -> bytes:
        m = self._Log(level=level, message=text, name=name)
        m.timestamp.FromNanoseconds(int(t_ns))
        return m.SerializeToString()

    def _log(self, t_ns: int, level: int, name: str, text: str):
        self._w.add_message(self._ch_log, t_ns, self._message(t_ns, level, name, text), t_ns)

    def step(self, ts, action, tel, gt) -> None:
        """Log one control step: the observation ``ts`` the agent saw, its ``action``, its
        telemetry ``tel`` and the world's truth ``gt`` (a GroundTruth). Only the step's record is
        made here (copies: small arrays as lists, the particles and the zone as bytes); its
        messages are encoded by the writer (:class:`wcnav.logs.encoder.StepEncoder`, in the child
        process by default)."""
        c0 = time.perf_counter()
        obs = ts.observation
        t_ns = int(round(float(obs["time"]) * 1e9))

        # the observation, exactly (repr floats; dtypes in the channel metadata)
        o = {k: np.asarray(obs[k]).tolist() for k in self._obs_keys}
        o["step_type"] = int(ts.step_type)
        o["reward"] = None if ts.reward is None else float(ts.reward)
        o["discount"] = None if ts.discount is None else float(ts.discount)

        # the agent: its telemetry (scalars flattened), the action
        st = {k: float(v) for k, v in tel.scalars.items()}
        st["action"] = np.asarray(action, float).tolist()
        est = odo = None
        if tel.estimate is not None:
            est = st["estimate"] = np.asarray(tel.estimate, float).tolist()
        if tel.estimate_cov is not None:
            st["estimate_cov"] = np.asarray(tel.estimate_cov, float).tolist()
        if tel.odometry is not None:
            odo = st["odometry"] = np.asarray(tel.odometry, float).tolist()
        if tel.mode is not None:
            st["mode"] = tel.mode
        events = list(tel.events)
        st["events"] = events
        if tel.arrived is not None:
            st["arrived"] = bool(tel.arrived)

        p32 = None
        if self._ch_particles is not None and tel.particles is not None:
            p32 = np.asarray(tel.particles)[self._pidx].astype(np.float32).tobytes()    # a copy, pickled as bytes
        zone = None
        if self._ch_zone is not None and tel.zone is not None:
            zone = np.asarray(tel.zone, float).tobytes()                     # a copy, likewise
        people = None
        if self._ch_people is not None and gt.people:
            people = people_scene(self.scenario, gt.people, t_ns).SerializeToString()

        # events
        logs = [self._message(t_ns, 2, "agent", ev) for ev in events]
        n_col = int(gt.collisions)
        x, y = float(gt.x), float(gt.y)
        if n_col > self._collisions:
            logs.append(self._message(t_ns, 3, "world", f"collision #{n_col} at ({x:.3f}, {y:.3f})"))
            self._collisions = n_col
        n_people = int(gt.collisions_people)
        if n_people > self._collisions_people:
            logs.append(self._message(t_ns, 3, "world", f"collision with a person #{n_people} at ({x:.3f}, {y:.3f})"))
            self._collisions_people = n_people
        term = gt.termination
        if term and term != self._termination:
            self._termination = term
            level = 4 if term == "diverged" else 2
            logs.append(self._message(t_ns, level, "world", f"episode ended: {term}"
                                      + (f" ({gt.divergence})" if gt.divergence else "")))

        # the physics state at the control rate
        phys = None
        if self._ch_phys is not None:
            data = self._physics.data
            phys = {"time": float(data.time), "qpos": np.asarray(data.qpos).tolist(),
                    "qvel": np.asarray(data.qvel).tolist()}

        self._w.add_step((t_ns, self.steps, o, st, gt.as_dict(), est, odo, p32,
                          np.asarray(obs["ranges"], float).tolist(), zone, people, logs, phys))
        self.steps += 1
        self.last_time_ns = t_ns
        if t_ns >= self._next_flush:
            self._w.flush()
            self._next_flush = t_ns + self._flush_ns
        self.step_seconds += time.perf_counter() - c0

    def ended(self, reason: str | None) -> None:
        """The episode's stop reason from the rollout (it may be the agent's ``arrived``): the
        ``end`` metadata's ``termination``."""
        if reason and reason != self._termination and self.last_time_ns is not None:
            self._termination = reason
            self._log(self.last_time_ns, 2, "episode", f"episode ended: {reason}")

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
                "end_time": _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds"),
                "log_overhead_s": f"{self.step_seconds:.6f}",
            })
            self._w.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LogObserver:
    """The rollout observer that writes the run's MCAP log: the writer opens at the first step,
    when the agent's first telemetry says which topics there are."""

    def __init__(self, path, scenario, seed: int, engine: str, log_particles="every", agent_info=None, **options):
        self.args = (path, scenario, seed, engine)
        self.log_particles = check_log_particles(log_particles)
        self.agent_info, self.options = agent_info, options
        self.writer: RunLogWriter | None = None
        self.env = self.agent = None

    def start(self, env, agent):
        self.env, self.agent = env, agent

    def step(self, ts, action, tel, gt):
        if self.writer is None:
            path, sc, seed, engine = self.args
            self.writer = RunLogWriter(path, sc, seed, engine, self.env, tel, self.log_particles,
                                       agent_files=attachments(self.agent), agent_info=self.agent_info,
                                       **self.options)
        self.writer.step(ts, action, tel, gt)

    def end(self, gt):
        if self.writer is not None:
            self.writer.ended(gt.termination)

    def close(self):
        if self.writer is not None:
            self.writer.close()
