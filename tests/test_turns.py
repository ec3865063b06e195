"""One owner of every turn decision (wcnav.agent.arbiter), arrival withheld while lost
(wcnav.agent.arrival) and the false_arrival metric."""
from __future__ import annotations

import math

import numpy as np

import wcnav
from wcnav import config
from wcnav.agent.arbiter import TurnArbiter
from wcnav.agent.arrival import ArrivalCheck, landmark_heading
from wcnav.agent.safety import uncertainty
from wcnav.metrics.run import false_arrival


def test_the_first_side_is_held_by_every_layer_until_its_reason_has_ended():
    """Bug caught: ``side`` answering each caller's own wish (the DVZ left, the monitor right)."""
    a = TurnArbiter(hold=1.0)
    assert a.side("blocked", 0.0, wanted=+0.3) == 1.0
    assert a.side("escape", 0.1, wanted=-1.0) == 1.0          # the monitor asks: it gets the held side
    assert a.command(0.3, -0.5, 0.2) == (0.3, 0.0)           # the controller's turn against it: straightened
    assert a.command(0.0, -0.5, 0.2, free=lambda s: False) == (0.0, 0.5)   # a pivot against it: the held way round
    assert a.command(0.3, 0.4, 0.2) == (0.3, 0.4)            # with it: untouched
    a.release_if_over(1.1)                                   # 0.9 s after the last reason: still held
    assert a.held == 1.0
    assert a.command(0.0, -0.5, 1.1, free=lambda s: True) == (0.0, -0.5)   # its way is free: released
    assert a.held == 0.0
    a.side("blocked", 0.2, wanted=+1.0)
    a.release_if_over(1.1)
    assert a.held == 1.0
    a.release_if_over(1.3)
    assert a.held == 0.0 and a.command(0.3, -0.5, 1.3) == (0.3, -0.5)


def test_the_first_side_is_the_free_one():
    """Bug caught: choosing the wanted side although its pivot is not free (the monitor then
    refuses it and escapes the other way: two owners again)."""
    a = TurnArbiter()
    assert a.side("blocked", 0.0, wanted=+1.0, free=lambda s: s < 0) == -1.0
    b = TurnArbiter()
    assert b.side("blocked", 0.0, wanted=+1.0, free=lambda s: False) == 1.0   # neither: as wanted


def test_only_the_monitor_can_overrule_the_held_side_and_it_says_so():
    a = TurnArbiter()
    a.side("blocked", 0.0, +1.0)
    a.take_events()
    a.force(-1.0, "escape", 0.5)
    assert a.held == -1.0 and any("forced right" in e for e in a.take_events())


def pivot_reversals(scenario, seed, engine, overrides, time_limit):
    """The commanded turns on the spot (|u| < 0.05 m/s, |r| >= 0.1 rad/s) and how often their sign
    changes, over the first ``time_limit`` s."""
    sc = config.load_scenario(scenario, {**overrides, "time_limit": time_limit})
    env, agent = wcnav.load(sc, engine=engine, seed=seed), wcnav.make_agent(sc, seed=seed)
    ts, signs = env.reset(), []
    while True:
        action = agent(ts)
        if abs(agent.u) < 0.05 and abs(agent.r) >= 0.1:
            signs.append(math.copysign(1.0, agent.r))
        if ts.last() or agent.done:
            break
        ts = env.step(action)
    return len(signs), sum(a != b for a, b in zip(signs, signs[1:]))


def test_a_chair_facing_an_obstacle_head_on_does_not_turn_back_and_forth():
    """paper-fig3, physics, seed 0, with the collision monitor: before the arbiter the DVZ's
    blocked pivot chose left, the monitor's escape right, and the chair turned back and forth to the
    time limit: with the monitor's memory of before (echoes on the cones' axes), 27 reversals of
    the turn on the spot in 20 s without the arbiter (``safety.arbiter = false``, the bug this
    catches, checked here), none with it; with the default memory (arcs) at most one."""
    axis = {"agent.safety.enabled": True, "agent.safety.echoes": "axis"}
    pivots, flips = pivot_reversals("paper-fig3", 0, "physics", axis, 20.0)
    assert pivots >= 10 and flips == 0                  # it did have to turn on the spot, one way
    _, flips_without = pivot_reversals("paper-fig3", 0, "physics", {**axis, "agent.safety.arbiter": False}, 20.0)
    assert flips_without >= 10                          # the two owners of before
    pivots, flips = pivot_reversals("paper-fig3", 0, "physics", {"agent.safety.enabled": True}, 20.0)
    assert pivots >= 10 and flips <= 1


