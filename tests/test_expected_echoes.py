"""The particle filter's expected reading with an ultrasonic sonar (``agent.localization.expected =
"sensor"``, wcnav.geometry.kernels.cone_echo) against the world's own model of that sonar
(wcnav.world.sensors.UltrasonicSonar, its numpy reference), and what it does for the estimate."""
from __future__ import annotations

import numpy as np
import pytest
from test_geometry import random_map

import wcnav
from wcnav import config, geometry
from wcnav.agent.localizers.particle import ParticleLocalizer, sonar_echoes
from wcnav.world.sensors import UltrasonicSonar


def test_the_filter_expects_what_the_ultrasonic_sonar_returns():
    """Random maps of smooth, rough and diffuse walls, boxes and cylinders, random poses: the
    agent's expected reading equals the world model's deterministic echo (rules 1-3, its numpy
    reference) where smooth shapes keep their critical angle and the others echo at any
    incidence (the agent's rule: sonar_echoes), at least the blind zone, max range for none; and
    it is not the exact cone's (over 10 % of the readings differ). Bugs caught: the critical
    angle not applied (the cone), the beam pattern left out, the critical angles in another order
    than the map's shapes (circles first)."""
    rng = np.random.default_rng(3)
    sc = config.load_scenario("paper-fig3", {"sensors.model": "ultrasonic"})
    u = sc.sensors.ultrasonic
    sonar = geometry.Sonar.from_config(sc.sensors)
    differs = total = 0
    for _ in range(3):
        obstacles = random_map(rng, n_rect=6, n_circ=3)
        obstacles = [o.model_copy(update={"surface": str(s)})
                     for o, s in zip(obstacles, rng.choice(["smooth", "rough", "diffuse"], len(obstacles)))]
        obstacles = [obstacles[i] for i in rng.permutation(len(obstacles))]      # cylinders among the rest
        world = geometry.Map.from_obstacles(obstacles)
        model = UltrasonicSonar(sc.sensors, [u.critical_angle["smooth"] if o.surface == "smooth" else np.pi / 2
                                             for o in geometry.shape_obstacles(obstacles)], sc.sensors.cone_half_angle)
        poses = np.column_stack([rng.uniform(-9, 9, 200), rng.uniform(-9, 9, 200), rng.uniform(-3.2, 3.2, 200)])
        got = sonar_echoes(sonar, sc.sensors, obstacles).read(world, poses)
        ideal = sonar.read(world, poses)
        for pose, row, cone in zip(poses, got, ideal):
            r, _ = model.echoes_numpy(sonar.view(world, pose))
            want = np.where(np.isfinite(r) & (r < sonar.max_range), np.maximum(r, u.blind_zone), sonar.max_range)
            np.testing.assert_allclose(row, np.minimum(want, sonar.max_range), atol=1e-12)
            differs += int((np.abs(row - cone) > 1e-9).sum())
            total += len(row)
    assert differs > 0.1 * total


def test_the_agent_knows_the_sonar_of_the_world_it_runs_in():
    """The run's AgentSpec carries the world's sonar model when the scenario gives none (the
    chair knows its own sensors); the filter then expects ultrasonic echoes in physics and the
    cone in the kinematic world, and the cone whenever ``expected = "cone"``. Bug caught: the
    engine left out of the spec (the filter expects the cone in physics: 10 cm estimates in
    doorways, tests below)."""
    sc = config.load_scenario("doorways", {"generator.door_width": 0.85}, seed=7)
    assert wcnav.AgentSpec.from_scenario(sc, "physics").sensors.model == "ultrasonic"
    assert wcnav.AgentSpec.from_scenario(sc, "kinematic").sensors.model == "ideal"
    assert wcnav.AgentSpec.from_scenario(sc).sensors.model is None
    assert ParticleLocalizer(wcnav.AgentSpec.from_scenario(sc, "physics")).sonar.echo is not None
    assert ParticleLocalizer(wcnav.AgentSpec.from_scenario(sc, "kinematic")).sonar.echo is None
    cone = config.load_scenario(sc, {"agent.localization.expected": "cone"})
    assert ParticleLocalizer(wcnav.AgentSpec.from_scenario(cone, "physics")).sonar.echo is None
    given = config.load_scenario(sc, {"sensors.model": "ideal"})
    assert wcnav.AgentSpec.from_scenario(given, "physics").sensors.model == "ideal"


@pytest.mark.parametrize("expected", ["sensor", "cone"])
def test_with_an_ultrasonic_sonar_the_estimate_stays_within_3_cm(expected):
    """The first 25 s of a doorways run (0.85 m doors, the kinematic world with the ultrasonic
    sonar: the physics world's sonar without its dynamics): the filter's position RMSE is below
    3 cm when it expects the sonar's echoes (1.8 cm), above 5 cm when it expects the exact cone
    (8 cm; the physics world measured 10-15 cm so, and every first door missed). Bug caught: any of
    the above, the filter's sonar not the one it was given."""
    res = wcnav.run("doorways", seed=72, engine="kinematic", log=False, plot=False,
                    overrides={"generator.door_width": 0.85, "sensors.model": "ultrasonic", "time_limit": 25.0,
                               "agent.localization.expected": expected})
    rmse = res["metrics"]["est_rmse_m"]
    assert (rmse < 0.03) if expected == "sensor" else (rmse > 0.05), rmse
