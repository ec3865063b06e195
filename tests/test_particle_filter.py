"""The particle filter: filterpy's residual resampling, normalized weights, convergence."""
import math

import numpy as np
import pytest
from filterpy.monte_carlo import residual_resample as filterpy_residual

import wcnav
from wcnav import config, geometry
from wcnav.agent import particle_filter
from wcnav.agent.particle_filter import ParticleFilter, residual_resample
from wcnav.config import load_scenario


def test_deterministic_copies_are_filterpys():
    rng = np.random.default_rng(0)
    for _ in range(20):
        w = rng.gamma(0.5, size=300)
        w /= w.sum()
        ours = residual_resample(w, np.random.default_rng(1))
        theirs = filterpy_residual(w)
        k = int(np.floor(len(w) * w).sum())
        np.testing.assert_array_equal(ours[:k], theirs[:k])
        assert len(ours) == len(w)


def test_integer_weights_resample_exactly_like_filterpy():
    w = np.array([0.25, 0.0, 0.5, 0.25])
    np.testing.assert_array_equal(residual_resample(w, np.random.default_rng(0)), filterpy_residual(w))


def test_residual_draws_follow_eq_23():
    """The N_bar random picks are multinomial with p_i = (N w_i - floor(N w_i)) / N_bar (eq. 23)."""
    w = np.array([0.13, 0.31, 0.07, 0.49])
    n = len(w)
    copies = np.floor(n * w)
    p = (n * w - copies) / (n * w - copies).sum()
    rng = np.random.default_rng(5)
    counts = np.zeros(n)
    trials = 20000
    for _ in range(trials):
        idx = residual_resample(w, rng)
        counts += np.bincount(idx, minlength=n) - copies
    n_bar = n - copies.sum()
    expected = trials * n_bar * p
    chi2 = float(np.sum((counts - expected) ** 2 / np.where(expected > 0, expected, 1)))
    assert chi2 < 16.3        # chi-square, 3 dof, p = 0.001


def make_filter(**over):
    sc = load_scenario("paper-fig4", {f"agent.localization.{k}": v for k, v in over.items()})
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    pose0 = np.array([sc.start.x, sc.start.y, sc.start.theta])
    return ParticleFilter(sc.agent.localization, pose0, sc.chair.track, sonar, world, np.random.default_rng(0)), sonar, world, pose0


@pytest.mark.parametrize("likelihood", ["sum", "product"])
def test_weights_stay_normalized(likelihood):
    pf, sonar, world, pose0 = make_filter(likelihood=likelihood, init_std=[0.3, 0.3, 0.1])
    for k in range(10):
        pf.predict(0.05, 0.05)
        truth = pose0 + np.array([0.05 * (k + 1), 0.0, 0.0])
        pf.update(sonar.read(world, truth)[0])
        assert pf.weights.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(pf.weights >= 0)


def test_update_on_detections_only_ignores_a_blank_scan():
    pf, sonar, world, _ = make_filter()
    before = pf.particles.copy()
    assert not pf.update(np.full(sonar.n, sonar.max_range))
    np.testing.assert_array_equal(pf.particles, before)


def test_filter_converges_where_odometry_drifts():
    over = {"chair.errors.left_radius_scale": 1.01, "chair.errors.track_scale": 1.05}
    r = wcnav.run("paper-fig5", seed=0, engine="kinematic", overrides=over, log=False)
    m = r["metrics"]
    assert m["odom_final_error_m"] > 1.0
    assert m["est_final_error_m"] < 0.4 and m["est_rmse_m"] < m["odom_rmse_m"] / 3


