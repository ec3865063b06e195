"""The re-planner's own memory of what the map does not know (wcnav.agent.sightings)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from test_doors import wall_across_the_first_leg

from wcnav import config, geometry
from wcnav.agent.sightings import Sightings


def _sonar() -> geometry.Sonar:
    return geometry.Sonar.from_config(config.load_scenario("clutter", seed=5).sensors)


def test_an_echo_is_remembered_in_the_map_frame_until_a_reading_sees_through_it():
    """The unexplained echoes nearer than ``reach`` are kept on their cones' axes, placed with the
    estimate (sensor j at pose + R(theta) (x_j, y_j), the echo r_j further along theta + bearing_j);
    a later reading of the same cone at max range erases its point, and after ``lifetime`` the
    rest is forgotten. Caught (each planted once): the reach ignored (the 2.5 m echo kept), the
    rotation transposed (R(-theta)), no carving, no forgetting."""
    sonar = _sonar()
    mem = Sightings(lifetime=60.0, cell=0.01, reach=2.0)
    pose = np.array([1.0, -2.0, 0.7])
    ranges = np.array([1.0, 2.5, sonar.max_range, 0.6])
    seen = np.array([True, True, True, False])
    fresh = np.ones(sonar.n, bool)
    mem.update(sonar, pose, ranges, seen, fresh, 0.0, 0.1, 0.5)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    sx, sy = pose[0] + c * sonar.x[0] - s * sonar.y[0], pose[1] + s * sonar.x[0] + c * sonar.y[0]
    a = pose[2] + sonar.bearing[0]
    np.testing.assert_allclose(mem.xy, [[sx + 1.0 * math.cos(a), sy + 1.0 * math.sin(a)]], atol=1e-12)

    clear = np.full(sonar.n, sonar.max_range)
    mem.update(sonar, pose, clear, np.zeros(sonar.n, bool), np.array([False, True, True, True]), 1.0, 0.1, 0.5)
    assert len(mem.xy) == 1                    # sensor 0 did not fire: the point stays
    mem.update(sonar, pose, clear, np.zeros(sonar.n, bool), fresh, 2.0, 0.1, 0.5)
    assert len(mem.xy) == 0                    # its cone seen through

    mem.update(sonar, pose, ranges, seen, fresh, 3.0, 0.1, 0.5)
    mem.update(sonar, pose, clear, np.zeros(sonar.n, bool), np.zeros(sonar.n, bool), 63.5, 0.1, 0.5)
    assert len(mem.xy) == 0                    # forgotten after the lifetime


def test_the_re_plan_still_avoids_what_the_monitor_has_forgotten():
    """A wall of echoes across the route's first leg, held by the re-planner's memory only (the
    monitor's, 20 s long, has forgotten it): the new route keeps the half-width plus the route
    clearance from it (shapely). Caught: the re-plan around the monitor's memory only (the
    previous behaviour, which sent clutter-unknown seed 2033 back and forth between two ways)."""
    sc, agent, wall = wall_across_the_first_leg({"agent.replan_memory": 60.0})     # off by default
    agent.monitor.reset()
    agent.sightings.points = np.column_stack([wall, np.zeros(len(wall))])
    agent._replan_if_blocked(10.0)
    assert any("re-planned" in e for e in agent.events)
    path = shapely.LineString([tuple(agent.start[:2])] + [tuple(g) for g in agent.goals])
    assert path.distance(shapely.MultiPoint([tuple(p) for p in wall])) >= agent.half_width + 0.15 - 0.05
    assert tuple(agent.goals[-1]) == pytest.approx((sc.target.x, sc.target.y))
