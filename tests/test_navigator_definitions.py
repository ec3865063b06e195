"""The navigator's own arithmetic from its docstrings (wcnav.agent.navigator), each part worked by
hand here: the command's wheel-speed limit (one common scale), the blocked-ahead test (the whole arc
of some cone inside the swept corridor and within stop_clearance of the front), eq. (14)'s
integration over a period with the chair's limits, and the hysteresis switch (sec. 3.4).
Written against the mutation audit's survivors of ``navigator`` (docs/testing.md); each test names
the mutants it was seen to kill."""
import math

import numpy as np
import pytest

from wcnav import AgentSpec
from wcnav.agent import dvz
from wcnav.agent.navigator import Navigator
from wcnav.config import load_scenario

OPEN = {"obstacles": [], "sensors.range_noise_std": 0.0}


def navigator(**over) -> Navigator:
    sc = load_scenario("paper-fig3", {**OPEN, **over})
    return Navigator(AgentSpec.from_scenario(sc), seed=0)


@pytest.mark.parametrize("limit", [None, 1.5, 100.0])
def test_a_command_is_the_rim_speeds_over_the_radius_scaled_once_to_the_limit(limit):
    """w = (V_L, V_R) / radius; if its larger magnitude exceeds min(max_wheel_speed, limit) both are
    scaled by the same factor (the turn's ratio kept); u, r are the kinematics of the scaled rims."""
    nav = navigator(**{"agent.safety.enabled": False})
    rng = np.random.default_rng(7)
    lim = min(nav.max_wheel, limit) if limit is not None else nav.max_wheel
    for _ in range(200):
        vl, vr = rng.uniform(-1.5, 1.5, 2)
        w = nav._command(vl, vr, limit=limit, prefer_turn=0.3)
        want = np.array([vl, vr]) / nav.radius
        peak = max(abs(want[0]), abs(want[1]))
        if peak > lim:
            want = want * (lim / peak)
        np.testing.assert_allclose(w, want, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(nav.wheels, want * nav.radius, rtol=1e-12, atol=1e-15)
        rim_l, rim_r = want * nav.radius
        assert nav.u == pytest.approx(0.5 * (rim_l + rim_r), rel=1e-12, abs=1e-15)
        assert nav.r == pytest.approx((rim_r - rim_l) / nav.track, rel=1e-12, abs=1e-15)


def blocked_by_hand(nav: Navigator, ranges: np.ndarray) -> bool:
    """The definition with the sensors' layout read from the scenario, not the Sonar's ray arrays."""
    p, sensors = nav.cfg.dvz, nav.spec.sensors
    k = sensors.rays_per_cone
    offsets = np.linspace(-sensors.cone_half_angle, sensors.cone_half_angle, k) if k > 1 else np.zeros(1)
    for s, r in zip(sensors.layout, ranges):
        a = s.bearing + offsets
        x, y = s.x + r * np.cos(a), s.y + r * np.sin(a)
        in_corridor = all(abs(yy) < nav.half_width + p.path_margin for yy in y)
        near = any(xx - nav.front < p.stop_clearance for xx in x) and r < sensors.max_range
        if in_corridor and near:
            return True
    return False


def test_blocked_ahead_is_a_whole_arc_in_the_corridor_near_the_front():
    """Random readings, some at max range (no echo): the navigator's test equals the definition
    worked sensor by sensor. Kills mutants of _blocked's corridor (``<`` of |y|, ``+ path_margin``),
    its nearness (``x - front``, ``< stop_clearance``, ``r < max_range``) and the all/any
    reductions."""
    nav = navigator()
    rng = np.random.default_rng(3)
    n, mx = nav.sonar.n, nav.sonar.max_range
    seen = {True: 0, False: 0}
    for _ in range(3000):
        ranges = rng.uniform(0.05, 1.2, n)
        ranges[rng.random(n) < 0.3] = mx
        want = blocked_by_hand(nav, ranges)
        assert nav._blocked(ranges) == want, ranges
        seen[want] += 1
    assert min(seen.values()) > 100           # both answers exercised


def test_no_echo_never_blocks_even_inside_the_corridor():
    """A reading at max range is no echo: it blocks nothing even if a short max range puts its arc
    in the corridor, near the front (``r < max_range`` -> ``<=``)."""
    nav = navigator(**{"sensors.max_range": 0.15})
    ranges = np.full(nav.sonar.n, nav.sonar.max_range)
    assert not blocked_by_hand(nav, ranges)
    assert not nav._blocked(ranges)
    assert blocked_by_hand(nav, ranges - 1e-9)      # the same arcs as echoes would block
    assert nav._blocked(ranges - 1e-9)


def deformation(nav: Navigator, px, py, u: float) -> dvz.Deformation:
    rho, beta = dvz.polar_bins(np.asarray(px, float), np.asarray(py, float), nav.cfg.dvz.sectors)
    return dvz.deformation(rho, beta, u, nav.cfg.dvz)


def to_the_side(nav: Navigator, rng, u: float) -> dvz.Deformation:
    """The zone with 1-5 obstacles drawn 0.4-1.5 m away to the sides (0.6-2.2 rad off the
    heading either way), so that nothing blocks."""
    n = rng.integers(1, 6)
    ang = rng.uniform(0.6, 2.2, n) * rng.choice([-1.0, 1.0], n)
    dist = rng.uniform(0.4, 1.5, n)
    return deformation(nav, dist * np.cos(ang), dist * np.sin(ang), u)


@pytest.mark.parametrize("u_meas", [0.0, 0.2, 0.45])
def test_avoidance_integrates_eq_14_over_the_period_within_the_limits(u_meas):
    """Not blocked: u = max(creep, clip(u_meas + dt * du/dt, 0, max_speed)), r = clip(r_dvz +
    max(0, 1 - I / goal_fade) * r_goal, +-max_yaw_rate), with (du/dt, r_dvz) eq. (14)'s
    (wcnav.agent.dvz.control_law). Obstacles to the side, so that nothing blocks."""
    nav = navigator(**{"agent.safety.enabled": False})
    p = nav.cfg.dvz
    rng = np.random.default_rng(11)
    done = 0
    for _ in range(300):
        df = to_the_side(nav, rng, u_meas)
        dt, phi, r_goal = 0.1, rng.uniform(-1, 1), rng.uniform(-1.5, 1.5)
        nav._ranges = np.full(nav.sonar.n, nav.sonar.max_range)
        nav._turn = 0.0
        u, r = nav._avoid(df, u_meas, dt, phi, r_goal, np.zeros(0), np.zeros(0))
        u_dot, r_dvz = dvz.control_law(df, u_meas, p)
        want_u = max(p.creep_speed, min(max(u_meas + dt * u_dot, 0.0), p.max_speed))
        want_r = min(max(r_dvz + max(0.0, 1.0 - df.I / p.goal_fade) * r_goal, -p.max_yaw_rate), p.max_yaw_rate)
        assert u == pytest.approx(want_u, rel=1e-12, abs=1e-15)
        assert r == pytest.approx(want_r, rel=1e-12, abs=1e-15)
        done += df.I > 0
    assert done > 100                           # the zone was intruded in most draws


def test_blocked_the_chair_turns_on_the_spot_one_way_until_clear():
    """Blocked (arbiter off): u = 0 and r = side * max(|r_dvz|, min_turn_rate), the side chosen once —
    the DVZ's yaw-rate sign, else the target's, else left — and kept while blocked, dropped when
    clear. Kills the side's choice (``abs(r_dvz) > 1e-3``, ``phi != 0``, the ``1.0`` default),
    ``max`` of the turn rate, and the latch (``_turn == 0.0``)."""
    nav = navigator(**{"agent.safety.arbiter": False})
    p = nav.cfg.dvz
    n, mx = nav.sonar.n, nav.sonar.max_range
    ahead = np.full(n, mx)
    front = int(np.argmin(np.abs([s.bearing for s in nav.spec.sensors.layout])))
    ahead[front] = 0.1
    assert nav._blocked(ahead)
    nav._ranges, nav._turn = ahead, 0.0
    none = deformation(nav, [], [], 0.0)          # nothing in the zone: r_dvz = 0
    assert dvz.control_law(none, 0.0, p)[1] == 0.0
    # no DVZ turn, no target turn: left, at the least turn rate
    u, r = nav._avoid(none, 0.0, 0.1, 0.0, 0.0, np.zeros(0), np.zeros(0))
    assert (u, r) == (0.0, p.min_turn_rate)
    # no DVZ turn: the target's side, kept while blocked even when the target's side flips
    nav._turn = 0.0
    assert nav._avoid(none, 0.0, 0.1, -0.4, 0.0, np.zeros(0), np.zeros(0)) == (0.0, -p.min_turn_rate)
    assert nav._avoid(none, 0.0, 0.1, +0.4, 0.0, np.zeros(0), np.zeros(0)) == (0.0, -p.min_turn_rate)
    # clear: the side is dropped, and the next block chooses again
    nav._ranges = np.full(n, mx)
    u, r = nav._avoid(none, 0.0, 0.1, +0.4, 0.0, np.zeros(0), np.zeros(0))
    assert nav._turn == 0.0 and u == p.creep_speed
    nav._ranges = ahead
    assert nav._avoid(none, 0.0, 0.1, +0.4, 0.0, np.zeros(0), np.zeros(0)) == (0.0, p.min_turn_rate)
    # a DVZ turn: its side and magnitude, over the target's
    for side in (1.0, -1.0):
        df = deformation(nav, [0.6], [side * 0.25], 0.3)
        r_dvz = dvz.control_law(df, 0.0, p)[1]
        assert abs(r_dvz) > 1e-3
        nav._turn = 0.0
        u, r = nav._avoid(df, 0.0, 0.1, -math.copysign(0.4, r_dvz), 0.0, np.zeros(0), np.zeros(0))
        want = math.copysign(max(abs(r_dvz), p.min_turn_rate), r_dvz)
        assert u == 0.0
        assert r == pytest.approx(min(max(want, -p.max_yaw_rate), p.max_yaw_rate), rel=1e-12)


def test_the_uncertainty_the_monitor_and_arrival_read_is_this_steps_localizer_spread():
    """Every step, the navigator's (position std, heading std) is wcnav.agent.safety.uncertainty of
    the localizer's telemetry after that step's predict and update — not a stale one. Kills the cache's
    ``tel is not self._uncertainty_of`` -> ``not (...)`` (the (0, 0) of the reset for ever)."""
    from wcnav.agent.safety import uncertainty
    from wcnav.world.kinematic import KinematicWorld
    sc = load_scenario("paper-fig3", {**OPEN, "chair.errors.initial_pose_std": [0.05, 0.05, 0.02]})
    env, nav = KinematicWorld(sc, seed=0), Navigator(AgentSpec.from_scenario(sc), seed=0)
    ts = env.reset()
    stds = []
    for _ in range(8):
        action = nav(ts)
        want = uncertainty(nav.localizer.telemetry())
        assert nav._uncertainty() == want and nav._uncertainty() == want
        stds.append(want)
        ts = env.step(action)
    assert all(p > 0.0 and h > 0.0 for p, h in stds) and len(set(stds)) > 1


@pytest.mark.parametrize("lookahead", [0.45, 1.0])
def test_in_a_door_the_chair_pursues_the_centre_line_point_lookahead_ahead_capped_past_the_exit(lookahead):
    """In a door (hallway.toml's), the go-to point is the centre line's point ``lookahead`` beyond the
    chair's own, at most ``exit`` + 0.5 m past the door's plane. With a lookahead of 1 m the cap binds.
    Kills ``exit + 0.5`` -> ``exit / 0.5`` (the cap never binds at the default lookahead)."""
    from wcnav.world.kinematic import KinematicWorld
    sc = load_scenario("hallway", {"start": {"x": 3.2, "y": 0.05, "theta": 0.0}, "sensors.range_noise_std": 0.0,
                                   "agent.doors.lookahead": lookahead})
    env, nav = KinematicWorld(sc, seed=0), Navigator(AgentSpec.from_scenario(sc), seed=0)
    dc = nav.cfg.doors
    asked = []
    fuzzy = nav.fuzzy
    nav.fuzzy = lambda est, goal: (asked.append((np.array(est), nav.door, np.array(goal))), fuzzy(est, goal))[1]
    ts = env.reset()
    for _ in range(80):
        ts = env.step(nav(ts))
    in_door = [(est, d, goal) for est, d, goal in asked if d is not None]
    capped = 0
    for est, d, goal in in_door:
        s = d.frame(est[0], est[1])[0]
        np.testing.assert_allclose(goal, d.point(min(s + lookahead, dc.exit + 0.5)), atol=1e-12)
        capped += s + lookahead > dc.exit + 0.5
    assert len(in_door) > 20 and (capped > 0) == (lookahead > 0.5)


@pytest.mark.parametrize("heading", [0.3, -0.3, 1.2])
def test_at_a_doors_gate_not_lined_up_the_chair_backs_up_straight_along_the_door(heading):
    """At the gate with a lateral offset too large to fix by a turn (docs of Navigator._through): the
    rims of u = -reverse_speed, r = clip(-turn_gain * heading, +-max_turn_rate), i.e.
    V_L,R = u -+ r L / 2, until ``approach`` - 0.05 m before the plane. Kills ``r * track / 2.0`` ->
    ``** 2.0`` and the clip's sign."""
    sc = load_scenario("hallway", {"sensors.range_noise_std": 0.0})
    nav = Navigator(AgentSpec.from_scenario(sc), seed=0)
    d, dc = nav.doors[0], nav.cfg.doors
    s = -(nav.front + 0.5 * dc.gate)                    # within the gate
    x, y = d.point(s, 0.3)                              # 0.3 m off the centre line: more than a turn can fix
    nav.estimate = np.array([x, y, d.direction + heading])
    nav._realign = nav._align = False
    nav.events = []
    vl, vr = nav._through(d, d.point(0.0))
    u, r = -dc.reverse_speed, min(max(-dc.turn_gain * heading, -dc.max_turn_rate), dc.max_turn_rate)
    assert (vl, vr) == pytest.approx((u - r * nav.track / 2, u + r * nav.track / 2), rel=1e-12)
    assert nav._realign and nav.events[-1].endswith("backing up")
    nav.estimate = np.array([*d.point(-dc.approach + 0.04, 0.3), d.direction + heading])
    nav._through(d, d.point(0.0))
    assert not nav._realign                             # far enough back: try again


@pytest.mark.parametrize("r_dvz", [5e-4, -5e-4, 0.0])
def test_a_dvz_turn_below_a_milliradian_per_second_leaves_the_side_to_the_target(r_dvz, monkeypatch):
    """Blocked, with eq. (14)'s yaw rate below 1e-3 rad/s (no side of its own): the chair turns towards
    the target (phi's sign), at the least turn rate. Kills ``abs(r_dvz) > 1e-3`` -> ``!= 1e-3`` (a
    tiny DVZ turn taking the side)."""
    nav = navigator(**{"agent.safety.arbiter": False})
    p = nav.cfg.dvz
    monkeypatch.setattr(dvz, "control_law", lambda df, u, params: (0.0, r_dvz))
    ahead = np.full(nav.sonar.n, nav.sonar.max_range)
    ahead[int(np.argmin(np.abs([s.bearing for s in nav.spec.sensors.layout])))] = 0.1
    none = deformation(nav, [], [], 0.0)
    for phi in (-0.4, 0.4):
        nav._ranges, nav._turn = ahead, 0.0
        u, r = nav._avoid(none, 0.0, 0.1, phi, 0.0, np.zeros(0), np.zeros(0))
        assert (u, r) == (0.0, math.copysign(p.min_turn_rate, phi))


@pytest.mark.parametrize("kind", ["axis", "arc"])
def test_the_monitor_remembers_unexplained_echoes_as_axis_points_or_as_arcs(kind):
    """safety.echoes: "axis" remembers each unexplained echo as the one point on its cone's axis at
    its range; "arc" as points of its cone's arc at that range, across the cone. One step beside an
    unknown cylinder (the known map empty: every echo is unexplained), the memory in the world frame
    at the start pose, worked from the sensor layout. Kills ``sc.echoes == "axis"`` -> ``not (...)``."""
    from wcnav.world.kinematic import KinematicWorld
    sc = load_scenario("paper-fig3", {"obstacles": [{"kind": "cylinder", "center": [0.9, 0.8], "radius": 0.25,
                                                     "known": False}],
                                      "sensors.range_noise_std": 0.0, "agent.safety.echoes": kind,
                                      "agent.safety.memory_cell": 0.0})
    env, nav = KinematicWorld(sc, seed=0), Navigator(AgentSpec.from_scenario(sc), seed=0)
    ts = env.reset()
    raw = np.asarray(ts.observation["ranges"], float)
    nav(ts)
    x0, y0, th0 = sc.start.x, sc.start.y, sc.start.theta
    mem = nav.monitor.memory[:, :2]
    echo = [(s, r) for s, r in zip(sc.sensors.layout, raw) if r < sc.sensors.max_range - nav.cfg.safety.explained]
    assert echo
    origins = [(x0 + math.cos(th0) * s.x - math.sin(th0) * s.y, y0 + math.sin(th0) * s.x + math.cos(th0) * s.y)
               for s, _ in echo]
    if kind == "axis":
        want = [(ox + r * math.cos(th0 + s.bearing), oy + r * math.sin(th0 + s.bearing))
                for (s, r), (ox, oy) in zip(echo, origins)]
        np.testing.assert_allclose(mem, want, atol=1e-9)
        return
    assert len(mem) > len(echo)
    off_axis = []
    for px, py in mem:                  # each point on some echoing sensor's arc, at its range, in its cone
        fits = [abs(math.hypot(px - ox, py - oy) - r) < 1e-9
                and abs(math.remainder(math.atan2(py - oy, px - ox) - th0 - s.bearing, 2 * math.pi))
                <= sc.sensors.cone_half_angle + 1e-9
                for (s, r), (ox, oy) in zip(echo, origins)]
        assert any(fits)
        k = fits.index(True)
        (s, _), (ox, oy) = echo[k], origins[k]
        off_axis.append(abs(math.remainder(math.atan2(py - oy, px - ox) - th0 - s.bearing, 2 * math.pi)))
    assert max(off_axis) > 0.5 * sc.sensors.cone_half_angle


def test_echoes_the_known_map_explains_are_not_remembered_and_an_unknown_one_is():
    """safety.echoes = "axis": an echo is remembered only if it is nearer than the known map's range
    (from the estimate) by more than ``safety.explained``. Beside a known box and an unknown cylinder,
    after one step the memory holds the cylinder's echoes only: each remembered point is nearer to the
    cylinder than to the box. Kills ``ranges < expected - explained`` -> ``+ explained``."""
    from wcnav.world.kinematic import KinematicWorld
    obstacles = [{"kind": "box", "center": [1.6, -0.2], "size": [0.6, 0.6], "known": True},
                 {"kind": "cylinder", "center": [-0.2, 1.4], "radius": 0.25, "known": False}]
    sc = load_scenario("paper-fig3", {"obstacles": obstacles, "sensors.range_noise_std": 0.0,
                                      "chair.errors.initial_pose_std": [0.0, 0.0, 0.0],
                                      "agent.safety.echoes": "axis"})
    env, nav = KinematicWorld(sc, seed=0), Navigator(AgentSpec.from_scenario(sc), seed=0)
    ts = env.reset()
    raw = np.asarray(ts.observation["ranges"], float)
    expected = nav.sonar.read(nav.known_map, nav.start)[0]
    box_echo = (raw < sc.sensors.max_range) & (np.abs(raw - expected) < 1e-6)
    assert box_echo.any()                      # the box is seen, and the map explains it
    nav(ts)
    mem = nav.monitor.memory[:, :2]
    assert len(mem) > 0
    d_cyl = np.hypot(mem[:, 0] + 0.2, mem[:, 1] - 1.4) - 0.25
    d_box = nav.known_map.points_distance(mem)
    assert (d_cyl < d_box).all() and (d_cyl < 0.05).all()


def test_only_readings_taken_this_period_enter_the_dvz_memory():
    """_obstacle_points (agent.dvz.memory_time > 0): of this step's echoes only the fresh ones (the
    sensors that fired since the last step) are added to the DVZ's memory; without a ``fresh`` mask,
    every echo. Kills ``p.memory_time > 0`` -> ``== 0`` in the fresh guard (stale readings remembered)."""
    nav = navigator(**{"agent.safety.enabled": False})
    assert nav.cfg.dvz.memory_time > 0
    n = nav.sonar.n
    ranges = np.full(n, 0.8)
    fresh = np.arange(n) % 3 == 0
    nav._explained = np.zeros(n, bool)
    nav._memory = np.zeros((0, 4))
    nav._obstacle_points(ranges, 0.0, fresh)
    assert len(nav._memory) == int(fresh.sum())
    nav._memory = np.zeros((0, 4))
    nav._obstacle_points(ranges, 0.0)
    assert len(nav._memory) == n


def test_a_chair_that_has_not_moved_for_twice_the_replan_period_replans_as_stuck():
    """agent.route with re-planning: a chair whose odometry has moved less than ``replan_progress`` for
    twice ``replan_period`` is stuck and re-plans, even when the way ahead is clear of what it remembers;
    one that keeps moving is not. Kills the anchor's ``> replan_progress`` -> ``!= replan_progress``
    (the anchor reset every step: never stuck)."""
    over = {"agent.route": True, "agent.replan_when_blocked": False}
    for moving in (False, True):
        nav = navigator(**over)
        nav.monitor.memory = np.array([[-3.0, -3.0, 0.0]])      # one remembered echo, far behind
        period = nav.cfg.replan_period
        events = []
        for k in range(int(2 * period / 0.5) + 2):
            t = 0.5 * k
            if moving:
                nav.odometry.pose[:2] = nav.start[:2] + 0.2 * k
            nav.events = []
            nav._replan_if_blocked(t)
            events += nav.events
        stuck = [e for e in events if e.startswith("route: re-planned") and e.find("(stuck)") > 0]
        assert bool(stuck) == (not moving), events


@pytest.mark.parametrize("on_the_way", [False, True])
def test_a_moving_chair_replans_only_when_a_remembered_echo_touches_the_way_ahead(on_the_way):
    """replan_when_blocked: a moving chair re-plans when a remembered echo lies within half-width +
    margin of the way ahead, and not for one far off it. Kills ``d < near`` -> ``d > near``."""
    nav = navigator(**{"agent.route": True})
    goal = nav.goals[-1]
    echo = 0.5 * (nav.start[:2] + goal) if on_the_way else np.array([-3.0, -3.0])
    nav.monitor.memory = np.array([[echo[0], echo[1], 0.0]])
    events = []
    for k in range(int(2 * nav.cfg.replan_period / 0.5) + 2):
        nav.odometry.pose[:2] = nav.start[:2] + 0.2 * k
        nav.events = []
        nav._replan_if_blocked(0.5 * k)
        events += nav.events
    assert any(e.startswith("route: re-planned") for e in events) == on_the_way, events


@pytest.mark.parametrize("inside", [False, True])
def test_the_way_ahead_is_blocked_within_half_width_plus_margin_of_an_echo(inside):
    """replan_when_blocked: an echo 3 cm inside half-width + margin of the way ahead (shapely's
    distance to the polyline from the estimate through the remaining goals, cut at
    ``replan_horizon``) makes the first call re-plan; one 3 cm outside does not. Kills
    ``half_width + margin`` -> ``half_width / margin`` (the open survivor of docs/testing.md's
    navigator sample: a way "blocked" by an echo 3 m off it), seen failing with it planted."""
    from shapely.geometry import LineString, Point
    from shapely.ops import substring

    nav = navigator(**{"agent.route": True})
    near = nav.half_width + nav.cfg.safety.margin
    a, b = np.asarray(nav.estimate[:2]), np.asarray(nav.goals[nav.goal_index])
    along = (b - a) / np.hypot(*(b - a))
    mid = a + 0.5 * min(float(np.hypot(*(b - a))), nav.cfg.replan_horizon) * along
    echo = mid + np.array([-along[1], along[0]]) * (near + (-0.03 if inside else 0.03))
    way = substring(LineString([tuple(a)] + [tuple(g) for g in nav.goals[nav.goal_index:]]), 0.0,
                    nav.cfg.replan_horizon)
    assert (way.distance(Point(*echo)) < near) == inside        # the oracle agrees with the setup
    nav.monitor.memory = np.array([[echo[0], echo[1], 0.0]])     # odometry frame = world at the start
    nav.events = []
    nav._replan_if_blocked(0.0)
    assert any(e.startswith("route: re-planned") for e in nav.events) == inside, nav.events


def test_remembered_echoes_are_placed_in_the_world_with_the_estimate():
    """_seen(): the monitor's memory (odometry frame) taken into the chair frame at the odometry pose,
    then into the world at the estimate: p_world = estimate_xy + R(estimate_theta) p_chair. Kills
    ``c * p[:, 0]`` -> ``c ** p[:, 0]`` (and the like) in that rotation."""
    nav = navigator(**{"agent.route": True})
    rng = np.random.default_rng(4)
    pts = rng.uniform(-3, 3, (20, 2))
    nav.monitor.memory = np.column_stack([pts, np.zeros(20)])
    nav.odometry.pose[:] = [0.4, -0.2, 0.7]
    nav.estimate = np.array([1.5, 2.0, -1.1])
    x, y, th = nav.odometry.pose
    c, s = math.cos(th), math.sin(th)
    chair = np.column_stack([c * (pts[:, 0] - x) + s * (pts[:, 1] - y), -s * (pts[:, 0] - x) + c * (pts[:, 1] - y)])
    ex, ey, et = nav.estimate
    want = np.column_stack([ex + math.cos(et) * chair[:, 0] - math.sin(et) * chair[:, 1],
                            ey + math.sin(et) * chair[:, 0] + math.cos(et) * chair[:, 1]])
    np.testing.assert_allclose(nav._seen(), want, atol=1e-12)


@pytest.mark.parametrize("phi", [0.5 * math.pi + 0.01, 2.0, math.pi, -0.5 * math.pi - 0.01, -2.5])
def test_in_avoidance_with_the_goal_behind_eq_14_has_no_creep_floor_and_the_target_its_full_pull(phi):
    """Not blocked, the goal more than 90 deg off the heading: u = clip(u_meas + dt * du/dt, 0,
    max_speed) (no creep floor), r = clip(r_dvz + r_goal, +-max_yaw_rate) (the target's pull not
    faded), with (du/dt, r_dvz) eq. (14)'s. The bug it guards against (hallway-people social
    seeds 3, 11, 27 of the shipped suite): the creep speed drove the chair away from its goal
    behind people walking on, for 8 m, until its back, where it has no sensor, met a person.
    Planted: the creep branch for every phi (the former rule); seen failing."""
    nav = navigator(**{"agent.safety.enabled": False, "agent.dvz.goal_behind": True})
    p = nav.cfg.dvz
    rng = np.random.default_rng(12)
    slow = 0
    for _ in range(200):
        u_meas = rng.uniform(0.0, 0.45)
        df = to_the_side(nav, rng, u_meas)
        nav._ranges = np.full(nav.sonar.n, nav.sonar.max_range)
        nav._turn = 0.0
        r_goal = rng.uniform(-1.5, 1.5)
        u, r = nav._avoid(df, u_meas, 0.1, phi, r_goal, np.zeros(0), np.zeros(0))
        u_dot, r_dvz = dvz.control_law(df, u_meas, p)
        assert u == pytest.approx(min(max(u_meas + 0.1 * u_dot, 0.0), p.max_speed), rel=1e-12, abs=1e-15)
        assert r == pytest.approx(min(max(r_dvz + r_goal, -p.max_yaw_rate), p.max_yaw_rate), rel=1e-12, abs=1e-15)
        slow += u < p.creep_speed
    assert slow > 50                            # the floor would have lifted these


@pytest.mark.parametrize("phi", [0.5 * math.pi - 0.01, -0.5 * math.pi + 0.01])
def test_in_avoidance_with_the_goal_ahead_the_creep_speed_still_applies(phi):
    """The goal within 90 deg of the heading: the paper's avoidance (eq. 14 with the creep floor),
    unchanged, with `agent.dvz.goal_behind` on or off; off (the default) the floor applies with the
    goal behind too. Planted: the goal-behind rule at |phi| > 45 deg; the rule on whatever the
    setting; each seen failing."""
    for on in (True, False):
        nav = navigator(**{"agent.safety.enabled": False, "agent.dvz.goal_behind": on})
        df = deformation(nav, [0.8], [0.9], 0.0)
        nav._ranges = np.full(nav.sonar.n, nav.sonar.max_range)
        u, _ = nav._avoid(df, 0.0, 0.1, phi, 0.0, np.zeros(0), np.zeros(0))
        assert u >= nav.cfg.dvz.creep_speed
    # off (the default), the creep floor applies with the goal behind too
    u, _ = nav._avoid(df, 0.0, 0.1, math.copysign(2.5, phi), 0.0, np.zeros(0), np.zeros(0))
    assert u >= nav.cfg.dvz.creep_speed


def _unicycle(pose, u, r, seconds, n=400):
    """The test's own kinematics: the unicycle in n small steps (midpoint heading)."""
    x, y, th = (float(v) for v in pose)
    out, h = [], seconds / n
    for _ in range(n):
        mid = th + 0.5 * r * h
        x, y, th = x + u * h * math.cos(mid), y + u * h * math.sin(mid), th + r * h
        out.append((x, y, th))
    return out


def _first_within(nav: Navigator, box, u: float, r: float, seconds: float, margin: float) -> float:
    """shapely: the first time the footprint held on (u, r) from the start comes within ``margin`` of ``box``."""
    from shapely.geometry import Polygon
    x0, x1, y0, y1 = nav.spec.chair.footprint
    for i, (x, y, th) in enumerate(_unicycle(nav.start, u, r, seconds)):
        c, s = math.cos(th), math.sin(th)
        foot = Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])
        if foot.distance(box) < margin:
            return (i + 1) * seconds / 400
    return math.inf