def test_beam_em_recovers_known_mixture_weights():
    """Readings drawn from a known beam mixture (Probabilistic Robotics, Table 6.1); EM (Table
    6.2) from the default start recovers its weights, sigma_hit and lambda_short."""
    from wcnav.calibration import sensor_fit
    rng = np.random.default_rng(7)
    truth = config.BeamModel(z_hit=0.70, z_short=0.10, z_max=0.12, z_rand=0.08, sigma_hit=0.05, lambda_short=1.5)
    z_star = rng.uniform(0.5, 3.5, 20000)
    z = sensor_fit.sample_beam(z_star, truth, 4.0, rng)
    fit = sensor_fit.fit_beam(z, z_star, 4.0)
    np.testing.assert_allclose(fit.weights(), [0.70, 0.10, 0.12, 0.08], atol=0.015)
    assert fit.sigma_hit == pytest.approx(0.05, rel=0.05)
    assert fit.lambda_short == pytest.approx(1.5, rel=0.25)


def test_beam_density_integrates_to_one_and_matches_the_filter_kernel():
    from scipy.integrate import quad

    from wcnav.agent.particle_filter import beam_density
    from wcnav.calibration import sensor_fit
    b = config.BeamModel()
    for zs in (0.3, 1.7, 3.9):
        cont, _ = quad(lambda z, zs=zs: float(beam_density(z, zs, b, 4.0)), 0.0, 4.0, points=[zs], limit=200)
        assert cont + b.z_max == pytest.approx(1.0, abs=1e-6)
        z = np.linspace(0, 4.0, 50)
        p = sensor_fit.component_densities(z, np.full(50, zs), b.sigma_hit, b.lambda_short, 4.0)
        np.testing.assert_allclose(beam_density(z, zs, b, 4.0), np.array([b.z_hit, b.z_short, b.z_max, b.z_rand]) @ p,
                                   rtol=1e-9)


def test_beam_likelihood_survives_a_random_reading_that_the_gaussian_does_not():
    """One gross outlier among four readings (0.1 m or 3 m where 0.93 m is expected): the paper's
    Gaussian product moves the estimate onto particles that half-explain it; the beam mixture
    keeps it at the true pose."""
    sc = config.load_scenario("paper-fig5")
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    pose = np.array([2.2, 2.6, 0.785])
    for outlier in (0.1, 3.0):
        z = sonar.read(world, pose)[0].copy()
        z[1] = outlier
        errs = {}
        for lik in ("product", "beam"):
            cfg = sc.agent.localization.model_copy(update={"likelihood": lik, "resample_threshold": 1e-9})
            pf = ParticleFilter(cfg, pose, sc.chair.track, sonar, world, np.random.default_rng(0))
            pf.update(z)
            errs[lik] = float(np.hypot(*(pf.estimate()[:2] - pose[:2])))
        assert errs["beam"] < 0.03 and errs["product"] > 0.1, errs


SHORT_BEAM = config.BeamModel(z_hit=0.75, z_short=0.10, z_max=0.10, z_rand=0.05, sigma_hit=0.15, lambda_short=1.0)


def _mixture_oracle(z, zs, b, z_max_range):
    """Table 6.1 from scipy.stats: a normal truncated to [0, z_max], an exponential truncated to
    [0, z*], a uniform on [0, z_max] (below the maximum range)."""
    from scipy import stats
    hit = stats.truncnorm.pdf(z, -zs / b.sigma_hit, (z_max_range - zs) / b.sigma_hit, loc=zs, scale=b.sigma_hit)
    short = np.where(z <= zs, stats.truncexpon.pdf(z, b.lambda_short * zs, scale=1.0 / b.lambda_short), 0.0)
    return b.z_hit * hit, b.z_short * short, b.z_rand / z_max_range


