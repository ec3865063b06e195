"""The 2-D map, the ray-cast kernel and clearance.

The map is two arrays: oriented rectangles (walls and boxes) and circles (cylinders). The
kernel casts many poses x many rays in one compiled call — 1000 particles x the sonar rays is
the workload of the particle filter's update (paper eq. 18, y_m^j(x^i)) — and caps every range at
the sensor's maximum. A ray that starts inside an obstacle reads 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numba
import numpy as np

_RECT_COLS = 7   # cx, cy, hx, hy, cos(yaw), sin(yaw), yaw


@numba.njit(cache=True, inline="always")
def _slab(lo, ld, h, tmin, tmax):
    """Clip [tmin, tmax] by the slab |lo + t ld| <= h; empty when tmin > tmax."""
    if ld != 0.0:
        t1 = (-h - lo) / ld
        t2 = (h - lo) / ld
        if t1 > t2:
            t1, t2 = t2, t1
        return max(tmin, t1), min(tmax, t2)
    if lo < -h or lo > h:
        return 1.0, -1.0
    return tmin, tmax


@numba.njit(cache=True, inline="always")
def _receding(lo, ld, h):
    """Outside the slab |lo + t ld| <= h and not moving into it: the ray misses, whatever the
    other slab says (decided without the slab's divisions)."""
    return (lo > h and ld >= 0.0) or (lo < -h and ld <= 0.0)


@numba.njit(cache=True, inline="always")
def _ray_rect_local(lx, ly, ldx, ldy, hx, hy, best):
    """Ray from (lx, ly) along (ldx, ldy) in the rectangle's frame (slab method; the interval
    is the same whichever slab clips first)."""
    if _receding(ly, ldy, hy) or _receding(lx, ldx, hx):
        return best
    tmin, tmax = _slab(ly, ldy, hy, -np.inf, np.inf)
    if tmin > tmax:
        return best
    tmin, tmax = _slab(lx, ldx, hx, tmin, tmax)
    if tmax < tmin or tmax < 0.0:
        return best
    t = tmin if tmin > 0.0 else 0.0          # origin inside: range 0
    return t if t < best else best


@numba.njit(cache=True, inline="always")
def _ray_circle(fx, fy, dx, dy, r, best):
    """Ray from (fx, fy) relative to the circle's centre along the unit (dx, dy)."""
    cc = fx * fx + fy * fy - r * r
    if cc <= 0.0:
        return 0.0
    b = fx * dx + fy * dy
    if b >= 0.0:
        return best
    disc = b * b - cc
    if disc < 0.0:
        return best
    # numerically stable smaller root of t^2 + 2bt + cc = 0
    t = cc / (-b + math.sqrt(disc))
    return t if t < best else best


@numba.njit(cache=True, inline="always")
def _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out):
    """All rays of pose i. Rays are grouped by origin: rays first[g]..first[g+1]-1 start at
    (ox, oy)[first[g]]; per origin, each shape is moved into its own frame once for all its rays."""
    n_rays = ox.shape[0]
    c = math.cos(pth[i])
    s = math.sin(pth[i])
    for j in range(n_rays):
        out[i, j] = max_range
    reach = max_range * (1.0 + 1e-9) + 1e-9     # beyond this from the origin no hit can count
    for g in range(first.shape[0] - 1):
        j0, j1 = first[g], first[g + 1]
        x0 = px[i] + c * ox[j0] - s * oy[j0]
        y0 = py[i] + s * ox[j0] + c * oy[j0]
        for k in range(rects.shape[0]):
            rc, rs = rects[k, 4], rects[k, 5]
            rx = x0 - rects[k, 0]
            ry = y0 - rects[k, 1]
            lx = rc * rx + rs * ry
            ly = -rs * rx + rc * ry
            ex = max(abs(lx) - rects[k, 2], 0.0)       # origin-to-rectangle distance
            ey = max(abs(ly) - rects[k, 3], 0.0)
            if ex * ex + ey * ey > reach * reach:
                continue
            for j in range(j0, j1):
                dx = c * ca[j] - s * sa[j]          # cos(theta + angle), by the addition formula
                dy = s * ca[j] + c * sa[j]
                out[i, j] = _ray_rect_local(lx, ly, rc * dx + rs * dy, -rs * dx + rc * dy,
                                            rects[k, 2], rects[k, 3], out[i, j])
        for k in range(circles.shape[0]):
            fx = x0 - circles[k, 0]
            fy = y0 - circles[k, 1]
            if fx * fx + fy * fy > (circles[k, 2] + reach) ** 2:
                continue
            for j in range(j0, j1):
                dx = c * ca[j] - s * sa[j]
                dy = s * ca[j] + c * sa[j]
                out[i, j] = _ray_circle(fx, fy, dx, dy, circles[k, 2], out[i, j])


