"""The one rule for what a fresh reading writes into and erases from the memory of echoes
(wcnav.agent.echoes, docs/people.md), from its definition: against a shapely oracle of the
region a reading sees through, the property that what a reading writes the same sensor's reading
through it erases, and a person who walked away is not remembered where they stood."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

import wcnav
from wcnav import config, geometry
from wcnav.agent import echoes, registry

MARGIN, EDGE = 0.1, 0.5


def sonar():
    return geometry.Sonar.from_config(config.Sensors())


def seen_region(s, j, r, margin, edge):
    """The oracle: the part of sensor j's cone a reading r sees through, a shapely polygon traced
    from the definition rho < min(r, max_range * edge^((theta/alpha)^2)) - margin, |theta| <= alpha."""
    th = np.linspace(-s.half_angle, s.half_angle, 721)
    rho = np.minimum(r, s.max_range * edge ** ((th / s.half_angle) ** 2)) - margin
    ang = s.bearing[j] + th
    return Polygon([(s.x[j], s.y[j])] + list(zip(s.x[j] + rho * np.cos(ang), s.y[j] + rho * np.sin(ang))))


def test_a_reading_erases_what_it_sees_through_like_shapely_says():
    """Random points against the union of the fresh sensors' seen regions (shapely). Seen to fail
    with only the cone's central half erasing (the former rule) and with the beam's reach ignored
    (a max-range reading trusted to max_range at the cone's edge)."""
    s = sonar()
    rng = np.random.default_rng(7)
    pts = rng.uniform([-0.5, -4.0], [4.5, 4.0], (6000, 2))
    ranges = np.array([2.5, 1.2, s.max_range, 0.8])
    fresh = np.array([True, True, True, False])
    got = echoes.seen_through(s, pts, ranges, fresh, MARGIN, EDGE)
    region = unary_union([seen_region(s, j, ranges[j], MARGIN, EDGE) for j in range(s.n) if fresh[j]])
    want = np.array([region.contains(Point(p)) for p in pts])
    near = np.array([region.boundary.distance(Point(p)) < 2e-3 for p in pts])
    assert (got == want)[~near].all()
    assert got.sum() > 300 and (want & ~near).sum() > 300             # the test means something


def test_an_arc_lies_inside_its_cone_at_the_centres_of_its_parts():
    """Each arc point lies at the reading's range, at the off-axis angles alpha(2i + 1 - k)/k.
    Seen to fail with the arc sampled on the cone's rays (its ends on the cone's edges)."""
    s = sonar()
    k = len(s.ray_x) // s.n
    ranges = np.array([1.0, 2.0, s.max_range, 0.5])
    pts = echoes.arc_points(s, ranges, np.array([True, True, True, False]))
    assert len(pts) == 2 * k                   # sensors 0 and 1; 2 read no echo, 3 is not kept
    for j, block in ((0, pts[:k]), (1, pts[k:])):
        assert np.hypot(block[:, 0] - s.x[j], block[:, 1] - s.y[j]) == pytest.approx(ranges[j])
        ang = np.arctan2(block[:, 1] - s.y[j], block[:, 0] - s.x[j]) - s.bearing[j]
        assert ang == pytest.approx(s.half_angle * (2 * np.arange(k) + 1 - k) / k)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(j=st.integers(0, 3), r=st.floats(0.3, 2.2), turn=st.floats(-1.0, 1.0))
def test_what_a_reading_writes_the_same_sensors_reading_through_it_erases(j, r, turn):
    """The rule's consistency: the arc a reading r writes is erased by the same sensor's max-range
    reading from the same place after the chair turned by less than alpha/(8k) (odometry's drift
    while it waits). Seen to fail with the arc's ends on the cone's edges and with only the
    central half of the cone erasing (the blind strip of docs/people.md)."""
    s = sonar()
    k = len(s.ray_x) // s.n
    keep = np.zeros(s.n, bool)
    keep[j] = True
    ranges = np.full(s.n, s.max_range)
    ranges[j] = r
    pts = echoes.arc_points(s, ranges, keep)
    d = turn * s.half_angle / (8 * k)
    c, sn = math.cos(d), math.sin(d)                      # the points in the chair frame after it turned by d
    turned = np.column_stack([c * pts[:, 0] + sn * pts[:, 1], -sn * pts[:, 0] + c * pts[:, 1]])
    assert echoes.seen_through(s, turned, np.full(s.n, s.max_range), keep, MARGIN, EDGE).all()


def test_a_reading_at_a_point_keeps_it_and_the_edge_is_trusted_only_to_its_reach():
    """On the axis a reading 5 cm past a point keeps it (within the margin), 15 cm past erases it;
    at 0.9 of the half-angle a max-range reading erases a point at 1.5 m and keeps one at 2.2 m
    (R = 4 * 0.5^0.81 = 2.28 m, minus the margin). Seen to fail with the margin's sign flipped
    and with the reach ignored."""
    s = sonar()
    j = 1
    fresh = np.zeros(s.n, bool)
    fresh[j] = True

    def at(frac, d):
        a = s.bearing[j] + frac * s.half_angle
        return [s.x[j] + d * math.cos(a), s.y[j] + d * math.sin(a)]

    ranges = np.full(s.n, s.max_range)
    ranges[j] = 1.05
    assert not echoes.seen_through(s, np.array([at(0.0, 1.0)]), ranges, fresh, MARGIN, EDGE)[0]
    ranges[j] = 1.15
    assert echoes.seen_through(s, np.array([at(0.0, 1.0)]), ranges, fresh, MARGIN, EDGE)[0]
    ranges[j] = s.max_range
    got = echoes.seen_through(s, np.array([at(0.9, 1.5), at(0.9, 2.2), at(1.05, 1.0)]), ranges, fresh, MARGIN, EDGE)
    assert got.tolist() == [True, False, False]           # the last: outside the cone


def test_the_monitor_forgets_a_person_who_walked_away():
    """A person stands 2.4 m ahead of the chair, then walks off sideways while the chair still faces
    where they stood: a second later the monitor remembers nothing there (without the rule: for
    20 s). Seen to fail with the former rules (only the cone's central half erasing: the arc's ends
    on the two front cones' inner edges stay) and with the erasing removed from the navigator."""
    sc = config.scenario_from_dict({"name": "leave", "target": {"x": 6.0, "y": 0.0}, "start": {"x": 0.0},
                                    "time_limit": 5.0, "sensors": {"range_noise_std": 0.0},
                                    "people": [{"start": [2.4, 0.0], "route": [[2.4, 4.0]], "delay": 1.5,
                                                "speed": 2.0}]})
    env = wcnav.load(sc, engine="kinematic", seed=0)
    agent = registry.build(wcnav.AgentSpec.from_scenario(sc), 0)
    agent.reset()
    ts = env.reset()
    where = np.array([2.15, 0.0])                        # the person's near side
    remembered = {}
    while not ts.last():
        action = agent(ts)
        t = float(ts.observation["time"])
        mem = agent.monitor.memory
        remembered[round(t, 1)] = int(np.sum(np.hypot(mem[:, 0] - where[0], mem[:, 1] - where[1]) < 0.4))
        ts = env.step(action)
    assert max(v for t, v in remembered.items() if t < 1.5) > 0          # it was remembered
    assert all(v == 0 for t, v in remembered.items() if t >= 2.5)       # and forgotten


def test_a_box_seen_on_its_face_is_remembered_as_deep_as_echo_depth():
    """A box 0.4 m deep 1.5 m ahead of sensor s2, read as the exact cone reads it (its face): the
    arc alone lies on the face, outside the box's far half (shapely); with the layers behind it
    (``safety.echo_depth`` 0.3 m, ``echo_layer`` 0.1 m) points lie up to 0.3 m deep inside it, each
    on its own ray at the reading plus a layer from the sensor, and a reading at a layer's range
    through the same sensor keeps it (a reading never erases what lies behind it). Caught: the
    layers dropped (``behind`` ignored), and the layers laid behind the sensor's origin instead
    of along the rays (points at the reading minus the layer)."""
    s = sonar()
    j = 1
    face = 1.5
    cx = s.x[j] + (face + 0.2) * math.cos(s.bearing[j])
    cy = s.y[j] + (face + 0.2) * math.sin(s.bearing[j])
    th = s.bearing[j]
    c, si = math.cos(th), math.sin(th)
    def world(a, b):                                           # box frame -> sensor frame
        return cx + c * a - si * b, cy + si * a + c * b

    corners = [world(a, b) for a, b in ((-0.2, -0.6), (0.2, -0.6), (0.2, 0.6), (-0.2, 0.6))]
    box = Polygon(corners)
    ob = config.Box(center=(cx, cy), size=(0.4, 1.2), yaw=th)
    r = geometry.Sonar.from_config(config.Sensors()).read(geometry.Map.from_obstacles([ob]), np.zeros(3))[0]
    assert r[j] == pytest.approx(face, abs=0.02)
    keep = np.arange(s.n) == j
    arc = echoes.arc_points(s, r, keep)
    deep = echoes.arc_points(s, r, keep, echoes.depths(0.3, 0.1))
    assert echoes.depths(0.3, 0.1) == pytest.approx((0.1, 0.2, 0.3)) and echoes.depths(0.0, 0.1) == ()
    assert len(deep) == 4 * len(arc)
    far_half = Polygon([world(a, b) for a, b in ((0.0, -0.6), (0.2, -0.6), (0.2, 0.6), (0.0, 0.6))])
    assert not any(far_half.contains(Point(p)) for p in arc)
    inside = [p for p in deep if box.contains(Point(p))]
    near_face = LineString(corners[:1] + corners[3:])
    assert max(near_face.distance(Point(p)) for p in inside) > 0.25     # 0.3 m behind the face, inside it
    rho = np.hypot(deep[:, 0] - s.x[j], deep[:, 1] - s.y[j])
    want = np.concatenate([np.full(len(arc), r[j] + d) for d in (0.0, 0.1, 0.2, 0.3)])
    assert np.allclose(rho, want)
    assert not echoes.seen_through(s, deep, r, keep, MARGIN, EDGE).any()
