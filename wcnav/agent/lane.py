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
"""
from __future__ import annotations

import math

import numpy as np

from wcnav import geometry
from wcnav.geometry import kernels

Point = tuple[float, float]
STEP = 0.1                 # m between the samples of a leg at which the passage is measured
MIN_SHIFT = 0.1            # m; a lane nearer the leg than this is not worth two waypoints (a door's jambs)


def offset(known: geometry.Map, a: Point, b: Point, half_width: float, wall_gap: float,
           corridor: float, lead: float) -> float:
    """Lateral shift (m, + to the left of a -> b) of the leg's lane: at each sample of the leg
    between ``lead`` from its ends where the passage across it (left + right room) is narrower
    than ``corridor``, the place whose right side is ``wall_gap`` from the right wall, at most the
    passage's middle; the least shift over those samples. 0 when no sample is in a corridor, or
    the shift would move the chair less than ``MIN_SHIFT`` to the right."""
    length = math.dist(a, b)
    if length <= 2.0 * lead:
        return 0.0
    ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
    s = np.arange(lead, length - lead + 1e-9, STEP)
    poses = np.column_stack([a[0] + ux * s, a[1] + uy * s, np.full(len(s), math.atan2(uy, ux))])
    room = known.cast(poses, np.zeros(2), np.zeros(2), np.array([0.5 * math.pi, -0.5 * math.pi]), corridor)
    left, right = room[:, 0], room[:, 1]
    narrow = left + right < corridor
    if not narrow.any():
        return 0.0
    lateral = np.minimum(-right + half_width + wall_gap, 0.5 * (left - right))[narrow]
    shift = float(lateral.max())
    return shift if shift <= -MIN_SHIFT else 0.0


def keep_right(known: geometry.Map, start: Point, goals: list[Point], half_width: float, wall_gap: float,
               corridor: float, lead: float) -> tuple[list[Point], set[Point]]:
    """The goals with each corridor leg's lane entered and left (module docstring), and the goals
    that end a lane (driving towards one, the chair is in its lane)."""
    out: list[Point] = []
    ends: set[Point] = set()
    a = start
    for b in goals:
        d = offset(known, a, b, half_width, wall_gap, corridor, lead)
        if d < 0.0:
            length = math.dist(a, b)
            ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
            p = (a[0] + ux * lead - uy * d, a[1] + uy * lead + ux * d)
            q = (b[0] - ux * lead - uy * d, b[1] - uy * lead + ux * d)
            if kernels.segment_distance(p[0], p[1], q[0], q[1], known.rect_polygons, known.circles) > half_width:
                out += [p, q]
                ends.add(q)
        out.append(b)
        a = b
    return out, ends
