"""What one sonar reading says about the space the map does not know (docs/sensors.md): an
addition to the paper, for the collision monitor's memory (wcnav.agent.safety) and the DVZ's.

A reading r of a cone of half-angle alpha says two things (the cone model of the sensor, sec. 5
and docs/sensors.md): something lies at range r *somewhere on the arc* across the cone, and
nothing lies in the cone nearer than r.

- **What a reading writes** (``arc_points``): the arc, not the one point on the cone's axis (which
  understates a near obstacle's extent by r·tan(alpha) to each side), sampled at the centres of
  ``rays_per_cone`` (k) equal parts of it — at off-axis angles alpha·(2i + 1 - k)/k, so every
  written point lies inside its cone, alpha/k from its edges.
- **What lies behind it** (``arc_points``' ``behind``): an obstacle is as deep as it is wide, and a
  cone sees only its near face; the face it did not see (the far side of a box passed on one side,
  its corner the chair turns into when it has gone round) is remembered as layers of the same arc
  ``safety.echo_layer`` apart up to ``safety.echo_depth`` behind the reading. A reading never
  erases what lies behind its own range, so a layer is forgotten only when another reading sees
  through it — from a place where the obstacle does not stand in the way.
- **What a reading erases** (``seen_through``, the one rule for every memory of echoes): a
  remembered point at range rho and off-axis angle theta from a sensor that read r this step is
  erased when it lies in that sensor's cone (|theta| <= alpha) and
  rho < min(r, R(theta)) - ``margin``, with R(theta) = max_range · ``edge_range``^((theta/alpha)²)
  the range to which the agent trusts its beam to answer at theta (the beam pattern of
  docs/sensors.md: a transducer is weaker at its edges, and a far obstacle there may not answer).
  A reading *at* a remembered point never erases it (the margin absorbs the range noise and the
  drift of the odometry frame); an obstacle that moved away (a person), an outlier or a multipath
  echo is forgotten as soon as a reading sees through it.

Every point a reading writes is thereby erased by the same sensor's reading through it from the
same pose (``tests/test_echoes.py``): before, the arc was written across the whole cone and
erased only in its central half, so the arc's ends on the two front cones' inner edges — parallel
to the chair's heading, 0.23 m apart, a strip no cone's centre ever covers — stayed 20 s where a
person had stood (docs/people.md). A point in no cone (that strip, the sides) is not seen and is
kept until it ages out of the memory.
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np

from wcnav import geometry


def arc_offsets(sonar: geometry.Sonar) -> np.ndarray:
    """The off-axis angles of an arc's samples: the centres of k equal parts of the cone."""
    return _offsets(float(sonar.half_angle), len(sonar.ray_x) // sonar.n).copy()


@functools.cache
def _offsets(half_angle: float, k: int) -> np.ndarray:
    """:func:`arc_offsets`, once per cone (read only: :func:`remember_arcs` passes it on each step)."""
    return half_angle * (2.0 * np.arange(k) + 1.0 - k) / k


def axis_points(sonar: geometry.Sonar, ranges, keep) -> np.ndarray:
    """The readings that ``keep`` (booleans, one per sensor) selects, as points on their cones'
    axes in the chair frame (N, 2)."""
    r = np.asarray(ranges, float)
    keep = np.asarray(keep, bool)
    return np.column_stack([sonar.x[keep] + r[keep] * np.cos(sonar.bearing[keep]),
                            sonar.y[keep] + r[keep] * np.sin(sonar.bearing[keep])])


@functools.cache
def depths(depth: float, layer: float) -> tuple[float, ...]:
    """The layers behind an echo (module docstring): ``layer``, 2·``layer``, ... up to ``depth``."""
    n = int(math.floor(depth / layer + 1e-9)) if depth > 0.0 else 0
    return tuple(layer * (i + 1) for i in range(n))


def arc_points(sonar: geometry.Sonar, ranges, keep, behind=()) -> np.ndarray:
    """The arcs (chair frame, (M, 2)) of the readings ``ranges`` of the sensors where ``keep``, and
    the same arcs each distance of ``behind`` (m) farther along their rays."""
    ranges = np.asarray(ranges, float)
    sel = np.asarray(keep, bool) & (ranges < sonar.max_range)
    if not sel.any():
        return np.zeros((0, 2))
    off = arc_offsets(sonar)
    k = len(off)
    ang = (sonar.bearing[sel][:, None] + off[None, :]).ravel()
    r = np.repeat(ranges[sel], k)
    sx, sy = np.repeat(sonar.x[sel], k), np.repeat(sonar.y[sel], k)
    if len(behind):
        m = len(behind) + 1
        r = (r[None, :] + np.array([0.0, *behind])[:, None]).ravel()
        ang, sx, sy = np.tile(ang, m), np.tile(sx, m), np.tile(sy, m)
    return np.column_stack([sx + r * np.cos(ang), sy + r * np.sin(ang)])


def reach(sonar: geometry.Sonar, off_axis, edge_range: float) -> np.ndarray:
    """R(theta) = max_range · edge_range^((theta/alpha)²): how far a reading is trusted to see at
    off-axis angle theta (module docstring)."""
    return sonar.max_range * edge_range ** ((np.asarray(off_axis, float) / sonar.half_angle) ** 2)


def seen_through(sonar: geometry.Sonar, points: np.ndarray, ranges, fresh, margin: float,
                 edge_range: float) -> np.ndarray:
    """Which ``points`` (chair frame, (N, 2)) a ``fresh`` reading sees through and so erases: in
    its cone, nearer than min(reading, R(theta)) - ``margin`` (module docstring). Compiled
    (:func:`seen_through_into`) unless ``COMPILED`` is off: then :func:`seen_through_numpy`."""
    if not COMPILED:
        return seen_through_numpy(sonar, points, ranges, fresh, margin, edge_range)
    pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 2))
    out = np.zeros(len(pts), bool)
    if len(pts):
        seen_through_into(pts, sonar.x, sonar.y, sonar.bearing, sonar.half_angle, sonar.max_range,
                      np.asarray(ranges, float), np.asarray(fresh, bool), float(margin), float(edge_range), out)
    return out


