"""The ultrasonic model (wcnav.world.sensors, docs/sensors.md) per surface and per zone, against
its definition worked out by hand from the scene's geometry (issue 29):

- a wall whose normal is inside the cone returns from its foot (incidence 0) if the beam pattern
  r_max(theta) = max_range * beam_edge_range^((theta/alpha)^2) reaches it;
- otherwise the nearer edge ray's hit returns, at incidence |normal angle| - alpha, only if that is
  at most the surface's critical angle (smooth 15 deg, rough 45, diffuse 90) and within the edge's
  beam range max_range * beam_edge_range;
- two surfaces in one cone: each edge ray is judged by the surface it hits;
- an echo nearer than the blind zone reads the blind zone, then the Gaussian noise, then the clip
  to [blind zone, max range].
"""
import math

import numpy as np
import pytest
from scipy import stats

from wcnav import config, geometry
from wcnav.world import kinematic, physics, sensors

SENSOR = np.array([0.7, 0.0])
FRONT = [{"name": "f", "x": 0.7, "y": 0.0, "bearing": 0.0}]
QUIET = {"sensors.model": "ultrasonic", "sensors.range_noise_std": 0.0, "sensors.ultrasonic.resolution": 0.0,
         "sensors.ultrasonic.outlier_rate": 0.0, "sensors.ultrasonic.dropout_rate": 0.0}
# the configured inputs (config defaults, docs/sensors.md): critical angles 15, 45, 90 deg as the
# radians the defaults give, the cone's half-angle 0.3927 rad (22.5 deg), max range, beam edge
CRITICAL_DEG = {"smooth": math.degrees(0.2618), "rough": math.degrees(0.7854), "diffuse": 90.0}
ALPHA_DEG, MAX_RANGE, EDGE = math.degrees(0.3927), 4.0, 0.5


def wall(normal_deg, distance, surface, half_length=6.0, side=0):
    """A wall whose face is at ``distance`` from the sensor along the direction ``normal_deg``
    from its axis; ``side`` = +1/-1 keeps only the half that lies on that side of the crossing
    of the sensor's axis (two walls meeting in front of the sensor without overlapping)."""
    n = np.array([math.cos(math.radians(normal_deg)), math.sin(math.radians(normal_deg))])
    t = np.array([-n[1], n[0]])
    foot = SENSOR + (distance + 0.05) * n                     # the centre line, 5 cm behind the face
    if side:
        cross = foot + t * (-(foot[1]) / t[1])                 # where the centre line crosses y = 0
        start = cross + np.sign(side) * t * np.sign(t[1]) * 0.15
        end = start + np.sign(side) * t * np.sign(t[1]) * half_length
        return {"kind": "wall", "start": list(start), "end": list(end), "thickness": 0.1, "surface": surface}
    return {"kind": "wall", "start": list(foot - half_length * t), "end": list(foot + half_length * t),
            "thickness": 0.1, "surface": surface}


def scene(obstacles, **extra):
    return config.load_scenario("paper-fig3", {**QUIET, "sensors.layout": FRONT, "obstacles": obstacles,
                                               "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
                                               "target": {"x": -3.0, "y": 0.0}, **extra})


def first_reading(sc, engine="kinematic"):
    env = kinematic.KinematicWorld(sc, seed=0) if engine == "kinematic" else physics.load(sc, seed=0)
    return float(env.reset().observation["ranges"][0])


def expected(normal_deg, distance, surface):
    """The reading the definition gives for one long wall (module docstring)."""
    a = abs(normal_deg)
    if a <= ALPHA_DEG:                               # the foot is in the cone: incidence 0
        r_max = MAX_RANGE * EDGE ** ((a / ALPHA_DEG) ** 2)
        return distance if distance <= r_max else MAX_RANGE
    incidence = a - ALPHA_DEG                        # the nearer edge ray
    r = distance / math.cos(math.radians(incidence))
    if incidence <= CRITICAL_DEG[surface] and r <= MAX_RANGE * EDGE:
        return r
    return MAX_RANGE


CASES = [(0.0, 1.5), (0.0, 3.9), (10.0, 3.0), (10.0, 3.4), (20.0, 2.2), (20.0, 2.45), (-20.0, 2.2),
         (30.0, 1.2), (-35.0, 1.2), (45.0, 1.2), (60.0, 1.2), (-70.0, 1.2), (80.0, 1.2), (60.0, 1.7)]


@pytest.mark.parametrize("surface", ["smooth", "rough", "diffuse"])
def test_every_surface_at_every_incidence_and_range_zone(surface):
    """Bugs caught (each put into wcnav/world/sensors.py once): the edge's beam range not applied
    (80 deg at 1.2 m reads 2.24 m instead of nothing), the critical-angle test reversed (>=)."""
    got, want = [], []
    for normal_deg, distance in CASES:
        got.append(first_reading(scene([wall(normal_deg, distance, surface)])))
        want.append(expected(normal_deg, distance, surface))
    assert got == pytest.approx(want, abs=1e-6), list(zip(CASES, got, want))
    assert len({w == MAX_RANGE for w in want}) == 2            # the table has echoes and silences


