"""What the route remembers having seen (an addition to the paper, docs/paper-notes.md).

The collision monitor's memory of echoes (wcnav.agent.safety) is short — ``safety.memory_time``
seconds within ``safety.memory_radius`` metres, in the odometry frame — which is right for not
hitting things, and wrong for choosing a way: a re-plan around what the chair saw on one side of
an obstacle the map does not know sends it the other way, and when it has gone there, the first
side is forgotten and the next re-plan sends it back (clutter-unknown seed 2033 went round this
loop until the time limit). The route therefore keeps its own memory, in the map frame (placed
with the estimate), for ``agent.replan_memory`` seconds: the unexplained echoes (on their cones'
axes) of the readings nearer than ``replan_reach``, one point per ``replan_cell``,
each forgotten as soon as a fresh reading sees through it (the free cone up to a reading,
``echoes.seen_through``, the monitor's one rule), so an obstacle that has moved away, or an echo that was never there,
does not close a way for long.
"""
from __future__ import annotations

import math

import numpy as np

from wcnav import geometry
from wcnav.agent import echoes


class Sightings:
    """Points (map frame) where the chair has seen what the map does not know, with the time."""

    def __init__(self, lifetime: float, cell: float, reach: float, most: int = 4000) -> None:
        self.lifetime, self.cell, self.reach, self.most = float(lifetime), float(cell), float(reach), int(most)
        self.points = np.zeros((0, 3))           # x, y, time last seen

    def reset(self) -> None:
        self.points = np.zeros((0, 3))

    @property
    def xy(self) -> np.ndarray:
        return self.points[:, :2]

    def update(self, sonar: geometry.Sonar, pose, ranges, seen, fresh, t: float,
               carve_margin: float, carve_edge_range: float) -> None:
        """Forget the points a ``fresh`` reading sees through and the old ones; then add the axis
        points of the readings ``seen`` (the unexplained fresh echoes) nearer than ``reach``, one
        point per cell (the newest), all placed with ``pose`` (the estimate). Not the arcs: an
        arc is as wide as the cone (1.5 m at 2 m for a 22.5-degree half-angle), and remembered for
        a minute, the arcs of one obstacle seen from a few places close the gaps beside it."""
        x, y, th = (float(v) for v in pose)
        c, s = math.cos(th), math.sin(th)
        mem = self.points[t - self.points[:, 2] <= self.lifetime]
        if len(mem):
            dx, dy = mem[:, 0] - x, mem[:, 1] - y
            local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
            mem = mem[~echoes.seen_through(sonar, local, ranges, fresh, carve_margin, carve_edge_range)]
        r = np.asarray(ranges, float)
        keep = np.asarray(seen, bool) & (r <= self.reach) & (r < sonar.max_range)
        arc = echoes.axis_points(sonar, r, keep)
        if len(arc):
            new = np.column_stack([x + c * arc[:, 0] - s * arc[:, 1], y + s * arc[:, 0] + c * arc[:, 1],
                                   np.full(len(arc), float(t))])
            mem = np.concatenate([mem, new])
            mem = echoes.newest_per_cell(mem, self.cell)                   # the newest of each cell
        self.points = mem[-self.most:]
