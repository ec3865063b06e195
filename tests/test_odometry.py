"""Odometry error models (wcnav.agent.odometry), UMBmark in physics, the Monte Carlo fit and its
NEES consistency test (wcnav.evaluation.odometry_check). The full Monte Carlo is `wcnav odometry`."""
import math

import numpy as np
import pytest

import wcnav
from wcnav import cli, config, geometry
from wcnav.agent import odometry as odo
from wcnav.agent.kinematics import step, wrap
from wcnav.agent.particle_filter import ParticleFilter
from wcnav.evaluation import error_model, manoeuvres, odometry_check, umbmark
from wcnav.world import physics

OPEN = odometry_check.OPEN
DISTURBED = {"physics.disturbances.roughness_height": 0.003, "physics.disturbances.random_patches": 20,
             "physics.disturbances.caster_swivel": 1.0, "physics.disturbances.occupant_mass_std": 10.0,
             "physics.disturbances.occupant_com_std": [0.03, 0.03, 0.03]}


def _filter(loc_over=None, seed=0):
    sc = config.load_scenario("paper-fig5", loc_over or {})
    sonar = geometry.Sonar.from_config(sc.sensors)
    known = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    return ParticleFilter(sc.agent.localization, (0.0, 0.0, 0.3), sc.chair.track, sonar, known,
                          np.random.default_rng(seed)), sc


# --------------------------------------------------------------------------- the models

def test_default_prediction_is_the_original_per_wheel_model_bit_for_bit():
    pf, sc = _filter()
    loc = sc.agent.localization
    assert loc.motion_model.kind == "wheel"
    rng = np.random.default_rng(0)
    ref = np.asarray((0.0, 0.0, 0.3))[None, :] + rng.standard_normal((pf.n, 3)) * np.asarray(loc.init_std)
    ref[:, 2] = wrap(ref[:, 2])
    np.testing.assert_array_equal(pf.particles, ref)
    for dl, dr in [(0.05, 0.06), (-0.02, 0.03), (0.0, 0.0)]:
        pf.predict(dl, dr)
        d = np.array([dl, dr])          # the original eq. (17) code path
        std = np.sqrt(loc.motion_noise[0] * np.abs(d) + loc.motion_noise[1] * d * d + loc.motion_floor_std ** 2)
        noisy = d[None, :] + rng.standard_normal((pf.n, 2)) * std[None, :]
        ref = step(ref, noisy[:, 0], noisy[:, 1], sc.chair.track)
        ref[:, 2] = wrap(ref[:, 2])
        np.testing.assert_array_equal(pf.particles, ref)


def test_odometry_corrections_scale_wheels_and_track():
    o = odo.Odometry((0, 0, 0), 0.17, 0.56, 2048, scales=(0.99, 1.01, 1.05))
    o.increments([0, 0])
    dl, dr = o.increments([2048, 2048])
    assert dl == pytest.approx(2 * math.pi * 0.17 * 0.99) and dr == pytest.approx(2 * math.pi * 0.17 * 1.01)
    assert o.track == pytest.approx(0.56 * 1.05)
    plain = odo.Odometry((0, 0, 0), 0.17, 0.56, 2048)
    assert plain.m_per_tick == 2.0 * math.pi * 0.17 / 2048 and plain.track == 0.56


@pytest.mark.parametrize("kind", ["wheel", "thrun"])
def test_sampled_spread_matches_the_predicted_covariance(kind):
    """The particles' covariance after a few steps equals the first-order prediction: in
    particular Thrun's alphas are variances (the sample's std is their square root)."""
    model = odo.WheelNoise(0.002, 0.001, 0.001) if kind == "wheel" else odo.ThrunNoise((0.02, 0.01, 0.004, 0.002), (0.002, 0.003))
    inc = [(0.05, 0.06)] * 5 + [(-0.04, 0.04)] * 3 + [(-0.05, -0.05)] * 2       # forward arc, spin, reverse
    rng = np.random.default_rng(1)
    parts = np.zeros((40000, 3))
    for dl, dr in inc:
        parts = model.move(parts, dl, dr, 0.56, rng)
    mean = np.zeros(3)
    for dl, dr in inc:
        mean = step(mean, dl, dr, 0.56)
    e = parts - mean
    e[:, 2] = wrap(e[:, 2])
    P = odo.propagate_covariance(model, inc, (0, 0, 0), 0.56)
    np.testing.assert_allclose(np.cov(e.T), P, rtol=0.06, atol=2e-7)