def test_beam_short_component_is_thruns_truncated_exponential():
    """With a short component (z_short > 0): the mixture integrates to 1 over [0, z_max] (scipy's
    quad, the unit mass at z_max included) and equals scipy.stats' truncated normal, truncated
    exponential and uniform at every reading. Caught (planted once): p_short's truncation
    1 - exp(-lambda z*) left out (the integral is then 1.004-1.1, the density off below z*)."""
    from scipy.integrate import quad

    from wcnav.agent.particle_filter import beam_density
    b = SHORT_BEAM
    for zs in (0.3, 1.7, 3.9):
        cont, _ = quad(lambda z, zs=zs: float(beam_density(z, zs, b, 4.0)), 0.0, 4.0, points=[zs], limit=200)
        assert cont + b.z_max == pytest.approx(1.0, abs=1e-6)
        z = np.linspace(0.0, 3.99, 57)
        z = z[np.abs(z - zs) > 1e-9]
        hit, short, rand = _mixture_oracle(z, zs, b, 4.0)
        np.testing.assert_allclose(beam_density(z, zs, b, 4.0), hit + short + rand, rtol=1e-9)


def fig5_readings():
    """paper-fig5's scenario, sonar and known map, a pose among its obstacles (2.2, 2.6, 0.785),
    the noise-free readings there and the sensors that echo (at least two)."""
    sc = config.load_scenario("paper-fig5")
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    pose = np.array([2.2, 2.6, 0.785])
    z = sonar.read(world, pose)[0].copy()
    echo = np.flatnonzero(z < sonar.max_range)
    assert len(echo) >= 2
    return sc, sonar, world, pose, z, echo


def test_short_gate_leaves_out_exactly_the_readings_the_belief_calls_short():
    """The gate (Fox, Burgard & Thrun's distance filter): P_short = sum_i w^i z_short p_short / p
    (scipy.stats' densities as the oracle, non-uniform prior weights); a reading from an obstacle
    the map does not know (0.45 m where the map says 1-2 m) is left out, and the update is the
    one without it, bit for bit; with short_gate = 1 it is used. Caught (each planted once): the
    comparison reversed (P_short < gate), P_short averaged without the weights (unweighted mean:
    the probabilities differ by > 1e-3), the gated reading still added to the weights."""
    from wcnav.agent.particle_filter import short_probability
    sc, sonar, world, pose, z, echo = fig5_readings()
    short_j = int(echo[np.argmax(z[echo])])          # 1.73 m expected
    z_short = z.copy()
    z_short[short_j] = 0.5
    loc = sc.agent.localization.model_copy(update={"likelihood": "beam", "resample_threshold": 1e-9,
                                                   "init_std": (0.3, 0.3, 0.1)})

    def filt(gate):
        pf = ParticleFilter(loc.model_copy(update={"beam": SHORT_BEAM.model_copy(update={"short_gate": gate})}),
                            pose, sc.chair.track, sonar, world, np.random.default_rng(3))
        pf.update(z)                         # non-uniform prior weights for the gated update
        return pf

    gated, twin, ungated = filt(0.5), filt(0.5), filt(1.0)
    w0 = gated.weights
    assert w0.max() > 5.0 * w0.min()
    pred = sonar.read(world, gated.particles)
    hit, short, rand = _mixture_oracle(np.broadcast_to(z_short, pred.shape), pred, SHORT_BEAM, sonar.max_range)
    at_max = z_short >= sonar.max_range
    p = np.where(at_max, SHORT_BEAM.z_max, hit + short + rand)
    oracle = w0 @ np.where(at_max, 0.0, short / p)
    np.testing.assert_allclose(short_probability(z_short, pred, w0, SHORT_BEAM, sonar.max_range), oracle,
                               rtol=1e-9, atol=1e-12)
    assert oracle[short_j] > 0.5 and (np.delete(oracle, short_j) < 0.5).all(), oracle

    gated.update(z_short)
    keep = np.ones(sonar.n, bool)
    keep[short_j] = False
    twin.update(z_short, fresh=keep)
    ungated.update(z_short)
    assert gated.gated == 1 and ungated.gated == 0
    np.testing.assert_array_equal(gated.log_w, twin.log_w)
    assert not np.allclose(ungated.weights, gated.weights)


