"""Keeping to the right of a corridor: an addition to the paper (docs/people.md), off by default.

The paper's navigator drives straight for its goal, down the middle of a corridor; in a 2 m
hallway a 0.66 m chair there leaves 0.6 m on either side, too little for a person to pass, and
people walking towards it or overtaking it mill in front of it. A chair driven by a person keeps
to one side. With ``[agent.lane] enabled = true`` each leg of the chair's way (start -> waypoints
-> target) that runs along a corridor — a passage across the leg, measured on the known map from
the leg's line to either side, narrower than ``corridor`` — is moved to its right: the chair
drives a parallel line ``wall_gap`` from the right wall (its right side that far from it, never
past the passage's middle), entered ``lead`` after the leg's start and left ``lead`` before its
end, so that the leg's end (a waypoint, the target) is where it was. A leg stays as it was when
the moved line would pass nearer than the chair's half-width to the known map.

In its lane the chair's zone (the DVZ) ignores what the map explains, as in a door (the
collision monitor guards the walls), and when something the map does not hold intrudes the zone
— a person coming or passing — the chair *yields*: it stands at the side for up to
``yield_time`` so that they can go by on its left, then the paper's avoidance takes over.

With ``give_way`` (on when the lane is) the chair gives way on the corridor's other side when
what the map does not hold is ahead *in its lane*: an oncoming person keeping to the chair's
side does not leave their line for a chair, and the two would stand face to face for the rest of
the episode (the social force model's pedestrians, whose goal lies beyond the chair, do just
that: docs/people.md). Its lane then moves to the leg's mirror image (the chair's left side
``wall_gap`` from the left wall), re-entered ``lead`` ahead of where the chair is.

With ``wait_gap`` > 0 (and ``pursuit``, so that the chair is *on* its lane's line) the chair does
neither yield nor give way: when something the map does not hold intrudes its zone it *draws in*
to its wait line — the line whose side is ``wait_gap`` from the wall on the lane's side, steered
for ``draw_in`` ahead, slowly, the collision monitor keeping a door's margin to the walls —,
stands there lined up with the leg while a fresh reading the map does not explain is nearer than
``wait_reach`` (a person in the way, or passing), and ``wait_clear`` after the last such reading
comes out to its lane again and drives on. A chair in the middle of a 2 m corridor leaves 0.6 m on
either side and nobody gets past it; one standing 0.1 m from the wall leaves 1.09 m, and the
social force model's people pass it (docs/people.md, "waiting at the wall").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wcnav import geometry
from wcnav.geometry import kernels

Point = tuple[float, float]
STEP = 0.1                 # m between the samples of a leg at which the passage is measured
MIN_SHIFT = 0.1            # m; a lane nearer the leg than this is not worth two waypoints (a door's jambs)


def offset(known: geometry.Map, a: Point, b: Point, half_width: float, wall_gap: float,
           corridor: float, lead: float, side: float = -1.0) -> float:
    """Lateral shift (m, + to the left of a -> b) of the leg's lane: at each sample of the leg
    between ``lead`` from its ends where the passage across it (left + right room) is narrower
    than ``corridor``, the place whose right side is ``wall_gap`` from the right wall, at most the
    passage's middle; the least shift over those samples. 0 when no sample is in a corridor, or
    the shift would move the chair less than ``MIN_SHIFT`` to the right. ``side`` = +1: the
    mirror image, the lane on the left (its left side ``wall_gap`` from the left wall)."""
    length = math.dist(a, b)
    if length <= 2.0 * lead:
        return 0.0
    ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
    s = np.arange(lead, length - lead + 1e-9, STEP)
    poses = np.column_stack([a[0] + ux * s, a[1] + uy * s, np.full(len(s), math.atan2(uy, ux))])
    room = known.cast(poses, np.zeros(2), np.zeros(2), np.array([0.5 * math.pi, -0.5 * math.pi]), corridor)
    left, right = (room[:, 1], room[:, 0]) if side > 0.0 else (room[:, 0], room[:, 1])
    narrow = left + right < corridor
    if not narrow.any():
        return 0.0
    lateral = np.minimum(-right + half_width + wall_gap, 0.5 * (left - right))[narrow]
    shift = float(lateral.max())
    return -side * shift if shift <= -MIN_SHIFT else 0.0


@dataclass(frozen=True)
class Leg:
    """A leg a -> b of the chair's way that runs along a corridor, and its lanes: lateral shifts
    (m, + to the left of a -> b) on the right and on the left (0: no lane on that side)."""
    a: Point
    b: Point
    lead: float
    right: float
    left: float

    @property
    def length(self) -> float:
        return math.dist(self.a, self.b)

    def point(self, s: float, shift: float) -> Point:
        """The point ``s`` along the leg, ``shift`` to its left."""
        ux, uy = (self.b[0] - self.a[0]) / self.length, (self.b[1] - self.a[1]) / self.length
        return (self.a[0] + ux * s - uy * shift, self.a[1] + uy * s + ux * shift)

    def frame(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, 2) as (along the leg, to its left)."""
        ux, uy = (self.b[0] - self.a[0]) / self.length, (self.b[1] - self.a[1]) / self.length
        dx, dy = points[:, 0] - self.a[0], points[:, 1] - self.a[1]
        return ux * dx + uy * dy, -uy * dx + ux * dy


