"""The particle filter's fused update (issue 27, round 7: results may change in the last bits) against
its reference calls: the beam likelihood with one log a particle and the normalization in one call
(``particle_filter._update_beam`` against ``_weigh_beam``, numpy's sums and ``_normalize``), the mean
estimate and covariance in one pass (``_moments`` against the BLAS dots and ``_covariance``), the 2x2
largest eigenvalue in closed form (against LAPACK's ``eigvalsh``), and a closed loop with the fused
paths against one with the references. Rounding tolerances are stated per test; the oracles are the
reference code paths kept behind ``particle_filter.FUSED`` and ``safety.CLOSED_FORM``.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wcnav
from wcnav.agent import particle_filter as pfm
from wcnav.agent import safety
from wcnav.agent.kinematics import wrap
from wcnav.agent.odometry import heading_trig
from wcnav.config import load_scenario

MAX_RANGE = 4.0


def _reference_update(r, pred, beam, gated, log_w):
    """What ``ParticleFilter.update`` did before round 7: a sum of logs, numpy's sum, eq. (21), N_eff."""
    w = np.empty(len(log_w))
    shift = pfm._weigh_beam(r, pred, *beam, MAX_RANGE, gated, log_w, w)
    log_sum = np.log(w.sum())
    best = pfm._normalize(log_w, log_sum, w)
    n_eff = float(1.0 / np.sum(w * w))
    weights = np.exp(log_w - log_w.max())
    return shift + log_sum, best, n_eff, weights / weights.sum()


@st.composite
def _updates(draw):
    n = draw(st.integers(1, 60))
    k = draw(st.integers(1, 8))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    z_short = draw(st.sampled_from([0.0, 0.1]))
    z_rand = draw(st.sampled_from([0.0, 0.05]))         # 0 (with z_max 0): likelihoods down to 1e-300
    z_max = draw(st.sampled_from([0.0, 0.1]))
    z_hit = 1.0 - z_short - z_rand - z_max
    sigma = draw(st.sampled_from([0.01, 0.15, 0.5]))
    beam = (z_hit, z_short, z_max, z_rand, sigma, 1.0)
    r = rng.uniform(0.0, MAX_RANGE * 1.05, k)           # some at max range
    spread = draw(st.sampled_from([0.05, 0.5, 3.0]))     # 3 m: most particles 10-300 sigma off
    pred = np.clip(r[None, :] + rng.normal(0.0, spread, (n, k)), 0.0, MAX_RANGE)
    gated = rng.random(k) < draw(st.sampled_from([0.0, 0.3]))
    log_w = np.log(rng.dirichlet(np.ones(n)))
    return r, np.ascontiguousarray(pred), beam, gated, log_w


@settings(max_examples=300, deadline=None)
@given(_updates())
def test_fused_beam_update_is_the_reference_to_rounding(case):
    """Every output of the fused call within rounding of the reference's: the normalized log-weights
    to 1e-9 absolute (a log-weight is a sum of up to 8 logs of magnitude <= 690, rounded in another
    order), N_eff and the weights to 1e-9 relative, the largest weight's particle one whose reference
    weight is the largest to 1e-12. Caught (each planted once): the gate ignored in the product; the
    product never folded (two likelihoods of 1e-300 underflow to 0: a log-weight of -inf); the
    normalized weights divided by sum w^2 instead of sum w; the shift not subtracted before exp."""
    r, pred, beam, gated, log_w = case
    want_lw = log_w.copy()
    want_total, want_best, want_neff, want_w = _reference_update(r, pred, beam, gated, want_lw)
    got_lw, w = log_w.copy(), np.empty(len(log_w))
    shift, log_sum, best, n_eff, wn = pfm._update_beam(r, pred, *beam, MAX_RANGE, gated, got_lw, w)
    assert np.all(np.isfinite(got_lw)) == np.all(np.isfinite(want_lw))
    np.testing.assert_allclose(got_lw, want_lw, rtol=0, atol=1e-9)
    assert shift + log_sum == pytest.approx(want_total, rel=1e-12, abs=1e-9)
    assert n_eff == pytest.approx(want_neff, rel=1e-9)
    np.testing.assert_allclose(wn, want_w, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(w, np.exp(want_lw), rtol=1e-9, atol=1e-300)
    assert want_w[best] >= want_w.max() * (1.0 - 1e-12)


def test_fused_product_does_not_underflow_where_the_sum_of_logs_does_not():
    """Eight readings each of likelihood ~1e-300 (no uniform or max component, every particle 40 sigma
    off): the product of two would underflow; the fused call's log-weights are the reference's
    (finite, about 8 ln 1e-300 apart from a particle that explains the readings). Caught: the fold
    dropped (-inf for the far particles, and their N_eff share lost)."""
    r = np.full(8, 1.0)
    pred = np.vstack([np.full(8, 1.0), np.full(8, 1.6), np.full(8, 1.0 + 1e-3)])
    beam, gated = (1.0, 0.0, 0.0, 0.0, 0.015, 1.0), np.zeros(8, bool)
    want = np.log(np.full(3, 1 / 3))
    _reference_update(r, pred, beam, gated, want)
    got, w = np.log(np.full(3, 1 / 3)), np.empty(3)
    pfm._update_beam(r, pred, *beam, MAX_RANGE, gated, got, w)
    assert np.isfinite(want).all() and want[1] < -5000.0
    np.testing.assert_allclose(got, want, rtol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 400), st.integers(0, 2**32 - 1), st.sampled_from([0.0, math.pi, 2.0]))
