"""Passing known doors: an addition to the paper (docs/paper-notes.md).

The paper's DVZ treats a door frame like any obstacle: its zone, 1.1 m wide at the axle at rest,
is deformed by both jambs of a 0.9 m door at once, and the chair slows, stops or turns away in
front of the opening it should pass. Interior doors are 0.76-0.91 m wide, the chair 0.66 m.

What the navigator knows of a door is the known map. :func:`find_doors` finds the openings on
the chair's way: along the polyline of its goals (the route), every 5 cm, the free width across
the way (two rays of the known map, left and right); where it is below ``max_width`` the way
crosses an opening, whose plane is found where that width is least, over directions within 60°
of the way's (so a door crossed obliquely is still measured square). A door is its centre, its
direction (the normal of its plane, along the way) and its width.

Near a door (from ``approach`` before its plane to ``exit`` after it, within ``approach`` of its
centre line) the navigator passes it (wcnav.agent.navigator):

- it steers for a point ``lookahead`` ahead on the door's centre line instead of its current goal
  (:func:`pursue`: yaw rate ``turn_gain`` × the bearing of that point, forward speed ``speed`` ×
  cos² of it, none beyond 0.5 rad: it turns on the spot to line up first);
- when its front is ``gate`` before the plane and it is not lined up (:func:`lined_up`): if its
  lateral offset alone fits in ``aligned`` of the slack (only its heading is off, the pursuit still
  turning towards the centre line), it turns on the spot to the door's direction (``align``,
  :func:`turn_to`) until it is lined up — the heading is what the pursuit
  leaves off, and backing up to try the same pursuit again leaves it off again; else it backs up
  straight, at ``reverse_speed``, turning to the door's direction, to the approach and tries
  again;
- the DVZ's zone is cut to the opening: obstacle points farther from the centre line than the
  opening's half-width minus ``margin`` do not deform it (the jambs and the wall; an unknown
  obstacle *in* the opening still does), and the blocked test ignores readings the known map
  explains;
- the collision monitor keeps ``margin`` (not its own, wider margin) to the known frame, whose
  edges the sonar may not see at all — and after the door (``leave``), until a turn on the spot
  either way is free by its own margins: a door beside a wall leaves the chair nearer to the wall
  than those allow any escape.

The goals of the route inside a door's region are replaced by two: the start of the approach and
the end of the exit, on the centre line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wcnav import geometry


@dataclass(frozen=True)
class Door:
    centre: tuple[float, float]
    direction: float                 # rad, the way through (the normal of the door's plane)
    width: float                     # m, free width of the opening

    def frame(self, x: float, y: float) -> tuple[float, float]:
        """(s, lateral) of a world point: along the way from the door's plane, and across it."""
        dx, dy = x - self.centre[0], y - self.centre[1]
        c, s = math.cos(self.direction), math.sin(self.direction)
        return c * dx + s * dy, -s * dx + c * dy

    def point(self, s: float, lateral: float = 0.0) -> tuple[float, float]:
        c, sn = math.cos(self.direction), math.sin(self.direction)
        return (self.centre[0] + c * s - sn * lateral, self.centre[1] + sn * s + c * lateral)


