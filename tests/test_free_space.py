"""``safety.free_time`` (wcnav.agent.free_space, an option): the monitor's memory of where the sonar
has looked. From its definition: a cell is known free when a fresh reading sees through its centre
(in the cone, nearer than min(reading, R(theta)) - margin: shapely's region of tests/test_echoes.py)
or the footprint covers it; a turn on the spot or a backing up is a hit at the first sample where the
footprint's outline, outside the footprint at the start, comes into a cell not known free within
``free_time``. The premises are shapely's."""
import math

import numpy as np
import pytest
import shapely
from shapely.ops import unary_union

from wcnav import config, geometry
from wcnav.agent import free_space
from wcnav.agent.free_space import CELL, FreeSpace
from wcnav.agent.safety import CollisionMonitor, arc
from wcnav.config import Safety

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)
MARGIN, EDGE = 0.1, 0.5


def sonar():
    return geometry.Sonar.from_config(config.Sensors())


def seen_region(s, j, r):
    """Sensor j's cone seen through by a reading r (chair frame), traced from the definition."""
    th = np.linspace(-s.half_angle, s.half_angle, 721)
    rho = np.minimum(np.minimum(r, s.max_range * EDGE ** ((th / s.half_angle) ** 2)), free_space.FAR) - MARGIN
    ang = s.bearing[j] + th
    return shapely.Polygon([(s.x[j], s.y[j])] + list(zip(s.x[j] + rho * np.cos(ang), s.y[j] + rho * np.sin(ang))))


def footprint(x, y, th):
    x0, x1, y0, y1 = FOOTPRINT
    c, s = math.cos(th), math.sin(th)
    return shapely.Polygon([(x + c * px - s * py, y + s * px + c * py)
                            for px, py in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])


def test_a_cell_is_free_where_a_reading_saw_through_its_centre_or_the_footprint_covers_it():
    """Every cell of the grid against shapely: its centre in the union of the fresh sensors' seen
    regions (to ``FAR``) or in the footprint (placed at an odometry pose off the grid's cells), or,
    at this first step, within the corners' radius of the start. Seen to fail with the reading's own
    range trusted to the cone's edge (the beam's reach, R(theta), dropped), with the footprint not
    marked, with the start's disc not marked and with the cells beyond ``FAR`` marked."""
    s = sonar()
    pose = (0.37, -0.21, 0.6)
    ranges = np.array([2.5, 1.2, s.max_range, 0.8])
    fresh = np.array([True, True, True, False])
    fs = FreeSpace(FOOTPRINT, 20.0)
    fs.mark(s, pose, ranges, fresh, MARGIN, EDGE, 3.0)
    x, y, th = pose
    c, sn = math.cos(th), math.sin(th)
    chair = unary_union([seen_region(s, j, ranges[j]) for j in range(s.n) if fresh[j]])
    start = shapely.Point(x, y).buffer(max(math.hypot(a, b) for a in FOOTPRINT[:2] for b in FOOTPRINT[2:]), 256)
    world = unary_union([shapely.affinity.affine_transform(chair, [c, -sn, sn, c, x, y]), footprint(*pose), start])
    n = fs.grid.shape[0]
    i, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    cx, cy = (fs.origin[0] + i + 0.5) * CELL, (fs.origin[1] + k + 0.5) * CELL
    near = shapely.distance(world.boundary, shapely.points(cx, cy)) < 1e-3
    want = shapely.contains_xy(world, cx, cy)
    got = fs.grid == 3.0
    assert (got == want)[~near].all()
    assert want.sum() > 1000 and (fs.grid == -math.inf).sum() > 1000       # the test means something


