"""Pedestrians (wcnav.world.people, docs/people.md): the social force against Helbing & Molnar's
definition, computed here from the paper's formulas and constants; a property test that two
social people meeting in a corridor pass without contact; the sonar sees people (shapely as the
oracle of the cone against a disc); a collision with a person is counted and ends the episode,
in both worlds; the scenario checks and the hash without people."""
import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

import wcnav
from wcnav import config, geometry
from wcnav.world import people
from wcnav.world.kinematic import KinematicWorld

FOOTPRINT = (-0.30, 0.75, -0.33, 0.33)

# the paper's constants, typed in again here: the test does not read them from the module
TAU, V0, SIGMA, U0, R, DT_B, PHI, C = 0.5, 2.1, 0.3, 10.0, 0.2, 2.0, math.radians(100), 0.5


def corridor(width, length=12.0):
    return [config.Wall(start=(-2.0, -width / 2), end=(length, -width / 2)),
            config.Wall(start=(-2.0, width / 2), end=(length, width / 2))]


def V(r, y):
    """H&M eq. (4): V0 exp(-b / sigma), 2b = sqrt((|r| + |r - y|)^2 - |y|^2)."""
    n1, n2, ny = np.linalg.norm(r), np.linalg.norm(np.asarray(r) - y), np.linalg.norm(y)
    return V0 * math.exp(-0.5 * math.sqrt((n1 + n2) ** 2 - ny ** 2) / SIGMA)


def test_the_repulsion_of_a_standing_person_and_of_a_wall_is_the_gradient_by_hand():
    """With b at rest, b = |r|: f = (V0/sigma) exp(-|r|/sigma) r/|r|; a wall: (U0/R) exp(-d/R).
    Seen to fail with sigma = 0.35 and with R = 0.25 in the module."""
    r = np.array([0.6, 0.8])                                          # |r| = 1
    assert np.allclose(people.people_force(r, np.zeros(2)), V0 / SIGMA * math.exp(-1.0 / SIGMA) * r, rtol=1e-12)
    d = np.array([0.0, 0.3])
    assert np.allclose(people.border_force(d), [0.0, U0 / R * math.exp(-0.3 / R)], rtol=1e-12)


@pytest.mark.parametrize("r,y", [((1.0, 0.5), (-2.0, 0.3)), ((-0.4, 1.2), (0.5, 2.4)), ((2.0, -1.0), (0.0, -1.8))])
def test_the_repulsion_of_a_moving_person_is_minus_the_gradient_of_the_potential(r, y):
    """Central finite differences of eq. (4) written out here. Seen to fail with the factor
    (|r| + |r - y|) / (4b) written / (2b)."""
    r, y = np.array(r), np.array(y)
    h = 1e-6
    grad = np.array([(V(r + h * e, y) - V(r - h * e, y)) / (2 * h) for e in np.eye(2)])
    assert np.allclose(people.people_force(r, y), -grad, rtol=1e-6, atol=1e-9)


def test_the_total_force_on_a_person_in_a_known_configuration():
    """Person a at (0, 0) walking at (1, 0) towards (10, 0) with v0 = 1.2; b standing at (1, 0.5)
    (scripted, still waiting); b at (-1, 0.2) behind a, standing; a wall whose face is 0.95 m
    below a. By hand: the goal term (1.2 - 1)/0.5 along x; each person's repulsion at the disc
    gap (|r| - 0.5), weight 1 in front and 0.5 behind; the wall's and the chair's from a's centre
    (H&M's eq. 5 for point pedestrians: not at the disc's edge, d - 0.25, as before issue 31's
    fifth round). Seen to fail with the view weight not applied, with C = 0.3, without the gap,
    and with the borders' distance taken from the disc's edge again."""
    walls = [config.Wall(start=(-5.0, -1.0), end=(15.0, -1.0), thickness=0.1)]
    ps = [config.Person(start=(0.0, 0.0), route=[(10.0, 0.0)], behaviour="social", speed=1.2),
          config.Person(start=(1.0, 0.5), route=[(1.0, 3.0)], delay=100.0),
          config.Person(start=(-1.0, 0.2), route=[(-1.0, 3.0)], delay=100.0)]
    crowd = people.Crowd(ps, geometry.Map.from_obstacles(walls), FOOTPRINT)
    crowd.vel[0] = (1.0, 0.0)
    f = crowd.forces()[0]

    def repulsion(rab):
        n = np.linalg.norm(rab)
        g = n - 0.5                                                     # two 0.25 m discs
        return V0 / SIGMA * math.exp(-g / SIGMA) * rab / n
    want = np.array([(1.2 - 1.0) / TAU, 0.0])
    want += 1.0 * repulsion(np.array([-1.0, -0.5]))                    # b in front: in view
    want += C * repulsion(np.array([1.0, -0.2]))                       # behind: outside 200 deg
    want += np.array([0.0, U0 / R * math.exp(-0.95 / R)])
    assert np.allclose(f, want, rtol=1e-12, atol=1e-12)
    # the chair is a border: its footprint's nearest point, 0.4 m from a's centre
    f_chair = crowd.forces(chair_pose=(-1.15, 0.0, 0.0))[0]          # footprint front edge at x = -0.4
    assert np.allclose(f_chair - f, [U0 / R * math.exp(-0.4 / R), 0.0], rtol=1e-9)