def _corridor_filter(free_space, pose0, init_std, seed=4):
    """A filter in a 2 m corridor (walls' faces at y = +-1) with the nominal chair's footprint."""
    sc = load_scenario("hallway", {"agent.localization.free_space": free_space,
                                   "agent.localization.init_std": list(init_std),
                                   "agent.localization.resample_threshold": 1e-9})
    walls = [config.Box(center=[5.0, 1.1], size=[12.0, 0.2]), config.Box(center=[5.0, -1.1], size=[12.0, 0.2])]
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(walls)
    pf = ParticleFilter(sc.agent.localization, pose0, sc.chair.track, sonar, world, np.random.default_rng(seed),
                        sc.chair.footprint)
    return pf, sonar, world, walls, sc.chair.footprint


@pytest.mark.parametrize("margin", [0.0, 0.01, 0.05])
def test_the_map_prior_rules_out_exactly_the_particles_inside_a_wall(margin):
    """The map prior p(x | m) (agent.localization.free_space, issue 31): after an update, a particle
    has weight 0 exactly when its footprint shrunk by the margin overlaps the known map (shapely's
    intersection of the rotated rectangle with the walls is the oracle); the others keep the weights
    of the same update without the prior, up to normalization. The chair 0.1 m from the left wall,
    the particles spread 0.15 m and 20 deg. Catches the prior not applied, the margin's sign
    reversed (the footprint grown), the footprint's x and y swapped."""
    import shapely
    from shapely import affinity

    pose0 = np.array([3.0, 1.0 - 0.33 - 0.1, 0.0])
    pf, sonar, world, walls, fp = _corridor_filter(margin, pose0, (0.15, 0.15, 0.35))
    ref, *_ = _corridor_filter(None, pose0, (0.15, 0.15, 0.35))
    np.testing.assert_array_equal(pf.particles, ref.particles)
    z = sonar.read(world, pose0[None])[0]
    pf.update(z)
    ref.update(z)
    x0, x1, y0, y1 = fp
    body = shapely.box(x0 + margin, y0 + margin, x1 - margin, y1 - margin)
    solid = shapely.union_all([shapely.box(w.center[0] - w.size[0] / 2, w.center[1] - w.size[1] / 2,
                                           w.center[0] + w.size[0] / 2, w.center[1] + w.size[1] / 2) for w in walls])
    inside = np.array([affinity.translate(affinity.rotate(body, th, origin=(0, 0), use_radians=True), x, y)
                       .intersects(solid) for x, y, th in pf.particles])
    assert 50 < inside.sum() < len(inside) - 50           # the case tests something
    w, w_ref = pf.weights, ref.weights
    assert np.all(w[inside] == 0.0)
    assert np.all(w[~inside] > 0.0)
    np.testing.assert_allclose(w[~inside], w_ref[~inside] / w_ref[~inside].sum(), rtol=1e-9)
    assert pf.impossible == inside.sum()


def test_the_map_prior_leaves_the_weights_when_every_particle_is_inside():
    """Every particle in the wall (the belief or the map is wrong there): the prior does nothing
    rather than leave no particle of positive weight. Catches the guard removed (NaN weights)."""
    pose0 = np.array([3.0, 1.05, 0.0])
    pf, sonar, world, *_ = _corridor_filter(0.0, pose0, (0.01, 0.01, 0.01))
    ref, *_ = _corridor_filter(None, pose0, (0.01, 0.01, 0.01))
    z = np.full(sonar.n, 1.0)
    pf.update(z)
    ref.update(z)
    np.testing.assert_array_equal(pf.weights, ref.weights)
    assert pf.impossible == 0 and np.isfinite(pf.weights).all()


