"""Doors (wcnav.agent.doors) and the doorways family's frames, against shapely and the scenario
files' own geometry (the monitor's echoes: tests/test_echoes.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

import wcnav
from wcnav import config, geometry
from wcnav.agent import doors


def test_the_hallway_door_is_found_where_its_file_puts_it():
    """hallway.toml: jambs from y = +-1 to +-0.6 at x = 4, 0.15 m thick: a 1.2 m opening crossed
    along +x; the corridor itself (2 m) is no door. Bug caught: the width taken along the way
    instead of across it."""
    sc = config.load_scenario("hallway")
    known = geometry.Map.from_obstacles(sc.obstacles)
    path = [(sc.start.x, sc.start.y)] + [tuple(w) for w in sc.waypoints] + [(sc.target.x, sc.target.y)]
    found = doors.find_doors(known, path, max_width=1.3)
    assert len(found) == 1
    seg, d = found[0]
    assert seg == 0
    assert d.width == pytest.approx(1.2, abs=0.01)
    assert d.centre[1] == pytest.approx(0.0, abs=0.01) and abs(d.centre[0] - 4.0) <= 0.08
    assert abs(math.remainder(d.direction, 2 * math.pi)) < 0.05


@pytest.mark.parametrize("width", [0.8, 0.85, 1.0])
def test_each_generated_door_has_its_clear_width_between_two_frames(width):
    """The doorways family: per door two smooth 5 cm jambs; the clear width between them (shapely)
    is door_width, the chair (0.66 m) fits, and the agent finds each door with that width."""
    sc = config.load_scenario("doorways", {"generator.door_width": width}, seed=1234)
    frames = [o for o in sc.obstacles if o.kind == "box"]
    assert len(frames) == 2 * sc.generator.doors
    assert all(o.surface == "smooth" and min(o.size) == pytest.approx(0.05) for o in frames)
    polys = [shapely.affinity.rotate(shapely.box(o.center[0] - o.size[0] / 2, o.center[1] - o.size[1] / 2,
                                                 o.center[0] + o.size[0] / 2, o.center[1] + o.size[1] / 2),
                                     o.yaw, use_radians=True) for o in frames]
    gaps = sorted(polys[i].distance(polys[i + 1]) for i in range(0, len(polys), 2))
    assert gaps == pytest.approx([width] * sc.generator.doors, abs=1e-9)
    agent = wcnav.make_agent(sc, seed=1234)
    assert [round(d.width, 2) for d in agent.doors] == pytest.approx([width] * sc.generator.doors, abs=0.011)


def test_pursuit_lines_up_before_it_moves():
    track = 0.56
    vl, vr = doors.pursue((0.0, 0.0, 0.0), (1.0, 0.0), 0.25, 1.5, 0.6, track)
    assert (vl, vr) == pytest.approx((0.25, 0.25))                         # on the line: straight, at speed
    vl, vr = doors.pursue((0.0, 0.0, 0.0), (0.0, 1.0), 0.25, 1.5, 0.6, track)
    assert vl + vr == pytest.approx(0.0) and vr > 0                       # 90 deg off: on the spot, left


def test_lined_up_is_the_front_corners_inside_the_slack():
    """A 0.85 m door, a 0.66 m chair, 2 cm margin: 7.5 cm of slack each side, 70 % of it usable."""
    assert doors.lined_up(0.85, 0.66, 0.02, 0.0, 0.0, 0.75)
    assert doors.lined_up(0.85, 0.66, 0.02, 0.05, 0.0, 0.75)
    assert not doors.lined_up(0.85, 0.66, 0.02, 0.06, 0.0, 0.75)
    assert not doors.lined_up(0.85, 0.66, 0.02, 0.0, math.asin(0.06 / 0.75), 0.75)


def test_a_leg_through_an_obstacle_is_no_door():
    """paper-fig3's straight leg runs through its cylinder and paper-fig4's through a box: the
    width across the leg there is zero, which is no door. Bug caught: a 0 m "door" at the cylinder
    (the zone was cut to it and the chair drove at the cylinder)."""
    for name in ("paper-fig3", "paper-fig4", "paper-fig5"):
        assert wcnav.make_agent(name, seed=0).doors == []


def wall_across_the_first_leg(overrides: dict | None = None):
    """A clutter room's (seed 5) navigator at its start, and 25 points (map frame) of a 1.2 m wall
    across its route's first leg, 0.6 of the way along: (scenario, agent, wall)."""
    sc = config.load_scenario("clutter", overrides or {}, seed=5)
    agent = wcnav.make_agent(sc, seed=5)
    agent.reset()
    agent.estimate = agent.start.copy()
    a, b = agent.start[:2], agent.goals[0]
    mid = a + 0.6 * (b - a)
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.hypot(*(b - a))
    return sc, agent, np.array([mid + s * n for s in np.linspace(-0.6, 0.6, 25)])


def test_the_route_is_re_planned_around_what_the_chair_has_seen():
    """A clutter room: a wall of remembered echoes across the route's first leg. The new route
    keeps the chair's half-width plus the route clearance from every one of them (shapely), and
    ends at the target. Bug caught: the re-plan on the known map only (the echoes left out)."""
    sc, agent, wall = wall_across_the_first_leg()
    c, s_ = math.cos(agent.start[2]), math.sin(agent.start[2])
    d = wall - agent.start[:2]                                                   # world -> chair frame
    local = np.column_stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]])
    agent.monitor.reset()
    agent.monitor.remember(local, agent.odometry.pose, 0.0)
    agent._replan_if_blocked(10.0)
    assert any("re-planned" in e for e in agent.events)
    path = shapely.LineString([tuple(agent.start[:2])] + [tuple(g) for g in agent.goals])
    assert path.distance(shapely.MultiPoint([tuple(p) for p in wall])) >= agent.half_width + 0.15 - 0.05
    assert tuple(agent.goals[-1]) == pytest.approx((sc.target.x, sc.target.y))