def test_moments_are_the_blas_estimate_and_covariance(n, seed, centre):
    """``_moments`` (one pass, the means the covariance's) against the reference estimate (BLAS dots,
    ``np.arctan2``) and ``_covariance``, clouds around headings 0, 2 and pi (wrapping): the mean to
    1e-12 m, the heading to 1e-12 rad (wrapped), the covariance to 1e-12 relative of its largest entry.
    Caught: the sine and cosine sums swapped in the atan2; the weights left out of the heading's means."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.normal(2.0, 0.3, n), rng.normal(-1.0, 0.3, n), wrap(rng.normal(centre, 0.4, n))])
    w = rng.dirichlet(np.full(n, 0.3))
    cs = np.empty((2, n))
    heading_trig(p, cs)
    est, cov = pfm._moments(p, w, cs)
    want_est = np.array([w @ p[:, 0], w @ p[:, 1], np.arctan2(w @ cs[1], w @ cs[0])])
    assert np.abs(est[:2] - want_est[:2]).max() <= 1e-12
    assert abs(wrap(est[2] - want_est[2])) <= 1e-12
    want_cov = pfm._covariance(p, w, cs)
    np.testing.assert_allclose(cov, want_cov, rtol=0, atol=1e-12 * max(np.abs(want_cov).max(), 1e-300))
    assert np.array_equal(cov, cov.T)


@settings(max_examples=500, deadline=None)
@given(st.floats(1e-12, 1e2), st.floats(1e-12, 1e2), st.floats(-1.0, 1.0), st.integers(0, 1))
def test_closed_form_eigenvalue_is_lapacks(a, c, rho, degenerate):
    """The largest eigenvalue of [[a, b], [b, c]] (a covariance: |b| <= sqrt(ac)), including equal
    variances and |rho| = 1, within 1e-12 of the largest entry of LAPACK's ``eigvalsh``. Caught: the
    smallest eigenvalue (hypot subtracted); hypot((a - c), b) without the halves."""
    if degenerate:
        c = a
    b = rho * math.sqrt(a * c)
    cov = np.array([[a, b], [b, c]])
    want = float(np.linalg.eigvalsh(cov)[-1])
    assert safety.largest_eigenvalue(cov) == pytest.approx(want, rel=0, abs=1e-12 * max(a, c))


def _closed_loop(scenario, seed, fused, time_limit):
    old = pfm.FUSED, safety.CLOSED_FORM
    pfm.FUSED = safety.CLOSED_FORM = fused
    try:
        sc = load_scenario(scenario, {"time_limit": time_limit}, seed=seed)
        env, agent = wcnav.load(sc, engine="kinematic", seed=seed), wcnav.make_agent(sc, seed=seed)
        ts, rows = env.reset(), []
        while True:
            a = agent(ts)
            tel = agent.telemetry()
            rows.append((np.asarray(a, float), tel.estimate, np.asarray(tel.estimate_cov), np.asarray(tel.weights),
                         tel.mode, tel.scalars["resampled"]))
            if ts.last() or agent.done:
                return rows
            ts = env.step(a)
    finally:
        pfm.FUSED, safety.CLOSED_FORM = old


@pytest.mark.parametrize("scenario, seed", [("paper-fig5", 0), ("clutter", 11)])
def test_closed_loop_fused_filter_is_the_reference_filter_to_rounding(scenario, seed):
    """A kinematic closed loop (25 s) with the fused update, moments and eigenvalue against one with
    the references: the same steps, modes and resampling steps, every action, estimate, covariance and
    weight within 1e-9 (the golden runs measured 1e-14 m apart). Caught: N_eff's sum of squares off
    by 1e-3 (a resampling step moved). Seen not to matter, each dropped alone: the caches' reset in
    ``predict`` or at the start of ``update`` (the caches are also keyed on the particles' and
    log-weights' identity; the reset at the start of ``update`` is what keeps the map prior's in-place
    -inf from reading stale weights)."""
    want = _closed_loop(scenario, seed, False, 25.0)
    got = _closed_loop(scenario, seed, True, 25.0)
    assert len(got) == len(want) > 100
    assert sum(w[5] for w in want) > 0                   # resampling at work
    for g, w in zip(got, want):
        assert g[4] == w[4] and g[5] == w[5]
        for x, y in zip(g[:4], w[:4]):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