def widths(known: geometry.Map, points: np.ndarray, headings: np.ndarray,
           reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Free distance to the left and to the right (capped at ``reach``) of each point, across its heading."""
    poses = np.column_stack([points, headings])
    r = known.cast(poses, np.zeros(2), np.zeros(2), np.array([math.pi / 2, -math.pi / 2]), reach)
    return r[:, 0], r[:, 1]


def find_doors(known: geometry.Map, path, max_width: float, min_width: float = 0.0,
               step: float = 0.05) -> list[tuple[int, Door]]:
    """The openings between ``min_width`` (what the chair fits through) and ``max_width`` that the
    polyline ``path`` ((x, y) points) crosses, each with the index of the path segment it is on
    (module docstring). Where the path runs through an obstacle (a straight leg the reactive layers
    must get round) there is no door."""
    path = np.asarray(path, float).reshape(-1, 2)
    pts, heads, seg = [], [], []
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        n = max(1, int(math.ceil(math.dist(a, b) / step)))
        f = np.arange(n) / n
        pts.append(a + f[:, None] * (b - a))
        heads.append(np.full(n, math.atan2(b[1] - a[1], b[0] - a[0])))
        seg.append(np.full(n, k))
    if not pts or not (len(known.rects) or len(known.circles)):
        return []
    p, h, sg = np.concatenate(pts), np.concatenate(heads), np.concatenate(seg)
    left, right = widths(known, p, h, max_width)
    narrow = ((left + right < max_width) & (left + right >= min_width) & (left > 0.0) & (right > 0.0)
              & (known.points_distance(p) > 0.0))
    doors: list[tuple[int, Door]] = []
    k = 0
    while k < len(p):
        if not narrow[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(p) and narrow[j + 1]:
            j += 1
        i = k + int(np.argmin((left + right)[k:j + 1]))
        c = p[i] + (left[i] - right[i]) / 2 * np.array([-math.sin(h[i]), math.cos(h[i])])
        door = _square(known, c, h[i], max_width, min_width)
        if door is not None:
            doors.append((int(sg[i]), door))
        k = j + 1
    return doors


def _square(known: geometry.Map, c, heading: float, max_width: float, min_width: float) -> Door | None:
    """The door at ``c``: the direction within 60 deg of ``heading`` whose cross-section is narrowest."""
    turns = np.radians(np.arange(-60, 61, 5))
    for _ in range(2):                                  # centre, then re-centre on the square section
        left, right = widths(known, np.tile(c, (len(turns), 1)), heading + turns, max_width)
        ok = (left > 0.0) & (right > 0.0)
        if not ok.any():
            return None
        i = int(np.argmin(np.where(ok, left + right, np.inf)))
        if not min_width <= left[i] + right[i] < max_width:
            return None
        h = heading + turns[i]
        c = np.asarray(c) + (left[i] - right[i]) / 2 * np.array([-math.sin(h), math.cos(h)])
    return Door((float(c[0]), float(c[1])), float(h), float(left[i] + right[i]))


def pursue(pose, point, speed: float, gain: float, max_turn: float, track: float) -> tuple[float, float]:
    """Rim speeds (V_L, V_R) that steer ``pose`` for ``point`` (module docstring)."""
    x, y, th = (float(v) for v in pose)
    e = math.remainder(math.atan2(point[1] - y, point[0] - x) - th, 2.0 * math.pi)
    r = max(-max_turn, min(max_turn, gain * e))
    u = speed * math.cos(e) ** 2 if abs(e) < 0.5 else 0.0
    return u - r * track / 2.0, u + r * track / 2.0


def lined_up(width: float, chair_width: float, margin: float, lateral: float, heading: float,
             front: float, usable: float = 0.7) -> bool:
    """Will the chair's front corners pass the opening? Its slack on each side, (width - chair
    width) / 2 - margin, must hold the lateral offset plus the front corners' swing
    (``front`` × |sin heading|), with 1 - ``usable`` of it (30 %) to spare for what the pursuit
    does on the way."""
    slack = 0.5 * (width - chair_width) - margin
    return abs(lateral) + front * abs(math.sin(heading)) <= usable * slack


def turn_to(heading: float, gain: float, least: float, most: float, track: float) -> tuple[float, float]:
    """Rim speeds (V_L, V_R) of a turn on the spot that brings ``heading`` (rad, from the door's
    direction) to 0: yaw rate ``gain`` × -heading, at least ``least`` (a slow turn a real chair's
    casters and motors would not carry out) and at most ``most`` rad/s."""
    r = -math.copysign(min(most, max(least, gain * abs(heading))), heading)
    return -r * track / 2.0, r * track / 2.0
