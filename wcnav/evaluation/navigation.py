"""Navigation-quality metrics of one run: efficiency (SPL), safety (danger time) and ride comfort.

- ``spl`` — success weighted by (normalized inverse) path length, Anderson et al., "On
  Evaluation of Embodied Navigation Agents" (2018), as in Habitat: ``S * l / max(p, l)`` with S
  = 1 if the target was reached, p the chair's path length, l the shortest collision-free path
  length from the true start to the target (:func:`shortest_path`).
- ``danger_time_frac`` — the fraction of control steps whose clearance (footprint to nearest
  obstacle) is below a safety distance: MRPB's safety metric (Wen et al., "MRPB 1.0: A Unified
  Benchmark for the Evaluation of Mobile Robot Local Planning Approaches", ICRA 2021).
- comfort, from the true forward speed v and yaw rate omega sampled at each control step:
  ``mean_abs_accel_mps2`` = mean |dv/dt|, ``rms_jerk_mps3`` = RMS of d2v/dt2 (finite differences
  over the control steps), ``curvature_p95_per_m`` = 95th percentile of |omega / v| over the steps
  with |v| >= a pivot speed (a pivot turn has unbounded curvature and says nothing of the path),
  ``total_turn_deg`` = sum of |wrapped heading change|;
- command smoothness: ``cmd_speed_tv_mps`` and ``cmd_yaw_rate_tv_rps``, the total variation
  sum |u_{k+1} - u_k| of the commanded forward speed r (w_L + w_R) / 2 and yaw rate
  r (w_R - w_L) / L (nominal r and L: what the controller asked for).

The shortest path (docs/metrics.md): the obstacles (known and unknown) are inflated by the
footprint's inscribed radius — the distance from the axle midpoint to the nearest footprint edge,
so that every collision-free pose has its reference point at least that far from every obstacle
and ``l`` never exceeds a path the chair could drive (SPL <= 1). Cells of an occupancy grid are
free when their centre is at least that radius from every obstacle; Dijkstra's algorithm
runs over the 16-neighbourhood (moves (1,0), (1,1), (2,1) and their symmetries, each allowed
when every cell of the rectangle it spans is free; cost = the move's Euclidean length), and the
cell path is then shortened by string pulling (a vertex is dropped while the straight segment
past it stays at least the radius from every obstacle).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wcnav import geometry

TOUCH = 1e-9        # m: a disc touching an obstacle (distance == radius, up to rounding) is free
MOVES = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3)
         if (abs(di), abs(dj)) in ((1, 0), (0, 1), (1, 1), (2, 1), (1, 2))]


def inscribed_radius(footprint) -> float:
    """Largest disc about the chair's reference point inside its footprint (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = footprint
    return float(min(-x0, x1, -y0, y1))


@dataclass
class Grid:
    """An occupancy grid: cell (i, j) has its centre at (x0 + j h, y0 + i h)."""
    x0: float
    y0: float
    h: float
    free: np.ndarray                   # (rows, cols) bool

    def centre(self, ij):
        ij = np.asarray(ij)
        return np.column_stack([self.x0 + ij[..., 1] * self.h, self.y0 + ij[..., 0] * self.h])

    def index(self, p) -> tuple[int, int]:
        return int(round((p[1] - self.y0) / self.h)), int(round((p[0] - self.x0) / self.h))


def occupancy(world: geometry.Map, radius: float, bounds, cell: float) -> Grid:
    """Cells over ``bounds`` (x_min, x_max, y_min, y_max), free at least ``radius`` from every obstacle."""
    x0, x1, y0, y1 = bounds
    cols, rows = int(math.ceil((x1 - x0) / cell)) + 1, int(math.ceil((y1 - y0) / cell)) + 1
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    pts = np.column_stack([x0 + jj.ravel() * cell, y0 + ii.ravel() * cell])
    free = (world.points_distance(pts) >= radius - TOUCH).reshape(rows, cols)
    return Grid(x0, y0, cell, free)


def move_allowed(free: np.ndarray, di: int, dj: int) -> np.ndarray:
    """(rows, cols) bool: the move (di, dj) from each cell stays inside the grid and every cell
    of the rectangle spanned by the two cells is free."""
    rows, cols = free.shape
    ok = np.zeros_like(free)
    i0, i1 = max(0, -di), rows - max(0, di)
    j0, j1 = max(0, -dj), cols - max(0, dj)
    block = np.ones((i1 - i0, j1 - j0), bool)
    for a in range(min(0, di), max(0, di) + 1):
        for b in range(min(0, dj), max(0, dj) + 1):
            block &= free[i0 + a:i1 + a, j0 + b:j1 + b]
    ok[i0:i1, j0:j1] = block
    return ok


