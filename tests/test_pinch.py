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


def strip_gap(pose, left: bool, floor: float, pinch: float) -> float:
    """The widest of the 6 strips beside a side (shapely) clear of the walls; 0 when none is."""
    x0, x1, y0, y1 = FOOTPRINT
    shape = walls_shape()
    c, s = math.cos(pose[2]), math.sin(pose[2])
    gap = 0.0
    for w in np.linspace(floor, pinch, 6):
        ya, yb = (y1, y1 + w) if left else (y0 - w, y0)
        poly = shapely.Polygon([(pose[0] + c * px - s * py, pose[1] + s * px + c * py)
                                for px, py in ((x0, ya), (x1, ya), (x1, yb), (x0, yb))])
        if not poly.intersects(shape):
            gap = float(w)
    return gap


@settings(max_examples=100, deadline=None)
@given(y=st.floats(-0.35, 0.35), th=st.floats(-0.6, 0.6))
def test_the_lateral_gap_is_the_widest_strip_beside_the_side_that_shapely_finds_clear(y, th):
    """``pinch_lateral``: each side's gap at a pose is the widest of the 6 strips beside it clear of
    the walls, as shapely's intersection test says (poses within 1e-6 m of a strip's edge aside)."""
    m = monitor(pinch=0.6, pinch_lateral=True)
    pose = np.array([3.0, y, th])
    for i, left in enumerate((True, False)):
        got = float(m._lateral_gaps(i, pose[None, :])[0])
        want = strip_gap(pose, left, m.cfg.pinch_floor, m.cfg.pinch)
        if got != want:                     # only where shapely and the kernel round a touching edge apart
            near = [abs(strip_gap(pose + d, left, m.cfg.pinch_floor, m.cfg.pinch) - want) > 0
                    for d in (np.array([0, 1e-6, 0]), np.array([0, -1e-6, 0]))]
            assert any(near), (left, got, want)


def test_a_wall_ahead_holds_the_side_distance_but_not_the_lateral_gap():
    """A chair driving straight at a wall ~0.55 m ahead, the corridor's walls far beside it: the
    side's distance to the map is the front corner's (held by pinch 0.6), which is what
    held the crossing's chairs 0.4 m short of a target by a wall; the strips beside the sides are
    clear, so the lateral gap holds nothing (the front is the cones')."""
    end = Wall(start=(4.35, -1.0), end=(4.35, 1.0))
    for lateral, held in ((False, True), (True, False)):
        m = CollisionMonitor(FOOTPRINT, geometry.Map.from_obstacles([*WALLS, end]),
                             Safety(pinch=0.6, pinch_lateral=lateral))
        m.pinch_active = True
        hit = m._pinch_first_hit(0.2, 0.0, 1.0, 20, np.array([3.0, 0.0, 0.0]))
        assert (hit < math.inf) == held