@numba.njit(cache=True)
def _trig(ang):
    ca = np.empty(ang.shape[0])
    sa = np.empty(ang.shape[0])
    for j in range(ang.shape[0]):
        ca[j] = math.cos(ang[j])
        sa[j] = math.sin(ang[j])
    return ca, sa


@numba.njit(cache=True)
def _cast(px, py, pth, ox, oy, ang, first, rects, circles, max_range, out):
    ca, sa = _trig(ang)
    for i in range(px.shape[0]):
        _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out)


@numba.njit(cache=True, parallel=True)
def _cast_parallel(px, py, pth, ox, oy, ang, first, rects, circles, max_range, out):
    """:func:`_cast` with the poses split over threads (the same arithmetic per ray)."""
    ca, sa = _trig(ang)
    for i in numba.prange(px.shape[0]):
        _cast_row(i, px, py, pth, ox, oy, ca, sa, first, rects, circles, max_range, out)


# Fewer poses than this are cast on one thread: in the closed loop (one 1000-particle update per
# control step) waking the thread pool costs more than it saves (bench/, issue 8 note).
PARALLEL_MIN_POSES = 4096


@numba.njit(cache=True)
def _reduce_min(rays, group, n_groups, out):
    for i in range(rays.shape[0]):
        for g in range(n_groups):
            out[i, g] = np.inf
        for j in range(rays.shape[1]):
            g = group[j]
            if rays[i, j] < out[i, g]:
                out[i, g] = rays[i, j]


@numba.njit(cache=True)
def _seg_point_dist(ax, ay, bx, by, px, py):
    ex = bx - ax
    ey = by - ay
    l2 = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / l2 if l2 > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    qx = ax + t * ex - px
    qy = ay + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@numba.njit(cache=True)
def _separated(P, Q):
    """Separating-axis test for two convex polygons (vertices CCW)."""
    for poly in (P, Q):
        n = poly.shape[0]
        for i in range(n):
            ex = poly[(i + 1) % n, 0] - poly[i, 0]
            ey = poly[(i + 1) % n, 1] - poly[i, 1]
            nx, ny = ey, -ex
            pmin = np.inf
            pmax = -np.inf
            for k in range(P.shape[0]):
                v = P[k, 0] * nx + P[k, 1] * ny
                pmin = min(pmin, v)
                pmax = max(pmax, v)
            qmin = np.inf
            qmax = -np.inf
            for k in range(Q.shape[0]):
                v = Q[k, 0] * nx + Q[k, 1] * ny
                qmin = min(qmin, v)
                qmax = max(qmax, v)
            if pmax < qmin or qmax < pmin:
                return True
    return False


@numba.njit(cache=True)
def _poly_poly_dist(P, Q):
    if not _separated(P, Q):
        return 0.0
    best = np.inf
    for A, B in ((P, Q), (Q, P)):
        n = A.shape[0]
        for i in range(n):
            for k in range(B.shape[0]):
                d = _seg_point_dist(A[i, 0], A[i, 1], A[(i + 1) % n, 0], A[(i + 1) % n, 1],
                                    B[k, 0], B[k, 1])
                best = min(best, d)
    return best


@numba.njit(cache=True)
def _poly_point_dist(P, px, py):
    """Distance from a point to a convex polygon (0 inside)."""
    n = P.shape[0]
    inside = True
    best = np.inf
    for i in range(n):
        ax, ay = P[i, 0], P[i, 1]
        bx, by = P[(i + 1) % n, 0], P[(i + 1) % n, 1]
        if (bx - ax) * (py - ay) - (by - ay) * (px - ax) < 0.0:
            inside = False
        best = min(best, _seg_point_dist(ax, ay, bx, by, px, py))
    return 0.0 if inside else best


@numba.njit(cache=True)
def _clearance(poly, rect_polys, circles):
    best = np.inf
    for k in range(rect_polys.shape[0]):
        best = min(best, _poly_poly_dist(poly, rect_polys[k]))
    for k in range(circles.shape[0]):
        d = _poly_point_dist(poly, circles[k, 0], circles[k, 1]) - circles[k, 2]
        best = min(best, max(d, 0.0))
    return best


