"""The particle filter's motion noise (eq. 17) is the odometry error measured against contact
physics (``agent.localization.motion_noise_from``, docs/odometry.md section 7.2), and the paper's
setting is one switch away."""

import numpy as np
import pytest

from wcnav import config
from wcnav.agent import odometry as odo
from wcnav.calibration import error_model
from wcnav.config.agent import MEASURED_WHEEL_NOISE


def test_the_ml_floor_is_the_mean_squared_mahalanobis_distance_per_dimension():
    """With only the per-step floor f² free, P_j = f² B_j and the negative log-likelihood
    sum_j log det(f² B_j) + e_j' B_j^-1 e_j / f² is least at f² = sum_j e_j' B_j^-1 e_j / (3 N):
    the derivation of a measured row by hand. Drawn errors from real manoeuvres' bases (a line,
    a turn on the spot, a square), with a known floor. (Caught: the log-determinant left out of
    ``error_model.nll`` -> the fit ran to its upper bound.)"""
    rng = np.random.default_rng(7)
    track, ds = 0.56, 0.04
    line = np.full((120, 2), ds)
    spin = np.column_stack([-np.full(90, 0.03), np.full(90, 0.03)])
    square = np.concatenate([np.full((75, 2), ds), np.column_stack([-np.full(22, 0.02), np.full(22, 0.02)])] * 4)
    model = odo.WheelNoise(0.0, 0.0, 1.0)
    B = np.stack([odo.covariance_basis(model, inc, (0.0, 0.0, 0.3), track)[-1]
                  for inc in (line, spin, square) for _ in range(20)])
    true_f2 = 3.7e-7
    errors = np.stack([rng.multivariate_normal(np.zeros(3), true_f2 * b[2]) for b in B])
    by_hand = np.mean([e @ np.linalg.solve(b[2], e) for e, b in zip(errors, B)]) / 3.0
    fitted = error_model.fit(errors, B, [0.0, 0.0, 1e-8, 0.0, 0.0, 0.0], free=[0, 0, 1, 0, 0, 0])
    assert fitted[2] == pytest.approx(by_hand, rel=1e-3)
    assert 0.5 * true_f2 < by_hand < 2.0 * true_f2          # and the drawn errors carry the floor they were drawn with


def test_the_default_noise_is_the_measured_flat_floor_and_paper_gives_the_old_setting():
    """Unset, motion_noise and motion_floor_std are the flat floor's measured row; 'paper' is the
    setting wcnav had (docs/paper-notes.md: 0.001 m, 0.0005 and a 1 mm floor, written here from
    the docs, not from the table); a value the user sets wins over the source. (Caught: the
    source's row applied over an explicit motion_floor_std.)"""
    loc = config.load_scenario("paper-fig3", {}).agent.localization
    assert loc.motion_noise_from == "flat"
    assert (*loc.motion_noise, loc.motion_floor_std) == MEASURED_WHEEL_NOISE["flat"]
    paper = config.load_scenario("paper-fig3", {"agent.localization.motion_noise_from": "paper"}).agent.localization
    assert (*paper.motion_noise, paper.motion_floor_std) == (0.001, 0.0005, 0.001)
    mixed = config.load_scenario("paper-fig3", {"agent.localization.motion_noise_from": "paper",
                                                "agent.localization.motion_floor_std": 0.002}).agent.localization
    assert (*mixed.motion_noise, mixed.motion_floor_std) == (0.001, 0.0005, 0.002)


def test_the_noise_is_hashed_by_its_values_not_by_its_source():
    """A run's config hash is of the values the filter computes with: the paper's source and the
    same three numbers written out hash alike, and so do the measured flat row set explicitly
    under another source and the default; the two settings differ. (Caught: the source hashed
    into config_sha256.)"""
    loc = "agent.localization."
    flat = MEASURED_WHEEL_NOISE["flat"]
    h = {name: config.config_hash(config.load_scenario("paper-fig3", over)) for name, over in {
        "default": {},
        "paper": {loc + "motion_noise_from": "paper"},
        "paper, written out": {loc + "motion_noise": [0.001, 0.0005], loc + "motion_floor_std": 0.001},
        "flat, under paper": {loc + "motion_noise_from": "paper", loc + "motion_noise": list(flat[:2]),
                              loc + "motion_floor_std": flat[2]},
    }.items()}
    assert h["paper"] == h["paper, written out"]
    assert h["flat, under paper"] == h["default"]
    assert h["paper"] != h["default"]


def test_the_default_covers_the_kinematic_worlds_slip_in_every_shipped_scenario():
    """The kinematic world's only random odometry error is wheel_slip_std = s per substep: a
    per-wheel variance s² ds² / n_sub per control step (a = 0, b = s² / n_sub;
    test_odometry's kinematic fit), its encoder counts add at most one tick, not a random walk.
    At the motors' limit (chair.max_wheel_speed) the filter's per-wheel variance must be at least
    that, or the filter is more confident than the world's odometry. (Caught: paper-fig5's
    wheel_slip_std 0.02 raised to 0.1.)"""
    from wcnav.paths import shipped_names
    for name in shipped_names("scenario"):
        sc = config.load_scenario(name, {})
        loc, chair = sc.agent.localization, sc.chair
        n_sub = max(1, round(sc.agent.control_period / sc.kinematic_substep))
        ds = chair.max_wheel_speed * chair.wheel_radius * sc.agent.control_period
        world = chair.errors.wheel_slip_std ** 2 * ds * ds / n_sub
        trusted = loc.motion_noise[0] * ds + loc.motion_noise[1] * ds * ds + loc.motion_floor_std ** 2
        assert trusted >= world, (name, trusted, world)