# rad: a point this far outside a cone is out of it without its angle computed (seen_through_into)
_CONE_SLACK = 1e-6


@numba.njit(cache=True)
def seen_through_into(pts, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range, out):
    """:func:`seen_through_numpy`'s test per point and fresh sensor, compiled (its result can differ
    only where a point lies on a cone's edge or at the erasing range to the last bit: numpy's
    arctan2 and power are not libm's on every CPU). The angle and the edge's range are computed
    only for a point nearer than the reading and ahead of the sensor (a half-angle < 90 deg), and
    not for one outside the cone by more than ``_CONE_SLACK`` (its cosine to the axis below
    cos(alpha + slack): rounding errors of 1e-15 rad cannot bring the computed angle within
    the cone); the edge's range only for a point within the cone."""
    outside = math.cos(min(half + _CONE_SLACK, math.pi))
    for j in range(sx.shape[0]):
        if not fresh[j]:
            continue
        cb, sb = math.cos(bearing[j]), math.sin(bearing[j])
        for q in range(pts.shape[0]):
            if not out[q] and sees_through(pts[q, 0] - sx[j], pts[q, 1] - sy[j], cb, sb, bearing[j], ranges[j],
                                           half, max_range, edge_range, margin, outside):
                out[q] = True


@numba.njit(cache=True, inline="always")
def sees_through(dx, dy, cb, sb, bearing, reading, half, max_range, edge_range, margin, outside):
    """The one rule for one point and one reading: (dx, dy) from the sensor (axis at ``bearing``,
    cos and sin ``cb``, ``sb``) is in the cone, nearer than min(``reading``, R(theta)) - ``margin``.
    ``outside``: the cosine to the axis below which a point is out of the cone without its angle
    computed (:func:`seen_through_into`'s slack; -1: always computed)."""
    rho = math.hypot(dx, dy)
    along = dx * cb + dy * sb
    if rho >= reading - margin or along <= 0.0 or along < rho * outside:
        return False          # not nearer than the reading (so than min(reading, R)), behind, or out of the cone
    off = abs((math.atan2(dy, dx) - bearing + math.pi) % (2.0 * math.pi) - math.pi)
    if off > half:
        return False
    return rho < min(reading, max_range * edge_range ** ((min(off, half) / half) ** 2)) - margin


