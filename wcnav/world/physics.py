"""The MuJoCo world: a dm_control ``Physics`` with wheelchair accessors, a ``Task`` and :func:`load`.

The environment has the kinematic world's observation and action specs (the table in
:mod:`wcnav.world.kinematic`).

Action: ``[left, right]`` drive-wheel speed commands, rad/s, in +-``chair.max_wheel_speed``,
sent to the velocity actuators. Encoders are the wheel joint angles quantized by
:func:`sensors.encoder_ticks`. Sonar, on MuJoCo's own geometry and against obstacles only (geom
group 0: never the chair, never the floor): the exact cone (``[sensors] cone = "exact"``) from
each obstacle's nearest point to a probe sphere at the sensor (``mj_geomDistance``) and the two
edge rays (``mj_multiRay``, with the hit surfaces' normals), or the nearest of a cone of rays
(``cone = "rays"``). The ``ultrasonic`` model (the default here, docs/sensors.md;
:class:`sensors.UltrasonicSonar`) fires each sensor on its schedule, at the physics step of its
firing time, and draws from the task's random state; the ``ideal`` one adds noise from that
state (:func:`sensors.noisy_ranges`) at every observation.

Ground truth is updated after every physics step: wheel slip (|rim speed - ground speed of the
contact point| / max(|rim speed|, eps), along the heading; ``max_wheel_slip`` in docs/results.md) always;
chair-obstacle contact (collisions are its rising edges) and clearance (:mod:`wcnav.geometry`
on the true pose) every step within ``NEAR`` of an obstacle, and farther away as often as a
bound on the chair's speed requires to notice any approach. A MuJoCo warning ends the episode
as ``"diverged"``, with the state rolled back to the start of that control step.

The episode ends as in the kinematic world (:mod:`wcnav.world.ending`): ``"diverged"``,
``"collision"`` (``[episode] end_on_collision``; if off, the contact forces push the chair back
and the episode goes on), ``"settled"`` (at rest on the true speeds for ``[episode]
settle_time`` after moving) or ``"time_limit"``; the rollout also ends it when the agent declares
arrival. Entering the target's disk ends nothing: the reward is 1.0 on each control step that
ends inside it.
"""
from __future__ import annotations

import collections
import math
from collections.abc import Callable

import mujoco as mj
import numba
import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from wcnav import geometry
from wcnav.config import ConfigError, Scenario, load_scenario
from wcnav.engines import sonar_model
from wcnav.geometry import EDGE_COLS, EDGE_INCIDENCE, EDGE_SHAPE, EDGE_T, EDGE_T2, EDGE_X, EDGE_Y
from wcnav.stops import WorldStop
from wcnav.world import arena, ending, kinematic, mjc, people, sensors, terrain
from wcnav.world.truth import GroundTruth

PREFIX = "wheelchair/"
SLIP_EPS = 0.05           # m/s: rim speeds below this count as this (slip of a stopped wheel)
NEAR = 0.5                # m: within this clearance, clearance and contacts are checked every step
CONTACT_GATE = 0.02       # m: MuJoCo's contact list is read only below this footprint clearance
SPEED_SAFETY = 2.0        # bound on any footprint point's speed = this x the rolling bound
_GEOMGROUP = np.array(arena.SONAR_GEOMGROUP, dtype=np.uint8)


@numba.njit(cache=True)
def _slip(qvel, sensordata, xmat, base, index, radius, eps, out):
    """Slip of both wheels (module docstring); index rows: (wheel dof, hub-velocity sensor address)."""
    hx, hy, hz = xmat[base, 0], xmat[base, 3], xmat[base, 6]
    for w in range(2):
        dof, a = index[w, 0], index[w, 1]
        rim = qvel[dof] * radius[w]
        ground = sensordata[a] * hx + sensordata[a + 1] * hy + sensordata[a + 2] * hz
        out[w] = abs(rim - ground) / max(abs(rim), eps)


@numba.njit(cache=True)
def _any(counts) -> bool:
    """``any(counts)`` for MuJoCo's (strided) warning counters, without a numpy scalar per element."""
    for n in counts:
        if n:
            return True
    return False


@numba.njit(cache=True)
def _nearest(dist, max_range) -> float:
    """The nearest hit of ``mj_multiRay`` distances (-1: no hit), capped at ``max_range``."""
    best = max_range
    for r in dist:
        if r >= 0.0 and r < best:
            best = r
    return best


@numba.njit(cache=True)
def _blank_view(near, off, pt, edge):
    """A cone view that sees nothing: near inf, off-axis NaN, points 0, edge rays without a hit."""
    near[:] = np.inf
    off[:] = np.nan
    pt[:] = 0.0
    edge[:, :, EDGE_T], edge[:, :, EDGE_SHAPE], edge[:, :, EDGE_T2] = np.inf, -1.0, np.inf
    edge[:, :, EDGE_INCIDENCE], edge[:, :, EDGE_X], edge[:, :, EDGE_Y] = np.nan, np.nan, np.nan


@numba.njit(cache=True)
def _near_parts(gaps, fromtos, o, axis, lateral, tan_half, max_range, probe_radius, near, off, pt):
    """The nearest-point parts of one sensor's exact cone (:meth:`Physics.cone_view`) from the
    ``mj_geomDistance`` gaps and segments to every shape: the nearest point into ``pt``; its
    distance and off-axis angle into ``near`` and ``off`` when it lies in the sector within range
    (0 and 0 when the sensor is inside the shape). Dot products summed in index order."""
    for q in range(gaps.shape[0]):
        vx, vy, vz = fromtos[q, 3] - o[0], fromtos[q, 4] - o[1], fromtos[q, 5] - o[2]
        pt[q, 0], pt[q, 1] = fromtos[q, 3], fromtos[q, 4]
        if gaps[q] + probe_radius <= 0.0:                   # the sensor inside the obstacle
            near[q], off[q] = 0.0, 0.0
            continue
        r = gaps[q] + probe_radius
        along = vx * axis[0] + vy * axis[1] + vz * axis[2]
        lat = vx * lateral[0] + vy * lateral[1] + vz * lateral[2]
        if r <= max_range and along > 0.0 and abs(lat) <= along * tan_half:
            near[q], off[q] = r, math.atan2(lat, along)