def test_the_compiled_forces_are_the_numpy_definition():
    """Crowd.forces (the kernel the worlds use) against Crowd.reference_forces (this module's
    numpy functions, tested above) in random configurations with walls, a cylinder and the chair.
    Seen to fail with the kernel's view weight using +f instead of -f."""
    rng = np.random.default_rng(0)
    obstacles = corridor(3.0) + [config.Cylinder(center=(5.0, 0.8), radius=0.3)]
    world = geometry.Map.from_obstacles(obstacles)
    for trial in range(100):
        ps = [config.Person(start=tuple(rng.uniform([0, -1], [10, 1])), behaviour="social", repeat="loop",
                            route=[tuple(rng.uniform([0, -1], [10, 1])) for _ in range(2)],
                            radius=float(rng.uniform(0.2, 0.3)), detour=bool(rng.random() < 0.5)) for _ in range(4)]
        crowd = people.Crowd(ps, world, FOOTPRINT, trial)
        crowd.pos += rng.normal(0.0, 0.3, crowd.pos.shape)
        crowd.vel = rng.normal(0.0, 1.0, crowd.vel.shape)
        pose = (rng.uniform(0, 10), rng.uniform(-1, 1), rng.uniform(-3, 3))
        goal = crowd.goal.copy()
        want = crowd.reference_forces(pose)
        crowd.goal[:] = goal
        assert np.allclose(crowd.forces(pose), want, rtol=1e-9, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(ya=st.floats(-0.6, 0.6), yb=st.floats(-0.6, 0.6), va=st.floats(0.8, 1.6), vb=st.floats(0.8, 1.6),
       seed=st.integers(0, 2 ** 16))
def test_two_social_people_walking_towards_each_other_in_a_corridor_pass_without_contact(ya, yb, va, vb, seed):
    """A 3 m corridor, 10 m apart, any lateral places and speeds, even exactly head on (the
    fluctuation breaks the symmetry): their discs never overlap and each gets past the other.
    Seen to fail without the disc gap (centre distances down to 0.28 m, or 0 head on) and with
    the fluctuation off (head on: they stop face to face). In a 2 m corridor the walls' stronger
    force (U0/R = 50 m/s^2 against V0/sigma = 7) squeezes them together: they graze (docs/people.md)."""
    ps = [config.Person(start=(0.0, ya), route=[(10.0, ya)], behaviour="social", speed=va),
          config.Person(start=(10.0, yb), route=[(0.0, yb)], behaviour="social", speed=vb)]
    crowd = people.Crowd(ps, geometry.Map.from_obstacles(corridor(3.0)), FOOTPRINT, seed)
    closest = math.inf
    for _ in range(3000):
        crowd.step(None)
        closest = min(closest, float(np.hypot(*(crowd.pos[0] - crowd.pos[1]))))
    assert closest > 0.5
    assert crowd.pos[0, 0] > 9.0 and crowd.pos[1, 0] < 1.0


def test_round_the_chair_a_person_aims_at_the_shorter_tangent_of_its_grown_footprint():
    """H&M's desired direction is the shortest way to the waypoint; round a convex obstacle it
    runs through a tangent corner. The oracle: shapely's convex hull of the person, the waypoint
    and the footprint grown (mitred) by radius + R; the person's two neighbours on that hull are
    the tangents, and the aim is the one with the shorter way p -> corner -> g; within 0.3 m (the
    waypoint radius) of that corner, the hull's next vertex (the next corner, or g). With the line
    clear of the grown footprint, or the person inside it, no detour. Seen to fail with the longer
    side taken, with the footprint grown by the radius alone, and with the next corner taken on
    the wrong side."""
    rng = np.random.default_rng(7)
    world = geometry.Map.from_obstacles([])
    crowd = people.Crowd([config.Person(start=(9.0, 9.0), route=[(9.0, 8.0)])], world, FOOTPRINT)
    detoured = 0
    for _ in range(400):
        pose = (*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi))
        p, g, radius = rng.uniform(-4.0, 4.0, 2), rng.uniform(-4.0, 4.0, 2), rng.uniform(0.2, 0.3)
        q = radius + R
        grown = shapely.affinity.translate(shapely.affinity.rotate(shapely.box(*np.array(FOOTPRINT)[[0, 2, 1, 3]])
                                                                   .buffer(q, join_style="mitre"),
                                                                   pose[2], origin=(0, 0), use_radians=True),
                                           pose[0], pose[1])
        got = people.detour(p, g, radius, crowd._chair_row(pose), world)
        if grown.covers(Point(p)) or not shapely.LineString([p, g]).intersects(grown):
            assert got is None
            continue
        hull = shapely.MultiPoint([tuple(p), tuple(g), *grown.exterior.coords[:-1]]).convex_hull
        hull = list(hull.exterior.coords)[:-1]
        k = min(range(len(hull)), key=lambda j: math.dist(hull[j], p))
        j = min((k - 1, k + 1), key=lambda j: math.dist(p, hull[j % len(hull)]) + math.dist(hull[j % len(hull)], g))
        want = np.array(hull[j % len(hull)])
        if math.dist(p, want) < 0.3:                     # reached: the hull's next vertex on that side
            want = np.array(hull[(j + (j - k)) % len(hull)])
        assert got is not None and np.allclose(got, want, atol=1e-9)
        detoured += 1
    assert detoured > 50