@pytest.mark.parametrize("side", ["ahead-left", "behind"])
def test_a_turn_on_the_spot_is_a_hit_where_the_outline_first_comes_where_no_one_looked(side):
    """All cells known free but those wholly beyond a cell-aligned line y = 0.75 m (the front-left
    corner's way) or in the quadrant x < -0.35 m, y > 0 (the rear-left corner's); a pivot left of
    1.2 rad from the origin: the first hit is the first sample at which shapely's footprint comes
    into that region. Seen to fail
    with the outline's x placed with the rotation's sine the wrong sign (behind) and with the
    outline's corners left out (ahead-left)."""
    fs = FreeSpace(FOOTPRINT, 20.0)
    fs.now = 10.0
    n = fs.grid.shape[0]
    fs.grid[:, :] = 10.0
    if side == "ahead-left":
        line = 0.75                                         # m, a cell edge: 15 cells
        cells = (fs.origin[1] + np.arange(n)) * CELL >= line - 1e-9
        beyond = (slice(None), cells)

        def crossed(poly):
            return poly.bounds[3] > line
    else:
        line = -0.35                                        # and y > 0: the quadrant behind-left
        cells = (fs.origin[0] + np.arange(n) + 1) * CELL <= line + 1e-9
        left = (fs.origin[1] + np.arange(n)) * CELL >= -1e-9
        beyond = np.ix_(cells, left)

        def crossed(poly):
            return poly.intersection(shapely.box(-10.0, 0.0, line, 10.0)).area > 0.0
    fs.grid[beyond] = -math.inf
    tau = np.linspace(0.0, 3.0, 301)
    rel = arc(0.0, 0.4, tau)
    want = next(k for k in range(len(tau)) if crossed(footprint(*rel[k])))
    assert 5 < want < 300
    assert fs.first_unseen((0.0, 0.0, 0.0), rel) == want
    fs.grid[beyond] = 10.0 - 20.0 - 1e-6                  # looked, but longer ago than free_time
    assert fs.first_unseen((0.0, 0.0, 0.0), rel) == want
    fs.grid[beyond] = 10.0 - 20.0 + 1e-6                  # looked within free_time
    assert fs.first_unseen((0.0, 0.0, 0.0), rel) == -1


def test_the_monitor_turns_and_backs_up_only_where_it_has_looked_and_drives_forward_as_before():
    """An empty map and no echoes: with ``free_time`` a turn on the spot and a backing up are not free
    until the grid knows their sweep free (the chair's own footprint only is known: nothing has been
    read), a forward command passes untouched either way; off, all pass. Seen to fail with backing up
    not tested (|u| < PIVOT_SPEED instead of u < PIVOT_SPEED)."""
    empty = geometry.Map.from_obstacles([])
    on = CollisionMonitor(FOOTPRINT, empty, Safety(free_time=20.0))
    off = CollisionMonitor(FOOTPRINT, empty, Safety())
    p = np.zeros(3)
    s = sonar()
    far = (5.0, 0.0, 0.0)                                 # the start, where the chair may turn, is 5 m away
    on.free.mark(s, far, np.full(s.n, s.max_range), np.zeros(s.n, bool), MARGIN, EDGE, 1.0)   # no fresh reading
    assert not on.pivot_free(1.0, p, p) and not on.pivot_free(-1.0, p, p)
    assert off.pivot_free(1.0, p, p) and off.pivot_free(-1.0, p, p)
    assert on.time_to_collision(-0.1, 0.0, 1.0, p, p) < math.inf
    assert on.check(0.3, 0.2, p, p).action == "pass"
    on.free.grid[:, :] = 1.0                              # everything looked at, at t = 1
    assert on.pivot_free(1.0, p, p) and on.time_to_collision(-0.1, 0.0, 1.0, p, p) == math.inf
    on.reset()
    assert (on.free.grid == -math.inf).all()


@pytest.mark.parametrize("step", [(7.0, 0.0), (-5.0, 3.0)])
def test_the_grid_moves_with_the_chair_and_keeps_what_it_knew(step):
    """A cell marked free keeps its time when the grid is re-centred under a chair that moved near
    its edge (its world position, not its index, is what is kept). Seen to fail with the re-centring
    copy's offset taken the wrong way."""
    s = sonar()
    fs = FreeSpace(FOOTPRINT, 20.0)
    fs.mark(s, (0.0, 0.0, 0.0), np.full(s.n, 2.0), np.ones(s.n, bool), MARGIN, EDGE, 1.0)
    before = {(fs.origin[0] + i, fs.origin[1] + k) for i, k in zip(*np.nonzero(fs.grid == 1.0))}
    fs.mark(s, (step[0], step[1], 0.0), np.full(s.n, s.max_range), np.zeros(s.n, bool), MARGIN, EDGE, 2.0)
    assert fs.origin != (-free_space.SIZE // 2, -free_space.SIZE // 2)
    after = {(fs.origin[0] + i, fs.origin[1] + k) for i, k in zip(*np.nonzero(fs.grid == 1.0))}
    lo = (fs.origin[0], fs.origin[1])
    hi = (lo[0] + free_space.SIZE, lo[1] + free_space.SIZE)
    kept = {c for c in before if lo[0] <= c[0] < hi[0] and lo[1] <= c[1] < hi[1]}
    assert after == kept and len(kept) > 50
