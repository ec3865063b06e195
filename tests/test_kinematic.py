"""The paper's kinematic world as a dm_env.Environment."""
import math
import unittest

import numpy as np
import pytest
from dm_env import test_utils

import wcnav
from wcnav.world import sensors


class KinematicEnvironmentTest(test_utils.EnvironmentTestMixin):
    def make_object_under_test(self):
        return wcnav.load("paper-fig3", engine="kinematic", seed=3, overrides={"time_limit": 3.0})

    def make_action_sequence(self):
        # full speed straight at the obstacle, then random in-range commands: episodes reach LAST
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for i in range(400):
            yield np.array([5.0, 5.0]) if i % 40 < 20 else rng.uniform(spec.minimum, spec.maximum, size=spec.shape)


class TestKinematicEnvironment(KinematicEnvironmentTest, unittest.TestCase):
    pass


def rollout(seed, n=80):
    env = wcnav.load("paper-fig4", engine="kinematic", seed=seed)
    ts = env.reset()
    obs = [ts.observation]
    for k in range(n):
        ts = env.step(np.array([3.0 + math.sin(k / 7), 3.5]))
        obs.append(ts.observation)
    return obs, env


def test_same_seed_same_observations_bit_for_bit():
    a, _ = rollout(7)
    b, _ = rollout(7)
    c, _ = rollout(8)
    for oa, ob in zip(a, b):
        for k in oa:
            assert np.array_equal(oa[k], ob[k])
    assert any(not np.array_equal(oa["ranges"], oc["ranges"]) for oa, oc in zip(a, c))


def test_ground_truth_is_not_in_the_observation():
    env = wcnav.load("paper-fig5", engine="kinematic", seed=0)
    ts = env.reset()
    assert list(ts.observation) == ["encoders", "ranges", "range_age", "time"]
    assert {"x", "y", "theta", "v", "omega"} <= set(env.ground_truth().as_dict())


def test_true_wheels_follow_the_configured_errors():
    """Equal wheel commands: a larger left wheel turns the chair right at rate (v_L - v_R)/L_true."""
    sc_over = {"chair.errors.left_radius_scale": 1.02, "chair.errors.track_scale": 1.1, "time_limit": 100.0,
               "chair.errors.initial_pose_std": [0.0, 0.0, 0.0], "obstacles": [],
               "chair.errors.right_radius_scale": 1.0, "chair.errors.wheel_slip_std": 0.0}
    env = wcnav.load("paper-fig5", engine="kinematic", seed=0, overrides=sc_over)
    env.reset()
    g0 = env.ground_truth()
    for _ in range(10):
        env.step(np.array([2.0, 2.0]))
    g1 = env.ground_truth()
    r, L = 0.17, 0.56 * 1.1
    expected = 1.0 * 2.0 * r * (1.0 - 1.02) / L
    assert g1.theta - g0.theta == pytest.approx(expected, rel=1e-9)


def test_encoders_quantize_the_wheel_angle():
    ticks = sensors.encoder_ticks(np.array([0.0, 2 * math.pi, -1e-9, 2 * math.pi * 1.5]), 2048)
    assert ticks.tolist() == [0, 2048, -1, 3072]


def test_collision_ends_the_episode():
    env = wcnav.load("paper-fig3", engine="kinematic", seed=0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([4.0, 4.0]))      # straight into the cylinder
    gt = env.ground_truth()
    assert gt.termination == "collision" and gt.collisions == 1 and ts.discount == 0.0


@pytest.mark.parametrize("wheels, turning", [((2.0, 2.0), 2), ((0.0, 2.0), 1), ((-2.0, 0.0), 1)])
def test_wheel_slips_are_gaussian_and_the_largest_of_the_turning_wheels_is_reported(wheels, turning):
    """Each substep each wheel's ground speed is off by a relative slip N(0, wheel_slip_std)
    (docs: eq. 3 with slip), and ``max_wheel_slip`` is the largest |slip| of the wheels that turn
    over the control step: with n substeps and m turning wheels its CDF is (2 Phi(s / std) - 1)^(n m)
    (KS test over 600 steps).
    Mutants caught: the slips ``standard_normal * std`` -> ``** std``, the right wheel's slip counted
    only when it turns backwards (``w_r != 0`` -> ``w_r < 0``)."""
    from scipy import stats
    std = 0.05
    env = wcnav.load("paper-fig3", engine="kinematic", seed=5,
                     overrides={"chair.errors.wheel_slip_std": std, "obstacles": [],
                                "target": {"x": 60.0, "y": 60.0}, "time_limit": 100.0})
    env.reset()
    n = env.n_sub
    got = []
    for _ in range(600):
        env.step(np.array(wheels))
        got.append(env.ground_truth().max_wheel_slip)
    cdf = lambda s: (2.0 * stats.norm.cdf(np.asarray(s) / std) - 1.0) ** (n * turning)   # noqa: E731
    assert stats.kstest(got, cdf).pvalue > 1e-3


@pytest.mark.parametrize("speed, yaw, settles", [(0.0, 0.019, True), (0.0, 0.021, False), (0.009, 0.0, True),
                                                 (0.011, 0.0, False)])