@numba.njit(cache=True)
def _clearance_at(local, x, y, th, rect_polys, circles):
    c = math.cos(th)
    s = math.sin(th)
    poly = np.empty_like(local)
    for k in range(local.shape[0]):
        poly[k, 0] = x + c * local[k, 0] - s * local[k, 1]
        poly[k, 1] = y + s * local[k, 0] + c * local[k, 1]
    return _clearance(poly, rect_polys, circles)


@numba.njit(cache=True)
def _clearances(local, poses, rect_polys, circles, out):
    for i in range(poses.shape[0]):
        out[i] = _clearance_at(local, poses[i, 0], poses[i, 1], poses[i, 2], rect_polys, circles)


@numba.njit(cache=True)
def _points_distance(points, rect_polys, circles, out):
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best = np.inf
        for k in range(rect_polys.shape[0]):
            best = min(best, _poly_point_dist(rect_polys[k], px, py))
        for k in range(circles.shape[0]):
            d = math.sqrt((px - circles[k, 0]) ** 2 + (py - circles[k, 1]) ** 2) - circles[k, 2]
            best = min(best, max(d, 0.0))
        out[i] = best


def origin_groups(ox: np.ndarray, oy: np.ndarray) -> np.ndarray:
    """Start indices of the runs of rays that share an origin, and the end (for the kernel)."""
    new_origin = np.flatnonzero(np.r_[True, (np.diff(ox) != 0) | (np.diff(oy) != 0)])
    return np.r_[new_origin, len(ox)].astype(np.int64)


