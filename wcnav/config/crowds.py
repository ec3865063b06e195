"""Scenario families with pedestrians (``[generator] kind``; docs/people.md): each seed draws the
people's lateral places, delays and routes (their speeds, when unset, are the crowd's own draw).

- ``hallway-people``: a 2 m corridor along start -> target; ``people`` persons (default 3), one
  in two walking towards the chair from beyond the target, keeping to one side (0.35-0.63 m off
  the centre line: there is room to pass on the other), the others overtaking it from behind
  it, from 3.5 m behind its start to 3.5 m beyond its target (0.58-0.63 m off the centre line:
  they brush past a chair that keeps to the middle; they walk on past the target, not to a stand
  beside it: docs/people.md, the eleventh round), each after a random delay;
- ``crossing``: a wall across the way with a 1.2 m door half-way; beyond it a 7 m wide hall in
  which ``people`` persons (default 2) walk back and forth across the chair's way, 1-2.5 m past
  the door;
- ``crowd``: an empty 8 m room around start and target with ``people`` persons (default 4; a
  suite's matrix sweeps the density), each walking a loop through three random points of the room.

``behaviour`` (default ``scripted``) is every generated person's.

``SETTINGS``: a family's own defaults of the agent and the episode, set where the scenario (or a
``--set``, a suite's matrix) leaves them unset. ``hallway-people`` waits at the wall: the lane
with pure pursuit, the wait 0.1 m from the wall, the pivot's limit, and the ending's
``wait_near`` (docs/people.md, "Waiting at the wall").
"""
from __future__ import annotations

import math

import numpy as np

RADIUS = 0.25            # m, a generated person's disc
T = 0.15                 # m, wall thickness
BEHIND = 3.5             # m, hallway-people: where overtakers start behind the chair's start, and end
                         # beyond its target (the corridor goes on 0.5 m further each way)


def _frame(start, target):
    length = math.dist(start, target)
    ux, uy = (target[0] - start[0]) / length, (target[1] - start[1]) / length

    def at(s, lateral):
        return [float(start[0] + ux * s - uy * lateral), float(start[1] + uy * s + ux * lateral)]
    return length, at


def _box(at, s0, s1, half):
    """Four walls enclosing s in [s0, s1], lateral in [-half, half] of the start->target frame."""
    return [{"kind": "wall", "start": at(s0, half), "end": at(s1, half), "thickness": T},
            {"kind": "wall", "start": at(s0, -half), "end": at(s1, -half), "thickness": T},
            {"kind": "wall", "start": at(s0, -half), "end": at(s0, half), "thickness": T},
            {"kind": "wall", "start": at(s1, -half), "end": at(s1, half), "thickness": T}]


def _bounds(at, s0, s1, half):
    pts = np.array([at(s0, half), at(s0, -half), at(s1, half), at(s1, -half)])
    return float(pts[:, 0].min()), float(pts[:, 0].max()), float(pts[:, 1].min()), float(pts[:, 1].max())


def _person(start, route, behaviour, delay=0.0, repeat="once", detour=None):
    out = {"start": start, "route": route, "behaviour": behaviour, "delay": round(float(delay), 2),
           "repeat": repeat, "radius": RADIUS}
    return out if detour is None else {**out, "detour": bool(detour)}


def _hallway_people(g: dict, start, target, rng, half_width):
    length, at = _frame(start, target)
    half = 1.0
    n = 3 if g.get("people") is None else int(g["people"])
    behaviour = g.get("behaviour") or "scripted"
    back, ahead = -BEHIND - 0.5, length + BEHIND + 0.5
    obs = _box(at, back, ahead, half)
    lat_max = half - T / 2 - RADIUS - 0.05
    people = []
    for k in range(n):
        side = 1.0 if rng.random() < 0.5 else -1.0
        if k % 2 == 0:          # towards the chair, from beyond the target to behind the start
            lateral = side * float(rng.uniform(0.35, lat_max))
            people.append(_person(at(length + 0.5, lateral), [at(-BEHIND, lateral)], behaviour, rng.uniform(0.0, 12.0),
                                  detour=g.get("detour")))
        else:                   # overtaking: from behind the chair to beyond the target
            lateral = side * float(rng.uniform(0.58, lat_max))
            people.append(_person(at(-BEHIND, lateral), [at(length + BEHIND, lateral)], behaviour,
                                  rng.uniform(0.0, 6.0), detour=g.get("detour")))
    return obs, _bounds(at, back, ahead, half), [], people


def _crossing(g: dict, start, target, rng, half_width):
    length, at = _frame(start, target)
    if length < 4.0:
        raise ValueError(f"crossing: start and target are {length:.1f} m apart (at least 4 m)")
    half, door = 3.5, 1.2
    n = 2 if g.get("people") is None else int(g["people"])
    behaviour = g.get("behaviour") or "scripted"
    s_door = length / 2
    obs = _box(at, -1.0, length + 1.0, half)
    obs += [{"kind": "wall", "start": at(s_door, door / 2), "end": at(s_door, half), "thickness": T},
            {"kind": "wall", "start": at(s_door, -half), "end": at(s_door, -door / 2), "thickness": T}]
    people = []
    far = half - T / 2 - RADIUS - 0.1
    for k in range(n):
        s = s_door + float(rng.uniform(1.0, min(2.5, length - s_door - 0.5)))
        side = 1.0 if k % 2 == 0 else -1.0
        people.append(_person(at(s, side * far), [at(s, -side * far)], behaviour, rng.uniform(0.0, 6.0),
                              repeat="back-and-forth", detour=g.get("detour")))
    return obs, _bounds(at, -1.0, length + 1.0, half), [], people


def _crowd(g: dict, start, target, rng, half_width):
    length, at = _frame(start, target)
    size = 8.0
    s0, s1, half = length / 2 - size / 2, length / 2 + size / 2, size / 2
    n = 4 if g.get("people") is None else int(g["people"])
    behaviour = g.get("behaviour") or "scripted"
    obs = _box(at, s0, s1, half)
    m = T / 2 + RADIUS + 0.2
    people: list[dict] = []
    while len(people) < n:
        pts = [at(float(rng.uniform(s0 + m, s1 - m)), float(rng.uniform(-half + m, half - m))) for _ in range(3)]
        if math.dist(pts[0], start) < 1.6 or math.dist(pts[0], target) < 0.8:
            continue              # not standing on the chair at its start, nor on the target
        if any(math.dist(pts[0], p["start"]) < 2 * RADIUS + 0.2 for p in people):
            continue
        people.append(_person(pts[0], pts[1:], behaviour, 0.0, repeat="loop", detour=g.get("detour")))
    return obs, _bounds(at, s0, s1, half), [], people


FAMILIES = {"hallway-people": _hallway_people, "crossing": _crossing, "crowd": _crowd}
SETTINGS: dict[str, dict] = {
    "hallway-people": {"agent": {"lane": {"enabled": True, "pursuit": 1.0, "wait_gap": 0.1},
                                 "dvz": {"pivot_limit": 1.0}},
                       "episode": {"wait_near": 1.2}}}