def test_thrun_model_is_selectable_and_reverses_sensibly():
    pf, _ = _filter({"agent.localization.motion_model.kind": "thrun",
                     "agent.localization.motion_model.track_scale": 1.05})
    assert isinstance(pf.noise, odo.ThrunNoise) and pf.track == pytest.approx(0.56 * 1.05)
    before = pf.particles.copy()
    pf.predict(-0.05, -0.05)                  # reversing: rot1 = pi, not a half-turn of noise
    dth = wrap(pf.particles[:, 2] - before[:, 2])
    assert np.abs(dth).max() < 0.05
    with pytest.raises(config.ConfigError, match="motion_model.kind"):
        config.load_scenario("paper-fig5", {"agent.localization.motion_model.kind": "gauss"})


# --------------------------------------------------------------------------- Borenstein

@pytest.mark.parametrize("alpha,beta", [(0.02, 0.0), (0.0, 0.015), (-0.01, 0.01)])
def test_borenstein_formulas_recover_type_a_and_b_errors(alpha, beta):
    """An ideal square with under-rotation alpha per turn and a heading change beta per leg."""
    L = 4.0

    def ret(direction):
        x = y = th = 0.0
        s = 1 if direction == "ccw" else -1
        for _ in range(4):
            for _ in range(400):
                th += beta / 800
                x, y = x + L / 400 * math.cos(th), y + L / 400 * math.sin(th)
                th += beta / 800
            th += s * (math.pi / 2 - alpha)
        return x
    a, b, E_d, E_b = umbmark.borenstein(ret("cw"), ret("ccw"), L, 0.56)
    tol = 0.05 * max(abs(alpha), abs(beta)) + 2e-4        # first order: small cross terms
    assert a == pytest.approx(alpha, abs=tol)
    assert b == pytest.approx(beta, abs=tol)
    assert (E_b > 1) == (alpha > 0) or alpha == 0
    assert (E_d > 1) == (beta > 0) or beta == 0


def test_umbmark_in_physics_recovers_the_radius_ratio_and_the_effective_track():
    errors = {"chair.errors.left_radius_scale": 0.997, "chair.errors.right_radius_scale": 1.003,
              "chair.errors.track_scale": 1.03}
    sc = config.load_scenario("paper-fig5", {**errors, **OPEN})
    ests = umbmark.calibrate(sc, side=2.0, runs=1, seeds=[0], engine="physics", iterations=2)
    E_d, E_b = umbmark.compose(ests)
    L_eff, E_b_true = umbmark.effective_track([r for e in ests for r in e.runs], sc)
    assert E_d == pytest.approx(1.003 / 0.997, rel=0.002)
    assert E_b == pytest.approx(E_b_true, rel=0.01)
    assert L_eff > 1.01 * 0.56 * 1.03                   # scrub: more than the geometric track
    assert ests[0].e_max > 5 * ests[-1].e_max


# --------------------------------------------------------------------------- Monte Carlo and NEES

def _mc(engine, seeds, names, over, scales=(1.0, 1.0, 1.0)):
    cfg = odometry_check.OdometryConfig(scenario="paper-fig5", set=over, montecarlo={
        "seeds": 2, "manoeuvres": names, "straight_length": 2.0, "spin_angle": math.pi, "arc_radius": 1.5,
        "arc_angle": 1.6})
    return odometry_check.monte_carlo(cfg, scales, engine, seeds=seeds), cfg


def test_fitted_model_is_consistent_and_an_overconfident_one_is_not_in_physics():
    over = {**DISTURBED, "chair.errors.left_radius_scale": 1.0, "chair.errors.right_radius_scale": 1.0,
            "chair.errors.track_scale": 1.0}
    runs, cfg = _mc("physics", range(5), ["straight", "spin"], over, scales=(1.0, 1.0, 1.04))
    e = odometry_check.final_errors(runs)
    assert np.all(np.isfinite(e)) and np.abs(e[:, :2]).max() < 0.3
    assert len({tuple(np.round(r["err"][-1], 9)) for r in runs}) == len(runs)       # seeds differ
    B, _ = odometry_check.bases(runs, "wheel")
    p = error_model.fit(e, B, [1e-4, 1e-4, 1e-8])
    P = error_model.covariances(p, B)
    good = error_model.consistency(e, P)
    bad = error_model.consistency(e, P / 25.0)
    assert good.passed, good
    assert not bad.passed and bad.verdict == "too confident"


