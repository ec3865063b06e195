"""``safety.arc_radius`` (wcnav.agent.free_space, an option): a forward arc tighter than that radius
is a hit at the first sample where its footprint's outline, outside the strip straight ahead of the
footprint at the start (x >= x0, y0 <= y <= y1), comes into a cell not known free; straight and
wider moves are not tested. The premises are shapely's: the footprint swept along the exact arc, the
strip and the region not looked at as polygons."""
import math

import numpy as np
import pytest
import shapely

from wcnav import config, geometry
from wcnav.agent.free_space import CELL, OUTLINE, FreeSpace
from wcnav.agent.safety import CollisionMonitor, arc
from wcnav.config import Safety

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)


def footprint(x, y, th):
    x0, x1, y0, y1 = FOOTPRINT
    c, s = math.cos(th), math.sin(th)
    return shapely.Polygon([(x + c * px - s * py, y + s * px + c * py)
                            for px, py in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])


def longest_piece(lines) -> float:
    """The length of the longest connected piece of a (multi)line."""
    parts = getattr(lines, "geoms", [lines])
    return max((p.length for p in parts), default=0.0)


@pytest.mark.parametrize("region", ["beside-left", "ahead"])
def test_a_tight_arc_is_a_hit_where_its_outline_first_leaves_the_strip_into_unseen_ground(region):
    """All cells known free but those wholly beyond a cell-aligned line: y = 0.45 m (beside the chair,
    where the inner front side slides on a tight left arc) or x = 0.80 m (ahead of it). For a left
    arc of radius 0.33 m, the first unseen sample lies between the first sample at which shapely's
    footprint, less the strip, overlaps that region, and the first at which its outline has a piece
    of at least ``OUTLINE`` there (then an outline point must lie in it); a straight move, which never
    leaves the strip, is never a hit, though its footprint comes into the region ahead. Seen to fail
    with the strip not applied (the footprint at the start skipped instead: ahead) and with the
    outline's points taken in the current frame's strip instead of the start's (both)."""
    x0, x1, y0, y1 = FOOTPRINT
    fs = FreeSpace(FOOTPRINT, math.inf)
    fs.now = 10.0
    n = fs.grid.shape[0]
    fs.grid[:, :] = 10.0
    strip = shapely.box(x0, y0, 100.0, y1)
    if region == "beside-left":
        line = 0.45                                          # 9 cells
        fs.grid[:, (fs.origin[1] + np.arange(n)) * CELL >= line - 1e-9] = -math.inf
        unseen = shapely.box(-100.0, line, 100.0, 100.0)
    else:
        line = 0.80                                          # 16 cells
        fs.grid[(fs.origin[0] + np.arange(n)) * CELL >= line - 1e-9, :] = -math.inf
        unseen = shapely.box(line, -100.0, 100.0, 100.0)
    outside = unseen.difference(strip)
    tau = np.linspace(0.0, 3.0, 301)
    rel = arc(0.3, 0.9, tau)
    polys = [footprint(*p) for p in rel]
    lo = next(k for k, p in enumerate(polys) if p.intersection(outside).area > 0.0)
    hi = next(k for k, p in enumerate(polys) if longest_piece(p.exterior.intersection(outside)) >= OUTLINE)
    assert 3 < lo <= hi < 300 and hi - lo <= 10              # the bounds mean something
    got = fs.first_unseen((0.0, 0.0, 0.0), rel, strip=True)
    assert lo <= got <= hi
    straight = arc(0.3, 0.0, tau)
    assert any(footprint(*p).intersects(unseen) for p in straight) == (region == "ahead")
    assert fs.first_unseen((0.0, 0.0, 0.0), straight, strip=True) == -1


def test_the_monitor_tests_only_forward_arcs_tighter_than_the_radius():
    """An empty map, no echoes, only the chair's start (the disc its corners turn in) known free:
    with ``arc_radius`` 0.5 m a forward arc of radius 0.33 m is a hit (it slides out of that disc
    beside the chair), an arc of radius 1 m and a straight move pass; a turn on the spot and a
    backing up are not tested (``free_time`` is off); with the option off (no grid) all pass. Seen to
    fail with the radius test inverted (u > |r| x arc_radius), and with cells never looked at taken as
    known free when the window is unbounded (free_time 0)."""
    empty = geometry.Map.from_obstacles([])
    s = geometry.Sonar.from_config(config.Sensors())
    on = CollisionMonitor(FOOTPRINT, empty, Safety(arc_radius=0.5))
    off = CollisionMonitor(FOOTPRINT, empty, Safety())
    assert off.free is None and on.free is not None
    p = np.zeros(3)
    on.free.mark(s, p, np.full(s.n, s.max_range), np.zeros(s.n, bool), 0.1, 0.5, 1.0)   # no fresh reading
    for mon, tight in ((on, True), (off, False)):
        assert (mon.time_to_collision(0.3, 0.9, 3.0, p, p) < math.inf) == tight
        assert (mon.check(0.3, -0.9, p, p).action != "pass") == tight
        assert mon.time_to_collision(0.3, 0.3, 3.0, p, p) == math.inf          # radius 1 m
        assert mon.time_to_collision(0.3, 0.0, 3.0, p, p) == math.inf          # straight
        assert mon.time_to_collision(0.0, 0.9, 3.0, p, p) == math.inf          # on the spot
        assert mon.time_to_collision(-0.1, 0.0, 3.0, p, p) == math.inf         # backing up
    on.free.grid[:, :] = 1.0                                                   # everything looked at
    assert on.time_to_collision(0.3, 0.9, 3.0, p, p) == math.inf