def test_a_chair_creeping_or_turning_below_the_rest_thresholds_settles(speed, yaw, settles):
    """At rest means true |v| <= rest_speed (0.01 m/s) and true |omega| <= rest_yaw_rate (0.02
    rad/s), with v = (v_l + v_r) / 2 and omega = (v_r - v_l) / track from the true radii and
    track: after driving 1 s, a turn on the spot at 0.019 rad/s or a creep at 0.009 m/s ends the
    episode ("settled") settle_time (2 s) later; at 0.021 rad/s or 0.011 m/s it does not in 5 s.
    Mutants caught: the yaw rate ``(v_r - v_l) / track`` -> ``** track``, the speed
    ``(v_l + v_r) / 2`` -> ``** 2``."""
    env = wcnav.load("paper-fig3", engine="kinematic", seed=0,
                     overrides={"obstacles": [], "time_limit": 30.0, "chair.errors.wheel_slip_std": 0.0})
    env.reset()
    for _ in range(10):
        assert not env.step(np.array([2.0, 2.0])).last()
    v = 0.5 * yaw * env.true_track                                  # each wheel's ground speed about the mean
    pivot = np.array([(speed - v) / env.true_radius[0], (speed + v) / env.true_radius[1]])
    steps = [env.step(pivot) for _ in range(21)]                    # t0 at the first, t0 + 2 s at the 21st
    assert not any(ts.last() for ts in steps[:-1])
    if settles:
        assert steps[-1].last() and env.ground_truth().termination == "settled"
    else:
        assert not steps[-1].last() and not any(env.step(pivot).last() for _ in range(29))


def test_people_far_away_do_not_change_how_the_chair_moves():
    """The world with people integrates eq. (3) substep by substep (the crowd moves between
    substeps): a person walking back and forth 40 m away, beyond every sensor, leaves the chair's
    true poses those of the same run without people, bit for bit, and both runs stop at the same
    contact with the wall driven into. Mutant caught: the substep loop's ``stop and (contact)`` ->
    ``stop or (contact)`` (with end_on_collision every control step ended after its first substep)."""
    over = {"obstacles": [{"kind": "wall", "start": [3.0, -5.0], "end": [3.0, 45.0], "thickness": 0.1}],
            "start": {"x": 0.0, "y": 0.0, "theta": 0.0}, "target": {"x": 8.0, "y": 0.0}, "time_limit": 20.0,
            "chair.errors.wheel_slip_std": 0.02}
    poses = {}
    for crowd in (False, True):
        extra = {"people": [{"start": [-40.0, 40.0], "route": [[-30.0, 40.0]]}]} if crowd else {}
        env = wcnav.load("paper-fig3", engine="kinematic", seed=2, overrides={**over, **extra})
        env.reset()
        track = []
        for _ in range(200):
            ts = env.step(np.array([3.0, 2.9]))
            g = env.ground_truth()
            track.append((g.x, g.y, g.theta, g.collisions))
            if ts.last():
                break
        poses[crowd] = track
    assert poses[True] == poses[False] and poses[False][-1][3] == 1 and len(poses[False]) < 200


def test_the_ultrasonic_sonar_reads_at_the_substeps_true_heading():
    """The kinematic world's ultrasonic sensors fire at the poses of the substeps (x, y and
    heading): a chair facing north 1.5 m from a wall, its front sensor reads the wall, not what
    lies east. Mutant caught: the substep path's heading ``path[k, 2] = th`` written into
    ``path[k, 1]``."""
    over = {"sensors.model": "ultrasonic", "sensors.range_noise_std": 0.0, "sensors.ultrasonic.resolution": 0.0,
            "sensors.ultrasonic.outlier_rate": 0.0, "sensors.ultrasonic.dropout_rate": 0.0,
            "sensors.layout": [{"name": "f", "x": 0.5, "y": 0.0, "bearing": 0.0}],
            "obstacles": [{"kind": "wall", "start": [-3.0, 2.05], "end": [3.0, 2.05], "thickness": 0.1}],
            "start": {"x": 0.0, "y": 0.0, "theta": math.pi / 2}, "target": {"x": 0.0, "y": -3.0}}
    env = wcnav.load("paper-fig3", engine="kinematic", seed=0, overrides=over)
    env.reset()
    for _ in range(5):
        ts = env.step(np.zeros(2))
    assert float(ts.observation["ranges"][0]) == pytest.approx(1.5, abs=1e-9)


def test_a_scripted_person_is_where_its_speed_has_taken_it_at_each_step():
    """With people the crowd moves to each substep's end before the chair's contact test: at the
    end of control step n a scripted person walking at 1 m/s from (-8, 4) towards (8, 4) is at
    x = -8 + n * period (ground truth's ``people``). Mutant caught: ``advance_to(t0 + (k + 1) * dt)``
    -> ``t0 + k * dt`` (the crowd a substep behind)."""
    env = wcnav.load("paper-fig3", engine="kinematic", seed=0, overrides={
        "obstacles": [], "people": [{"start": [-8.0, 4.0], "route": [[8.0, 4.0]], "speed": 1.0}]})
    env.reset()
    for n in range(1, 11):
        env.step(np.zeros(2))
        x, y = env.ground_truth().people[0][:2]
        assert x == pytest.approx(-8.0 + n * env.period, abs=1e-9) and y == pytest.approx(4.0, abs=1e-9)
