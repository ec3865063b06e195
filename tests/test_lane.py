"""Keeping to the right of a corridor (wcnav.agent.lane, agent.lane; docs/people.md): the lane's
shift against shapely's distance from the leg to the right wall, none in an open room or for a
door's jambs, and the navigator's goals with the lane entered and left."""
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString

import wcnav
from wcnav import config, geometry
from wcnav.agent import lane

HALF_WIDTH, GAP, CORRIDOR, LEAD = 0.33, 0.25, 3.0, 1.0


def _map(name, seed=2001):
    sc = config.load_scenario(name, {}, seed=seed)
    return sc, geometry.Map.from_obstacles(sc.obstacles)


def test_in_a_corridor_the_lane_keeps_the_chairs_right_side_wall_gap_from_the_right_wall():
    """hallway-people: shapely's distance from the start-target line to the nearest wall on its
    right, minus the half-width and the gap, is the shift (to the right: negative). Seen to fail
    with the left and right rooms swapped (the chair keeps left)."""
    sc, known = _map("hallway-people")
    a, b = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
    polys = [shapely.Polygon(p) for p in known.rect_polygons]
    for y in (0.0, 0.1, -0.1):                    # the leg along the middle, and off it either way
        leg = LineString([(a[0], y), (b[0], y)])
        right = min(leg.distance(p) for p in polys if p.centroid.y < sc.start.y - 0.5)   # the leg runs along +x
        got = lane.offset(known, (a[0], y), (b[0], y), HALF_WIDTH, GAP, CORRIDOR, LEAD)
        assert math.isclose(got, -(right - HALF_WIDTH - GAP), abs_tol=1e-9)
    want = lane.offset(known, a, b, HALF_WIDTH, GAP, CORRIDOR, LEAD)
    goals, ends = lane.keep_right(known, a, [b], HALF_WIDTH, GAP, CORRIDOR, LEAD)
    assert np.allclose(goals, [(a[0] + LEAD, want), (b[0] - LEAD, want), b])    # entered, left, the target kept
    assert ends == {goals[1]}


def test_no_lane_in_an_open_room_or_through_a_door():
    """crowd (an 8 m room): no passage narrower than 3 m; crossing: the door's 1.2 m jambs across
    the way would shift the whole leg by 2 cm, below MIN_SHIFT. Seen to fail (crossing) without
    MIN_SHIFT."""
    for name in ("crowd", "crossing"):
        sc, known = _map(name)
        a, b = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
        assert lane.offset(known, a, b, HALF_WIDTH, GAP, CORRIDOR, LEAD) == 0.0
        assert lane.keep_right(known, a, [b], HALF_WIDTH, GAP, CORRIDOR, LEAD) == ([b], set())


def test_the_navigator_drives_its_lane_only_when_asked():
    """Off: the paper's goals; on (hallway-people's own default, crowds.SETTINGS): the lane's two
    waypoints before the target."""
    off = wcnav.make_agent("hallway-people", seed=2001, overrides={"agent.lane.enabled": False}, engine="kinematic")
    on = wcnav.make_agent("hallway-people", seed=2001, engine="kinematic")
    assert [tuple(g) for g in off.goals] == [(10.0, 0.0)]
    assert len(on.goals) == 3 and tuple(on.goals[-1]) == (10.0, 0.0) and on.goals[0][1] < -0.3


def test_the_left_lane_is_the_mirror_image_keeping_the_left_side_wall_gap_from_the_left_wall():
    """side = +1: shapely's distance from the leg to the nearest wall on its left, minus the
    half-width and the gap, is the shift (to the left: positive), for legs on and off the middle.
    Seen to fail with the rooms not swapped for the left."""
    sc, known = _map("hallway-people")
    a, b = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
    polys = [shapely.Polygon(p) for p in known.rect_polygons]
    for y in (0.0, 0.1, -0.1):
        leg = LineString([(a[0], y), (b[0], y)])
        left = min(leg.distance(p) for p in polys if p.centroid.y > sc.start.y + 0.5)
        got = lane.offset(known, (a[0], y), (b[0], y), HALF_WIDTH, GAP, CORRIDOR, LEAD, side=1.0)
        assert math.isclose(got, left - HALF_WIDTH - GAP, abs_tol=1e-9)


def _person(leg, s, lateral, radius=0.25, n=9):
    """Points on the near half of a person's disc, ``s`` along the leg and ``lateral`` to its left
    (the echoes a chair coming along the leg would get), in the world."""
    ang = np.linspace(0.5 * math.pi, 1.5 * math.pi, n)
    return np.array([leg.point(s + radius * math.cos(t), lateral + radius * math.sin(t)) for t in ang])