def test_turn_to_turns_the_heading_back_between_its_least_and_most_rate():
    """A turn on the spot (V_L = -V_R) towards heading 0: right for a heading to the left, at
    gain x heading, at least the least rate and at most the most. Bug caught: the sign reversed
    (the chair turns away from the door's direction), the least rate ignored (a 0.02 rad/s
    command the casters do not carry out)."""
    track = 0.56
    for heading, rate in ((0.1, 0.15), (0.2, 0.3), (-0.05, 0.15), (1.0, 0.6)):
        vl, vr = doors.turn_to(heading, 1.5, 0.15, 0.6, track)
        assert vl == pytest.approx(-vr)
        assert (vr - vl) / track == pytest.approx(-math.copysign(rate, heading))


def gate_case(lateral: float, heading: float, overrides: dict | None = None):
    """A doorways navigator (0.85 m doors) believed at its first door's gate (the front 0.1 m
    before the gate line), ``lateral`` off its centre line and ``heading`` off its direction:
    (agent, door, rim speeds of the door behaviour)."""
    sc = config.load_scenario("doorways", {"generator.door_width": 0.85, **(overrides or {})}, seed=61)
    agent = wcnav.make_agent(sc, seed=61)
    agent.reset()
    d = agent.doors[0]
    s = -(agent.front + agent.cfg.doors.gate) + 0.1
    agent.estimate = np.array([*d.point(s, lateral), d.direction + heading])
    agent.events = []
    return agent, d, agent._through(d, d.point(s + 0.45))


def test_at_the_gate_a_chair_off_only_in_heading_turns_to_the_door():
    """0.85 m door, 7.5 cm of slack: 1 cm off the centre line and 0.08 rad off the door's
    direction (the front's swing 6 cm: not lined up) the chair turns on the spot to the right
    until lined up, then drives on; 5 cm off (more than half the slack) it backs up as before,
    and with ``doors.align = false`` always. Bugs caught: the turn for any lateral offset (a
    chair 5 cm off turned straight would still not fit), the turn never ended (it ends once
    lined up), the setting ignored."""
    agent, d, (vl, vr) = gate_case(0.01, 0.08)
    assert vl == pytest.approx(-vr) and vr < 0
    assert any("turning to the door" in e for e in agent.events)
    agent.estimate[2] = d.direction + 0.01                    # turned: lined up, the pursuit again
    vl, vr = agent._through(d, d.point(-0.5))
    assert not agent._align and vl + vr > 0
    agent, d, (vl, vr) = gate_case(0.05, 0.08)
    assert vl + vr < 0 and any("backing up" in e for e in agent.events)
    agent, d, (vl, vr) = gate_case(0.01, 0.08, {"agent.doors.align": False})
    assert vl + vr < 0 and any("backing up" in e for e in agent.events)


@pytest.mark.parametrize("leave", [True, False])
def test_a_door_beside_a_wall_is_left_with_the_doors_margin(leave):
    """Doorways seed 101, 0.80 m doors: the third door's edge is 10 cm from the corridor's wall,
    so on its centre line the chair leaves it 14.5 cm from that wall, which the monitor's own
    margin and inflation (5 + 5 cm) leave no turn on the spot nor backing up: it stops for good
    (the episode settles). Keeping the door's margin until a turn either way is free by the
    monitor's own (``doors.leave``) it arrives. Bug caught: the door's margins dropped at its
    exit (as before; every door beside a wall at 0.80 m settled, 8 of 8 such seeds)."""
    res = wcnav.run("doorways", seed=101, engine="kinematic", log=False, plot=False,
                    overrides={"generator.door_width": 0.8, "agent.doors.leave": leave})
    assert res["metrics"]["collisions"] == 0
    assert (res["stop"] == "arrived") if leave else (res["stop"] == "settled"), res["stop"]


@pytest.mark.parametrize("expected", ["sensor", "cone"])
def test_in_physics_the_first_door_is_passed(expected):
    """MuJoCo, its ultrasonic sonar, doorways seed 62 with 0.85 m doors, up to the first door
    passed (13 s): no collision when the filter expects the sonar's echoes; with the exact cone
    (the filter's model before) the estimate is off by more than the door's slack and the chair
    hits the frame (8.6 s). Bug caught: the physics world's chair not told its sonar's model,
    or the filter's expected reading not the sonar's."""
    # measured with the paper's motion noise: with the measured one (docs/odometry.md, 7.2) the exact
    # cone's chair no longer hits this frame in this run
    sc = config.load_scenario("doorways", {"generator.door_width": 0.85, "agent.localization.expected": expected,
                                           "agent.localization.motion_noise_from": "paper"}, seed=62)
    env = wcnav.load(sc, engine="physics", seed=62)
    nav = wcnav.make_agent(sc, seed=62, engine="physics")
    ts, passed = env.reset(), False
    while float(ts.observation["time"]) < 20.0 and not ts.last() and not passed:
        ts = env.step(nav(ts))
        passed = "door passed" in nav.events
    collided = env.ground_truth().collisions > 0
    assert (passed and not collided) if expected == "sensor" else collided