@numba.njit(cache=True)
def _edge_parts(dist, gid, vec, nrm, o, shape_of_geom, max_range, edge):
    """The two edge rays' records of one sensor (:meth:`Physics.cone_view`) from ``mj_multiRay``'s
    distances, geoms and normals (the multipath leg is left at inf)."""
    for e in range(2):
        t = dist[e]
        edge[e, EDGE_T2] = np.inf
        if t < 0.0 or t > max_range or shape_of_geom[gid[e]] < 0:
            edge[e, EDGE_T], edge[e, EDGE_SHAPE] = np.inf, -1.0
            edge[e, EDGE_INCIDENCE] = edge[e, EDGE_X] = edge[e, EDGE_Y] = np.nan
            continue
        b = 3 * e
        dot = vec[b] * nrm[b] + vec[b + 1] * nrm[b + 1] + vec[b + 2] * nrm[b + 2]
        cos_inc = min(1.0, max(0.0, -dot))
        edge[e, EDGE_T], edge[e, EDGE_SHAPE] = t, shape_of_geom[gid[e]]
        edge[e, EDGE_INCIDENCE] = math.acos(cos_inc)
        edge[e, EDGE_X], edge[e, EDGE_Y] = o[0] + t * vec[b], o[1] + t * vec[b + 1]


@numba.njit(cache=True)
def _cone_parts(m, d, which, probes, obstacles, geom_xpos, frames, tan_half, max_range, probe_radius, geomgroup,
                shape_of_geom, gaps, fromtos, vec, dist, gid, nrm, near, off, pt, edge):
    """:meth:`Physics.cone_view`'s loop over the sensors ``which`` in compiled code: per sensor,
    ``mj_geomDistance`` from its probe to every shape (``fromtos`` rows), :func:`_near_parts`, the
    two edge rays by ``mj_multiRay`` (their directions, distances, geoms and normals kept in row j
    of ``vec``, ``dist``, ``gid``, ``nrm``) and :func:`_edge_parts` — the same calls as the loop in
    Python, in the same order."""
    xpos, rows = geom_xpos.ctypes.data, fromtos.ctypes.data
    for j in which:
        probe = probes[j]
        o = geom_xpos[probe]
        for q in range(obstacles.shape[0]):
            gaps[q] = mjc.mj_geomDistance(m, d, probe, obstacles[q], max_range + 1.0, rows + 48 * q)
        _near_parts(gaps, fromtos, o, frames[j, 0], frames[j, 1], tan_half, max_range, probe_radius,
                    near[j], off[j], pt[j])
        for e in range(2):
            for c in range(3):
                vec[j, 3 * e + c] = frames[j, 2 + e, c]
        mjc.mj_multiRay(m, d, xpos + 24 * probe, vec[j].ctypes.data, geomgroup.ctypes.data, 1, -1,
                        gid[j].ctypes.data, dist[j].ctypes.data, nrm[j].ctypes.data, 2, max_range)
        _edge_parts(dist[j], gid[j], vec[j], nrm[j], o, shape_of_geom, max_range, edge[j])


@numba.njit(cache=True)
def _cone_view(m, d, which, probes, obstacles, geom_xpos, frames, tan_half, max_range, probe_radius, geomgroup,
               shape_of_geom, gaps, fromtos, vec, dist, gid, nrm, near, off, pt, edge, origin):
    """:meth:`Physics.cone_view` in one compiled call: the view blanked (:func:`_blank_view`), each
    sensor's origin (its probe's x, y) into ``origin``, then :func:`_cone_parts` for the sensors
    ``which`` (the same values as the separate calls: copies and the same kernels)."""
    _blank_view(near, off, pt, edge)
    for j in range(probes.shape[0]):
        origin[j, 0], origin[j, 1] = geom_xpos[probes[j], 0], geom_xpos[probes[j], 1]
    _cone_parts(m, d, which, probes, obstacles, geom_xpos, frames, tan_half, max_range, probe_radius, geomgroup,
                shape_of_geom, gaps, fromtos, vec, dist, gid, nrm, near, off, pt, edge)


# the task's per-physics-step truth, in one array (one compiled call per physics step)
MAX_SLIP, SKIP, CLEARANCE, MIN_CLEARANCE, STEP_BOUND, SLIP = range(6)   # SLIP: 2 scratch slots


@numba.njit(cache=True)
def _truth_substep(qvel, sensordata, xmat, xpos, base, index, radius, footprint, rect_polys, circles, state):
    """After one physics step: the larger wheel slip into ``state[MAX_SLIP]``; unless the last
    clearance allows skipping this step, the footprint clearance of the true pose and the number of
    steps that may be skipped (no footprint point, moving at most ``state[STEP_BOUND]`` m a step,
    can come within NEAR of an obstacle in them). Returns True when MuJoCo's contact list must be
    read (clearance at most CONTACT_GATE)."""
    slip = state[SLIP:SLIP + 2]
    _slip(qvel, sensordata, xmat, base, index, radius, SLIP_EPS, slip)
    state[MAX_SLIP] = max(state[MAX_SLIP], max(slip[0], slip[1]))
    if state[SKIP] > 0.0:
        state[SKIP] -= 1.0
        return False
    clearance = geometry.clearance_at(footprint, xpos[base, 0], xpos[base, 1],
                                       math.atan2(xmat[base, 3], xmat[base, 0]), rect_polys, circles)
    state[CLEARANCE] = clearance
    state[MIN_CLEARANCE] = min(state[MIN_CLEARANCE], clearance)
    state[SKIP] = float(int(min((clearance - NEAR) / state[STEP_BOUND], 1e9)))
    return clearance <= CONTACT_GATE