def test_false_arrival_is_a_declaration_outside_the_tolerance():
    dist = np.array([3.0, 1.0, 0.5, 0.35, 0.2, 0.1])
    assert false_arrival(np.array([0, 0, 0, 1, 1, 1], bool), dist, 0.3) == 1     # declared at 0.35 m
    assert false_arrival(np.array([0, 0, 0, 0, 1, 1], bool), dist, 0.3) == 0     # declared at 0.2 m
    assert false_arrival(np.zeros(6, bool), dist, 0.3) == 0                      # never declared


def test_arrival_is_withheld_while_the_estimate_is_more_uncertain_than_the_tolerance():
    c = ArrivalCheck(tolerance=0.3, lost_time=5.0)
    assert c.certain(0.29) and not c.certain(0.31)
    _, ev = c.withhold(10.0, 0.5, *_sonar_map_pose((0.0, 0.0, 0.0)))
    assert any("arrival withheld" in e for e in ev)
    _, ev = c.withhold(15.0, 0.5, *_sonar_map_pose((0.0, 0.0, 0.0)))
    assert c.lost and any(e.startswith("lost") for e in ev)


def _sonar_map_pose(pose):
    from wcnav import geometry
    sc = config.load_scenario("paper-fig3")
    return geometry.Sonar.from_config(sc.sensors), geometry.Map.from_obstacles(sc.obstacles), np.array(pose)


def test_the_landmark_heading_points_the_sonars_at_the_known_map():
    """From (4, 4) the only obstacle, paper-fig3's cylinder at (2, 2), lies at 225 deg: the heading
    found must make some cone hold it (it is within 4 m), and none is found out of range."""
    sonar, known, _ = _sonar_map_pose((0, 0, 0))
    h = landmark_heading(sonar, known, (4.0, 4.0, 0.0))
    to_cylinder = math.atan2(2.0 - 4.0, 2.0 - 4.0)
    off = abs(math.remainder(h - to_cylinder, 2 * math.pi))
    assert off <= float(np.max(np.abs(sonar.bearing))) + sonar.half_angle
    assert landmark_heading(sonar, known, (9.0, 9.0, 0.0)) is None      # 9.9 m away: nothing to see


def test_an_uncertain_chair_does_not_declare_arrival_where_the_paper_navigator_does():
    """paper-fig3 in the kinematic world with an initial estimate spread far beyond the target's
    tolerance (the cloud never shrinks in the open space past the cylinder) and a stop radius the
    zero-order controller reaches: without the check the agent declares arrival with a position std
    above the 0.3 m tolerance; with it, it never does while the std exceeds it, says so (event,
    telemetry ``lost``) and turns to a landmark. Bug caught: the declaration not gated by the check (seen failing)."""
    # the paper's motion noise keeps the cloud wide (with the measured one it shrinks to a declared
    # std of 0.14 m at arrival: no uncertain chair to test; docs/odometry.md, 7.2)
    over = {"agent.localization.init_std": [0.6, 0.6, 0.02], "chair.errors.initial_pose_std": [0.0, 0.0, 0.0],
            "agent.safety.lost_time": 5.0, "agent.stop_radius": 0.25, "time_limit": 40.0,
            "agent.localization.motion_noise_from": "paper"}
    res = {}
    for check in (True, False):
        sc = config.load_scenario("paper-fig3", {**over, "agent.safety.arrival_check": check})
        env, agent = wcnav.load(sc, engine="kinematic", seed=3), wcnav.make_agent(sc, seed=3)
        ts, lost, events, declared_std = env.reset(), [], [], None
        while True:
            action = agent(ts)
            tel = agent.telemetry()
            if tel.arrived and declared_std is None:
                declared_std = uncertainty(agent.localizer.telemetry())[0]
            lost.append(tel.scalars.get("lost", 0.0))
            events += tel.events
            if ts.last() or agent.done:
                break
            ts = env.step(action)
        res[check] = (declared_std, max(lost), events)
    assert res[False][0] is not None and res[False][0] > 0.3       # the paper: arrival, though uncertain
    assert res[True][0] is None or res[True][0] <= 0.3
    assert res[True][1] == 1.0 and any("arrival withheld" in e for e in res[True][2])