@pytest.mark.parametrize("seed", range(4))
def test_a_person_walking_straight_at_a_chair_waiting_at_the_wall_goes_round_it(seed):
    """The stand-off of issue 31's twelfth round, as in hallway-people social s8301 (paper), where
    main ended at the time limit: in the family's 2 m corridor (1.85 m between the walls' faces) the
    chair waits at (3.65, -0.47), 0.07 rad towards the right wall, and a slow social person
    (0.81 m/s) walks from 10.5 m to -3.5 m on y = -0.47, the chair's own line. The straight way is
    blocked; round the wall side there is no room, round the other 1.1 m. The person gets past,
    never touching the chair (shapely: the disc against the footprint) nor a wall. Seen to fail
    without the detour (the person stands at (4.94, 0.19) for good: the goal's force and the
    chair's corner in equilibrium). Squarely parallel to the wall (heading 0) the same
    person still stands: the limit of H&M's border force against a 0.81 m/s drive (docs/people.md)."""
    walls = [config.Wall(start=(-6.0, y), end=(14.0, y), thickness=0.15) for y in (-1.0, 1.0)]
    ps = [config.Person(start=(10.5, -0.47), route=[(-3.5, -0.47)], behaviour="social", speed=0.81, detour=True)]
    crowd = people.Crowd(ps, geometry.Map.from_obstacles(walls), FOOTPRINT, seed)
    pose = (3.65, -0.47, -0.07)
    chair = shapely.affinity.translate(shapely.affinity.rotate(shapely.box(-0.30, -0.33, 0.75, 0.33), pose[2],
                                                               origin=(0, 0), use_radians=True), pose[0], pose[1])
    for _ in range(4000):
        crowd.step(pose)
        assert Point(crowd.pos[0]).distance(chair) > 0.25
        assert abs(crowd.pos[0, 1]) < 0.925 - 0.25
    assert crowd.pos[0, 0] < -3.0