# what ended a run of compiled substeps (_substeps)
NO_EVENT, WARNED, CONTACTS, DUE = range(4)
COMPILED_SUBSTEPS = mjc.AVAILABLE     # the substep loop compiled (False: the Python loop, the same arithmetic)
COMPILED_CONE = mjc.AVAILABLE         # the cone view's loop compiled (False: in Python, the same calls)
ONE_READ = True                       # the ground truth's state in one read (Physics.chair_state; False: its accessors)


@numba.njit(cache=True)
def _substeps(m, d, n, warnings, qvel, sensordata, xmat, xpos, base, index, radius, footprint, rect_polys,
              circles, state, count, dt, next_fire):
    """Up to ``n`` physics steps (mj_step2 then mj_step1, as :meth:`Physics.step`), each followed by
    :func:`_truth_substep` and the step count, until one needs Python: a MuJoCo warning (the step
    not counted: ``WARNED``), MuJoCo's contact list to read (``CONTACTS``) or a sonar firing due at
    this step (``DUE``: ``count * dt >= next_fire - 1e-6``). Returns (steps taken, what ended them);
    every step before the last had neither (no contact: the caller clears its contact flag)."""
    for k in range(n):
        mjc.mj_step2(m, d)
        mjc.mj_step1(m, d)
        if _any(warnings):
            return k + 1, WARNED
        need = _truth_substep(qvel, sensordata, xmat, xpos, base, index, radius, footprint, rect_polys,
                              circles, state)
        count[0] += 1
        if need:
            return k + 1, CONTACTS
        if count[0] * dt >= next_fire - 1e-6:
            return k + 1, DUE
    return n, NO_EVENT


_ARENAS: collections.OrderedDict = collections.OrderedDict()     # per process: the last few arenas' MJCF


def _arena_xml(scenario: Scenario, seed: int) -> tuple[str, dict]:
    """The arena's MJCF text and assets (:func:`arena.xml`: :func:`arena.build`'s, the chair's part
    made once per process), once per process for each scenario and, where the seed draws something
    in it (``physics.disturbances``: rough floor, random patches, occupant spread), each seed: a
    suite's runs of one scenario share it."""
    d = scenario.physics.disturbances
    seeded = (d.roughness_height > 0.0 or d.random_patches > 0 or d.occupant_mass_std > 0
              or any(d.occupant_com_std))
    key = (scenario.model_dump_json(), seed if seeded else None)
    hit = _ARENAS.get(key)
    if hit is None:
        hit = _ARENAS[key] = arena.xml(scenario, seed)
        while len(_ARENAS) > 8:
            _ARENAS.popitem(last=False)
    _ARENAS.move_to_end(key)
    return hit