def test_kinematic_fit_recovers_the_injected_slip_and_passes_held_out():
    over = {"chair.errors.wheel_slip_std": 0.03, "chair.errors.left_radius_scale": 1.0,
            "chair.errors.right_radius_scale": 1.0, "chair.errors.track_scale": 1.0}
    runs, cfg = _mc("kinematic", range(24), ["straight", "spin"], over)     # no arc: eq. (3) is Euler (see docs)
    seeds = np.array([r["seed"] for r in runs])
    fit_i, test_i = np.flatnonzero(seeds % 2 == 0), np.flatnonzero(seeds % 2 == 1)
    res = odometry_check.analyse(runs, "wheel", fit_i, test_i, None, cfg.montecarlo)
    # the world's noise is a per-wheel model with a = 0, b = sigma^2 / substeps per control period;
    # at cruise a|ds| and b ds^2 are collinear, so compare the predicted covariances, not (a, b)
    truth = error_model.covariances([0.0, 0.03 ** 2 / 10, 0.0], res["B"])
    fitted = error_model.covariances(res["params"], res["B"])
    ratio = np.trace(fitted, axis1=1, axis2=2) / np.trace(truth, axis1=1, axis2=2)
    assert np.all((ratio > 0.6) & (ratio < 1.6)), (res["params"], ratio)
    assert res["fitted"].passed, res["fitted"]
    assert res["overconfident"].verdict == "too confident"


# --------------------------------------------------------------------------- disturbances

def test_disturbances_are_seeded_and_off_by_default():
    base = config.load_scenario("paper-fig3")
    plain = physics.Physics.from_scenario(base, seed=3)
    assert plain.model.nhfield == 0
    assert not any((plain.model.id2name(g, "geom") or "").startswith("random_patch") for g in range(plain.model.ngeom))
    sc = config.load_scenario("paper-fig3", DISTURBED)
    a, b, c = (physics.Physics.from_scenario(sc, seed=s) for s in (3, 3, 4))
    assert a.model.nhfield == 1
    np.testing.assert_array_equal(a.model.hfield_data, b.model.hfield_data)
    assert not np.array_equal(a.model.hfield_data, c.model.hfield_data)
    occ = lambda p: p.model.body_mass[p.model.name2id("wheelchair/occupant", "body")]  # noqa: E731
    assert occ(plain) == 80.0 and occ(a) == occ(b) != occ(c)
    env = physics.load(sc, seed=3)
    env.reset()
    swivel = [env.physics.named.data.qpos[f"wheelchair/{s}_caster_swivel"][0] for s in ("left", "right")]
    assert all(0 < abs(v) <= 1.0 for v in swivel)


# --------------------------------------------------------------------------- the command

def test_config_and_cli_errors(tmp_path, capsys):
    cfg = odometry_check.load_config(None, {"umbmark.side": "2.5", "chair.errors.track_scale": "1.05"})
    assert cfg.umbmark.side == 2.5 and cfg.set["chair.errors.track_scale"] == 1.05
    with pytest.raises(config.ConfigError, match="umbmark.sides"):
        odometry_check.load_config(None, {"umbmark.sides": "2"})
    assert cli.main(["odometry", "--set", "montecarlo.seeds=-1", "--out", str(tmp_path)]) == 2
    assert "montecarlo.seeds" in capsys.readouterr().err
    assert cli.main(["odometry", "--config", str(tmp_path / "none.toml")]) == 2


def test_motion_model_toml_drops_into_a_scenario(tmp_path):
    over = odometry_check.model_overrides((0.997, 1.003, 1.04), "thrun", [0.01, 0.001, 0.002, 0.0001, 1e-6, 4e-6])
    odometry_check.write_motion_model(tmp_path / "mm.toml", over, "test")
    data = config.read_toml(config.resolve("paper-fig5", "scenario"))
    mm = config.read_toml(tmp_path / "mm.toml")
    data.setdefault("agent", {}).setdefault("localization", {}).update(mm["agent"]["localization"])
    sc = config.scenario_from_dict(data)
    m = sc.agent.localization.motion_model
    assert m.kind == "thrun" and m.track_scale == 1.04 and m.floor_std[1] == pytest.approx(0.002)
    agent = wcnav.make_agent(sc)
    assert agent.odometry.track == pytest.approx(0.56 * 1.04) and agent.pf.track == pytest.approx(0.56 * 1.04)
    assert isinstance(manoeuvres.square(2.0, "cw")[1], manoeuvres.Segment)