@pytest.mark.parametrize("ahead", [1.0, 3.0])
def test_free_way_lets_go_of_the_held_side_only_when_straight_is_not_free_and_the_controllers_way_is(ahead):
    """``safety.free_way``: the arbiter holds left; the controller wants (0.3, -1.0), a turn right.
    With a box ahead-left whose sweep straight ahead comes within the margin sooner than
    ``time_before_collision`` while the turn right keeps the margin plus the most the monitor
    inflates the footprint (``max_inflation``) over the horizon (shapely, the test's own unicycle),
    the held side is let go and the controller's command goes on untouched; with the box 3 m away
    (both free) the side stays held and the command is straightened, as without the option.
    Planted bugs, each seen failing: ``_free_way`` always False (r straightened to 0 into the
    box's sweep: the monitor slowed it, the chair forward-and-back of clutter-unknown 6056, 6280);
    the straight test dropped (the side let go with the box 3 m away)."""
    import shapely

    from wcnav.agent.kinematics import inverse
    box = shapely.box(ahead - 0.1, 0.35, ahead + 0.1, 0.65)
    over = {"start.theta": 0.0, "obstacles": [{"kind": "box", "center": [ahead, 0.5], "size": [0.2, 0.3]}]}
    sc = load_scenario("paper-fig3", {**OPEN, **over})
    horizon, tbc = sc.agent.safety.horizon, sc.agent.safety.time_before_collision
    for free_way in (True, False):
        nav = navigator(**over, **{"agent.safety.free_way": free_way})
        sc = nav.cfg.safety
        straight = _first_within(nav, box, 0.3, 0.0, horizon, sc.margin)
        turn = _first_within(nav, box, 0.3, -1.0, horizon, sc.margin + sc.max_inflation)
        assert turn == math.inf and (straight < tbc) == (ahead == 1.0)          # the premise, by shapely
        nav.arbiter.side("escape", 0.0, 1.0)                                     # held: left
        nav.arbiter.take_events()
        nav._command(*inverse(0.3, -1.0, nav.track), prefer_turn=-1.0)
        let_go = free_way and ahead == 1.0
        assert any("released left" in e for e in nav.events) == let_go, (free_way, nav.events)
        assert nav.arbiter.held == (0.0 if let_go else 1.0)
        if let_go or ahead == 3.0:                                               # passed untouched
            assert nav.safety_action == "pass"
            assert (nav.u, nav.r) == (pytest.approx(0.3, abs=1e-12), pytest.approx(-1.0 if let_go else 0.0, abs=1e-12))
        else:                                                                    # straightened, then slowed
            assert nav.safety_action == "slow" and nav.r == 0.0 and 0.0 < nav.u < 0.3