def test_gate_fallback_uses_every_reading_when_the_gate_would_leave_out_most_recent_ones():
    """The gate's fallback (ROS AMCL's beam_skip_error_threshold): the gate's decisions on the last
    skip_window fresh readings are counted; when more than the threshold's fraction would be left
    out, the update uses every reading — Table 6.1's product over all of them, computed here from
    the public beam_density. Window = 2 updates' readings, threshold 0.5: a clean update then an
    all-short one is exactly half (gate kept: the gate-only twin's weights, bit for bit); a second
    all-short one is all (fallback). Caught (each planted once): only the current update counted
    (the first all-short update falls back), the fallback flagged but the gated readings still left
    out, the fraction compared with >= (half already falls back)."""
    from wcnav.agent.particle_filter import beam_density
    sc, sonar, world, pose, z, echo = fig5_readings()
    z_all_short = z.copy()
    z_all_short[echo] = 0.3 * z[echo]                # a person close by on every sonar that echoes
    loc = sc.agent.localization.model_copy(update={"likelihood": "beam", "resample_threshold": 1e-9,
                                                   "init_std": (0.05, 0.05, 0.02)})

    def filt(skip):
        beam = SHORT_BEAM.model_copy(update={"short_gate": 0.5, "skip_error_threshold": skip,
                                             "skip_window": 2 * len(echo)})
        return ParticleFilter(loc.model_copy(update={"beam": beam}), pose, sc.chair.track, sonar, world,
                              np.random.default_rng(5))

    skip, gate_only = filt(0.5), filt(None)
    for pf in (skip, gate_only):
        pf.update(z)
        assert pf.gated == 0 and not pf.gate_skipped
        pf.update(z_all_short)                       # half the window would be gated: not more than half
    assert gate_only.gated == len(echo) and skip.gated == len(echo) and not skip.gate_skipped
    np.testing.assert_array_equal(skip.log_w, gate_only.log_w)

    before = skip.log_w.copy()
    pred = sonar.read(world, skip.particles)[:, echo]
    oracle = before + np.log(beam_density(np.broadcast_to(z_all_short[echo], pred.shape), pred, SHORT_BEAM,
                                          sonar.max_range) + 1e-300).sum(axis=1)
    oracle -= oracle.max()
    oracle -= np.log(np.exp(oracle).sum())
    skip.update(z_all_short)                         # the whole window would be gated: fall back
    gate_only.update(z_all_short)
    assert skip.gate_skipped and skip.gated == 0 and skip.updated
    assert gate_only.gated == len(echo) and not gate_only.updated
    np.testing.assert_allclose(skip.log_w, oracle, rtol=1e-9, atol=1e-9)
    assert not np.allclose(skip.log_w, gate_only.log_w)


def test_gate_fallback_and_recovery_are_in_the_config_hash_only_when_set():
    """skip_error_threshold and recovery unset and skip_window at its default leave the hash as before the
    fallback existed (checked by the golden files' hashes); set, they change it. Caught: the
    fields always left out of the hash (two configs that run differently hash alike)."""
    base = load_scenario("crossing")
    on = load_scenario("crossing", {"agent.localization.beam.skip_error_threshold": 0.9})
    window = load_scenario("crossing", {"agent.localization.beam.skip_window": 4})
    recovery = load_scenario("crossing", {"agent.localization.recovery": {}})
    hashes = {config.config_hash(s) for s in (base, on, window, recovery)}
    assert len(hashes) == 4