class Physics(mujoco.Physics):
    """MuJoCo physics of one arena, with small accessors for the chair and its sensors."""

    @classmethod
    def from_scenario(cls, scenario: Scenario, seed: int = 0) -> Physics:
        xml, assets = _arena_xml(scenario, seed)
        physics = cls.from_xml_string(xml, assets=assets)
        physics._bind(scenario)
        return physics

    def _bind(self, scenario: Scenario) -> None:
        m = self.model.ptr
        name = lambda kind, n: mj.mj_name2id(m, kind, PREFIX + n)  # noqa: E731
        self._root_qadr = m.jnt_qposadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, PREFIX + "chair_root/")]
        self._base = name(mj.mjtObj.mjOBJ_BODY, "base")
        self._wheel_dadr = [int(m.jnt_dofadr[name(mj.mjtObj.mjOBJ_JOINT, f"{s}_wheel")])
                            for s in arena.WHEELS]
        self._wheel_body = np.array([name(mj.mjtObj.mjOBJ_BODY, f"{s}_wheel") for s in arena.WHEELS])
        self.wheel_radius = [float(m.geom_size[name(mj.mjtObj.mjOBJ_GEOM, f"{s}_wheel"), 0])
                             for s in arena.WHEELS]
        self.track = float(m.body_pos[self._wheel_body[0], 1] - m.body_pos[self._wheel_body[1], 1])
        adr = lambda n: m.sensor_adr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_SENSOR, PREFIX + n)]  # noqa: E731
        self._encoder = np.array([adr(f"{s}_wheel_angle") for s in arena.WHEELS])
        self._hub_vel = [int(adr(f"{s}_hub_vel")) for s in arena.WHEELS]
        self._axle_vel = slice(adr("axle_vel"), adr("axle_vel") + 3)
        self._axle_angvel = adr("axle_angvel") + 2
        # chair = every geom of the base subtree; obstacles = the arena's obstacle_<i> geoms
        chair_bodies = [b for b in range(m.nbody) if self._in_subtree(b, self._base)]
        self._chair_geom = np.isin(m.geom_bodyid, chair_bodies)
        geom_name = lambda g: mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or ""  # noqa: E731
        self._obstacle_geom = np.array([geom_name(g).startswith("obstacle_") for g in range(m.ngeom)])
        s = scenario.sensors
        self.max_range = float(s.max_range)
        self.cone = s.cone
        self.half_angle = float(s.cone_half_angle)
        self._tan_half = math.tan(self.half_angle)
        self._bearing = np.array([sensor.bearing for sensor in s.layout], float)
        self._probe = np.array([name(mj.mjtObj.mjOBJ_GEOM, arena.sonar_probe_name(i)) for i in range(len(s.layout))])
        # people's geoms are shapes of the cone view after the obstacles (their critical angles follow)
        self._person_geom_ids = np.array([mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"person_{i}")
                                          for i in range(len(scenario.people))], dtype=np.int64)
        self._person_geom = np.isin(np.arange(m.ngeom), self._person_geom_ids)
        self.person_mocap = np.array([m.body_mocapid[mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, f"person_{i}")]
                                      for i in range(len(scenario.people))], dtype=np.int64)
        self._obstacles = np.array([mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, f"obstacle_{i}")
                                    for i in range(len(scenario.obstacles))] + list(self._person_geom_ids), dtype=np.int64)
        self._shape_of_geom = np.full(m.ngeom, -1, np.int64)
        self._shape_of_geom[self._obstacles] = np.arange(len(self._obstacles))
        b, h = self._bearing[:, None], self.half_angle
        self._sensor_frames = np.stack([np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
                                        for a in (b[:, 0], b[:, 0] + math.pi / 2, b[:, 0] + h, b[:, 0] - h)], axis=1)
        self._edge_vec = np.empty((len(s.layout), 6))              # per sensor: its edge rays
        self._edge_dist = np.empty((len(s.layout), 2))
        self._edge_geom = np.empty((len(s.layout), 2), dtype=np.int32)
        self._edge_normal = np.empty((len(s.layout), 6))
        self._all_sensors = np.arange(len(s.layout))
        self._one_geom = np.empty(1, dtype=np.int32)
        self._obstacle_ids = [int(g) for g in self._obstacles]
        self._gaps = np.empty(len(self._obstacles))
        self._fromtos = np.empty((len(self._obstacles), 6))       # mj_geomDistance's segments, one row each
        n, k = len(s.layout), len(self._obstacles)                  # cone_view(ids=...)'s arrays
        self._firing_view = (np.empty((n, k)), np.empty((n, k)), np.empty((n, k, 2)), np.empty((n, 2, EDGE_COLS)),
                             np.empty((n, 2)))
        self.multipath = scenario.sensors.ultrasonic.multipath_rate > 0.0
        self._sonar_sites = np.array([[name(mj.mjtObj.mjOBJ_SITE, arena.sonar_site_name(i, k))
                                       for k in range(s.rays_per_cone)] for i in range(len(s.layout))])
        # per sensor: the flat site_xmat indices of its rays' directions (each site's z axis)
        self._sonar_axes = (9 * self._sonar_sites[:, :, None] + np.array([2, 5, 8])).reshape(len(s.layout), -1)
        self._ray_vec = np.empty(3 * s.rays_per_cone)
        self._ray_dist = np.empty(s.rays_per_cone)
        self._ray_geom = np.empty(s.rays_per_cone, dtype=np.int32)
        self._good = (np.empty(m.nq), np.empty(m.nv), np.empty(m.na), np.zeros(1))
        self._slip_index = np.array([[dof, a] for dof, a in zip(self._wheel_dadr, self._hub_vel)], np.int64)
        self._slip_radius = np.array(self.wheel_radius, float)
        self._warnings = self.data.ptr.warning.number        # a live view
        self._regions = list(scenario.floor.regions)         # terrain: the start pose stands on it
        if self._regions:                                    # the wheels' loads (tip-over margin)
            g = lambda n: name(mj.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
            self._load_class = np.full(m.ngeom, -1, np.int64)
            for k, part in enumerate(("caster_wheel", "anti_tip", "wheel")):
                for j, side in enumerate(arena.WHEELS):
                    self._load_class[g(f"{side}_{part}")] = 2 * k + j
            self._weight = float(m.body_subtreemass[self._base]) * float(np.linalg.norm(m.opt.gravity))
            self._force = np.empty(6)
        self.divergence: str | None = None
        self.after_substep: Callable[[Physics], None] | None = None   # run after every physics step
        # or, instead of the Python loop: run(physics, n) -> (steps taken, warned), compiled steps
        self.run_substeps: Callable[[Physics, int], tuple[int, bool]] | None = None

    def _in_subtree(self, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = self.model.ptr.body_parentid[body]
        return False

    # -- stepping
    def reset(self, keyframe_id=None):
        self.divergence = None
        super().reset(keyframe_id)

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps, each followed by ``after_substep``. Always dm_control's
        legacy step (mj_step2 then mj_step1), so positions, velocities and contacts are current.

        A MuJoCo warning (bad qpos/qvel/qacc, which MuJoCo also raises for non-finite values;
        full contact buffers) sets :attr:`divergence`, rolls the state back to where this call
        began (the last good control step) and stops stepping until the next reset.

        With :attr:`run_substeps` set (the task's compiled loop, :func:`_substeps`) the steps run in
        compiled code, back in Python only where a step needs it; the same calls in the same order."""
        m, d = self.model.ptr, self.data.ptr
        if self.divergence is not None:
            return
        qpos, qvel, act, t = self._good
        np.copyto(qpos, d.qpos)
        np.copyto(qvel, d.qvel)
        np.copyto(act, d.act)
        t[0] = d.time
        warnings, after, run = self._warnings, self.after_substep, self.run_substeps
        if run is not None:
            left = nstep
            while left > 0:
                done, warned = run(self, left)
                left -= done
                if warned:
                    self._diverge(float(t[0]))
                    return
            return
        for _ in range(nstep):
            mj.mj_step2(m, d)
            mj.mj_step1(m, d)
            if _any(warnings):            # zeroed by reset: any warning is a failed run
                self._diverge(float(t[0]))
                return
            if after is not None:
                after(self)

    def _diverge(self, t0: float) -> None:
        bad = [mj.mjtWarning(i).name for i, n in enumerate(self._warnings) if n]
        self.divergence = f"MuJoCo warning {', '.join(bad)} at t={t0:.4f} s"
        self._roll_back()

    def _roll_back(self) -> None:
        d = self.data.ptr
        qpos, qvel, act, t = self._good
        d.qpos[:], d.qvel[:], d.act[:], d.time = qpos, qvel, act, float(t[0])
        with self.suppress_physics_errors():
            mj.mj_forward(self.model.ptr, d)

    # -- accessors
    @property
    def root_qpos_address(self) -> int:
        """Index in qpos of the chair's free joint (x, y, z, then the orientation quaternion)."""
        return int(self._root_qadr)

    @property
    def base_body(self) -> int:
        """Body id of the chair's base (its frame: the drive-axle midpoint)."""
        return int(self._base)

    @property
    def slip_index(self) -> np.ndarray:
        """[left, right] rows of (wheel dof address, hub-velocity sensor address) of the slip kernel."""
        return self._slip_index

    @property
    def slip_radius(self) -> np.ndarray:
        """[left, right] drive-wheel radii (m) of the slip kernel."""
        return self._slip_radius

    def chair_pose(self) -> np.ndarray:
        """(x, y, theta) of the drive-axle midpoint; theta = heading of the chair's x axis."""
        d = self.data.ptr
        p, R = d.xpos[self._base], d.xmat[self._base]
        return np.array([p[0], p[1], math.atan2(R[3], R[0])])

    def set_chair_pose(self, pose) -> None:
        """Put the chair level on the floor at (x, y, theta), at rest (call ``forward`` after)."""
        x, y, th = pose
        q = self.data.ptr.qpos
        if self._regions:          # on the terrain's plane there (terrain.tilt)
            z, quat = terrain.tilt(self._regions, x, y, th)
            q[self._root_qadr:self._root_qadr + 7] = [x, y, z, *quat]
        else:
            q[self._root_qadr:self._root_qadr + 7] = [x, y, 0.0, *arena.yaw_quat(th)]
        self.data.ptr.qvel[:] = 0.0

    def roll_pitch(self) -> tuple[float, float]:
        """Roll and pitch of the chair, rad (ZYX Euler angles of the base)."""
        R = self.data.ptr.xmat[self._base]
        return math.atan2(R[7], R[8]), -math.asin(max(-1.0, min(1.0, R[6])))

    def wheel_loads(self) -> tuple[float, float, float] | None:
        """The tip-over margin's loads now (terrain only; None on a flat floor): the casters' and the
        anti-tip wheels' share of the chair's weight (normal contact forces / m g), and the less loaded
        side's share of all wheel loads (0.5: even; 0: that side lifts)."""
        if not self._regions:
            return None
        m, d = self.model.ptr, self.data.ptr
        load = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            if c.efc_address < 0:                      # not a constraint this step (excluded, gap)
                continue
            for gid in (c.geom1, c.geom2):
                k = self._load_class[gid]
                if k >= 0:
                    mj.mj_contactForce(m, d, i, self._force)
                    load[k] += max(self._force[0], 0.0)     # the solver's transients can be negative
        sides = load[0::2].sum(), load[1::2].sum()
        total = sides[0] + sides[1]
        return (float(load[0:2].sum() / self._weight), float(load[2:4].sum() / self._weight),
                float(min(sides) / total) if total > 0 else 0.0)

    def chair_velocity(self) -> tuple[float, float]:
        """Forward speed (m/s) of the axle midpoint along the heading, and yaw rate (rad/s)."""
        d = self.data.ptr
        R = d.xmat[self._base]
        v = d.sensordata[self._axle_vel]
        return float(v[0] * R[0] + v[1] * R[3] + v[2] * R[6]), float(d.sensordata[self._axle_angvel])

    def chair_state(self) -> tuple[float, ...]:
        """(x, y, theta, v, omega, roll, pitch, left, right, time) as Python floats: :meth:`chair_pose`,
        :meth:`chair_velocity`, :meth:`roll_pitch`, :meth:`wheel_angles` and the time read at once,
        by the same operations in the same order (the ground truth's reads; issue 27, round 12)."""
        d = self.data.ptr
        p, R = d.xpos[self._base].tolist(), d.xmat[self._base].tolist()
        sd = d.sensordata
        v = sd[self._axle_vel].tolist()
        left, right = sd[self._encoder].tolist()
        return (p[0], p[1], math.atan2(R[3], R[0]), v[0] * R[0] + v[1] * R[3] + v[2] * R[6],
                float(sd[self._axle_angvel]), math.atan2(R[7], R[8]), -math.asin(max(-1.0, min(1.0, R[6]))),
                left, right, float(d.time))

    def wheel_angles(self) -> np.ndarray:
        """[left, right] drive-wheel angles from the encoder (jointpos) sensors, rad; positive
        rolls forward."""
        return self.data.ptr.sensordata[self._encoder]

    def sonar_ranges(self) -> np.ndarray:
        """Noise-free reading of every sensor: nearest echo of its cone, capped at max range."""
        if self.cone == "exact":
            return self.cone_view().ideal(self.max_range)
        m, d = self.model.ptr, self.data.ptr
        out = np.empty(len(self._sonar_sites))
        xmat, vec, dist = d.site_xmat.reshape(-1), self._ray_vec, self._ray_dist
        for i, sites in enumerate(self._sonar_sites):
            np.take(xmat, self._sonar_axes[i], out=vec)
            mj.mj_multiRay(m, d, d.site_xpos[sites[0]], vec, _GEOMGROUP, 1, -1,
                           self._ray_geom, dist, None, len(sites), self.max_range)
            out[i] = _nearest(dist, self.max_range)
        return out

    def cone_view(self, sensors: np.ndarray | None = None, ids: np.ndarray | None = None) -> geometry.ConeView:
        """The parts of every sensor's exact cone (:class:`wcnav.geometry.ConeView`) from MuJoCo's
        geometry: nearest points by ``mj_geomDistance`` from the sensor's probe sphere (3-D; the
        sector test in the sensor's plane), edge rays by ``mj_multiRay`` with their normals, the
        second leg of a specular bounce by ``mj_ray``. Shapes are the scenario's obstacles, in order.
        With a boolean ``sensors`` mask only those sensors' rows are computed (the others see nothing).
        With the sensors' indices ``ids`` instead (a firing's view, read at once), the same view in
        arrays this Physics keeps: valid until the next call with ``ids``."""
        m, d = self.model.ptr, self.data.ptr
        if ids is None:
            n, k = len(self._probe), len(self._obstacles)
            near, off, pt, edge = np.empty((n, k)), np.empty((n, k)), np.empty((n, k, 2)), np.empty((n, 2, EDGE_COLS))
            origin = np.empty((n, 2))
            which = self._all_sensors if sensors is None else np.flatnonzero(sensors)
        else:
            near, off, pt, edge, origin = self._firing_view
            which = ids
        R = d.xmat[self._base].reshape(3, 3)
        heading = math.atan2(R[1, 0], R[0, 0])
        vec, dist, gid, nrm = self._edge_vec, self._edge_dist, self._edge_geom, self._edge_normal
        frames = self._sensor_frames @ R.T                 # per sensor: axis, lateral, +alpha, -alpha edges
        gaps, rows = self._gaps, self._fromtos
        if COMPILED_CONE:        # blank view, origins and the loop in one call
            _cone_view(*mjc.addresses(m, d), which, self._probe, self._obstacles, d.geom_xpos, frames, self._tan_half,
                       self.max_range, arena.PROBE_RADIUS, _GEOMGROUP, self._shape_of_geom, gaps, rows, vec, dist,
                       gid, nrm, near, off, pt, edge, origin)
        else:                    # the same in Python (the compiled loop's reference)
            tan_half = self._tan_half
            _blank_view(near, off, pt, edge)
            origin[:] = d.geom_xpos[self._probe, :2]
            for j in which:
                o = d.geom_xpos[self._probe[j]]
                probe = int(self._probe[j])
                for q, g in enumerate(self._obstacle_ids):
                    gaps[q] = mj.mj_geomDistance(m, d, probe, g, self.max_range + 1.0, rows[q])
                _near_parts(gaps, rows, o, frames[j, 0], frames[j, 1], tan_half, self.max_range, arena.PROBE_RADIUS,
                            near[j], off[j], pt[j])
                vec[j] = frames[j, 2:4].ravel()
                mj.mj_multiRay(m, d, o, vec[j], _GEOMGROUP, 1, -1, gid[j], dist[j], nrm[j], 2, self.max_range)
                _edge_parts(dist[j], gid[j], vec[j], nrm[j], o, self._shape_of_geom, self.max_range, edge[j])
        if self.multipath:       # the second leg of a specular bounce (reads the state only)
            for j in which:
                o = d.geom_xpos[self._probe[j]]
                for e in range(2):
                    rec = edge[j, e]
                    if rec[EDGE_SHAPE] < 0:
                        continue
                    u, nv = vec[j, 3 * e:3 * e + 3], nrm[j, 3 * e:3 * e + 3]
                    hit = o + dist[j, e] * u
                    bounce = u - 2.0 * float(u @ nv) * nv
                    t2 = mj.mj_ray(m, d, hit + 1e-6 * nv, bounce, _GEOMGROUP, 1, -1, self._one_geom)
                    rec[EDGE_T2] = t2 + 1e-6 if 0.0 <= t2 <= self.max_range else np.inf
        return geometry.ConeView(near, off, pt, edge, origin, heading + self._bearing)

    def set_people(self, xy: np.ndarray) -> None:
        """Move the people's mocap bodies to (n, 2) positions (felt from the next physics step)."""
        self.data.ptr.mocap_pos[self.person_mocap, :2] = xy

    def chair_person_contacts(self) -> int:
        """Number of active contacts between a chair geom and a person."""
        d = self.data.ptr
        if d.ncon == 0:
            return 0
        g = d.contact.geom
        hit = (self._chair_geom[g[:, 0]] & self._person_geom[g[:, 1]]) | \
              (self._chair_geom[g[:, 1]] & self._person_geom[g[:, 0]])
        return int(hit.sum())

    def chair_obstacle_contacts(self) -> int:
        """Number of active contacts between a chair geom and an obstacle."""
        d = self.data.ptr
        if d.ncon == 0:
            return 0
        g = d.contact.geom
        hit = (self._chair_geom[g[:, 0]] & self._obstacle_geom[g[:, 1]]) | \
              (self._chair_geom[g[:, 1]] & self._obstacle_geom[g[:, 0]])
        return int(hit.sum())


class Navigate(base.Task):
    """Drive to the scenario's target without collision (a dm_control suite ``Task``)."""

    def __init__(self, scenario: Scenario, random=None):
        super().__init__(random=random)
        self.scenario = scenario
        self.map = geometry.Map.from_obstacles(scenario.obstacles)
        self.footprint = geometry.footprint_polygon(scenario.chair.footprint)
        self.termination: WorldStop | None = None
        self._settling = ending.Settling(scenario.episode)
        self._inside = False
        c = scenario.chair
        v = c.max_wheel_speed * c.wheel_radius * max(c.errors.left_radius_scale, c.errors.right_radius_scale)
        reach = float(np.hypot(self.footprint[:, 0], self.footprint[:, 1]).max())
        self._speed_bound = SPEED_SAFETY * (v + 2 * v / (c.track * c.errors.track_scale) * reach)
        self.sonar_model = sonar_model(scenario.sensors, "physics")
        self._ultrasonic = None
        if self.sonar_model == "ultrasonic":
            crit = scenario.sensors.ultrasonic.critical_angle
            self._ultrasonic = sensors.UltrasonicSonar(scenario.sensors, [crit[ob.surface] for ob in scenario.obstacles]
                                                       + [crit[p.surface] for p in scenario.people],
                                                       scenario.sensors.cone_half_angle)
        self.crowd = (people.Crowd(scenario.people, self.map, scenario.chair.footprint,
                                   int(random) if isinstance(random, (int, np.integer)) else 0)
                      if scenario.people else None)

    def observation_spec(self, physics):
        return kinematic.observation_spec(self.scenario)

    def action_spec(self, physics):
        return kinematic.action_spec(self.scenario)

    def initialize_episode(self, physics: Physics):
        """True start = believed start perturbed by ``initial_pose_std`` (task's random state)."""
        pose = kinematic.start_pose(self.scenario, self.map, self.random.standard_normal)
        physics.set_chair_pose(pose)
        d = self.scenario.physics.disturbances
        if d.caster_swivel > 0.0:           # drawn only when asked: the default stream is unchanged
            for side, a in zip(arena.WHEELS, self.random.uniform(-d.caster_swivel, d.caster_swivel, 2)):
                physics.named.data.qpos[f"{PREFIX}{side}_caster_swivel"] = a
        if d.roughness_height > 0.0:        # start above the bumps
            physics.data.qpos[physics.root_qpos_address + 2] += d.roughness_height
        physics.forward()
        self._collisions_people, self._people_contact, self._people_skip = 0, False, 0
        if self.crowd is not None:
            self._people_vmax = float(people.MAX_SPEED * self.crowd.v0.max())
            self._people_bound = self._speed_bound * physics.timestep() + self._people_vmax * physics.timestep()
            self.crowd.reset()
            physics.set_people(self.crowd.pos)
        physics.after_substep = self._after_substep
        physics.run_substeps = self._run_substeps if COMPILED_SUBSTEPS and self.crowd is None else None
        self.termination = None
        self._settling.reset()
        self._inside = False
        self._collisions = 0
        self._contact = self._touched = False
        clearance = self.map.clearance(self.footprint, physics.chair_pose())
        self._truth = np.zeros(SLIP + 2)            # see _truth_substep
        self._truth[[CLEARANCE, MIN_CLEARANCE]] = clearance
        self._truth[STEP_BOUND] = self._speed_bound * physics.timestep()
        d = physics.data.ptr
        self._substep_args = (d.qvel, d.sensordata, d.xmat, d.xpos, physics.base_body, physics.slip_index,
                              physics.slip_radius, self.footprint, self.map.rect_polygons,
                              self.map.circles, self._truth)
        self._count = np.zeros(1, np.int64)        # physics steps so far
        self._mj = mjc.addresses(physics.model.ptr, d)
        self._dt = physics.timestep()
        self._next_fire = math.inf
        if self._ultrasonic is not None:            # every sensor has a first reading at the start, one by one
            self._ultrasonic.reset()
            self._ultrasonic.fire_each(physics.cone_view(), 0.0, self.random)
            self._next_fire = self._ultrasonic.schedule.next_after(0.0)
        # (base.Task.initialize_episode only calls after_step, which here decides termination)

    def before_step(self, action, physics: Physics):
        w = self.scenario.chair.max_wheel_speed
        a = np.asarray(action, dtype=float).reshape(2)
        if not (-w <= a[0] <= w and -w <= a[1] <= w):      # (np.clip of values within: the same)
            a = np.clip(a, -w, w)
        physics.set_control(a)                             # (copied into MuJoCo's ctrl)
        self._truth[MAX_SLIP] = 0.0
        self._touched = False

    @property
    def _n_phys(self) -> int:
        return int(self._count[0])

    def _run_substeps(self, physics: Physics, n: int) -> tuple[int, bool]:
        """Physics.run_substeps: up to ``n`` compiled steps (:func:`_substeps`), the step that needs
        Python finished here as :meth:`_after_substep` would (``(steps taken, warned)``)."""
        done, event = _substeps(self._mj[0], self._mj[1], n, physics._warnings, *self._substep_args,
                                self._count, self._dt, self._next_fire)
        if done > (0 if event == NO_EVENT else 1):     # steps without contact before the last
            self._contact = False
        if event == WARNED:
            return done, True
        if event != NO_EVENT:
            self._after_truth(physics, event == CONTACTS)
        return done, False

    def _after_substep(self, physics: Physics) -> None:
        """Slip every physics step; clearance and contacts every step near obstacles."""
        need = _truth_substep(*self._substep_args)
        self._count[0] += 1
        self._after_truth(physics, need)

    def _after_truth(self, physics: Physics, need: bool) -> None:
        """The rest of a physics step's bookkeeping: contacts (``need``: the footprint is close
        enough for MuJoCo to report one), the people, the sonar firings due, collisions."""
        # the collision geometry is the footprint box: MuJoCo can only report a chair-obstacle
        # contact when the footprint is (nearly) touching, so the contact list is read only then
        contact = need and physics.chair_obstacle_contacts() > 0
        if self.crowd is not None:
            self._people_substep(physics)
        n = int(self._count[0])
        if self._ultrasonic is not None and n * self._dt >= self._next_fire - 1e-6:
            t0, t1 = (n - 1) * self._dt, n * self._dt
            schedule = self._ultrasonic.schedule
            ids = np.flatnonzero(schedule.fired(t0, t1))
            if len(ids):                 # the firing's view in the Physics's own arrays, read at once
                self._ultrasonic.fire(physics.cone_view(ids=ids), ids, t1, self.random)
            self._next_fire = schedule.next_after(t1)
        if contact and not self._contact:
            self._collisions += 1
        self._contact = contact
        self._touched |= contact

    def _people_substep(self, physics: Physics) -> None:
        """The crowd to the next physics step's time when a crowd step is due (mocap bodies moved:
        the next step's kinematics and contacts see them there), and chair-person contact from
        MuJoCo's list when the footprint is near a person — the clearance to the people checked
        as often as the chair's speed bound and the people's top speed require to notice any
        approach (as for the obstacles)."""
        crowd = self.crowd
        assert crowd is not None
        t_next = (self._n_phys + 1) * self._dt
        pose = None
        if t_next >= (crowd.steps + 1) * people.STEP - 1e-9:
            pose = physics.chair_pose()
            if crowd.advance_to(t_next, pose):
                physics.set_people(crowd.pos)
        contact = False
        if self._people_skip > 0:
            self._people_skip -= 1
        else:
            pose = physics.chair_pose() if pose is None else pose
            c = geometry.clearance_at(self.footprint, pose[0], pose[1], pose[2], people.NO_RECTS, crowd.discs())
            jump = self._people_vmax * people.STEP
            self._people_skip = int(max(0.0, min((c - CONTACT_GATE - jump) / self._people_bound, 1e9)))
            contact = c <= CONTACT_GATE and physics.chair_person_contacts() > 0
        if contact and not self._people_contact:
            self._collisions_people += 1
        self._people_contact = contact
        self._touched |= contact

    def after_step(self, physics: Physics):
        """Decide the termination once per control step (before reward and discount)."""
        if self.termination is not None:
            return
        t = self._truth
        pose = physics.chair_pose()
        t[CLEARANCE] = self.map.clearance(self.footprint, pose)
        t[MIN_CLEARANCE] = min(t[MIN_CLEARANCE], t[CLEARANCE])
        x, y, _ = pose
        self._inside = ending.inside_target(x, y, self.scenario.target)
        near = people.waiting_clearance(self.crowd, self.footprint, pose, self.scenario.episode.wait_near)
        settled = self._settling.update(float(physics.data.time), *physics.chair_velocity(), near)
        if physics.divergence is not None:
            self.termination = "diverged"
        elif (self._collisions > 0 or self._collisions_people > 0) and self.scenario.episode.end_on_collision:
            self.termination = "collision"
        elif settled:
            self.termination = "settled"

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        s = self.scenario.sensors
        ticks = self.scenario.chair.errors.encoder_ticks_per_rev
        if self._ultrasonic is not None:
            ranges, age = self._ultrasonic.observe(self._n_phys * physics.timestep())
        else:
            ranges = sensors.noisy_ranges(physics.sonar_ranges(), self.random, s.range_noise_std, s.max_range)
            age = np.zeros(len(s.layout))
        return collections.OrderedDict(
            encoders=sensors.encoder_ticks(physics.wheel_angles(), ticks),
            ranges=ranges,
            range_age=age,
            time=np.float64(physics.data.time),
        )

    def get_reward(self, physics) -> float:
        return 1.0 if self._inside else 0.0

    def get_termination(self, physics):
        return None if self.termination is None else 0.0

    def ground_truth(self, physics: Physics) -> GroundTruth:
        """True state for the evaluator (never shown to the agent). ``in_contact``: the chair
        touched an obstacle during the last control step; ``max_wheel_slip``: over that step."""
        if ONE_READ:
            x, y, th, v, omega, roll, pitch, left, right, time = physics.chair_state()
        else:                                    # the reference: one accessor a quantity
            x, y, th = physics.chair_pose()
            v, omega = physics.chair_velocity()
            roll, pitch = physics.roll_pitch()
            left, right = physics.wheel_angles().tolist()
            time = float(physics.data.time)
        loads = physics.wheel_loads()
        tip = {} if loads is None else dict(zip(("caster_load", "anti_tip_load", "side_load"), loads))
        return GroundTruth(x=float(x), y=float(y), theta=float(th), v=v, omega=omega,
                           in_contact=bool(self._touched), collisions=int(self._collisions),
                           clearance=float(self._truth[CLEARANCE]), min_clearance=float(self._truth[MIN_CLEARANCE]),
                           max_wheel_slip=float(self._truth[MAX_SLIP]), termination=self.termination,
                           time=time, wheel_angles=(left, right), roll=roll, pitch=pitch,
                           divergence=physics.divergence, **tip,
                           **({} if self.crowd is None else
                              {"collisions_people": self._collisions_people, "people": self.crowd.state()}))


class Environment(control.Environment):
    """``control.Environment`` that ends at the time limit after a whole number of control
    steps (``ceil(time_limit / control_period)``) and exposes :meth:`ground_truth`."""

    def __init__(self, physics: Physics, task: Navigate, time_limit: float, n_sub_steps: int):
        period = physics.timestep() * n_sub_steps
        steps = math.ceil(time_limit / period - 1e-9) if math.isfinite(time_limit) else math.inf
        # half a step short: float rounding can never add or drop a step
        super().__init__(physics, task, time_limit=(steps - 0.5) * period, n_sub_steps=n_sub_steps)

    def step(self, action):
        ts = super().step(action)
        if ts.last():
            if self.task.termination is None:
                self.task.termination = "time_limit"
            elif ts.discount != 0.0:        # a real ending on the last step is still an ending
                ts = ts._replace(discount=0.0)
        return ts

    def reward_spec(self):
        return specs.Array((), np.float64, name="reward")

    def ground_truth(self) -> GroundTruth:
        return self.task.ground_truth(self.physics)


def load(scenario, seed: int = 0, overrides: dict | None = None) -> Environment:
    """The physics environment of ``scenario`` (a name, path or Scenario), seeded with ``seed``."""
    sc = load_scenario(scenario, overrides, seed=seed)
    try:
        n_sub = control.compute_n_steps(sc.agent.control_period, sc.physics.timestep)
    except ValueError:
        raise ConfigError(f"{sc.name}: agent.control_period ({sc.agent.control_period}) must be a whole "
                          f"multiple of physics.timestep ({sc.physics.timestep})") from None
    physics = Physics.from_scenario(sc, seed=seed)
    return Environment(physics, Navigate(sc, random=seed), sc.time_limit, n_sub)
