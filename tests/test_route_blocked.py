"""Two options of the navigator's re-planning (wcnav.agent.navigator), from their definitions:
``replan_unseen`` — a chair stuck (moved less than ``replan_progress`` in twice ``replan_period``)
re-plans on the known map even while the monitor remembers no echo; ``safety.blocked_speed`` — for
``replan_period`` seconds after the route was found blocked by what the map does not know with no
other way ("kept"), the command's fastest footprint point (|u| + |r| x the corner radius, the
footprint's farthest corner from the axle) moves at most ``blocked_speed`` (u and r scaled by one
factor: the same arc, driven slower; a turn on the spot too)."""
import math

import numpy as np
import pytest

from wcnav import AgentSpec
from wcnav.agent.navigator import Navigator
from wcnav.config import load_scenario

OPEN = {"obstacles": [], "sensors.range_noise_std": 0.0, "agent.route": True}


def navigator(**over) -> Navigator:
    sc = load_scenario("paper-fig3", {**OPEN, **over})
    return Navigator(AgentSpec.from_scenario(sc), seed=0)


@pytest.mark.parametrize("unseen", [False, True])
def test_a_stuck_chair_that_remembers_nothing_replans_only_with_replan_unseen(unseen):
    """The odometry still for twice the replan period, the memory empty: a "(stuck)" re-plan around
    0 echoes with the option, none without it (main's behaviour). Bug caught (planted): the option
    not read (``if not len(seen): return`` kept: no re-plan with it on)."""
    nav = navigator(**{"agent.replan_unseen": unseen, "agent.replan_when_blocked": False})
    nav.monitor.memory = np.zeros((0, 3))
    events = []
    for k in range(int(2 * nav.cfg.replan_period / 0.5) + 2):
        nav.events = []
        nav._replan_if_blocked(0.5 * k)
        events += nav.events
    stuck = [e for e in events if e.startswith("route: re-planned around 0") and "(stuck)" in e]
    assert bool(stuck) == unseen, events


def ring_around_the_chair(nav: Navigator) -> np.ndarray:
    """Remembered echoes every 2 cm on a circle of 1 m about the chair: the way ahead crosses it and
    no route leaves it."""
    g = np.asarray(nav.estimate[:2], float)
    a = np.linspace(0.0, 2.0 * math.pi, int(2.0 * math.pi / 0.02), endpoint=False)
    return np.column_stack([g[0] + np.cos(a), g[1] + np.sin(a), np.zeros(len(a))])


def test_after_the_route_is_kept_the_command_is_slowed_to_blocked_speed_for_the_replan_period():
    """The chair in a ring of echoes (no route: the "kept" event at t = 0); a command
    (u, r) = rims (0.5, 0.6) m/s, then a turn on the spot (-0.4, 0.4): within ``replan_period`` the
    fastest corner (the corner radius from the footprint, by hand) moves at ``blocked_speed`` and r / u
    is the command's own; after it (and with the option off) the command is the rims' own. Bugs
    caught (planted): the "kept" time not recorded (never slowed); u alone bounded (the pivot not
    slowed: clutter-unknown 6200 pivots into what no cone saw)."""
    for slow in (0.0, 0.15):
        nav = navigator(**{"agent.safety.blocked_speed": slow})
        nav.monitor.memory = ring_around_the_chair(nav)       # odometry frame = world at the start
        nav.events = []
        nav._replan_if_blocked(0.0)
        assert "route: blocked by what the map does not know, no other way; kept" in nav.events
        x0, x1, y0, y1 = nav.spec.chair.footprint
        corner = max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1))
        for vl, vr in ((0.5, 0.6), (-0.4, 0.4)):
            u0, r0 = 0.5 * (vl + vr), (vr - vl) / nav.track
            for t in (0.1, nav.cfg.replan_period - 0.1, nav.cfg.replan_period + 0.1):
                nav._t = t
                nav._command(vl, vr)
                if slow and t < nav.cfg.replan_period:
                    assert abs(nav.u) + abs(nav.r) * corner == pytest.approx(slow, rel=1e-9)
                    assert nav.r * u0 == pytest.approx(r0 * nav.u, abs=1e-12)
                    assert nav.r * r0 > 0.0
                else:
                    assert (nav.u, nav.r) == pytest.approx((u0, r0), rel=1e-12, abs=1e-15)