def test_recovery_follows_table_8_3_and_redraws_around_the_estimate():
    """Augmented MCL (Probabilistic Robotics, Table 8.3): w_avg = the prior-weighted mean of the
    readings' likelihood (per reading: its geometric mean), from the public beam_density; the first
    update starts w_slow = w_fast = w_avg, the second one's w_slow += a_slow (w_avg - w_slow),
    w_fast += a_fast (...), and max(0, 1 - w_fast / w_slow) of the particles (binomially) are
    re-drawn around the estimate after resampling; the averages then restart. Caught (each planted
    once): a_slow and a_fast swapped, the likelihood not taken per reading, w_avg from the
    normalized weights (always 1: no recovery), the re-drawn particles left where they were."""
    from wcnav.agent.particle_filter import beam_density
    sc, sonar, world, pose, z, echo = fig5_readings()
    z_bad = z.copy()
    z_bad[echo] = 0.3 * z[echo]
    rec = config.agent.Recovery(alpha_slow=0.05, alpha_fast=0.5, spread=(0.4, 0.4, 0.6))
    loc = sc.agent.localization.model_copy(update={"likelihood": "beam", "resample_threshold": 1e-9,
                                                   "init_std": (0.02, 0.02, 0.01), "beam": SHORT_BEAM,
                                                   "recovery": rec})
    pf = ParticleFilter(loc, pose, sc.chair.track, sonar, world, np.random.default_rng(2))

    def w_avg(readings):
        pred = sonar.read(world, pf.particles)[:, echo]
        p = beam_density(np.broadcast_to(readings[echo], pred.shape), pred, SHORT_BEAM, sonar.max_range)
        return float(pf.weights @ np.prod(p, axis=1)) ** (1.0 / len(echo))

    w1 = w_avg(z)
    pf.update(z)
    np.testing.assert_allclose([pf.w_slow, pf.w_fast], [w1, w1], rtol=1e-9)
    assert pf.inject_rate == 0.0 and pf.injected == 0
    w2 = w_avg(z_bad)
    slow, fast = w1 + 0.05 * (w2 - w1), w1 + 0.5 * (w2 - w1)
    rate = 1.0 - fast / slow
    assert 0.05 < rate < 0.95, rate
    pf.update(z_bad)
    np.testing.assert_allclose(pf.inject_rate, rate, rtol=1e-9)
    sd = math.sqrt(pf.n * rate * (1 - rate))
    assert abs(pf.injected - pf.n * rate) < 5 * sd and pf.resampled
    assert pf.w_slow == pf.w_fast == 0.0
    far = np.hypot(pf.particles[:, 0] - pose[0], pf.particles[:, 1] - pose[1]) > 0.2   # > 10 sigma of init
    assert abs(far.sum() - pf.injected * math.exp(-0.5 * (0.2 / 0.4) ** 2)) < 5 * math.sqrt(pf.injected)


def test_the_beam_density_is_table_6_1_with_libms_erf():
    """The likelihood (``beam_density``, the filter's kernel, whose normalizer is ``wcnav.agent.erfc``'s
    table since issue 27's round 9) against the mixture computed with math.erf in Python: for z* in
    [0, z_max] (the cast's) within 1e-15 relative (the normalizer, >= 1/2 there, is within 1.5 ulps of 1
    of libm's, tests/test_erfc.py), and exactly where the normalizer is 1 (z* 6 sigma sqrt 2 from 0 and
    z_max); beyond, where both take the normalizer as a difference of nearly equal terms, within 1e-11.
    Caught: the shortcut from |x| >= 5 (erf(5) = 1 - 1.5e-12: the old kernel's bug, planted as X_MAX = 5)."""
    beam, max_range = config.BeamModel(), 4.0
    rng = np.random.default_rng(3)
    z, zs = rng.uniform(0.0, max_range, 2000), rng.uniform(-0.5, max_range + 0.5, 2000)
    s2 = beam.sigma_hit * math.sqrt(2.0)
    for a, b in zip(z, zs):
        mass = 0.5 * (math.erf((max_range - b) / s2) - math.erf(-b / s2))
        e = (a - b) / beam.sigma_hit
        want = beam.z_rand / max_range + (beam.z_hit * math.exp(-0.5 * e * e)
                                          / (beam.sigma_hit * math.sqrt(2.0 * math.pi) * mass) if mass > 0.0 else 0.0)
        got = particle_filter.beam_density(a, b, beam, max_range)[()]
        assert got == pytest.approx(want, rel=1e-15 if 0.0 <= b <= max_range else 1e-11, abs=0.0)
        if min(b, max_range - b) >= 6.0 * s2:
            assert got == want