def test_the_chair_gives_way_on_the_other_side_to_what_is_ahead_in_its_lane():
    """wcnav.agent.lane.give_way on hallway-people's lanes, from its definition: a person ahead in
    the chair's lane (on its side of the corridor, 0.35-0.63 m off the middle as the family's
    oncoming people walk) -> the other side's lane; the same person with the chair already on the
    other side, a person in the middle (as near to either lane), or behind the chair -> None.
    Planted bugs: the comparison's sides swapped (the chair moves into the person), and the
    points behind the chair kept; each seen failing."""
    sc, known = _map("hallway-people")
    a, b = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
    _, ends = lane.lanes(known, a, [b], HALF_WIDTH, GAP, CORRIDOR, LEAD)
    (leg, right), = ends.values()
    assert right < 0.0 < leg.left and math.isclose(leg.left, -right, abs_tol=1e-9)   # the corridor is symmetric
    for lateral in (0.35, 0.5, 0.63):
        for side in (1.0, -1.0):                  # the person on the chair's right, then its left
            ahead = _person(leg, 6.0, -side * lateral)
            mine, theirs = (right, leg.left) if side > 0 else (leg.left, right)
            assert lane.give_way(leg, mine, 4.0, ahead) == theirs
            assert lane.give_way(leg, theirs, 4.0, ahead) is None
            assert lane.give_way(leg, mine, 7.0, ahead) is None          # behind the chair
    assert lane.give_way(leg, right, 4.0, _person(leg, 6.0, 0.0)) is None
    assert lane.give_way(leg, right, 4.0, np.zeros((0, 2))) is None
    one_sided = lane.Leg(leg.a, leg.b, leg.lead, right, 0.0)               # no lane on the left
    assert lane.give_way(one_sided, right, 4.0, _person(leg, 6.0, right)) is None


def test_the_wait_line_keeps_the_chairs_side_wait_gap_from_the_wall_on_its_lanes_side():
    """lane.wait_shift (agent.lane.wait_gap): in hallway-people shapely's distance from the wait
    line (between the lane's ends) to the walls is the half-width plus the wait gap, and it lies on
    the lane's side of its lane — right of the right lane, left of the left one; a wait gap not
    nearer the wall than the lane's gives the lane itself. Planted and seen failing: the side
    always the right (the left lane's wait line then crosses the corridor), the wait gap read as
    the lane's gap."""
    sc, known = _map("hallway-people")
    a, b = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
    polys = [shapely.Polygon(p) for p in known.rect_polygons]
    _, ends = lane.lanes(known, a, [b], HALF_WIDTH, GAP, CORRIDOR, LEAD)
    ((leg, right),) = ends.values()
    assert right == leg.right and leg.left > 0.0
    for shift, side in ((leg.right, -1.0), (leg.left, 1.0)):
        for gap in (0.1, 0.15):
            w = lane.wait_shift(known, leg, shift, HALF_WIDTH, gap, CORRIDOR)
            line = LineString([leg.point(LEAD, w), leg.point(leg.length - LEAD, w)])
            assert math.isclose(min(line.distance(p) for p in polys), HALF_WIDTH + gap, abs_tol=1e-9)
            assert (w - shift) * side == pytest.approx(GAP - gap, abs=1e-9)
        assert lane.wait_shift(known, leg, shift, HALF_WIDTH, GAP + 0.1, CORRIDOR) == shift


def test_a_chair_waiting_at_the_wall_lets_a_person_by_then_comes_out_and_arrives(tmp_path):
    """The closed loop of agent.lane.wait_gap with [episode] wait_near: a scripted person (who
    does not look) stands in the corridor 0.2 m left of the middle for 25 s, then walks past the
    chair down the corridor. A chair in its lane (wall_gap 0.25 m: its left side 0.015 m right of
    the middle) is in the person's way; one drawn in towards its wait line is not. The chair must
    stand near the person for more than settle_time without the episode ending (waiting, not
    settled), let the person by without contact, come out and arrive. Planted and seen failing:
    the wait line the lane itself (``_lane_wait``'s ``wait = shift``: the person walks into the
    chair, a person collision), and the kinematic world never giving the ending its clearance
    to the people (the run ends settled before the person has gone by). Arriving is the
    verdict's: within the target's tolerance (since the eleventh round's longer corridor the
    chair comes out later and its last creep ends settled 0.10 m from the target at 59 s)."""
    over = {"generator.people": 0, "time_limit": 60.0, "episode.wait_near": 1.2,
            "people": [{"start": [4.5, 0.2], "route": [[-3.5, 0.2]], "behaviour": "scripted", "speed": 1.0,
                        "delay": 25.0, "radius": 0.25}],
            "agent.lane.enabled": True, "agent.lane.pursuit": 1.0, "agent.lane.wait_gap": 0.1}
    run = config.load_scenario("hallway-people", over, seed=0)
    result = wcnav.run(run, seed=0, engine="kinematic", out=tmp_path, log=False, plot=False)
    z = np.load(tmp_path / "trace.npz")
    t, truth, person = z["t"], z["truth"], z["people"][:, 0]
    standing = (np.abs(z["speed"]) <= run.episode.rest_speed) & (t < 25.0) & (truth[:, 0] > 1.0)
    assert standing.sum() * run.agent.control_period > run.episode.settle_time   # it waited by the person
    assert result["metrics"]["collisions_people"] == 0
    assert (person[:, 0] < truth[:, 0] - 1.0).any()                              # the person got by
    assert result["stop"] in ("arrived", "settled") and result["passed"]
    assert result["metrics"]["final_distance_m"] <= run.target.tolerance


