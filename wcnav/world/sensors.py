"""Sensor models shared by both worlds: encoder quantization and the sonar (docs/sensors.md).

The sonar is ``ideal`` (the paper: every sensor reads its exact cone every control period, plus
Gaussian noise) or ``ultrasonic``: each world gives the parts of every sensor's exact cone
(:class:`wcnav.geometry.ConeView`, from its own geometry) and :class:`UltrasonicSonar` turns them
into readings with the same deterministic rules and the same random draws in both worlds:

1. echoes: a shape's nearest point inside the cone returns along the surface normal (incidence 0);
   an edge ray's first hit returns only if its incidence is at most the surface's critical angle;
2. beam pattern: a part at off-axis angle theta is detected up to
   r_max(theta) = max_range * beam_edge_range^((theta / alpha)^2);
3. the reading is the nearest echo; nothing: max_range; nearer than the blind zone: the blind zone;
4. multipath: an edge echo lost at oblique incidence returns, with probability multipath_rate,
   after its specular bounce off the next shape (range = first leg + second leg);
5. crosstalk: a sensor fired at the same instant as another hears, with probability
   crosstalk_rate, that one's echo when it is earlier than its own (path sensor_i -> echo point ->
   sensor_j, halved; the echo point in the hearing sensor's cone);
6. Gaussian noise, quantization to the resolution; outliers (uniform in [blind zone, max range])
   and dropouts (max range) with their rates.

A firing schedule (:class:`FiringSchedule`) says when each sensor fires; a reading is taken at the
world's inner step (kinematic substep, physics step) of its firing, and the observation carries
each reading's age.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from wcnav.geometry import EDGE_INCIDENCE, EDGE_SHAPE, EDGE_T, EDGE_T2, EDGE_X, EDGE_Y, ConeView


def encoder_ticks(wheel_angle: np.ndarray, ticks_per_rev: int) -> np.ndarray:
    """Cumulative ticks of an incremental encoder: floor(angle / 2pi * ticks_per_rev)."""
    return np.floor(np.asarray(wheel_angle) * (ticks_per_rev / (2.0 * math.pi))).astype(np.int64)


def noisy_ranges(true: np.ndarray, rng: np.random.Generator, std: float, max_range: float) -> np.ndarray:
    """Echoes get Gaussian noise, clipped to [0, max_range]; no echo reads ``max_range``.

    One normal draw per sensor every time, echo or not, so the random stream does not depend
    on what the sensors see. After the draws, compiled (:func:`_noisy`; ``COMPILED_NOISE``)."""
    z = rng.standard_normal(true.shape)
    if COMPILED_NOISE and type(true) is np.ndarray and true.dtype == np.float64 and true.ndim == 1:
        out = np.empty(true.shape[0])
        _noisy(true, z, float(std), float(max_range), out)
        return out
    noise = z * std
    echo = true < max_range
    return np.where(echo, np.clip(true + noise, 0.0, max_range), max_range)


COMPILED_NOISE = True       # noisy_ranges after its draws by _noisy (False: numpy, the reference)


@numba.njit(cache=True)
def _noisy(true, z, std, max_range, out):
    """:func:`noisy_ranges`' numpy after the draws ``z``, element by element with numpy's
    operations: ``z * std`` added, then clipped as ``np.clip`` does (a bound replaces only a value
    beyond it: NaN and -0.0 are kept, as numpy keeps them)."""
    for i in range(true.shape[0]):
        if true[i] < max_range:
            x = true[i] + z[i] * std
            x = 0.0 if x < 0.0 else x
            out[i] = max_range if x > max_range else x
        else:
            out[i] = max_range



class FiringSchedule:
    """When each sensor fires: sensor i every 1/rate_i s from its phase — 0 for all
    (simultaneous), i / (n rate_i) (sequential) or g / (G rate_i) for its group g (groups)."""

    def __init__(self, sensors):
        u = sensors.ultrasonic
        names = [s.name for s in sensors.layout]
        n = len(names)
        self.period = np.array([1.0 / (s.rate if s.rate is not None else u.rate) for s in sensors.layout])
        if u.firing == "simultaneous":
            slot, slots = np.zeros(n), 1
        elif u.firing == "sequential":
            slot, slots = np.arange(n, dtype=float), n
        else:
            groups = u.groups or [names[0::2], names[1::2]]
            slot = np.zeros(n)
            for g, members in enumerate(groups):
                for name in members:
                    slot[names.index(name)] = g
            slots = len(groups)
        self.phase = self.period * slot / slots

    def next_after(self, t: float) -> float:
        """The first firing time of any sensor after ``t`` (a cheap test before :meth:`fired`):
        ``min(phase + max(floor((t - phase) / period + 1e-9) + 1, 0) * period)``, compiled."""
        return float(_next_after(self.phase, self.period, float(t)))

    def fired(self, t0: float, t1: float) -> np.ndarray:
        """Which sensors fire in (t0, t1] (a boolean per sensor); with a 1 ns tolerance:
        ``floor((t1 - phase) / period + 1e-9) > floor((t0 - phase) / period + 1e-9)`` and
        ``t1 - phase >= -1e-9``, compiled."""
        out = np.empty(len(self.phase), np.bool_)
        _fired(self.phase, self.period, float(t0), float(t1), out)
        return out


@numba.njit(cache=True)
def _next_after(phase, period, t):
    """:meth:`FiringSchedule.next_after` per sensor (each operation numpy's, elementwise: exact)."""
    best = np.inf
    for i in range(phase.shape[0]):
        k = np.floor((t - phase[i]) / period[i] + 1e-9) + 1.0
        v = phase[i] + max(k, 0.0) * period[i]
        if v < best:
            best = v
    return best


@numba.njit(cache=True)
def _fired(phase, period, t0, t1, out):
    """:meth:`FiringSchedule.fired` per sensor into ``out``."""
    for i in range(phase.shape[0]):
        k0 = np.floor((t0 - phase[i]) / period[i] + 1e-9)
        k1 = np.floor((t1 - phase[i]) / period[i] + 1e-9)
        out[i] = (k1 > k0) and (t1 - phase[i] >= -1e-9)


@numba.njit(cache=True)
def _echoes(near, near_off, near_pt, edge, critical, max_range, half, edge_range, edge_beam, multipath,
            use_multipath, r, point):
    """:meth:`UltrasonicSonar.echoes_numpy` per sensor in one compiled pass, with numpy's
    operations (beam range by pow, the first of equal minima): into ``r`` and ``point``."""
    n, k = near.shape
    for i in range(n):
        r_near, k_near = np.inf, 0
        for q in range(k):
            off = near_off[i, q]
            if np.isnan(off):
                off = 0.0
            elif off == np.inf:
                off = np.finfo(np.float64).max
            elif off == -np.inf:
                off = -np.finfo(np.float64).max
            x = off / half
            v = near[i, q] if near[i, q] <= max_range * edge_range ** (x * x) else np.inf
            if q == 0 or v < r_near:
                r_near, k_near = v, q
        r_edge, e_best = np.inf, 0
        for e in range(2):
            t = edge[i, e, EDGE_T]
            shape = int(edge[i, e, EDGE_SHAPE])
            crit = critical[max(shape, 0)] if (shape >= 0 and critical.shape[0]) else -1.0
            echo = (t <= edge_beam) and (edge[i, e, EDGE_INCIDENCE] <= crit)
            v = t if echo else np.inf
            if use_multipath:
                late = t + edge[i, e, EDGE_T2]
                if multipath[i, e] and not echo and np.isfinite(late) and late <= max_range and t <= edge_beam:
                    v = min(v, late)
            if e == 0 or v < r_edge:
                r_edge, e_best = v, e
        if r_near <= r_edge:
            r[i] = r_near
            if k:
                point[i, 0], point[i, 1] = near_pt[i, k_near, 0], near_pt[i, k_near, 1]
            else:
                point[i, 0], point[i, 1] = 0.0, 0.0
        else:
            r[i] = r_edge
            point[i, 0], point[i, 1] = edge[i, e_best, EDGE_X], edge[i, e_best, EDGE_Y]


@numba.njit(cache=True)
def _read(out, ids, u, z, max_range, blind, noise_std, resolution, outlier_rate, dropout_rate, ranges):
    """Rule 6 for each fired sensor ``ids[a]`` with its draws ``u[a]``, ``z[a]``: an echo gets the
    blind zone, noise and quantization (round half to even, as ``np.round``), the reading is
    clipped to [blind zone, max range], then maybe an outlier or a dropout; into ``ranges``."""
    for a in range(ids.shape[0]):
        x = out[ids[a]]
        echo = np.isfinite(x) and x < max_range
        x = max(x, blind) + z[a] * noise_std if echo else max_range
        if resolution > 0.0 and echo:
            x = np.rint(x / resolution) * resolution
        x = min(max(x, blind), max_range)
        if u[a, 3] < outlier_rate:
            x = blind + u[a, 4] * (max_range - blind)
        if u[a, 5] < dropout_rate:
            x = max_range
        ranges[ids[a]] = x


@numba.njit(cache=True)
def _fire_alone(near, near_off, near_pt, edge, critical, max_range, half, edge_range, edge_beam, ids, u, z,
                multipath_rate, blind, noise_std, resolution, outlier_rate, dropout_rate, mp, r, point, ranges):
    """:meth:`UltrasonicSonar.fire` where no sensor hears another (one fired, or no crosstalk) in one
    compiled call: the multipath draws, :func:`_echoes`, :func:`_read` — the same kernels on the
    same values. Returns False, having changed nothing, where a part is NaN (the numpy path's case)."""
    for i in range(near.shape[0]):
        for q in range(near.shape[1]):
            if np.isnan(near[i, q]):
                return False
    mp[:] = False
    for a in range(ids.shape[0]):
        for e in range(2):
            mp[ids[a], e] = u[a, e] < multipath_rate
    _echoes(near, near_off, near_pt, edge, critical, max_range, half, edge_range, edge_beam, mp, True, r, point)
    _read(r, ids, u, z, max_range, blind, noise_std, resolution, outlier_rate, dropout_rate, ranges)
    return True


class UltrasonicSonar:
    """The ultrasonic model's state in one world: the last reading of each sensor and when it was
    taken. ``critical`` is the critical angle (rad) of each shape of that world's cone views."""

    DRAWS = 7            # uniforms per fired sensor: 2 multipath, crosstalk, outlier, its value, dropout, spare

    def __init__(self, sensors, critical: np.ndarray | Sequence[float], cone_half_angle: float):
        self.cfg = sensors.ultrasonic
        self.max_range = float(sensors.max_range)
        self.noise_std = float(sensors.range_noise_std)
        self.half = float(cone_half_angle)
        self.critical = np.asarray(critical, float)
        self.schedule = FiringSchedule(sensors)
        self.n = len(sensors.layout)
        c = self.cfg
        self._edge_beam = float(self.beam_range(self.half))
        self._rule6 = (float(c.blind_zone), self.noise_std, float(c.resolution), float(c.outlier_rate),
                       float(c.dropout_rate))
        self._mp, self._r, self._point = np.zeros((self.n, 2), np.bool_), np.empty(self.n), np.empty((self.n, 2))
        self.reset()

    def reset(self):
        self.ranges = np.full(self.n, self.max_range)
        self.taken = np.zeros(self.n)

    def beam_range(self, off_axis: np.ndarray | float) -> np.ndarray:
        """r_max(theta) = max_range * beam_edge_range^((theta / alpha)^2) (module docstring, 2)."""
        if self.half <= 0.0:
            return np.full(np.shape(off_axis), self.max_range)
        return self.max_range * self.cfg.beam_edge_range ** ((np.asarray(off_axis) / self.half) ** 2)

    def echoes(self, view: ConeView, multipath: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Deterministic part (rules 1-4): the nearest echo of every sensor (inf: none) and its point.
        ``multipath`` (S, 2) booleans: which lost edge echoes return after their bounce. Compiled
        (:func:`_echoes`, the same values as :meth:`echoes_numpy`)."""
        if self.half <= 0.0 or np.isnan(view.near).any():
            return self.echoes_numpy(view, multipath)
        r, point = np.empty(self.n), np.empty((self.n, 2))
        mp = np.zeros((self.n, 2), np.bool_) if multipath is None else np.asarray(multipath, np.bool_)
        _echoes(view.near, view.near_off, view.near_pt, view.edge, self.critical, self.max_range, self.half,
                float(self.cfg.beam_edge_range), self._edge_beam, mp, multipath is not None, r, point)
        return r, point

    def echoes_numpy(self, view: ConeView, multipath: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`echoes` in numpy (the reference of the compiled kernel)."""
        near = np.where(view.near <= self.beam_range(np.nan_to_num(view.near_off)), view.near, np.inf)
        edge = view.edge
        t = edge[:, :, EDGE_T]
        shape = edge[:, :, EDGE_SHAPE].astype(np.int64)
        crit = (np.where(shape >= 0, self.critical[np.maximum(shape, 0)], -1.0) if len(self.critical)
                else np.full(shape.shape, -1.0))
        edge_beam = self.beam_range(self.half)
        echo = (t <= edge_beam) & (edge[:, :, EDGE_INCIDENCE] <= crit)
        edge_r = np.where(echo, t, np.inf)
        if multipath is not None:
            late = t + edge[:, :, EDGE_T2]
            bounce = multipath & ~echo & np.isfinite(late) & (late <= self.max_range) & (t <= edge_beam)
            edge_r = np.where(bounce, np.minimum(edge_r, late), edge_r)
        k_near = np.argmin(near, axis=1) if near.shape[1] else np.zeros(self.n, np.int64)
        r_near = near[np.arange(self.n), k_near] if near.shape[1] else np.full(self.n, np.inf)
        e_best = np.argmin(edge_r, axis=1)
        r_edge = edge_r[np.arange(self.n), e_best]
        use_near = r_near <= r_edge
        r = np.where(use_near, r_near, r_edge)
        pt_near = view.near_pt[np.arange(self.n), k_near] if near.shape[1] else np.zeros((self.n, 2))
        pt_edge = edge[np.arange(self.n), e_best][:, [EDGE_X, EDGE_Y]]
        point = np.where(use_near[:, None], pt_near, pt_edge)
        return r, point

    def fire(self, view: ConeView, fired: np.ndarray, t: float, rng: np.random.Generator) -> None:
        """The sensors of ``fired`` (a boolean per sensor, or their indices in increasing order)
        take a reading at time ``t`` from ``view`` (all at once: they can hear each other). Draws
        ``DRAWS`` uniforms and one normal per fired sensor, always."""
        ids = np.flatnonzero(fired) if fired.dtype == np.bool_ else fired
        if len(ids) == 0:
            return
        c = self.cfg
        u = rng.random((len(ids), self.DRAWS))
        z = rng.standard_normal(len(ids))
        if self.half > 0.0 and (len(ids) == 1 or c.crosstalk_rate <= 0.0) and _fire_alone(
                view.near, view.near_off, view.near_pt, view.edge, self.critical, self.max_range, self.half,
                float(c.beam_edge_range), self._edge_beam, ids, u, z, float(c.multipath_rate), *self._rule6,
                self._mp, self._r, self._point, self.ranges):
            self.taken[ids] = t
            return
        multipath = np.zeros((self.n, 2), bool)
        multipath[ids] = u[:, 0:2] < c.multipath_rate
        r, point = self.echoes(view, multipath)
        out = r.copy()
        if len(ids) > 1 and c.crosstalk_rate > 0.0:              # rule 5
            for a, j in enumerate(ids):
                if u[a, 2] >= c.crosstalk_rate:
                    continue
                for i in ids:
                    if i == j or not np.isfinite(r[i]):
                        continue
                    q = point[i]
                    v = q - view.origin[j]
                    axis = view.axis[j]
                    along = v[0] * math.cos(axis) + v[1] * math.sin(axis)
                    lat = -v[0] * math.sin(axis) + v[1] * math.cos(axis)
                    if along <= 0.0 or abs(lat) > along * math.tan(self.half):
                        continue
                    path = 0.5 * (r[i] + math.hypot(v[0], v[1]))
                    if path < out[j]:
                        out[j] = path
        _read(out, ids, u, z, self.max_range, *self._rule6, self.ranges)           # rule 6
        self.taken[ids] = t

    def fire_each(self, view: ConeView, t: float, rng: np.random.Generator) -> None:
        """Every sensor fires alone (the first readings of an episode: no crosstalk)."""
        for i in range(self.n):
            one = np.zeros(self.n, bool)
            one[i] = True
            self.fire(view, one, t, rng)

    def observe(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(ranges, ages) at time ``t``: each sensor's last reading and how long ago it was taken."""
        return self.ranges.copy(), np.maximum(t - self.taken, 0.0)
