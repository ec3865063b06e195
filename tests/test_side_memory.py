"""``safety.side_memory`` (wcnav.agent.echoes.hold_unseen, an option): a remembered echo ages only
where a cone can see it — in the cone (|theta| <= alpha) nearer than R(theta) = max_range ·
edge^((theta/alpha)²). The premises are shapely's regions traced from that definition."""
import math

import numpy as np
import shapely
from shapely.ops import unary_union

import wcnav
from wcnav import config, geometry
from wcnav.agent import echoes, registry

EDGE = 0.5


def sonar():
    return geometry.Sonar.from_config(config.Sensors())


def view(s, j):
    """The oracle: the part of sensor j's cone a reading can see (chair frame)."""
    th = np.linspace(-s.half_angle, s.half_angle, 1441)
    rho = s.max_range * EDGE ** ((th / s.half_angle) ** 2)
    ang = s.bearing[j] + th
    return shapely.Polygon([(s.x[j], s.y[j])] + list(zip(s.x[j] + rho * np.cos(ang), s.y[j] + rho * np.sin(ang))))


def test_an_echo_ages_only_where_a_cone_can_see_it():
    """3000 remembered points around a chair at an odometry pose: after ``hold_unseen`` at time t a
    point's time is t exactly when it lies outside every sensor's view (shapely; points within 2 mm
    of a view's edge skipped), its old time otherwise, and no point moves. Seen to fail with the
    beam's reach dropped (the whole cone to max_range trusted: points beside the cones' edges far out
    kept ageing), with the cone's angle test dropped (every point within reach of a sensor aged, the
    sides and the back included) and with the cone twice as wide."""
    s = sonar()
    pose = (1.3, -0.7, 2.1)
    rng = np.random.default_rng(3)
    x, y, th = pose
    c, sn = math.cos(th), math.sin(th)
    chair = rng.uniform(-4.5, 4.5, (3000, 2))
    mem = np.column_stack([x + c * chair[:, 0] - sn * chair[:, 1], y + sn * chair[:, 0] + c * chair[:, 1],
                           rng.uniform(0.0, 5.0, len(chair))])
    before = mem.copy()
    got = echoes.hold_unseen(mem, s, pose, EDGE, 7.5)
    seen = unary_union([view(s, j) for j in range(s.n)])
    pts = shapely.points(chair)
    clear = shapely.distance(shapely.boundary(seen), pts) > 2e-3
    inside = shapely.contains(seen, pts)
    assert clear.sum() > 2900 and inside[clear].sum() > 300 and (~inside[clear]).sum() > 300
    assert np.array_equal(got[:, :2], mem[:, :2])
    expect = np.where(inside, mem[:, 2], 7.5)
    assert np.array_equal(got[clear, 2], expect[clear])
    assert np.array_equal(mem, before)                            # the input is not changed in place


def test_the_navigator_keeps_an_echo_beside_the_chair_past_memory_time():
    """The navigator's memory (``_remember``, readings that see nothing): an echo remembered beside
    the chair's rear corner, in no cone, and one ahead on sensor 2's axis, 1 m out, both remembered at
    t = 0; at t = 25 s no reading is fresh (nothing is erased). With ``memory_time`` 20 s, without
    the option both are forgotten; with it the one beside is kept (its time now 25 s) and the one
    ahead, where a cone can see it, ages and is forgotten.
    Seen to fail with the navigator's hook removed (the option read but not applied)."""
    kept = {}
    for on in (False, True):
        sc = config.scenario_from_dict({"name": "side", "target": {"x": 6.0, "y": 0.0}, "start": {"x": 0.0},
                                        "time_limit": 5.0, "agent": {"safety": {"side_memory": on}}})
        env = wcnav.load(sc, engine="kinematic", seed=0)
        agent = registry.build(wcnav.AgentSpec.from_scenario(sc), 0)
        agent.reset()
        agent(env.reset())
        s = agent.sonar
        ox, oy, oth = agent.odometry.pose
        c, sn = math.cos(oth), math.sin(oth)
        beside = (-0.2, -0.5)
        ahead = (s.x[1] + math.cos(s.bearing[1]), s.y[1] + math.sin(s.bearing[1]))
        agent.monitor.memory = np.array([[ox + c * px - sn * py, oy + sn * px + c * py, 0.0]
                                         for px, py in (beside, ahead)])
        agent._ranges = np.full(s.n, s.max_range)
        agent._explained = np.ones(s.n, bool)
        agent._remember(agent._ranges, np.zeros(s.n, bool), 25.0)   # no fresh reading: nothing erased
        kept[on] = agent.monitor.memory.copy()
    assert len(kept[False]) == 0
    assert len(kept[True]) == 1 and kept[True][0, 2] == 25.0
