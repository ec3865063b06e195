"""The monitor's memory of free space: where the sonar has looked (an addition to the paper,
docs/paper-notes.md; ``agent.safety.free_time``, an option, off).

The collision monitor's echo memory (wcnav.agent.safety) says where something was seen; it says
nothing of where nothing was looked for. A turn on the spot swings the footprint's corners out of
its own outline — the front corners 0.75 m ahead of the axle beside the sensors, outside every
cone, and the rear corners 0.12 m out past the chair's sides — and a corner that swings into an
obstacle no cone ever saw passes every echo test (clutter-unknown 9172: the rear-left corner,
pivoting right, into an unknown box that no reading had seen through).

This memory keeps, per ``CELL`` of the odometry frame, the last time a cell was known free:

- seen through by a fresh reading — the sonar model's one rule (wcnav.agent.echoes.seen_through):
  in the reading's cone, nearer than min(reading, R(theta)) - ``carve_margin``, at the cell's centre;
- or covered by the chair's own footprint (its centre inside the footprint at the odometry pose);
- and, at the first step, the disc the footprint's corners sweep turning on the spot where it
  stands (the one assumption: the chair starts where it can turn; without it, it cannot turn at
  all before it has driven — rooms 10133, 10143 settled at the start).

Cells farther than ``FAR`` from a sensor are not marked (a turn or a backing up reaches about 1 m;
the cone's cells to 4 m cost ~6 ms a step).

A turn on the spot or a backing up (u < ``PIVOT_SPEED``) is then a hit at the first sample of
its sweep where a point of the footprint's outline (``OUTLINE`` apart) outside the footprint at
the start lies in a cell not known free within ``free_time`` seconds
(wcnav.agent.safety.CollisionMonitor): "turn only where it has looked" — and back up only where
the chair has been (9172 again: backing up after its pivot had turned the way it came away from
its heading). Forward commands are not tested (the front corners' next centimetres are beside
the sensors, in no cone), except, with ``arc_radius`` > 0 (an option, off), a forward arc tighter
than that radius: its outline points outside the strip straight ahead of the footprint at the start
(x >= x0, y0 <= y <= y1) — the inner front side sliding sideways, the outer rear corner swinging
out — must lie in cells known free (within ``free_time`` if set, else ever): a straight move never
leaves the strip, so starts are as before (clutter-unknown 11001, 11246, 294: tight forward arcs
into boxes no cone had seen). The grid is ``SIZE`` cells square and moves with the chair (re-centred
when the chair comes within a quarter of it of an edge); a cell off the grid is not known free.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wcnav import geometry
from wcnav.agent.echoes import sees_through

CELL = 0.05          # m, a cell of the grid
SIZE = 256           # cells a side (12.8 m)
OUTLINE = 0.05       # m between the footprint outline's points that a sweep tests
FAR = 2.5            # m: cells farther from a sensor are not marked (a turn or a backing up reaches ~1 m)
PIVOT_SPEED = 0.05   # m/s: a command slower than this (a turn on the spot, backing up) is tested against the memory


def outline(rect, spacing: float = OUTLINE) -> np.ndarray:
    """Points (N, 2) along the outline of the footprint ``rect`` (x0, x1, y0, y1), at most
    ``spacing`` apart, corners included."""
    x0, x1, y0, y1 = rect
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    pts = []
    for (ax, ay), (bx, by) in zip(corners[:-1], corners[1:]):
        n = max(1, math.ceil(math.hypot(bx - ax, by - ay) / spacing))
        f = np.arange(n) / n
        pts.append(np.column_stack([ax + f * (bx - ax), ay + f * (by - ay)]))
    return np.concatenate(pts)


@numba.njit(cache=True)
def _mark(grid, ox, oy, cell, x, y, th, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range,
          rect, far, t):
    """Set to ``t`` the cells whose centre a fresh reading sees through (echoes.sees_through, the
    one rule) nearer than ``far`` or the footprint ``rect`` covers, the chair at (x, y, th)."""
    c, s = math.cos(th), math.sin(th)
    n = grid.shape[0]
    x0, x1, y0, y1 = rect
    for j in range(sx.shape[0] + 1):
        if j < sx.shape[0]:
            if not fresh[j]:
                continue
            reach = min(ranges[j], max_range, far) - margin
            if reach <= 0.0:
                continue
            wx, wy = x + c * sx[j] - s * sy[j], y + s * sx[j] + c * sy[j]
            cb, sb = math.cos(bearing[j]), math.sin(bearing[j])
            ax0 = ax1 = wx                              # the cone's bounding box: the sensor, the arc
            ay0 = ay1 = wy
            for q in range(9):
                a = th + bearing[j] + half * (q / 4.0 - 1.0)
                ax0, ax1 = min(ax0, wx + reach * math.cos(a)), max(ax1, wx + reach * math.cos(a))
                ay0, ay1 = min(ay0, wy + reach * math.sin(a)), max(ay1, wy + reach * math.sin(a))
            ax0, ax1, ay0, ay1 = ax0 - cell, ax1 + cell, ay0 - cell, ay1 + cell   # the arc between samples
        else:                                          # the footprint itself
            reach = math.hypot(max(-x0, x1), max(-y0, y1))
            wx, wy = x, y
            cb, sb = 1.0, 0.0
            ax0, ax1, ay0, ay1 = wx - reach, wx + reach, wy - reach, wy + reach
        i0 = max(0, int(math.floor(ax0 / cell)) - ox)
        i1 = min(n - 1, int(math.floor(ax1 / cell)) - ox)
        k0 = max(0, int(math.floor(ay0 / cell)) - oy)
        k1 = min(n - 1, int(math.floor(ay1 / cell)) - oy)
        for i in range(i0, i1 + 1):
            px = (ox + i + 0.5) * cell
            for k in range(k0, k1 + 1):
                py = (oy + k + 0.5) * cell
                dx, dy = px - x, py - y
                lx, ly = c * dx + s * dy, -s * dx + c * dy       # the cell's centre in the chair frame
                if j == sx.shape[0]:
                    if x0 <= lx <= x1 and y0 <= ly <= y1:
                        grid[i, k] = t
                    continue
                if sees_through(lx - sx[j], ly - sy[j], cb, sb, bearing[j], min(ranges[j], far), half, max_range,
                                edge_range, margin, -1.0):
                    grid[i, k] = t


@numba.njit(cache=True)
def _first_unseen(grid, ox, oy, cell, x, y, th, rel, pts, rect, since):
    """The first sample k of the sweep (relative poses ``rel``) at which an outline point ``pts``
    outside ``rect`` (start chair frame: the footprint, or the strip ahead of it) lies in a cell
    never known free or known free before ``since`` only (or off the grid); -1 when none."""
    n = grid.shape[0]
    x0, x1, y0, y1 = rect
    for k in range(1, rel.shape[0]):
        ck, sk = math.cos(rel[k, 2]), math.sin(rel[k, 2])
        for q in range(pts.shape[0]):
            lx = rel[k, 0] + ck * pts[q, 0] - sk * pts[q, 1]      # start chair frame
            ly = rel[k, 1] + sk * pts[q, 0] + ck * pts[q, 1]
            if x0 <= lx <= x1 and y0 <= ly <= y1:
                continue                                          # inside the footprint at the start
            wx = x + math.cos(th) * lx - math.sin(th) * ly
            wy = y + math.sin(th) * lx + math.cos(th) * ly
            i = int(math.floor(wx / cell)) - ox
            j = int(math.floor(wy / cell)) - oy
            if i < 0 or j < 0 or i >= n or j >= n or grid[i, j] < since or grid[i, j] == -math.inf:
                return k
    return -1


def _disc(origin, cell: float, n: int, x: float, y: float, radius: float) -> np.ndarray:
    """The cells (n x n booleans) whose centre lies within ``radius`` of (x, y)."""
    c = (np.arange(n) + 0.5) * cell
    cx, cy = origin[0] * cell + c, origin[1] * cell + c
    return np.hypot(cx[:, None] - x, cy[None, :] - y) <= radius


class FreeSpace:
    """Last time each cell of the odometry frame was known free (module docstring)."""

    def __init__(self, rect, free_time: float, size: int = SIZE, cell: float = CELL):
        self.rect = tuple(float(v) for v in rect)
        self.free_time = float(free_time)
        self.cell = float(cell)
        self.grid = np.full((size, size), -math.inf)
        self.origin = (-size // 2, -size // 2)       # cell index of grid[0, 0]
        self.now = 0.0
        self.points = outline(self.rect)
        x0, x1, y0, y1 = self.rect
        self.start_radius = max(math.hypot(px, py) for px in (x0, x1) for py in (y0, y1))
        self.started = False

    def _recentre(self, x: float, y: float) -> None:
        """Move the grid so that the chair is at its centre when it is within a quarter of an edge."""
        n = self.grid.shape[0]
        i, j = int(math.floor(x / self.cell)) - self.origin[0], int(math.floor(y / self.cell)) - self.origin[1]
        if n // 4 <= i < n - n // 4 and n // 4 <= j < n - n // 4:
            return
        di, dj = i - n // 2, j - n // 2
        new = np.full_like(self.grid, -math.inf)
        a0, a1 = max(0, di), min(n, n + di)
        b0, b1 = max(0, dj), min(n, n + dj)
        if a0 < a1 and b0 < b1:
            new[a0 - di:a1 - di, b0 - dj:b1 - dj] = self.grid[a0:a1, b0:b1]
        self.grid = new
        self.origin = (self.origin[0] + di, self.origin[1] + dj)

    def mark(self, sonar: geometry.Sonar, odom_pose, ranges, fresh, margin: float, edge_range: float,
             t: float) -> None:
        """This step: what the ``fresh`` readings see through, and the footprint, are free at ``t``."""
        x, y, th = (float(v) for v in odom_pose)
        self._recentre(x, y)
        self.now = float(t)
        if not self.started:                         # the start: the chair may turn where it stands
            self.started = True
            self.grid[_disc(self.origin, self.cell, self.grid.shape[0], x, y, self.start_radius)] = self.now
        _mark(self.grid, self.origin[0], self.origin[1], self.cell, x, y, th,
              sonar.x, sonar.y, sonar.bearing, float(sonar.half_angle), float(sonar.max_range),
              np.asarray(ranges, float), np.asarray(fresh, bool), float(margin), float(edge_range),
              self.rect, FAR, self.now)

    def first_unseen(self, odom_pose, rel: np.ndarray, strip: bool = False) -> int:
        """:func:`_first_unseen` for the sweep ``rel`` from ``odom_pose``, known free within ``free_time``
        (inf: ever); ``strip``: outline points straight ahead of the footprint are not tested (a forward arc)."""
        x, y, th = (float(v) for v in odom_pose)
        x0, x1, y0, y1 = self.rect
        rect = (x0, math.inf, y0, y1) if strip else self.rect
        return int(_first_unseen(self.grid, self.origin[0], self.origin[1], self.cell, x, y, th,
                                 np.ascontiguousarray(rel, dtype=float), self.points, rect,
                                 self.now - self.free_time))