def fits(known: geometry.Map, leg: Leg, shift: float, half_width: float) -> bool:
    """Is the lane ``shift`` from the leg, from ``lead`` after its start to ``lead`` before its end,
    farther than the chair's half-width from the known map?"""
    p, q = leg.point(leg.lead, shift), leg.point(leg.length - leg.lead, shift)
    return kernels.segment_distance(p[0], p[1], q[0], q[1], known.rect_polygons, known.circles) > half_width


def wait_shift(known: geometry.Map, leg: Leg, shift: float, half_width: float, wait_gap: float,
               corridor: float) -> float:
    """The wait line of the lane ``shift`` of ``leg`` (module docstring): the shift whose side on
    the lane's side (right for the right lane) is ``wait_gap`` from the wall; the lane itself when
    that would not move the chair towards the wall, or would not fit."""
    side = -1.0 if shift == leg.right else 1.0
    w = offset(known, leg.a, leg.b, half_width, wait_gap, corridor, leg.lead, side=side)
    if w == 0.0 or (w - shift) * side <= 0.0 or not fits(known, leg, w, half_width):
        return shift
    return w


def give_way(leg: Leg, shift: float, s_here: float, points: np.ndarray) -> float | None:
    """The lane to give way on (module docstring): the other side's shift, when the points
    (N, 2: what the map does not hold, ahead of the chair, which is ``s_here`` along the leg) are
    nearer sideways to the chair's lane ``shift`` than to the other by more than ``MIN_SHIFT``;
    else None (no lane there, nothing ahead, or nothing nearer the chair's lane)."""
    other = leg.left if shift == leg.right else leg.right
    if other == 0.0 or not len(points):
        return None
    s, lat = leg.frame(np.asarray(points, float))
    lat = lat[s > s_here]
    if not len(lat):
        return None
    here, there = float(np.min(np.abs(lat - shift))), float(np.min(np.abs(lat - other)))
    return other if there > here + MIN_SHIFT else None


def lanes(known: geometry.Map, start: Point, goals: list[Point], half_width: float, wall_gap: float,
          corridor: float, lead: float) -> tuple[list[Point], dict[Point, tuple[Leg, float]]]:
    """The goals with each corridor leg's right lane entered and left (module docstring), and the
    goals that end a lane (driving towards one, the chair is in its lane) with their leg and
    lane's shift."""
    out: list[Point] = []
    ends: dict[Point, tuple[Leg, float]] = {}
    a = start
    for b in goals:
        d = offset(known, a, b, half_width, wall_gap, corridor, lead)
        if d < 0.0:
            left = offset(known, a, b, half_width, wall_gap, corridor, lead, side=1.0)
            leg = Leg(a, b, lead, d, 0.0)
            if fits(known, leg, d, half_width):
                leg = Leg(a, b, lead, d, left if left > 0.0 and fits(known, leg, left, half_width) else 0.0)
                p, q = leg.point(lead, d), leg.point(leg.length - lead, d)
                out += [p, q]
                ends[q] = (leg, d)
        out.append(b)
        a = b
    return out, ends


def keep_right(known: geometry.Map, start: Point, goals: list[Point], half_width: float, wall_gap: float,
               corridor: float, lead: float) -> tuple[list[Point], set[Point]]:
    """:func:`lanes`: the goals, and the goals that end a lane."""
    out, ends = lanes(known, start, goals, half_width, wall_gap, corridor, lead)
    return out, set(ends)
