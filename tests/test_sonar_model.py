"""The ultrasonic sonar model (wcnav.world.sensors) in both worlds."""
import math

import numpy as np
import pytest
from test_geometry import random_map

from wcnav import config, geometry
from wcnav.world import kinematic, physics, sensors

FRONT = [{"name": "f", "x": 0.7, "y": 0.0, "bearing": 0.0}]
QUIET = {"sensors.model": "ultrasonic", "sensors.range_noise_std": 0.0, "sensors.ultrasonic.resolution": 0.0,
         "sensors.ultrasonic.outlier_rate": 0.0, "sensors.ultrasonic.dropout_rate": 0.0}


def wall_at(incidence_deg: float, distance: float, surface="smooth"):
    """A long wall whose normal makes ``incidence_deg`` with the front sensor's axis (+x), at
    ``distance`` from the sensor (0.7, 0) along that normal."""
    a = math.radians(incidence_deg)
    n = np.array([math.cos(a), math.sin(a)])
    foot = np.array([0.7, 0.0]) + (distance + 0.05) * n        # the face at distance
    t = np.array([-n[1], n[0]])
    return {"kind": "wall", "start": list(foot - 6 * t), "end": list(foot + 6 * t), "thickness": 0.1, "surface": surface}


def scene(obstacles, layout=FRONT, **extra):
    over = {**QUIET, "sensors.layout": layout, "obstacles": obstacles, "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "target": {"x": -3.0, "y": 0.0}, **extra}
    return config.load_scenario("paper-fig3", over)


def first_reading(sc, engine):
    env = kinematic.KinematicWorld(sc, seed=0) if engine == "kinematic" else physics.load(sc, seed=0)
    return env.reset().observation["ranges"]


@pytest.mark.parametrize("engine", ["kinematic", "physics"])
def test_a_smooth_wall_echoes_at_10_deg_incidence_and_not_at_40(engine):
    for inc, echo in ((0.0, True), (10.0, True), (-10.0, True), (40.0, False), (-40.0, False)):
        sc = scene([wall_at(inc, 1.5)])
        r = first_reading(sc, engine)[0]
        if echo:
            assert r == pytest.approx(1.5, abs=1e-6), (inc, r)     # along the normal: the perpendicular
        else:
            assert r == sc.sensors.max_range, (inc, r)
    # a rough wall returns at 40 deg: from the nearer edge ray, at 17.5 deg incidence
    r = first_reading(scene([wall_at(40.0, 1.5, "rough")]), engine)[0]
    assert r == pytest.approx(1.5 / math.cos(math.radians(40.0 - 22.5)), abs=1e-6)


@pytest.mark.parametrize("engine", ["kinematic", "physics"])
def test_beam_pattern_limits_range_off_axis_and_blind_zone(engine):
    # the normal 20 deg off axis: r_max = 4 * 0.5^((20/22.5)^2) = 2.316 m
    assert first_reading(scene([wall_at(20.0, 2.2)]), engine)[0] == pytest.approx(2.2, abs=1e-6)
    assert first_reading(scene([wall_at(20.0, 2.45)]), engine)[0] == 4.0
    short = {"chair.footprint": [-0.3, 0.71, -0.33, 0.33]}
    assert first_reading(scene([wall_at(0.0, 0.1)], **short), engine)[0] == pytest.approx(0.1524)
    assert first_reading(scene([wall_at(0.0, 0.2)], **short), engine)[0] == pytest.approx(0.2)


def test_both_worlds_give_the_same_echoes_on_random_maps():
    """The deterministic parts (rules 1-4, with and without the multipath bounce) from MuJoCo's
    geometry and from the kinematic kernel agree on random maps and poses."""
    rng = np.random.default_rng(11)
    obstacles = [o.model_dump() for o in random_map(rng, n_rect=6, n_circ=3)]
    for o, s in zip(obstacles, rng.choice(["smooth", "rough", "diffuse"], len(obstacles))):
        o["surface"] = str(s)
    sc = config.load_scenario("paper-fig3", {"obstacles": obstacles, "sensors.model": "ultrasonic",
                                             "sensors.ultrasonic.multipath_rate": 0.5,
                                             "start": {"x": 20.0, "y": 20.0}, "target": {"x": 21.0, "y": 20.0}})
    env = physics.load(sc, seed=0)
    env.reset()
    ph, task = env.physics, env.task
    kin = kinematic.KinematicWorld(sc, seed=0)
    sonar, world = kin.sonar, kin.map
    n_echo = n_bounce = 0
    for pose in np.column_stack([rng.uniform(-9, 9, 200), rng.uniform(-9, 9, 200), rng.uniform(-3, 3, 200)]):
        ph.set_chair_pose(pose)
        ph.forward()
        truth = ph.chair_pose()
        vk = sonar.view(world, truth)
        if world.points_distance(vk.origin).min() <= 1e-3:
            continue
        vp = ph.cone_view()
        for mp in (None, np.ones((sonar.n, 2), bool)):
            rk, pk = kin._ultrasonic.echoes(vk, mp)
            rp, pp = task._ultrasonic.echoes(vp, mp)
            np.testing.assert_array_equal(np.isfinite(rk), np.isfinite(rp))
            f = np.isfinite(rk)
            np.testing.assert_allclose(rp[f], rk[f], atol=1e-5)
            np.testing.assert_allclose(pp[f], pk[f], atol=1e-5)
            n_echo += f.sum() if mp is None else 0
            n_bounce += f.sum() if mp is not None else 0
    assert n_echo > 50 and n_bounce > n_echo


@pytest.mark.parametrize("engine", ["kinematic", "physics"])
def test_a_firing_schedule_gives_each_sensor_its_rate(engine):
    layout = [{"name": f"s{i}", "x": 0.7, "y": 0.1 * i, "bearing": 0.0, "rate": r}
              for i, r in enumerate((10.0, 5.0, 2.5, 20.0))]
    sc = scene([wall_at(0.0, 2.0)], layout, **{"sensors.ultrasonic.firing": "sequential", "time_limit": 4.0})
    env = kinematic.KinematicWorld(sc, seed=0) if engine == "kinematic" else physics.load(sc, seed=0)
    ts = env.reset()
    fresh = np.zeros(4)
    while not ts.last():
        ts = env.step([0.0, 0.0])
        fresh += ts.observation["range_age"] < sc.agent.control_period - 1e-9
        assert np.all(ts.observation["range_age"] <= 1 / np.array([10.0, 5.0, 2.5, 20.0]) + 1e-9)
    # a 20 Hz sensor is fresh every 0.1 s step, the others once per 1/rate
    np.testing.assert_array_equal(fresh, [40, 20, 10, 40])


def test_firing_schedule_phases():
    s = config.Sensors(ultrasonic={"firing": "sequential", "rate": 10.0})
    fs = sensors.FiringSchedule(s)
    np.testing.assert_allclose(fs.phase, [0.0, 0.025, 0.05, 0.075])
    s = config.Sensors(ultrasonic={"firing": "groups", "rate": 10.0})
    np.testing.assert_allclose(sensors.FiringSchedule(s).phase, [0.0, 0.05, 0.0, 0.05])
    times = np.arange(0, 1000) * 0.002
    counts = sum(fs.fired(t0, t1) for t0, t1 in zip(times[:-1], times[1:]))
    np.testing.assert_array_equal(counts, [19, 20, 20, 20])      # in (0, 1.998]: from 0.1 or from the phase


def test_crosstalk_only_between_sensors_fired_together():
    """Sensor a faces a smooth wall 1 m ahead; sensor b, 0.6 m to its right, looks 45 deg left, so
    that its own echo is lost (22.5 deg incidence at its nearer edge) while a's echo point lies in
    its cone. Fired together, b hears a's echo, (1 + |Q - b|) / 2 away; fired in sequence, nothing."""
    layout = [{"name": "a", "x": 0.7, "y": 0.3, "bearing": 0.0}, {"name": "b", "x": 0.7, "y": -0.3, "bearing": 0.785398}]
    crosstalk = (1.0 + math.hypot(1.0, 0.6)) / 2
    for firing, want in (("simultaneous", crosstalk), ("sequential", 4.0)):
        sc = scene([wall_at(0.0, 1.0)], layout,
                   **{"sensors.ultrasonic.firing": firing, "sensors.ultrasonic.crosstalk_rate": 1.0})
        for engine in ("kinematic", "physics"):
            env = kinematic.KinematicWorld(sc, seed=0) if engine == "kinematic" else physics.load(sc, seed=0)
            first = env.reset().observation["ranges"]
            np.testing.assert_allclose(first, [1.0, 4.0], atol=1e-6)     # the first readings: one by one
            r = env.step([0.0, 0.0]).observation["ranges"]
            np.testing.assert_allclose(r, [1.0, want], atol=1e-3)        # the physics chair settles by ~0.05 mm


def still_readings(sc, seed: int) -> np.ndarray:
    """Sensor 0's reading at every control step of a chair standing still until the time limit
    (the kinematic world)."""
    env = kinematic.KinematicWorld(sc, seed=seed)
    ts = env.reset()
    r = []
    while not ts.last():
        ts = env.step([0.0, 0.0])
        r.append(ts.observation["ranges"][0])
    return np.array(r)


def test_outliers_and_dropouts_come_at_their_rates():
    sc = scene([wall_at(0.0, 2.0)], **{"sensors.ultrasonic.outlier_rate": 0.1, "sensors.ultrasonic.dropout_rate": 0.2,
                                       "sensors.ultrasonic.rate": 10.0, "time_limit": 400.0})
    r = still_readings(sc, seed=3)
    n = len(r)
    drop = np.mean(r == 4.0)
    other = np.mean((np.abs(r - 2.0) > 1e-9) & (r < 4.0))
    # dropout 0.2 (+ outliers drawn at max range: none); outliers 0.1 of the rest, a few land near 2 m
    assert abs(drop - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n)
    assert abs(other - 0.08) < 4 * math.sqrt(0.08 * 0.92 / n)


def test_the_kinematic_world_is_ideal_and_the_physics_world_ultrasonic_by_default():
    sc = config.load_scenario("paper-fig5")
    env = kinematic.KinematicWorld(sc, seed=0)
    obs = env.reset().observation
    np.testing.assert_array_equal(obs["range_age"], np.zeros(4))
    assert env.sonar_model == "ideal"
    env = physics.load(sc, seed=0)
    ts = env.reset()
    assert env.task.sonar_model == "ultrasonic"
    for _ in range(3):
        ts = env.step([1.0, 1.0])
    assert ts.observation["range_age"].max() > 0.0          # sequential firing: some readings are older


def test_next_firing_time_is_the_first_that_fired_reports():
    for firing in ("sequential", "simultaneous", "groups"):
        s = config.Sensors(layout=[{"name": f"s{i}", "x": 0.7, "y": 0.0, "bearing": 0.0, "rate": r}
                                   for i, r in enumerate((10.0, 7.0, 3.0, 20.0))],
                           ultrasonic={"firing": firing})
        fs = sensors.FiringSchedule(s)
        t = 0.0
        for _ in range(200):
            nxt = fs.next_after(t)
            assert nxt > t
            steps = np.arange(t, nxt + 0.0105, 0.001)
            first = next(b for a, b in zip(steps[:-1], steps[1:]) if fs.fired(a, b).any())
            assert first == pytest.approx(nxt, abs=1e-3)
            t = nxt


def test_an_outlier_is_uniform_between_the_blind_zone_and_max_range():
    """The outlier's definition (config: "a reading uniform in [blind_zone, max_range]"): with
    outlier_rate 1 every reading is one; a KS test against that uniform, and none outside it.
    Mutant killed (mutation audit of world/sensors.py): ``max_range - blind`` -> ``max_range + blind``
    in the outlier's draw (readings beyond max_range)."""
    from scipy import stats
    sc = scene([wall_at(0.0, 2.0)], **{"sensors.ultrasonic.outlier_rate": 1.0, "sensors.ultrasonic.rate": 10.0,
                                       "time_limit": 100.0})
    blind, top = sc.sensors.ultrasonic.blind_zone, sc.sensors.max_range
    r = still_readings(sc, seed=5)
    assert len(r) > 500 and blind <= r.min() and r.max() <= top
    assert stats.kstest(r, stats.uniform(loc=blind, scale=top - blind).cdf).pvalue > 1e-3


@pytest.mark.parametrize("distance", [0.9, 2.0, 3.1])
def test_a_reading_is_quantized_to_the_nearest_step_of_the_resolution(distance):
    """Noise-free, the reading of a wall straight ahead is the true range rounded to the nearest
    multiple of ``resolution`` (1 inch here). Mutant killed (mutation audit of world/sensors.py):
    ``np.rint(x / resolution) * resolution`` -> ``/ resolution`` (every reading clipped to max range)."""
    res = 0.0254
    sc = scene([wall_at(0.0, distance)], **{"sensors.ultrasonic.resolution": res})
    r = first_reading(sc, "kinematic")[0]
    assert r == pytest.approx(round(distance / res) * res, abs=1e-9)
    assert abs(r - distance) <= res / 2 + 1e-9


def test_a_firing_alone_in_compiled_code_reads_what_the_general_path_reads(monkeypatch):
    """``UltrasonicSonar.fire`` of one sensor (no one to hear) runs in one compiled call
    (``sensors._fire_alone``); the general path — the multipath mask in numpy, ``echoes``,
    ``_read`` — is its reference: on the physics world's cone views along a drive through a
    clutter room (seed 0), with multipath, outliers and dropouts frequent and every surface's critical
    angle 3 degrees (most edge echoes lost, so their bounces count), each sensor fired alone,
    the same readings bit for bit and the generator left in the same place. Mutants caught: the
    edge rays' multipath draws swapped (``u[a, 1 - e]``); the multipath left out of the echoes
    (``use_multipath`` False)."""
    sc = config.load_scenario("clutter", {"sensors.ultrasonic.multipath_rate": 0.5,
                                             "sensors.ultrasonic.outlier_rate": 0.2,
                                             "sensors.ultrasonic.dropout_rate": 0.2})
    env = physics.load(sc, seed=3)
    env.reset()
    views = []
    for k in range(120):
        env.step([3.0, 2.4] if k % 30 < 20 else [1.0, -1.0])
        if k % 4 == 0:
            views.append(env.physics.cone_view())
    critical = [math.radians(3.0)] * len(sc.obstacles)
    assert sum(np.isfinite(v.edge[:, :, geometry.EDGE_T2]).sum() for v in views) > 20    # bounces to count
    fast = sensors.UltrasonicSonar(sc.sensors, critical, sc.sensors.cone_half_angle)
    slow = sensors.UltrasonicSonar(sc.sensors, critical, sc.sensors.cone_half_angle)
    rf, rs = np.random.default_rng(5), np.random.default_rng(5)
    compiled = sensors._fire_alone
    for k, view in enumerate(views):
        for i in range(fast.n):
            one = np.arange(fast.n) == i
            fast.fire(view, one, 0.1 * k, rf)
            monkeypatch.setattr(sensors, "_fire_alone", lambda *a: False)
            slow.fire(view, one, 0.1 * k, rs)
            monkeypatch.setattr(sensors, "_fire_alone", compiled)
            assert np.array_equal(fast.ranges, slow.ranges) and np.array_equal(fast.taken, slow.taken), (k, i)
    assert rf.random() == rs.random()