@numba.njit(cache=True)
def _newest_per_cell(xy, cell):
    """Whether each row of ``xy`` is the last (newest) of its cell of size ``cell``."""
    seen = {(0, 0): True}
    seen.clear()
    keep = np.zeros(xy.shape[0], np.bool_)
    for i in range(xy.shape[0] - 1, -1, -1):
        key = (int(math.floor(xy[i, 0] / cell)), int(math.floor(xy[i, 1] / cell)))
        if key not in seen:
            seen[key] = True
            keep[i] = True
    return keep


def newest_per_cell(mem: np.ndarray, cell: float) -> np.ndarray:
    """The rows of ``mem`` (x, y, ...) that are the newest (last) of their cell of size ``cell``, in
    their order: one remembered point per cell. Compiled unless ``COMPILED`` is off (then
    ``np.unique`` over the cells' keys, its reference)."""
    if not COMPILED:
        key = np.floor(mem[:, :2] / cell).astype(np.int64)
        _, last = np.unique(key[::-1], axis=0, return_index=True)
        return mem[np.sort(len(mem) - 1 - last)]
    return mem[_newest_per_cell(np.ascontiguousarray(mem[:, :2]), float(cell))]


def hold_unseen(memory: np.ndarray, sonar: geometry.Sonar, odom_pose, edge_range: float, t: float) -> np.ndarray:
    """``safety.side_memory`` (an option): the memory (rows x, y in the odometry frame, time) with
    the time of every point that no cone can see from ``odom_pose`` set to ``t``. A point can be
    seen when it lies in a cone (|theta| <= alpha, ahead of the sensor) nearer than R(theta)
    (:func:`reach`); only there can a reading refresh or erase it, so only there does its age run.
    Beside and behind the chair an echo is kept until it is farther than ``memory_radius`` or
    dropped by ``memory_points``: the box passed on one side is still there when the chair turns
    its rear corner into it (docs/paper-notes.md, round 10)."""
    mem = np.array(memory, dtype=float)
    if len(mem):
        x, y, th = (float(v) for v in odom_pose)
        _hold_unseen(mem, x, y, math.cos(th), math.sin(th), sonar.x, sonar.y, sonar.bearing,
                     float(sonar.half_angle), float(sonar.max_range), float(edge_range), float(t))
    return mem


@numba.njit(cache=True)
def _hold_unseen(mem, x, y, c, s, sx, sy, bearing, half, max_range, edge_range, t):
    """:func:`hold_unseen` in place, compiled: the one rule (:func:`sees_through`) with a reading
    that sees to the beam's reach (an infinite reading, no margin)."""
    outside = math.cos(min(half + _CONE_SLACK, math.pi))
    cb, sb = np.cos(bearing), np.sin(bearing)      # each sensor's axis, once (not once a point)
    for i in range(mem.shape[0]):
        dx, dy = mem[i, 0] - x, mem[i, 1] - y
        px, py = c * dx + s * dy, -s * dx + c * dy
        seen = False
        for j in range(sx.shape[0]):
            if sees_through(px - sx[j], py - sy[j], cb[j], sb[j], bearing[j], math.inf,
                            half, max_range, edge_range, 0.0, outside):
                seen = True
                break
        if not seen:
            mem[i, 2] = t


# the compiled seen_through and newest_per_cell; False: their numpy references (tests/test_agent_kernels.py)
COMPILED = True
# the navigator's monitor memory in one pass (remember_arcs); False: seen_through, arc_points, then remember
FUSED = True