def test_the_detour_does_not_take_a_side_whose_corner_lies_beyond_a_wall():
    """A thin wall 0.17 m below a chair standing at the origin: the grown footprint's lower corner
    lies 0.27 m beyond it, clear of it by more than a radius, and that side is the shorter for a
    person walking on y = -0.4; but the way from the chair's corner to it crosses the wall, so the
    person goes round the upper side. Seen to fail with the way's check left out (the lower)."""
    world = geometry.Map.from_obstacles([config.Wall(start=(-5.0, -0.5), end=(5.0, -0.5), thickness=0.02)])
    crowd = people.Crowd([config.Person(start=(9.0, 9.0), route=[(9.0, 8.0)])], world, FOOTPRINT)
    p, g, chair = np.array([5.0, -0.4]), np.array([-5.0, -0.4]), crowd._chair_row((0.0, 0.0, 0.0))
    aim = people.detour(p, g, 0.25, chair, world)
    assert aim is not None and np.allclose(aim, [0.75 + 0.45, 0.33 + 0.45])
    assert np.allclose(people.detour(p, g, 0.25, chair, geometry.Map.from_obstacles([])), [1.2, -0.78])   # no wall


def _past_a_standing_chair(y_chair, seed):
    """Social people of hallway-people (a 2 m corridor, 1.85 m between the walls' faces) and a
    chair standing (zero wheel speeds) at ``y_chair`` across it: how many of them get past it in
    40 s."""
    sc = config.load_scenario("hallway-people", {"generator.behaviour": "social", "time_limit": 40.0}, seed=seed)
    data = sc.model_dump(by_alias=True, mode="json")
    data["start"]["y"] = y_chair
    world = KinematicWorld(config.scenario_from_dict(data, "standing chair"), seed=seed)
    world.reset()
    ends = [p.route[-1][0] for p in world.scenario.people]
    got = [False] * len(ends)
    ts = None
    while ts is None or not ts.last():
        ts = world.step(np.zeros(2))
        for i, p in enumerate(world.ground_truth().people):
            got[i] = got[i] or (p[0] < -1.0 if ends[i] < 0.0 else p[0] > 1.5)   # beyond the chair
    assert world.ground_truth().collisions_people == 0
    return sum(got)


@pytest.mark.parametrize("seed", [3, 4])
def test_in_a_2m_corridor_people_pass_a_chair_that_keeps_right_and_not_one_in_the_middle(seed):
    """The geometry of hallway-people: a 0.66 m chair in the middle leaves 0.6 m on either side
    (a 0.5 m person, and the borders' repulsion) and nobody passes; standing 0.1 m from the right
    wall it leaves 1.09 m on its left, and every person passes it, those walking towards it and
    those overtaking it. Seen to fail (nobody passes the chair at the side) with the borders'
    force taken from the disc's edge, as before issue 31's fifth round."""
    assert _past_a_standing_chair(0.0, seed) == 0
    assert _past_a_standing_chair(-0.925 + 0.33 + 0.1, seed) == 3


@pytest.mark.parametrize("behaviour", ["scripted", "social"])
def test_no_hallway_person_ends_their_walk_beside_the_chair_at_its_target(behaviour):
    """hallway-people: where a person's walk ends (their route's last point; walked once, they
    stand there for the rest of the episode) is farther than the ending's ``wait_near`` from a
    chair at the target (anywhere within its tolerance along the corridor, facing along it): a
    person who stands by the target for good leaves the chair neither room to arrive nor, since it
    waits beside them, an end (docs/people.md, the eleventh round). shapely's distance between the
    footprint and the disc. Seen failing on the family as it was (the overtakers walked to 0.5 m
    beyond the target and stood there, 1 m before the corridor's dead end)."""
    for seed in range(30):
        sc = config.load_scenario("hallway-people", {"generator.behaviour": behaviour}, seed=seed)
        (sx, sy), (tx, ty) = (sc.start.x, sc.start.y), (sc.target.x, sc.target.y)
        heading = math.atan2(ty - sy, tx - sx)
        x0, x1, y0, y1 = FOOTPRINT
        for s in (-sc.target.tolerance, 0.0, sc.target.tolerance):
            cx, cy = tx + s * math.cos(heading), ty + s * math.sin(heading)
            chair = shapely.affinity.translate(shapely.affinity.rotate(
                Polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), heading, origin=(0, 0), use_radians=True), cx, cy)
            for p in sc.people:
                if p.repeat == "once":
                    end = Point(p.route[-1]).buffer(p.radius)
                    assert chair.distance(end) > sc.episode.wait_near, (seed, p.route[-1])


