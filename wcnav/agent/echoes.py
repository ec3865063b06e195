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

import math

import numba
import numpy as np

from wcnav import geometry


def arc_offsets(sonar: geometry.Sonar) -> np.ndarray:
    """The off-axis angles of an arc's samples: the centres of k equal parts of the cone."""
    k = len(sonar.ray_x) // sonar.n
    return sonar.half_angle * (2.0 * np.arange(k) + 1.0 - k) / k


def axis_points(sonar: geometry.Sonar, ranges, keep) -> np.ndarray:
    """The readings that ``keep`` (booleans, one per sensor) selects, as points on their cones'
    axes in the chair frame (N, 2)."""
    r = np.asarray(ranges, float)
    keep = np.asarray(keep, bool)
    return np.column_stack([sonar.x[keep] + r[keep] * np.cos(sonar.bearing[keep]),
                            sonar.y[keep] + r[keep] * np.sin(sonar.bearing[keep])])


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
    (:func:`_seen_through`) unless ``COMPILED`` is off: then :func:`seen_through_numpy`."""
    if not COMPILED:
        return seen_through_numpy(sonar, points, ranges, fresh, margin, edge_range)
    pts = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 2))
    out = np.zeros(len(pts), bool)
    if len(pts):
        _seen_through(pts, sonar.x, sonar.y, sonar.bearing, sonar.half_angle, sonar.max_range,
                      np.asarray(ranges, float), np.asarray(fresh, bool), float(margin), float(edge_range), out)
    return out


@numba.njit(cache=True)
def _seen_through(pts, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range, out):
    """:func:`seen_through_numpy`'s test per point and fresh sensor, compiled (its result can differ
    only where a point lies on a cone's edge or at the erasing range to the last bit: numpy's
    arctan2 and power are not libm's on every CPU). The angle and the edge's range are computed
    only for a point nearer than the reading and ahead of the sensor (a half-angle < 90 deg)."""
    for j in range(sx.shape[0]):
        if not fresh[j]:
            continue
        cb, sb = math.cos(bearing[j]), math.sin(bearing[j])
        for q in range(pts.shape[0]):
            if out[q]:
                continue
            dx, dy = pts[q, 0] - sx[j], pts[q, 1] - sy[j]
            rho = math.hypot(dx, dy)
            if rho >= ranges[j] - margin or dx * cb + dy * sb <= 0.0:
                continue          # not nearer than the reading (so than min(reading, R)), or behind the sensor
            off = abs((math.atan2(dy, dx) - bearing[j] + math.pi) % (2.0 * math.pi) - math.pi)
            free = min(ranges[j], max_range * edge_range ** ((min(off, half) / half) ** 2)) - margin
            if off <= half and rho < free:
                out[q] = True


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


# the compiled seen_through and newest_per_cell; False: their numpy references (tests/test_agent_kernels.py)
COMPILED = True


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