def remember_arcs(memory: np.ndarray, sonar: geometry.Sonar, odom_pose, ranges, fresh, keep, behind, t: float,
                  cell: float, margin: float, edge_range: float, memory_time: float, memory_radius: float,
                  most: int) -> np.ndarray:
    """The collision monitor's memory (rows x, y in the odometry frame, time) after one step's
    readings, in one compiled pass: the points the ``fresh`` readings see through erased
    (:func:`seen_through`), the arcs of the ``keep`` readings and their layers ``behind`` added at
    ``odom_pose`` (:func:`arc_points`), one point per cell of ``cell`` (:func:`newest_per_cell`;
    0: every point), those older than ``memory_time`` or further than ``memory_radius`` forgotten,
    the newest ``most`` kept — what ``CollisionMonitor.remember`` of those arcs after the erasure
    gives, with numpy's operation order: the same values to the bit (tests/test_agent_kernels.py)."""
    x, y, th = (float(v) for v in odom_pose)
    layers = _layers(tuple(behind)) if len(behind) else _NO_LAYERS
    return _remember_arcs(np.ascontiguousarray(memory, dtype=float), x, y, math.cos(th), math.sin(th), sonar.x,
                          sonar.y, sonar.bearing, sonar.half_angle, sonar.max_range,
                          _offsets(float(sonar.half_angle), len(sonar.ray_x) // sonar.n), layers,
                          np.asarray(ranges, float), np.asarray(fresh, np.bool_), np.asarray(keep, np.bool_),
                          float(margin), float(edge_range), float(t), float(cell), float(memory_time),
                          float(memory_radius), int(most))


_NO_LAYERS = np.zeros(0)


@functools.cache
def _layers(behind: tuple[float, ...]) -> np.ndarray:
    """0 and the depths ``behind``, once per setting (:func:`remember_arcs`' ``layers``)."""
    return np.array([0.0, *behind])


@numba.njit(cache=True)
def _remember_arcs(memory, x, y, c, s, sx, sy, bearing, half, max_range, off, layers, ranges, fresh, keep, margin,
                   edge_range, t, cell, memory_time, memory_radius, most):
    """:func:`remember_arcs`, compiled; ``layers``: 0 and the depths behind (empty: the arc alone)."""
    n0 = memory.shape[0]
    if n0:                                       # erase what the fresh readings see through
        pts = np.empty((n0, 2))
        for i in range(n0):
            dx, dy = memory[i, 0] - x, memory[i, 1] - y
            pts[i, 0] = c * dx + s * dy
            pts[i, 1] = -s * dx + c * dy
        seen = np.zeros(n0, np.bool_)
        seen_through_into(pts, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range, seen)
        memory = memory[~seen]
        n0 = memory.shape[0]
    n, k = ranges.shape[0], off.shape[0]
    n_sel = 0
    for j in range(n):
        if keep[j] and ranges[j] < max_range:
            n_sel += 1
    n_layers = max(1, layers.shape[0])
    m = n0 + n_layers * n_sel * k
    mem = np.empty((m, 3))
    mem[:n0] = memory
    row = n0
    for lay in range(n_layers):                  # the arcs (arc_points' order: layer, sensor, offset)
        for j in range(n):
            if not (keep[j] and ranges[j] < max_range):
                continue
            r = ranges[j] + layers[lay] if layers.shape[0] else ranges[j]
            for i in range(k):
                a = bearing[j] + off[i]
                px, py = sx[j] + r * math.cos(a), sy[j] + r * math.sin(a)
                mem[row, 0] = x + c * px - s * py
                mem[row, 1] = y + s * px + c * py
                mem[row, 2] = t
                row += 1
    if cell > 0.0 and m > n0:
        mem = mem[_newest_per_cell(np.ascontiguousarray(mem[:, :2]), cell)]
    live = np.empty(mem.shape[0], np.bool_)
    for i in range(mem.shape[0]):
        live[i] = (t - mem[i, 2] <= memory_time) and (math.hypot(mem[i, 0] - x, mem[i, 1] - y) <= memory_radius)
    kept = mem[live]
    return kept[max(0, kept.shape[0] - most):].copy()


def seen_through_numpy(sonar: geometry.Sonar, points: np.ndarray, ranges, fresh, margin: float,
                       edge_range: float) -> np.ndarray:
    """:func:`seen_through` in numpy: its reference."""
    pts = np.asarray(points, float).reshape(-1, 2)
    out = np.zeros(len(pts), bool)
    if not len(pts):
        return out
    ranges = np.asarray(ranges, float)
    for j in np.flatnonzero(np.asarray(fresh, bool)):
        dx, dy = pts[:, 0] - sonar.x[j], pts[:, 1] - sonar.y[j]
        rho = np.hypot(dx, dy)
        off = np.abs(np.remainder(np.arctan2(dy, dx) - sonar.bearing[j] + math.pi, 2.0 * math.pi) - math.pi)
        free = np.minimum(ranges[j], reach(sonar, np.minimum(off, sonar.half_angle), edge_range)) - margin
        out |= (off <= sonar.half_angle) & (rho < free)
    return out


@numba.njit(cache=True, inline="always")
def _chair_xy(mx, my, ox, oy, c, s):
    """A point (mx, my) of the odometry frame in the chair's frame, the chair at (ox, oy) heading
    (c, s) = (cos, sin): R(-theta) (p - o), as ``CollisionMonitor._chair_points`` computes it."""
    dx, dy = mx - ox, my - oy
    return c * dx + s * dy, -s * dx + c * dy


@numba.njit(cache=True)
def _to_chair(mem, ox, oy, c, s):
    """:func:`_chair_xy` of every point (M, >= 2)."""
    out = np.empty((mem.shape[0], 2))
    for i in range(mem.shape[0]):
        out[i, 0], out[i, 1] = _chair_xy(mem[i, 0], mem[i, 1], ox, oy, c, s)
    return out


def to_chair(mem: np.ndarray, odom_pose) -> np.ndarray:
    """The memory's points (kept in the odometry frame) in the current chair frame (M, 2): bit for bit
    ``CollisionMonitor._chair_points``'s numpy (tests/test_agent_kernels.py)."""
    ox, oy, th = (float(v) for v in odom_pose)
    return _to_chair(np.ascontiguousarray(mem, dtype=float), ox, oy, math.cos(th), math.sin(th))


@numba.njit(cache=True)
def _odometry_to_world(mem, ox, oy, c1, s1, x, y, c2, s2):
    """Points (M, >= 2) kept in the odometry frame, in the world frame with the chair at the estimate:
    p_chair = R(-theta_odom) (p - odom_xy), p_world = estimate_xy + R(theta_est) p_chair (the same
    products and sums, in the same order, as the two numpy steps)."""
    out = np.empty((mem.shape[0], 2))
    for i in range(mem.shape[0]):
        px, py = _chair_xy(mem[i, 0], mem[i, 1], ox, oy, c1, s1)
        out[i, 0] = x + c2 * px - s2 * py
        out[i, 1] = y + s2 * px + c2 * py
    return out


def odometry_to_world(mem: np.ndarray, odom_pose, estimate) -> np.ndarray:
    """:func:`_odometry_to_world` of a memory of echoes (the collision monitor's, kept in the odometry
    frame), bit for bit the chair-frame step then the estimate's (tests/test_agent_kernels.py).
    An empty memory (most steps of most runs) is the kernel's empty result without its call."""
    if not len(mem):
        return np.empty((0, 2))
    ox, oy, t1 = (float(v) for v in odom_pose)
    x, y, t2 = (float(v) for v in estimate)
    return _odometry_to_world(np.ascontiguousarray(mem, dtype=float), ox, oy, math.cos(t1), math.sin(t1), x, y,
                              math.cos(t2), math.sin(t2))
