"""Random scenario families: a ``[generator]`` section and a seed give a different obstacle field
per seed, always solvable: start and target are kept clear and connected for the chair.

- ``clutter``: a walled room of ``room`` metres with ``obstacles`` boxes and cylinders of sizes in
  ``size_range``, none within ``keep_clear`` of the start or the target;
- ``doorways``: a 2.4 m corridor from the start to the target crossed by ``doors`` walls, each with
  one opening of ``door_width`` at a random place (the hardest case for a wheelchair). A reactive
  method cannot *find* a door off its straight line (the chair circles in front of the wall), so
  the family also gives a route: a waypoint 1 m before each door's centre and one 1.5 m after it
  (the chair's rear must be through before it turns). Each opening has a frame: two thin
  (``door_frame`` deep), square-edged, smooth jambs proud of the wall — what a sonar at grazing
  incidence misses — and ``door_width`` is the clear width between them.
  What it tests is passing the door.

``unknown_fraction`` of the generated obstacles (not the room's or corridor's walls) are left out
of the agent's map (``known = false``: people, moved furniture), chosen by a stream of their own so
that the layout of a seed does not depend on it.

Solvability is checked on an occupancy grid of the obstacles inflated by the chair's half-width:
a breadth-first search must connect start and target. A field that fails is drawn again.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wcnav import geometry
from wcnav.config import crowds
from wcnav.config.world import Box, Cylinder, Wall

_KEY = 0xC1A77E          # the generator's stream, independent of the world's and the agent's


def _room_walls(x0, y0, x1, y1, t=0.15):
    return [{"kind": "wall", "start": [x0, y0], "end": [x1, y0], "thickness": t},
            {"kind": "wall", "start": [x1, y0], "end": [x1, y1], "thickness": t},
            {"kind": "wall", "start": [x1, y1], "end": [x0, y1], "thickness": t},
            {"kind": "wall", "start": [x0, y1], "end": [x0, y0], "thickness": t}]


def connected(obstacles: list[dict], start, target, inflate: float, bounds, cell: float = 0.1) -> bool:
    """Can a disc of radius ``inflate`` move from start to target among the obstacles?"""
    kinds = {"wall": Wall, "box": Box, "cylinder": Cylinder}
    world = geometry.Map.from_obstacles([kinds[o["kind"]](**o) for o in obstacles])
    x0, x1, y0, y1 = bounds
    geometry.check_grid(bounds, cell, "room", "the solvability check's grid")
    xs = np.arange(x0, x1 + cell, cell)
    ys = np.arange(y0, y1 + cell, cell)
    gx, gy = np.meshgrid(xs, ys)
    free = (world.points_distance(np.column_stack([gx.ravel(), gy.ravel()])) > inflate).reshape(gx.shape)

    def idx(p):
        return int(round((p[1] - y0) / cell)), int(round((p[0] - x0) / cell))

    s, g = idx(start), idx(target)
    if not (free[s] and free[g]):
        return False
    return bool(_reachable(free, s[0], s[1], g[0], g[1]))


@numba.njit(cache=True)
def _reachable(free, si, sj, gi, gj) -> bool:
    """Breadth-first search of the 4-connected free cells from (si, sj) for (gi, gj)."""
    ny, nx = free.shape
    seen = np.zeros((ny, nx), np.bool_)
    queue = np.empty((ny * nx, 2), np.int64)
    queue[0, 0], queue[0, 1] = si, sj
    seen[si, sj] = True
    head, tail = 0, 1
    while head < tail:
        i, j = queue[head, 0], queue[head, 1]
        head += 1
        if i == gi and j == gj:
            return True
        for q in range(4):
            a = i + (1 if q == 0 else -1 if q == 1 else 0)
            b = j + (1 if q == 2 else -1 if q == 3 else 0)
            if 0 <= a < ny and 0 <= b < nx and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                queue[tail, 0], queue[tail, 1] = a, b
                tail += 1
    return False


MAX_DRAWS = 1000        # random positions tried per obstacle before a family says it has no room


def _clutter(g: dict, start, target, rng, half_width):
    w, h = g.get("room", (10.0, 10.0))
    n = int(g.get("obstacles", 8))
    lo, hi = g.get("size_range", (0.3, 0.8))
    keep = float(g.get("keep_clear", 1.2))
    cx, cy = (start[0] + target[0]) / 2, (start[1] + target[1]) / 2
    x0, y0, x1, y1 = cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2
    obs = []
    draws = 0
    while len(obs) < n:
        draws += 1
        if draws > MAX_DRAWS * max(n, 1):
            raise ValueError(f"clutter: could place only {len(obs)} of {n} obstacles in {draws - 1} draws: "
                             f"keep_clear ({keep:g} m around start and target) and room ({w:g} x {h:g} m) leave "
                             "too little room")
        size = rng.uniform(lo, hi)
        p = rng.uniform([x0 + size, y0 + size], [x1 - size, y1 - size])
        if min(math.dist(p, start), math.dist(p, target)) < keep + size:
            continue
        if rng.random() < 0.5:
            obs.append({"kind": "cylinder", "center": [float(p[0]), float(p[1])], "radius": float(size / 2)})
        else:
            obs.append({"kind": "box", "center": [float(p[0]), float(p[1])],
                        "size": [float(size), float(rng.uniform(lo, hi))], "yaw": float(rng.uniform(-math.pi, math.pi))})
    return _room_walls(x0, y0, x1, y1) + obs, (x0, x1, y0, y1), []


def _doorways(g: dict, start, target, rng, half_width):
    """A corridor along the start->target line, walls across it with one door each."""
    doors = int(g.get("doors", 3))
    width = float(g.get("door_width", 0.9))
    frame = float(g.get("door_frame", 0.05))
    length = math.dist(start, target)
    if length < 2.0 * (doors + 1):
        raise ValueError(f"doorways: start and target are {length:.1f} m apart, too close for {doors} doors")
    ux, uy = (target[0] - start[0]) / length, (target[1] - start[1]) / length
    half = 1.2

    def at(s, lateral):
        return [start[0] + ux * s - uy * lateral, start[1] + uy * s + ux * lateral]

    t = 0.15
    obs = [{"kind": "wall", "start": at(-1.0, half), "end": at(length + 1.0, half), "thickness": t},
           {"kind": "wall", "start": at(-1.0, -half), "end": at(length + 1.0, -half), "thickness": t},
           {"kind": "wall", "start": at(-1.0, -half), "end": at(-1.0, half), "thickness": t},
           {"kind": "wall", "start": at(length + 1.0, -half), "end": at(length + 1.0, half), "thickness": t}]
    spacing = length / (doors + 1)
    waypoints = []
    for k in range(doors):
        s = spacing * (k + 1)
        c = rng.uniform(-half + width / 2 + frame + 0.1, half - width / 2 - frame - 0.1)
        waypoints += [at(s - 1.0, c), at(s + 1.5, c)]      # line up before the door, then through
        lo, hi = c - width / 2, c + width / 2               # the clear opening, between the frames
        if frame > 0.0:                                     # thin square-edged jambs, proud of the wall
            for edge, side in ((hi, 1.0), (lo, -1.0)):
                obs.append({"kind": "box", "center": at(s, edge + side * frame / 2), "size": [0.2, frame],
                            "yaw": math.atan2(uy, ux), "surface": "smooth"})
            lo, hi = lo - frame, hi + frame
        if hi < half - 0.01:
            obs.append({"kind": "wall", "start": at(s, hi), "end": at(s, half), "thickness": t})
        if lo > -half + 0.01:
            obs.append({"kind": "wall", "start": at(s, -half), "end": at(s, lo), "thickness": t})
    pts = np.array([at(-1.0, half), at(-1.0, -half), at(length + 1, half), at(length + 1, -half)])
    return obs, (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max()), waypoints


FAMILIES = {"clutter": _clutter, "doorways": _doorways, **crowds.FAMILIES}    # crowds: with people


def _unset(data: dict, settings: dict) -> dict:
    """``data`` with each of a family's ``settings`` (nested tables) where it has none."""
    out = dict(data)
    for k, v in settings.items():
        if isinstance(v, dict):
            have = out.get(k)
            out[k] = _unset(have if isinstance(have, dict) else {}, v)
        else:
            out.setdefault(k, v)
    return out