def grid_path(grid: Grid, s: tuple[int, int], g: tuple[int, int]):
    """Dijkstra over the 16-neighbourhood: (length in m, cell path (K, 2)) or (inf, None)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    rows, cols = grid.free.shape
    n = rows * cols
    src, dst, w = [], [], []
    flat = np.arange(n).reshape(rows, cols)
    for di, dj in MOVES:
        ok = move_allowed(grid.free, di, dj)
        a = flat[ok]
        src.append(a)
        dst.append(a + di * cols + dj)
        w.append(np.full(len(a), grid.h * math.hypot(di, dj)))
    graph = coo_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)).tocsr()
    si, gi = s[0] * cols + s[1], g[0] * cols + g[1]
    dist, pred = dijkstra(graph, directed=True, indices=si, return_predecessors=True)
    if not np.isfinite(dist[gi]):
        return math.inf, None
    path = [gi]
    while path[-1] != si:
        path.append(int(pred[path[-1]]))
    path = np.array(path[::-1])
    return float(dist[gi]), np.column_stack([path // cols, path % cols])


def segment_clear(world: geometry.Map, a, b, radius: float, step: float) -> bool:
    """The segment a-b stays at least ``radius`` from every obstacle (sampled every ``step``)."""
    n = max(2, int(math.ceil(math.dist(a, b) / step)) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.asarray(a, float)[None, :] * (1.0 - s) + np.asarray(b, float)[None, :] * s
    return bool(np.all(world.points_distance(pts) >= radius - TOUCH))


def string_pull(world: geometry.Map, pts: np.ndarray, radius: float, step: float) -> np.ndarray:
    """Drop polyline vertices while the shortcut past them stays clear."""
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        k = i + 1
        while k + 1 < len(pts) and segment_clear(world, pts[i], pts[k + 1], radius, step):
            k += 1
        out.append(pts[k])
        i = k
    return np.array(out)


def shortest_path(world: geometry.Map, start, goal, radius: float, cell: float = 0.05,
                  bounds=None, margin: float = 1.0):
    """The shortest path of a disc of ``radius`` from ``start`` to ``goal`` (see module):
    (length in m, polyline (K, 2)), or (inf, None) when the grid does not connect them."""
    start, goal = np.asarray(start, float)[:2], np.asarray(goal, float)[:2]
    if bounds is None:
        bx0, bx1, by0, by1 = world.bounds() if len(world.rects) or len(world.circles) else (0, 0, 0, 0)
        bounds = (min(bx0, start[0], goal[0]) - margin, max(bx1, start[0], goal[0]) + margin,
                  min(by0, start[1], goal[1]) - margin, max(by1, start[1], goal[1]) + margin)
    grid = occupancy(world, radius, bounds, cell)
    ends = []
    for p in (start, goal):               # the nearest free cell within two cells
        i, j = grid.index(p)
        best = None
        for di in range(-2, 3):
            for dj in range(-2, 3):
                a, b = i + di, j + dj
                if 0 <= a < grid.free.shape[0] and 0 <= b < grid.free.shape[1] and grid.free[a, b]:
                    d = math.dist(p, grid.centre((a, b))[0])
                    if best is None or d < best[0]:
                        best = (d, (a, b))
        if best is None:
            return math.inf, None
        ends.append(best[1])
    length, cells = grid_path(grid, ends[0], ends[1])
    if cells is None:
        return math.inf, None
    pts = np.vstack([start, grid.centre(cells), goal])
    poly = string_pull(world, pts, radius, cell / 4)
    return float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1))), poly


def spl(success: bool, path_length: float, shortest: float) -> float | None:
    """Success weighted by path length, S l / max(p, l) (None without a shortest path)."""
    if not math.isfinite(shortest):
        return None
    if not success:
        return 0.0
    return float(shortest / max(path_length, shortest)) if max(path_length, shortest) > 0 else 1.0


def danger_time_frac(clearance, safety_distance: float) -> float | None:
    c = np.asarray(clearance, float)
    return float(np.mean(c < safety_distance)) if len(c) else None


def comfort(t, v, omega, theta, pivot_speed: float) -> dict:
    """Acceleration, jerk, curvature and turning of the true motion (see module)."""
    t, v, omega, theta = (np.asarray(a, float) for a in (t, v, omega, theta))
    out = {"mean_abs_accel_mps2": None, "rms_jerk_mps3": None, "curvature_p95_per_m": None,
           "total_turn_deg": float(np.degrees(np.sum(np.abs((np.diff(theta) + np.pi) % (2 * np.pi) - np.pi))))}
    if len(t) >= 2:
        a = np.diff(v) / np.diff(t)
        out["mean_abs_accel_mps2"] = float(np.mean(np.abs(a)))
        if len(t) >= 3:
            jerk = np.diff(a) / np.diff((t[1:] + t[:-1]) / 2)
            out["rms_jerk_mps3"] = float(np.sqrt(np.mean(jerk ** 2)))
    moving = np.abs(v) >= pivot_speed
    if np.any(moving):
        out["curvature_p95_per_m"] = float(np.percentile(np.abs(omega[moving] / v[moving]), 95))
    return out


def command_variation(action, wheel_radius: float, track: float) -> dict:
    """Total variation of the commanded forward speed (m/s) and yaw rate (rad/s)."""
    w = np.asarray(action, float).reshape(-1, 2)
    v = wheel_radius * (w[:, 0] + w[:, 1]) / 2
    om = wheel_radius * (w[:, 1] - w[:, 0]) / track
    return {"cmd_speed_tv_mps": float(np.sum(np.abs(np.diff(v)))),
            "cmd_yaw_rate_tv_rps": float(np.sum(np.abs(np.diff(om))))}