def two_walls(left_surface, right_surface, d_left=1.0, d_right=1.3):
    """Two walls meeting ahead: normals at +50 and -50 deg, so that the left edge ray hits the left
    one and the right edge ray the right one, each at 27.5 deg incidence; no foot in the cone."""
    return [wall(50.0, d_left, left_surface, side=+1), wall(-50.0, d_right, right_surface, side=-1)]


@pytest.mark.parametrize("engine", ["kinematic", "physics"])
def test_two_materials_in_one_scene_each_edge_judged_by_its_own_surface(engine):
    """27.5 deg incidence: smooth (15 deg) is silent, rough (45 deg) echoes. Bug caught: the
    critical angle of every shape taken from the first obstacle's surface (the right wall's echo
    lost, or the smooth left wall's gained)."""
    inc = math.radians(50.0 - ALPHA_DEG)
    left, right = 1.0 / math.cos(inc), 1.3 / math.cos(inc)
    for ls, rs, want in (("smooth", "rough", right), ("rough", "smooth", left), ("rough", "rough", left),
                         ("smooth", "smooth", MAX_RANGE), ("diffuse", "smooth", left)):
        assert first_reading(scene(two_walls(ls, rs)), engine) == pytest.approx(want, abs=1e-6), (ls, rs)


def readings(sc, n, seed=1):
    """n readings of the front sensor at the start pose, straight from UltrasonicSonar."""
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles)
    crit = sc.sensors.ultrasonic.critical_angle
    us = sensors.UltrasonicSonar(sc.sensors, [crit[o.surface] for o in geometry.shape_obstacles(sc.obstacles)],
                                 sc.sensors.cone_half_angle)
    view = sonar.view(world, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(seed)
    out = np.empty(n)
    for k in range(n):
        us.fire(view, np.ones(1, bool), 0.1 * k, rng)
        out[k] = us.ranges[0]
    return out


STD = 0.03
NOISY = {"sensors.range_noise_std": STD}
SHORT = {"chair.footprint": [-0.3, 0.71, -0.33, 0.33]}       # a wall 5 cm from the sensor, clear of the chair


def test_inside_the_blind_zone_with_noise_readings_are_the_blind_zone_plus_a_half_normal():
    """An echo at 5 cm (blind zone 15.24 cm): the reading is the blind zone, then noise, then the
    clip to the blind zone: half the readings exactly the blind zone, the rest blind + |N(0, std)|.
    Bugs caught: the noise added before the blind zone (every reading exactly the blind zone), the
    noise std doubled, the final clip lost (readings below the blind zone)."""
    sc = scene([wall(0.0, 0.05, "smooth")], **NOISY, **SHORT)
    blind = sc.sensors.ultrasonic.blind_zone
    r = readings(sc, 4000)
    assert r.min() == blind
    at = np.mean(r == blind)
    assert abs(at - 0.5) < 4 * math.sqrt(0.25 / len(r))          # 4 sigma of a binomial
    excess = r[r > blind] - blind
    assert stats.kstest(excess, stats.halfnorm(scale=STD).cdf).pvalue > 1e-3


def test_beyond_the_blind_zone_the_noise_is_gaussian_and_the_far_end_is_clipped():
    """At 1.0 m: N(1.0, std). At 3.97 m (on axis, within the beam): clipped at max range, so
    P(reading = max range) = P(N > 0.03) = 0.16. Bugs caught: the noise std doubled, the clip lost."""
    r = readings(scene([wall(0.0, 1.0, "smooth")], **NOISY), 3000)
    assert stats.kstest(r, stats.norm(loc=1.0, scale=STD).cdf).pvalue > 1e-3
    r = readings(scene([wall(0.0, 3.97, "smooth")], **NOISY), 3000, seed=2)
    assert r.max() == MAX_RANGE
    p = 1.0 - stats.norm.cdf(0.03 / STD)
    assert abs(np.mean(r == MAX_RANGE) - p) < 4 * math.sqrt(p * (1 - p) / len(r))


def _hand_view(us, t_edge, incidence, near_shapes=1):
    """A ConeView built by hand: every sensor's first edge ray hits shape 0 at ``t_edge`` with
    ``incidence``, its second ray nothing; ``near_shapes`` shapes whose nearest points are outside
    every cone (near = inf, off-axis NaN)."""
    n = us.n
    edge = np.full((n, 2, geometry.EDGE_COLS), np.inf)
    edge[:, 0, geometry.EDGE_T] = t_edge
    edge[:, 0, geometry.EDGE_SHAPE] = 0.0
    edge[:, 0, geometry.EDGE_INCIDENCE] = incidence
    edge[:, 0, geometry.EDGE_X], edge[:, 0, geometry.EDGE_Y] = 1.5, -0.25
    edge[:, 1, geometry.EDGE_SHAPE] = -1.0
    edge[:, 1, geometry.EDGE_INCIDENCE] = 0.0
    return geometry.ConeView(np.full((n, near_shapes), np.inf), np.full((n, near_shapes), np.nan),
                             np.zeros((n, near_shapes, 2)), edge, np.zeros((n, 2)), np.zeros(n))


def _ultrasonic(surface="rough"):
    sc = scene([wall(0.0, 1.0, surface)])
    return sensors.UltrasonicSonar(sc.sensors, [math.radians(CRITICAL_DEG[surface])], sc.sensors.cone_half_angle)


@pytest.mark.parametrize("which", ["echoes", "echoes_numpy"])
def test_an_edge_hit_exactly_at_the_edge_beam_range_is_heard(which):
    """Rule 2 says "detected *up to* r_max(theta)": an edge ray's hit at exactly
    max_range * beam_edge_range (theta = alpha), at an incidence below the critical angle, is an
    echo at that range; a hair beyond it is none. Mutant caught: ``t <= edge_beam`` -> ``t < edge_beam``
    (in the numpy reference and in the compiled kernel)."""
    us = _ultrasonic()
    at = float(us.beam_range(us.half))
    assert at == MAX_RANGE * EDGE                           # the defaults: 4 m * 0.5
    r, point = getattr(us, which)(_hand_view(us, at, 0.1))
    assert np.all(r == at) and np.all(point == [1.5, -0.25])
    r, _ = getattr(us, which)(_hand_view(us, math.nextafter(at, math.inf), 0.1))
    assert np.all(r == np.inf)
    r, _ = getattr(us, which)(_hand_view(us, 1.0, math.radians(CRITICAL_DEG["rough"])))   # at the critical angle
    assert np.all(r == 1.0)


def test_in_a_world_without_shapes_the_compiled_echoes_are_the_numpy_echoes():
    """A map with no shapes (K = 0: no near points) and no edge hit: no echo, and the compiled
    kernel's point is the numpy reference's, bit for bit (its documented contract). Mutant caught:
    the kernel's empty-map point ``0.0, 0.0`` -> ``1.0, 0.0``."""
    us = _ultrasonic()
    v = _hand_view(us, np.inf, 0.0, near_shapes=0)
    v.edge[:, 0, geometry.EDGE_SHAPE] = -1.0
    r1, p1 = us.echoes(v)
    r2, p2 = us.echoes_numpy(v)
    assert np.all(r1 == np.inf) and np.array_equal(r1, r2) and np.array_equal(p1, p2)


def test_a_firing_draws_seven_uniforms_and_one_normal_per_fired_sensor_whatever_it_sees():
    """docs/sensors.md: every firing draws 7 uniforms and one normal per fired sensor from the
    world's generator, always, so the stream does not depend on what the sensors see: after
    firing k sensors at an echo or at nothing, the generator is where ``random((k, 7))`` then
    ``standard_normal(k)`` leave a copy of it. Mutant caught: ``DRAWS = 7`` -> ``6``."""
    us = _ultrasonic()
    for t_edge, fired in ((1.0, [True]), (np.inf, [True])):
        rng, ref = np.random.default_rng(8), np.random.default_rng(8)
        view = _hand_view(us, t_edge, 0.1)
        us.fire(view, np.array(fired), 0.0, rng)
        k = int(np.sum(fired))
        ref.random((k, 7))
        ref.standard_normal(k)
        assert rng.random() == ref.random()


def test_the_two_edge_rays_bounce_independently():
    """Rule 4: each lost edge echo returns after its bounce with probability multipath_rate, one
    draw per edge ray. Both rays of a cone lost at oblique incidence (beyond the critical angle),
    the first's bounce 2.0 m, the second's 2.5 m, rate 0.5: the reading is 2.0 with p = 0.5, 2.5
    when only the second bounces (p(1 - p) = 0.25), max range otherwise (0.25) — over 4000
    firings, each within 4 sigma. Mutant caught: the multipath draws ``u[:, 0:2]`` -> ``u[:, 1:2]``
    (one draw for both rays: 2.5 never read)."""
    sc = scene([wall(0.0, 1.0, "smooth")], **{"sensors.ultrasonic.multipath_rate": 0.5})
    us = sensors.UltrasonicSonar(sc.sensors, [math.radians(CRITICAL_DEG["smooth"])], sc.sensors.cone_half_angle)
    view = _hand_view(us, 1.0, 0.6)                          # 0.6 rad > 15 deg: lost
    view.edge[:, 1, :] = view.edge[:, 0, :]
    view.edge[:, 0, geometry.EDGE_T2], view.edge[:, 1, geometry.EDGE_T2] = 1.0, 1.5
    rng = np.random.default_rng(11)
    r = []
    for _ in range(4000):
        us.fire(view, np.array([True]), 0.0, rng)
        r.append(float(us.ranges[0]))
    r = np.array(r)
    assert set(np.unique(r)) == {2.0, 2.5, MAX_RANGE}
    for value, p in ((2.0, 0.5), (2.5, 0.25), (MAX_RANGE, 0.25)):
        assert abs(np.mean(r == value) - p) < 4 * math.sqrt(p * (1 - p) / len(r)), value