def test_with_a_pivot_limit_the_blocked_turn_never_turns_the_goal_further_off_than_the_limit():
    """``agent.dvz.pivot_limit`` (docs/people.md, the flight): blocked, the turn on the spot goes on
    while the goal is less than the limit off the heading or the turn brings it nearer the
    heading; else the chair stands (u = r = 0) until the way is clear. "Further off" is read from
    the geometry: the goal's bearing phi after a small turn r dt, |remainder(phi - r dt)| > |phi|.
    Off (0, the default) it turns whatever phi (the paper's). The limit acts only on a leg along a
    corridor (Navigator._in_corridor: hallway-people's lead into its lane, the first goal), never
    in a room (paper-fig3 emptied), where standing instead of turning cost clutter-unknown two
    rooms (docs/people.md). Planted and seen failing: the test of the turn's direction reversed
    (``r * phi > 0``), ``>=`` -> ``>`` at the limit (kept by the limit itself among the phis),
    the limit applied with the setting off, the limit applied in a room (``_in_corridor`` left
    out)."""
    limit = 1.0
    hallway = {"agent.safety.arbiter": False, "generator.people": 0, "sensors.range_noise_std": 0.0}
    for setting, room in ((limit, False), (0.0, False), (limit, True)):
        if room:
            nav = navigator(**{"agent.safety.arbiter": False, "agent.dvz.pivot_limit": setting})
        else:
            sc = load_scenario("hallway-people", {**hallway, "agent.dvz.pivot_limit": setting}, seed=2001)
            nav = Navigator(AgentSpec.from_scenario(sc), seed=0)
            nav._explained = np.zeros(nav.sonar.n, bool)
            assert nav._in_corridor
        p = nav.cfg.dvz
        n, mx = nav.sonar.n, nav.sonar.max_range
        ahead = np.full(n, mx)
        ahead[int(np.argmin(np.abs([s.bearing for s in nav.spec.sensors.layout])))] = 0.1
        none = deformation(nav, [], [], 0.0)
        stood = 0
        for phi in [*np.linspace(-3.1, 3.1, 63), limit, -limit]:
            for side in (1.0, -1.0):
                nav._ranges, nav._turn = ahead, side
                u, r = nav._avoid(none, 0.0, 0.1, float(phi), 0.0, np.zeros(0), np.zeros(0))
                turn = side * p.min_turn_rate
                further = abs(math.remainder(phi - turn * 0.01, 2.0 * math.pi)) > abs(phi)
                want = 0.0 if setting > 0.0 and not room and abs(phi) >= limit and further else turn
                assert (u, r) == (0.0, want), (setting, room, phi, side)
                stood += want == 0.0
        assert (stood > 40) == (setting > 0.0 and not room)


