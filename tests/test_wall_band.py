"""``safety.wall_band`` (wcnav.agent.safety, an option): a hysteresis on the clearance to the known
map. From its definition: once the chair is within the margin of the map, the clearance it had when
it came within it is kept (until it is out of the margin again), and a map sample of a sweep is a hit
only when it is closer than that clearance less ``wall_band`` (besides the monitor's "closer still by
``epsilon``"); a hit is "within the margin already" (time to collision 0) only when the shape it
comes that close to was within the margin at the start. Every premise is shapely's; each test runs
with the compiled sweep and with its numpy reference (``safety.COMPILED_SWEEP``)."""
import math

import numpy as np
import pytest
import shapely

from wcnav import geometry
from wcnav.agent import safety
from wcnav.agent.safety import CollisionMonitor
from wcnav.config import Box, Safety

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)
U = 0.3                                   # m/s, straight ahead: the sweep is 0.3 m long (horizon 1 s)
WALL_Y = 1.0                              # the near face of a wall along the chair's left


@pytest.fixture(autouse=True, params=[True, False], ids=["compiled", "numpy"])
def sweep(request, monkeypatch):
    monkeypatch.setattr(safety, "COMPILED_SWEEP", request.param)


def footprint(x, y, th):
    x0, x1, y0, y1 = FOOTPRINT
    c, s = math.cos(th), math.sin(th)
    return shapely.Polygon([(x + c * px - s * py, y + s * px + c * py)
                            for px, py in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])


WALL_BODY = shapely.box(-3.0, WALL_Y, 3.0, WALL_Y + 0.2)
WALL = Box(center=[0.0, WALL_Y + 0.1], size=[6.0, 0.2])


def monitor(obstacles, band):
    return CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles(list(obstacles)), Safety(wall_band=band))


def pose(clearance, closing):
    """A pose whose footprint is ``clearance`` from the wall and whose straight sweep of U for 1 s
    comes ``closing`` nearer it (heading sin^-1(closing / 0.3) into the wall); shapely's measures."""
    th = math.asin(closing / U)
    x1, y1 = FOOTPRINT[1], FOOTPRINT[3]
    y = WALL_Y - clearance - (x1 * math.sin(th) + y1 * math.cos(th))    # the front-left corner
    p = np.array([0.0, y, th])
    tau = np.linspace(0.0, 1.0, 301)
    gaps = [footprint(U * t * math.cos(th), y + U * t * math.sin(th), th).distance(WALL_BODY) for t in tau]
    assert gaps[0] == pytest.approx(clearance, abs=1e-9)
    assert min(gaps) == pytest.approx(clearance - closing, abs=1e-6)
    return p


def ttc(mon, p):
    return mon.check(U, 0.0, p, p).time_to_collision


def test_a_sweep_along_a_wall_that_closes_in_by_less_than_the_band_is_no_hit():
    """Inside the margin (0.03 of 0.05 m), a straight sweep 5 mm into the wall (the estimate's
    jitter: 0.017 rad) is a hit from inside (0 s) without the band and none with a band of 1 cm; one
    15 mm in is a hit either way. Bug caught (planted): the kernel's ``d < floor`` dropped (the band
    computed but not applied: 0 s with the band)."""
    for band, closing, want in ((0.0, 0.005, 0.0), (0.01, 0.005, math.inf), (0.01, 0.015, 0.0)):
        mon = monitor([WALL], band)
        assert ttc(mon, pose(0.03, closing)) == want, (band, closing)


def test_the_clearance_kept_is_the_one_where_the_chair_came_within_the_margin():
    """Entered the margin at 0.03 m (band 1 cm: hits below 0.02 m), the chair is later 0.024 m from the
    wall: a sweep 5 mm in (to 0.019 m) is a hit although only 5 mm nearer than its start; out of the
    margin (0.08 m) the kept clearance is let go, and the same pose's sweep is then judged from 0.024 m
    (no hit). Bug caught (planted): the kept clearance updated every step (``wall_entry = d0``: the
    chair creeps in by a band a step)."""
    mon = monitor([WALL], 0.01)
    assert ttc(mon, pose(0.03, 0.0)) == math.inf
    assert mon.wall_entry == pytest.approx(0.03, abs=1e-9)
    assert ttc(mon, pose(0.024, 0.005)) == 0.0
    assert ttc(mon, pose(0.08, 0.0)) == math.inf and mon.wall_entry is None
    assert ttc(mon, pose(0.024, 0.005)) == math.inf


def test_a_hit_on_a_shape_ahead_is_not_from_inside_because_a_wall_beside_is_near():
    """Parallel to the wall at 0.03 m (inside the margin), a box 0.25 m ahead of the front: the sweep
    first comes below the kept clearance less the band (0.02 m) to the box, at shapely's time t*;
    the time to collision is t* (within a sample) with the band, and 0 without it (the wall beside
    within the margin made every map hit one "from inside", and the chair backed up from a box
    0.25 m away: clutter-unknown 6075). Bugs caught (planted): ``per_shape`` ignored (0 s); in the
    numpy reference, the shape's start clearance not required within the margin."""
    box = Box(center=[0.75 + 0.25 + 0.1, 0.0], size=[0.2, 0.6])
    body = shapely.box(0.75 + 0.25, -0.3, 0.75 + 0.45, 0.3)
    p = pose(0.03, 0.0)
    tau = np.linspace(0.0, 1.0, 3001)
    gaps = np.array([footprint(U * t, p[1], 0.0).distance(body) for t in tau])
    assert footprint(0.0, p[1], 0.0).distance(body) > 0.05                 # the box: out of the margin at the start
    want = tau[np.flatnonzero(gaps < 0.02)[0]]
    assert 0.5 < want < 1.0
    assert ttc(monitor([WALL, box], 0.0), p) == 0.0
    assert ttc(monitor([WALL, box], 0.01), p) == pytest.approx(want, abs=0.02 / U + 1e-3)