def rect_vertices(cx: float, cy: float, hx: float, hy: float, yaw: float) -> np.ndarray:
    """Corners of an oriented rectangle, counter-clockwise, shape (4, 2)."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([cx, cy])


def footprint_polygon(footprint: Sequence[float]) -> np.ndarray:
    """Chair-frame footprint rectangle (x_min, x_max, y_min, y_max) as CCW vertices (4, 2)."""
    x0, x1, y0, y1 = footprint
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def transform(poly: np.ndarray, pose: Sequence[float]) -> np.ndarray:
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return poly @ np.array([[c, s], [-s, c]]) + np.array([x, y])


@dataclass(frozen=True)
class Map:
    """Oriented rectangles ``rects`` (N, 8) and circles ``circles`` (K, 3) in the world frame."""
    rects: np.ndarray
    circles: np.ndarray

    @classmethod
    def from_obstacles(cls, obstacles: Iterable, known_only: bool = False) -> "Map":
        rects, circles = [], []
        for ob in obstacles:
            if known_only and not ob.known:
                continue
            if ob.kind == "cylinder":
                circles.append((ob.center[0], ob.center[1], ob.radius))
                continue
            (cx, cy), (hx, hy), yaw = ob.rectangle()
            rects.append((cx, cy, hx, hy, math.cos(yaw), math.sin(yaw), yaw))
        return cls(np.array(rects, dtype=float).reshape(-1, _RECT_COLS),
                   np.array(circles, dtype=float).reshape(-1, 3))

    @property
    def rect_polygons(self) -> np.ndarray:
        """(N, 4, 2) CCW corners of every rectangle."""
        polys = getattr(self, "_polys", None)
        if polys is None:
            polys = np.array([rect_vertices(r[0], r[1], r[2], r[3], r[6]) for r in self.rects],
                             dtype=float).reshape(-1, 4, 2)
            object.__setattr__(self, "_polys", polys)
        return polys

    def cast(self, poses: np.ndarray, ox: np.ndarray, oy: np.ndarray, ang: np.ndarray,
             max_range: float, out: np.ndarray | None = None, first: np.ndarray | None = None) -> np.ndarray:
        """Ranges (P, R) of rays from chair-frame origins (ox, oy) at chair-frame angles ``ang``,
        for each of the P poses (x, y, theta); capped at ``max_range``."""
        poses = np.ascontiguousarray(poses, dtype=float).reshape(-1, 3)
        if out is None:
            out = np.empty((poses.shape[0], len(ox)))
        ox, oy = np.asarray(ox, float), np.asarray(oy, float)
        if first is None:
            first = origin_groups(ox, oy)
        kernel = _cast_parallel if poses.shape[0] >= PARALLEL_MIN_POSES else _cast
        kernel(poses[:, 0].copy(), poses[:, 1].copy(), poses[:, 2].copy(), ox, oy,
              np.asarray(ang, float), first, self.rects, self.circles, float(max_range), out)
        return out

    def clearance(self, poly: np.ndarray, pose: Sequence[float]) -> float:
        """Distance from a chair-frame polygon placed at ``pose`` to the nearest obstacle (0 on contact)."""
        return float(_clearance_at(poly, float(pose[0]), float(pose[1]), float(pose[2]),
                                   self.rect_polygons, self.circles))

    def clearances(self, poly: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """:meth:`clearance` of the polygon at each of the poses (K, 3), in one compiled call."""
        poses = np.ascontiguousarray(poses, dtype=float).reshape(-1, 3)
        out = np.empty(len(poses))
        _clearances(np.ascontiguousarray(poly, dtype=float), poses, self.rect_polygons, self.circles, out)
        return out

    def point_distance(self, x: float, y: float) -> float:
        """Distance from a point to the nearest obstacle (0 inside one)."""
        return float(self.points_distance(np.array([[x, y]], dtype=float))[0])

    def points_distance(self, points: np.ndarray) -> np.ndarray:
        """Distances (N,) from points (N, 2) to the nearest obstacle (0 inside one)."""
        out = np.empty(len(points))
        _points_distance(np.ascontiguousarray(points, dtype=float), self.rect_polygons, self.circles, out)
        return out

    def contains_point(self, x: float, y: float) -> bool:
        return self.point_distance(x, y) <= 0.0

    def bounds(self) -> tuple[float, float, float, float]:
        pts = [self.rect_polygons.reshape(-1, 2)]
        if len(self.circles):
            c = self.circles
            pts.append(np.concatenate([c[:, :2] - c[:, 2:], c[:, :2] + c[:, 2:]]))
        allp = np.concatenate(pts) if pts else np.zeros((0, 2))
        if len(allp) == 0:
            return (0.0, 0.0, 0.0, 0.0)
        return (float(allp[:, 0].min()), float(allp[:, 0].max()),
                float(allp[:, 1].min()), float(allp[:, 1].max()))


class Sonar:
    """An array of ultrasonic sensors, each a cone of rays whose nearest echo is the reading."""

    def __init__(self, layout, max_range: float, cone_half_angle: float, rays_per_cone: int):
        self.names = [s.name for s in layout]
        self.max_range = float(max_range)
        self.x = np.array([s.x for s in layout], float)
        self.y = np.array([s.y for s in layout], float)
        self.bearing = np.array([s.bearing for s in layout], float)
        k = int(rays_per_cone)
        offsets = np.linspace(-cone_half_angle, cone_half_angle, k) if k > 1 else np.zeros(1)
        self.ray_angle = (self.bearing[:, None] + offsets[None, :]).ravel()
        self.ray_x = np.repeat(self.x, k)
        self.ray_y = np.repeat(self.y, k)
        self.group = np.repeat(np.arange(len(layout)), k).astype(np.int64)
        self.first = origin_groups(self.ray_x, self.ray_y)
        self.n = len(layout)
        self._subsets: dict = {}

    @classmethod
    def from_config(cls, sensors) -> "Sonar":
        return cls(sensors.layout, sensors.max_range, sensors.cone_half_angle, sensors.rays_per_cone)

    def read(self, world: Map, poses: np.ndarray, rays_out: np.ndarray | None = None,
             out: np.ndarray | None = None, sensors: np.ndarray | None = None) -> np.ndarray:
        """Noise-free readings (P, S) of every sensor at every pose; with a boolean ``sensors``
        mask, (P, S_used) of those sensors only (their rays alone are cast)."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        ray_x, ray_y, ray_angle, group, first, n = self._subset(sensors)
        if rays_out is not None:
            rays_out = rays_out[:, :len(ray_x)]
        rays = world.cast(poses, ray_x, ray_y, ray_angle, self.max_range, rays_out, first)
        out = np.empty((poses.shape[0], n)) if out is None else out[:, :n]
        _reduce_min(rays, group, n, out)
        return out

    def _subset(self, sensors):
        if sensors is None or np.all(sensors):
            return self.ray_x, self.ray_y, self.ray_angle, self.group, self.first, self.n
        key = tuple(bool(b) for b in sensors)
        cached = self._subsets.get(key)
        if cached is None:
            keep = np.asarray(sensors, bool)[self.group]
            ids = np.flatnonzero(sensors)
            group = np.searchsorted(ids, self.group[keep]).astype(np.int64)
            rx, ry = self.ray_x[keep].copy(), self.ray_y[keep].copy()
            cached = (rx, ry, self.ray_angle[keep].copy(), group, origin_groups(rx, ry), len(ids))
            self._subsets[key] = cached
        return cached