@pytest.mark.parametrize("controller_r", [-1.0, 0.0])
def test_the_monitor_refusing_the_arbiters_straightening_does_not_renew_the_held_side(controller_r):
    """``safety.own_reason`` (wcnav.agent.arbiter: the side is held while a reason persists and for
    ``turn_hold`` after the last one ended; "escape" is the monitor not passing *the controller's*
    command). The arbiter holds left from t = 0; a box ahead-left makes the monitor slow a straight
    (0.3, 0) every step (the chair does not move here). Controller (0.3, -1.0): the arbiter
    straightens it to (0.3, 0), the monitor slows that — the arbiter's own doing, no reason — so the
    side is released ``turn_hold`` after t = 0 and the controller's turn right then passes. Controller
    (0.3, 0): its own command is slowed, the reason persists, the side stays held. Off (main), the
    straightened command's slowing renewed the hold every step: the side never let go (the forward
    and back of clutter-unknown 12022, docs/paper-notes.md); seen failing with the check removed
    from ``_monitored`` (held to the end for -1.0), and with ``persist`` dropped altogether (released
    for 0.0)."""
    from wcnav.agent.kinematics import inverse
    over = {"start.theta": 0.0, "obstacles": [{"kind": "box", "center": [1.0, 0.5], "size": [0.2, 0.3]}]}
    for own in (True, False):
        nav = navigator(**over, **{"agent.safety.own_reason": own})
        hold = nav.cfg.safety.turn_hold
        nav.arbiter.side("escape", 0.0, 1.0)                                     # held: left, at t = 0
        released_at, actions = None, []
        for k in range(1, 41):                                                   # 4 s at 0.1 s
            nav._t = t = 0.1 * k
            nav.arbiter.release_if_over(t)
            if not nav.arbiter.held and released_at is None:
                released_at = t
            nav._command(*inverse(0.3, controller_r, nav.track), prefer_turn=controller_r or 1.0)
            actions.append((nav.safety_action, nav.r))
        assert actions[0] == ("slow", 0.0)                                       # the premise: straight is slowed
        if own and controller_r < 0.0:
            assert released_at == pytest.approx(hold + 0.1)                      # the first step past the hold
            assert actions[-1] == ("pass", pytest.approx(-1.0, abs=1e-12))       # the controller's way, untouched
        else:
            assert released_at is None and nav.arbiter.held == 1.0