def test_a_scripted_person_walks_the_route_at_its_speed_and_back():
    """The compiled walk against the polyline by hand (and the readable scripted_at)."""
    p = config.Person(start=(0.0, 0.0), route=[(3.0, 0.0), (3.0, 4.0)], speed=1.0, repeat="back-and-forth")
    crowd = people.Crowd([p], geometry.Map.from_obstacles([]), FOOTPRINT)
    for t, want in ((2.0, (2.0, 0.0)), (5.0, (3.0, 2.0)), (9.0, (3.0, 2.0)), (13.0, (1.0, 0.0)), (15.0, (1.0, 0.0))):
        crowd.advance_to(t)
        assert np.allclose(crowd.pos[0], want, atol=1e-9), t
        assert np.allclose(crowd.scripted_at(0, t)[0], want, atol=1e-9), t
    assert np.allclose(crowd.vel[0], (1.0, 0.0))                       # out again after 14 s (cycle of 14 m)


def test_preferred_speeds_are_seeded_and_a_given_speed_is_kept():
    ps = [config.Person(start=(0.0, 0.0), route=[(1.0, 0.0)]),
          config.Person(start=(0.0, 1.0), route=[(1.0, 1.0)], speed=0.9)]
    a, b = people.preferred_speeds(ps, 3), people.preferred_speeds(ps, 3)
    assert a[0] == b[0] and a[1] == 0.9 and people.preferred_speeds(ps, 4)[0] != a[0]
    draws = people.preferred_speeds([ps[0]] * 4000, 0)
    assert abs(draws.mean() - 1.34) < 0.02 and abs(draws.std() - 0.26) < 0.02


# -------------------------------------------------------------------------- the sonar sees people

def sector(x0, y0, a, half, r, n=512):
    arc = [(x0 + r * math.cos(a + t), y0 + r * math.sin(a + t)) for t in np.linspace(-half, half, n)]
    return Polygon([(x0, y0), *arc])


def test_the_kinematic_sonar_sees_a_person_as_shapely_sees_the_disc_in_the_cone():
    """The world's readings (ideal sonar, no noise) with people walking: shapely's distance from
    the sensor to (sector n (walls u discs)), the discs built here from the crowd's positions.
    Seen to fail with the people left out of the sonar's map."""
    rng = np.random.default_rng(7)
    walls = corridor(2.4)
    sc = config.scenario_from_dict({"name": "p", "target": {"x": 8.0, "y": 0.0}, "start": {"x": 0.5},
                                    "sensors": {"range_noise_std": 0.0},
                                    "obstacles": [o.model_dump() for o in walls],
                                    "people": [{"start": [2.5, 0.3], "route": [[7.0, -0.6]]},
                                               {"start": [4.0, -0.5], "route": [[1.5, 0.7]], "radius": 0.3}]})
    env = wcnav.load(sc, engine="kinematic", seed=0)
    env.reset()
    sonar = env.sonar
    rects = [Polygon(p) for p in geometry.Map.from_obstacles(walls).rect_polygons]
    seen = 0
    for _ in range(40):
        env.crowd.advance_to(env.crowd.time + rng.uniform(0.05, 0.5))
        discs = [Point(p.x, p.y).buffer(r, quad_segs=256) for p, r in
                 zip((Point(*xy) for xy in env.crowd.pos), env.crowd.radius)]
        shapes = shapely.union_all(rects + discs)
        pose = np.array([rng.uniform(0.0, 1.5), rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5)])
        env._pose = pose
        got = env._observe()["ranges"]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        for j in range(sonar.n):
            x0, y0 = pose[0] + c * sonar.x[j] - s * sonar.y[j], pose[1] + s * sonar.x[j] + c * sonar.y[j]
            cone = sector(x0, y0, pose[2] + sonar.bearing[j], sonar.half_angle, sonar.max_range + 1)
            inside = cone.intersection(shapes)
            want = min(sonar.max_range, Point(x0, y0).distance(inside)) if not inside.is_empty else sonar.max_range
            assert got[j] == pytest.approx(want, abs=2e-3)
            person = cone.intersection(shapely.union_all(discs))
            seen += (not person.is_empty) and Point(x0, y0).distance(person) <= want + 2e-3
    assert seen > 20                                                    # the people were what they read


