"""The beam likelihood's soft cone edge (``agent.localization.beam.edge_blur``): with the
ultrasonic expected echo a reading's likelihood is the mean of Table 6.1 at the narrowed and the
widened cone, so one reading near a shape that sits at a cone's edge — expected at one particle,
not at its neighbour a few hundredths of a radian away — no longer decides between them (the
traced failure of paper-fig3 physics seed 1: an outlier beside the cylinder turned the heading
3 degrees in one update)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wcnav import config, geometry
from wcnav.agent.localizers.particle import sonar_echoes
from wcnav.agent.particle_filter import ParticleFilter, blurred_cones
from wcnav.config.world import Cylinder

CYL = (2.0, 0.0, 0.35)


def table_6_1(z, z_star, b, max_range):
    """p(z | z*) from the book's definition (hit normalized on [0, max], no short term, z < max)."""
    s = b.sigma_hit
    eta = 0.5 * (math.erf((max_range - z_star) / (s * math.sqrt(2))) - math.erf(-z_star / (s * math.sqrt(2))))
    hit = math.exp(-0.5 * ((z - z_star) / s) ** 2) / (s * math.sqrt(2 * math.pi) * eta)
    return b.z_hit * hit + b.z_rand / max_range


def edge_heading(sc, known):
    """The chair heading (near 0.47 rad, the chair at the origin) at which the cylinder enters
    sensor s4's cone: bisection on the exact cone's reading (the ideal sonar, checked against
    shapely's sector intersection in test_cone), not on the echo model under test."""
    cone = geometry.Sonar.from_config(sc.sensors)
    seen = lambda th: cone.read(known, np.array([[0.0, 0.0, th]]))[0, 3] < cone.max_range   # noqa: E731
    lo, hi = 0.3, 0.7
    assert not seen(lo) and seen(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if seen(mid) else (mid, hi)
    return hi


def two_particle_weights(blur, offset=0.02):
    """Weights of two particles at headings edge -+ ``offset`` (the first's cone holds the
    cylinder, the second's not) after one reading of s4 0.1 m short of the cylinder's edge echo."""
    sc = config.load_scenario("paper-fig3", {"sensors.model": "ultrasonic", "agent.localization.particles": 2,
                                             "agent.localization.init_std": [0.0, 0.0, 0.0],
                                             "agent.localization.beam.edge_blur": blur})
    obstacles = [Cylinder.model_validate({"kind": "cylinder", "center": CYL[:2], "radius": CYL[2],
                                                          "surface": "rough"})]
    known = geometry.Map.from_obstacles(obstacles)
    sonar = sonar_echoes(geometry.Sonar.from_config(sc.sensors), sc.sensors, obstacles)
    h = edge_heading(sc, known)
    poses = np.array([[0.0, 0.0, h + offset], [0.0, 0.0, h - offset]])
    expected = sonar.read(known, poses)[:, 3]
    assert expected[0] < 3.0 and expected[1] == sonar.max_range     # the construction: in / out of the cone
    pf = ParticleFilter(sc.agent.localization, poses[0], 0.5, sonar, known, np.random.default_rng(0))
    pf.particles = poses.copy()
    z = expected[0] - 0.1
    ranges = np.array([sonar.max_range, sonar.max_range, sonar.max_range, z])
    pf.update(ranges, fresh=np.array([False, False, False, True]))
    return pf.weights, z, expected[0], sc.agent.localization.beam, sonar.max_range


def test_a_sharp_edge_gives_the_particle_that_expects_the_echo_the_books_ratio():
    """edge_blur = 0: the ratio of the two weights is Table 6.1's hit+rand against rand alone
    (over 50 here) — the traced failure's mechanism, from the book's formula."""
    w, z, z_star, b, mr = two_particle_weights(0.0)
    want = table_6_1(z, z_star, b, mr) / (b.z_rand / mr)
    assert want > 50
    assert w[0] / w[1] == pytest.approx(want, rel=1e-9)


def test_the_soft_edge_gives_both_particles_the_mean_over_the_narrow_and_the_wide_cone():
    """edge_blur = 0.1 rad: both particles are within 0.1 rad of the edge, so both widened cones
    hold the cylinder and neither narrowed one does: each particle's likelihood is (p(z | max) +
    p(z | z*_wide)) / 2, and the ratio falls from about 100 to below 1.5. Bug caught (planted):
    the widened cone's term left out (both particles then weigh the same, ratio 1.0)."""
    w, z, _, b, mr = two_particle_weights(0.1)
    sc = config.load_scenario("paper-fig3", {"sensors.model": "ultrasonic"})
    obstacles = [Cylinder.model_validate({"kind": "cylinder", "center": CYL[:2], "radius": CYL[2],
                                                          "surface": "rough"})]
    known = geometry.Map.from_obstacles(obstacles)
    narrow, wide = blurred_cones(sonar_echoes(geometry.Sonar.from_config(sc.sensors), sc.sensors, obstacles), 0.1)
    h = edge_heading(sc, known)
    poses = np.array([[0.0, 0.0, h + 0.02], [0.0, 0.0, h - 0.02]])
    zn, zw = narrow.read(known, poses)[:, 3], wide.read(known, poses)[:, 3]
    assert (zn == mr).all() and (zw < 3.0).all()
    p = [0.5 * (b.z_rand / mr + table_6_1(z, zw[i], b, mr)) for i in range(2)]
    assert w[0] / w[1] == pytest.approx(p[0] / p[1], rel=1e-9)
    assert w[0] / w[1] < 1.5


def test_an_ideal_sonar_keeps_its_sharp_cone():
    """The soft edge models the real sonar's beam: with the exact (ideal) cone there is none, so
    the kinematic world's filter — the paper's — is unchanged. Bug caught: the blur applied to
    every sonar (the kinematic golden runs change)."""
    sc = config.load_scenario("paper-fig3")
    sonar = geometry.Sonar.from_config(sc.sensors)
    assert blurred_cones(sonar, 0.1) is None
    assert blurred_cones(sonar_echoes(sonar, sc.sensors, sc.obstacles), 0.0) is None
    narrow, wide = blurred_cones(sonar_echoes(sonar, sc.sensors, sc.obstacles), 0.1)
    assert (narrow.half_angle, wide.half_angle) == pytest.approx((sonar.half_angle - 0.1, sonar.half_angle + 0.1))