WAIT = {"agent.lane.enabled": True, "agent.lane.pursuit": 1.0, "agent.lane.wait_gap": 0.1,
        "agent.dvz.pivot_limit": 1.0, "episode.wait_near": 1.2}


def _settings(sc) -> dict:
    return {"agent.lane.enabled": sc.agent.lane.enabled, "agent.lane.pursuit": sc.agent.lane.pursuit,
            "agent.lane.wait_gap": sc.agent.lane.wait_gap, "agent.dvz.pivot_limit": sc.agent.dvz.pivot_limit,
            "episode.wait_near": sc.episode.wait_near}


def test_hallway_people_waits_at_the_wall_by_default_and_a_set_still_decides():
    """crowds.SETTINGS: the family hallway-people sets the wait (lane, pursuit, wait_gap, the
    pivot's limit, the ending's wait_near) where the scenario leaves them unset; a ``--set``
    (or a matrix) still decides each; the other families keep the settings' own defaults (read
    from the config's models, not from the family). Planted and seen failing: the family's
    settings written over the scenario's (``setdefault`` -> assignment: the ``--set`` lost), and
    the settings given to every family (crossing waits too)."""
    assert _settings(config.load_scenario("hallway-people", {}, seed=3)) == WAIT
    off = _settings(config.load_scenario("hallway-people", {"agent.lane.wait_gap": 0.0,
                                                            "agent.dvz.pivot_limit": 0.0}, seed=3))
    assert off == {**WAIT, "agent.lane.wait_gap": 0.0, "agent.dvz.pivot_limit": 0.0}
    ln, dv = config.agent.Lane(), config.agent.DVZ()
    plain = {"agent.lane.enabled": ln.enabled, "agent.lane.pursuit": ln.pursuit, "agent.lane.wait_gap": ln.wait_gap,
             "agent.dvz.pivot_limit": dv.pivot_limit, "episode.wait_near": config.scenario.EpisodeSettings().wait_near}
    for name in ("crossing", "crowd", "clutter"):
        assert _settings(config.load_scenario(name, {}, seed=3)) == plain, name


@pytest.mark.parametrize("kind,wait_filter,left_out", [
    ("paper", True, True), ("paper", None, False), ("paper-ekf", None, True), ("paper-ekf", False, False)])
def test_in_a_lane_with_the_wait_the_filter_leaves_out_a_reading_the_map_does_not_explain(kind, wait_filter, left_out):
    """agent.lane.wait_filter with wait_gap: in its lane the chair's filter is updated only with
    the readings the known map explains (Navigator._map_explains); unset, for every localizer but
    the paper's particle filter (the eleventh round: the EKF's chair drove into the wall drawing
    in, its heading pulled 0.1 rad by a person's echo inside its own gate). The bug it
    guards against: in MuJoCo's scripted hallway (people-physics s0, s7) a person passing a chair
    drawing in to the wall was the one echo on its left, the cloud turned 0.17 rad in 0.2 s to
    put the left wall there, and the chair drove into the right wall (docs/people.md). The
    oracle: the kinematic world without people or noise reads the known map itself, so its
    readings are the map's; one reading is made 0.5 m shorter (a person beside the chair). With
    the wait that sensor is left out and every other fresh one kept; without the wait (lane on,
    wait_gap 0) every fresh reading is used. Planted and seen failing: the filter given
    ``fresh`` unchanged (the person's echo used); unset taken as off for every localizer (the
    EKF's case fails) and as on (the particle filter's fails)."""
    over = {"generator.people": 0, "sensors.range_noise_std": 0.0, "agent.kind": kind}
    if wait_filter is not None:
        over["agent.lane.wait_filter"] = wait_filter
    for wait_gap in (0.1, 0.0):
        o = {**over, "agent.lane.wait_gap": wait_gap}
        env = wcnav.load("hallway-people", engine="kinematic", seed=2001, overrides=o)
        nav = wcnav.make_agent("hallway-people", seed=2001, overrides=o, engine="kinematic")
        ts = env.reset()
        ts = env.step(nav(ts))
        nav.goal_index = 1                        # in its lane (the goal ends it)
        assert nav._in_lane
        got: list = []

        def update(r, fresh=None, got=got, real=nav.localizer.update):
            got.append((np.array(r), fresh))
            return real(r, fresh)
        nav.localizer.update = update
        ranges = np.array(ts.observation["ranges"], float)
        k = int(np.argmin(ranges))
        person = ranges.copy()
        person[k] = ranges[k] - 0.5
        assert ranges[k] > 0.6
        ts.observation["ranges"] = person
        age = ts.observation.get("range_age")
        fresh = np.ones(len(ranges), bool) if age is None else np.asarray(age) < nav.cfg.control_period - 1e-9
        nav(ts)
        assert len(got) == 1
        used = np.ones(len(ranges), bool) if got[0][1] is None else np.asarray(got[0][1], bool)
        want = fresh.copy()
        if wait_gap > 0.0 and left_out:
            want[k] = False
        assert used.tolist() == want.tolist(), (wait_gap, used, want)