def generate(data: dict, seed: int, tries: int = 200) -> dict:
    """Raw scenario data with the generated obstacles appended (the generator section is kept)."""
    g = dict(data["generator"])
    kind = g.get("kind")
    if kind not in FAMILIES:
        raise ValueError(f"kind: expected one of {', '.join(FAMILIES)} (got {kind!r})")
    s, t = data.get("start", {}), data.get("target", {})
    start = (float(s.get("x", 0.0)), float(s.get("y", 0.0)))
    target = (float(t["x"]), float(t["y"]))
    fp = data.get("chair", {}).get("footprint", (-0.30, 0.75, -0.33, 0.33))
    half_width = max(-fp[2], fp[3])
    rng = np.random.default_rng([int(seed), _KEY])
    for _ in range(tries):
        obs, bounds, waypoints, *walkers = FAMILIES[kind](g, start, target, rng, half_width)
        walls = [o for o in obs if o["kind"] == "wall"]
        # a door is passable with 2 cm to spare (its frames are in the map); elsewhere 10 cm
        if connected(obs, start, target, half_width + (0.02 if kind == "doorways" else 0.1), bounds,
                     cell=0.02 if kind == "doorways" else 0.1):
            out = _unset(data, crowds.SETTINGS.get(kind, {}))
            frac = float(g.get("unknown_fraction", 0.0))
            if frac > 0.0:
                pick = np.random.default_rng([int(seed), _KEY, 1])
                for o in obs:
                    if o not in walls and pick.random() < frac:
                        o["known"] = False
            out["obstacles"] = list(data.get("obstacles", [])) + obs
            if waypoints and not data.get("waypoints"):
                out["waypoints"] = waypoints
            if walkers and walkers[0]:
                out["people"] = list(data.get("people", [])) + walkers[0]
            out["generated_seed"] = int(seed)
            return out
    raise ValueError(f"no solvable {kind} field in {tries} tries for seed {seed}: fewer or smaller obstacles?")
