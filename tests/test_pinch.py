"""``agent.safety.pinch`` (wcnav.agent.safety, docs/people.md "The pinched overtaker"): on the way to
the final goal the monitor does not let a side of the footprint, which no sonar cone covers, close
on the known map below ``pinch`` from a start clearance of at least ``pinch_floor``. Shapely is the
oracle of the sides' clearances; the people-physics hallway-people social s1 pose is the case.
Seen failing with the rule left out of ``_first_hit`` (the s1 command passes) and with the floor's
test inverted (the property fails)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString

from wcnav import geometry
from wcnav.agent.safety import CollisionMonitor, arc, compose
from wcnav.config import Safety, Wall

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)
WALLS = [Wall(start=(-2.0, -1.0), end=(14.0, -1.0)), Wall(start=(-2.0, 1.0), end=(14.0, 1.0))]   # a 2 m corridor


def monitor(**cfg) -> CollisionMonitor:
    m = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles(WALLS), Safety(**cfg))
    m.pinch_active = True
    return m


def walls_shape():
    out = []
    for w in WALLS:
        box = geometry.Map.from_obstacles([w]).rect_polygons[0]
        out.append(shapely.Polygon(box))
    return shapely.union_all(out)


def side_clearances(poses, left: bool):
    x0, x1, y0, y1 = FOOTPRINT
    y = y1 if left else y0
    shape = walls_shape()
    out = []
    for x, yy, th in poses:
        c, s = math.cos(th), math.sin(th)
        seg = LineString([(x + c * px - s * y, yy + s * px + c * y) for px in (x0, x1)])
        out.append(seg.distance(shape))
    return np.array(out)


def test_the_s1_creep_towards_the_wall_is_held_with_pinch_and_passes_without():
    """people-physics hallway-people social s1 at 48.0 s (the estimate (9.57, -0.07, 0.27), the
    command (0.155, -0.047)): the overtaker stood, unseen, between the chair's left side and the
    wall. The footprint's front-left end is 0.50 m from the wall and closing: held with pinch 0.6,
    passed untouched without it (and with the rule not active: not on the final goal)."""
    est, cmd = np.array([9.57, -0.073, 0.273]), (0.155, -0.047)
    off = monitor().check(*cmd, est, est)
    assert off.action == "pass"
    m = monitor(pinch=0.6)
    m.pinch_active = False
    assert m.check(*cmd, est, est).action == "pass"
    on = monitor(pinch=0.6).check(*cmd, est, est)
    assert on.action != "pass" and on.u < cmd[0]


@settings(max_examples=200, deadline=None)
@given(y=st.floats(-0.3, 0.3), th=st.floats(-0.6, 0.6), u=st.floats(0.05, 0.4), r=st.floats(-0.5, 0.5),
       pinch=st.floats(0.3, 0.7))
def test_the_pinch_hit_is_the_first_sample_where_shapely_puts_a_side_closing_below_pinch(y, th, u, r, pinch):
    """The rule's first hit against shapely's distances from each side (a segment) to the walls, on
    the monitor's own samples of the arc: the first sample nearer than ``pinch`` and than the start
    (by epsilon) on a side whose start clearance is at least ``pinch_floor``."""
    m = monitor(pinch=pinch)
    cfg = m.cfg
    est = np.array([3.0, y, th])
    reach = u + abs(r) * m.corner_radius
    n = int(min(cfg.max_samples, max(2, math.ceil(reach * cfg.horizon / cfg.resolution))))
    tau = np.linspace(0.0, cfg.horizon, n + 1)
    poses = compose(est, arc(u, r, tau))
    want = math.inf
    for left in (True, False):
        d = side_clearances(poses, left)
        if d[0] < cfg.pinch_floor:
            continue
        k = np.flatnonzero((d < pinch - 1e-6) & (d < d[0] - cfg.epsilon - 1e-6))
        k_loose = np.flatnonzero((d < pinch + 1e-6) & (d < d[0] - cfg.epsilon + 1e-6))
        if len(k):
            assert len(k_loose) and m._pinch_first_hit(u, r, cfg.horizon, n, est) <= tau[k[0]]
            want = min(want, float(tau[k[0]]))
    got = m._pinch_first_hit(u, r, cfg.horizon, n, est)
    assert got <= want
    if got < math.inf:                      # a hit shapely agrees is one (within rounding)
        k = int(np.searchsorted(tau, got))
        assert any(side_clearances(poses[[0, k]], left)[1] < pinch + 1e-6 for left in (True, False))


def test_off_the_rule_changes_nothing():
    """pinch = 0 (the default): the monitor's time to collision is the one without the rule, here
    and on the s1 command."""
    est = np.array([9.57, -0.073, 0.273])
    a, b = monitor(), monitor(pinch=0.0)
    for u, r in ((0.155, -0.047), (0.3, 0.2), (0.0, 0.4)):
        assert a.time_to_collision(u, r, 1.0, est, est) == b.time_to_collision(u, r, 1.0, est, est)


@pytest.mark.parametrize("y,th", [(0.0, 0.0), (-0.5, 0.0)])
def test_a_chair_parallel_to_the_walls_is_not_held(y, th):
    """Driving straight along the corridor closes no side on a wall: nothing is held."""
    m = monitor(pinch=0.6)
    assert m._pinch_first_hit(0.3, 0.0, 1.0, 30, np.array([3.0, y, th])) == math.inf