def test_the_physics_sonar_sees_a_person_where_the_kinematic_one_does():
    """The MuJoCo rangefinders' exact cone with a person as a mocap cylinder, against the kinematic
    kernel on the same discs. Seen to fail with the people's geoms left out of the cone view's shapes."""
    sc = config.scenario_from_dict({"name": "p", "target": {"x": 8.0, "y": 0.0}, "start": {"x": 0.5},
                                    "sensors": {"model": "ideal", "range_noise_std": 0.0},
                                    "people": [{"start": [2.3, 0.2], "route": [[7.0, 0.2]], "speed": 1.0}]})
    env = wcnav.load(sc, engine="physics", seed=0)
    env.reset()
    for _ in range(5):
        env.step(np.zeros(2))
    phys = env.physics
    crowd = env.task.crowd
    got = phys.sonar_ranges()
    k = geometry.Sonar.from_config(sc.sensors)
    want = k.read(people.with_discs(geometry.Map.from_obstacles([]), crowd.discs()), phys.chair_pose())[0]
    assert np.any(want < sc.sensors.max_range)
    assert np.allclose(got, want, atol=2e-3)


# -------------------------------------------------------------------------- collisions with people

@pytest.mark.parametrize("engine", ["kinematic", "physics"])
def test_a_person_walking_into_the_chair_is_a_collision_with_a_person(engine):
    """A scripted person walks straight at the chair (which the monitor and the DVZ stop): the
    run ends on ``collision`` with collisions_people = 1 and collisions = 0, and fails
    max_collisions_people. Seen to fail with the people's contact not counted."""
    sc = config.scenario_from_dict({"name": "into", "target": {"x": 6.0, "y": 0.0}, "start": {"x": 0.5},
                                    "time_limit": 15.0,
                                    "people": [{"start": [5.0, 0.0], "route": [[-2.0, 0.0]], "speed": 1.0}]})
    r = wcnav.run(sc, seed=0, engine=engine, log=False, plot=False)
    assert r["stop"] == "collision"
    assert r["metrics"]["collisions_people"] == 1 and r["metrics"]["collisions"] == 0
    assert r["metrics"]["people_min_distance_m"] == 0.0
    assert "max_collisions_people" in [f["criterion"] for f in r["failures"]]


# -------------------------------------------------------------------------- the scenario file

def base(**people):
    return {"name": "p", "target": {"x": 8.0, "y": 0.0}, "start": {"x": 0.5},
            "obstacles": [o.model_dump() for o in corridor(2.0)], "people": [people]}


@pytest.mark.parametrize("person,words", [
    ({"start": [3.0, 1.0], "route": [[5.0, 0.0]]}, "person 0: start (3.0, 1.0) is inside an obstacle"),
    ({"start": [3.0, 0.0], "route": [[3.0, 3.0]]}, "person 0: route leg 1 (3.0, 0.0) -> (3.0, 3.0) passes through"),
    ({"start": [1.0, 0.2], "route": [[5.0, 0.0]]}, "person 0: start (1.0, 0.2) overlaps the chair"),
])
def test_impossible_people_are_one_line_errors(tmp_path, person, words):
    import tomli_w
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(base(**person)))
    with pytest.raises(config.ConfigError) as e:
        config.load_scenario(f)
    assert words in str(e.value) and str(f) in str(e.value) and "\n" not in str(e.value)


def test_a_scenario_without_people_hashes_as_before_and_people_change_the_hash():
    """Seen to fail with ``people`` kept in the hashed data while empty."""
    import json
    from pathlib import Path
    golden = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())
    want = next(r["result"]["config_sha256"] for r in golden["runs"] if r["scenario"] == "hallway")
    sc = config.load_scenario("hallway")
    assert config.config_hash(sc) == want                   # written before people existed
    with_people = config.load_scenario("hallway", {"people": [{"start": [3.0, 0.0], "route": [[6.0, 0.0]]}]})
    assert config.config_hash(with_people) != config.config_hash(sc)
