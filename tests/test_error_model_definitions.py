"""The odometry error model's validation (wcnav.calibration.error_model, analysis) from its
definitions: P_j = sum_k p_k B_jk (+ jitter), NEES_j = e_j^T P_j^-1 e_j worked with numpy's solve,
the negative log-likelihood by hand, the two-sided chi^2 bounds on the average NEES from scipy
(Bar-Shalom et al. 2001, sec. 5.4) with its verdicts, the maximum-likelihood fit recovering known
parameters from draws of its own model, and the analysis' even/odd split and choice. Written against
the mutation audit of ``odometry_check`` (docs/testing.md); each test names the mutants it kills."""
import numpy as np
import pytest
from scipy import stats

from wcnav.calibration import error_model
from wcnav.calibration.odometry import analysis


def bases(rng, n: int, k: int) -> np.ndarray:
    """(n, k, 3, 3) symmetric positive semi-definite bases, each a random outer product sum."""
    a = rng.normal(size=(n, k, 3, 2))
    return np.einsum("nkia,nkja->nkij", a, a)


def test_covariances_nees_and_nll_are_their_formulas():
    """covariances = sum_k p_k B_k + 1e-12 I; NEES by numpy's solve; NLL = sum(log det P + NEES),
    inf when a covariance is not positive definite. Kills the einsum's operands, the jitter's sign,
    the inverse, ``logdet + nees`` -> ``-``, and the ``sign <= 0`` guard."""
    rng = np.random.default_rng(0)
    B = bases(rng, 40, 3)
    p = np.array([0.5, 2.0, 0.1])
    P = error_model.covariances(p, B)
    want = sum(p[k] * B[:, k] for k in range(3)) + 1e-12 * np.eye(3)
    np.testing.assert_allclose(P, want, rtol=1e-14, atol=1e-18)
    e = rng.normal(size=(40, 3))
    v = error_model.nees(e, P)
    np.testing.assert_allclose(v, [ej @ np.linalg.solve(Pj, ej) for ej, Pj in zip(e, P)], rtol=1e-9)
    assert (v > 0).all()
    want_nll = sum(np.log(np.linalg.det(Pj)) + ej @ np.linalg.solve(Pj, ej) for ej, Pj in zip(e, P))
    assert error_model.nll(p, e, B) == pytest.approx(want_nll, rel=1e-9)
    assert error_model.nll(-p, e, B) == np.inf                   # negative definite: no likelihood
    cancel = np.broadcast_to(-1e-12 * np.eye(3), (40, 1, 3, 3))   # the jitter cancelled: P = 0, singular
    assert not error_model.covariances([1.0], cancel).any()
    assert error_model.nll([1.0], e, cancel) == np.inf            # (sign <= 0 -> < 0: inverts a singular P)
    flat = B.copy()
    flat[:, :, 2, :] = flat[:, :, :, 2] = 0.0                    # singular but for the jitter: still finite
    assert np.isfinite(error_model.nll(p, e, flat))


@pytest.mark.parametrize("confidence", [0.95, 0.99])
def test_the_consistency_bounds_are_chi2s_and_the_verdicts_their_sides(confidence):
    """lo, hi = chi2.ppf((1 -+ c)/2, 3n) / n; consistent within [lo, hi] (closed), too confident above,
    too cautious below. Draws from the model itself are consistent about ``confidence`` of the time;
    the same draws against P / 4 too confident, against 4 P too cautious."""
    rng = np.random.default_rng(1)
    n = 30
    B = bases(rng, n, 2)
    P = error_model.covariances([1.0, 0.3], B)
    L = np.linalg.cholesky(P)
    passed = 0
    for _ in range(200):
        e = np.einsum("nij,nj->ni", L, rng.normal(size=(n, 3)))
        c = error_model.consistency(e, P, confidence)
        assert c.n == n and c.confidence == confidence
        assert c.lo == pytest.approx(stats.chi2.ppf((1 - confidence) / 2, 3 * n) / n, rel=1e-12)
        assert c.hi == pytest.approx(stats.chi2.ppf((1 + confidence) / 2, 3 * n) / n, rel=1e-12)
        assert c.anees == pytest.approx(float(np.mean(error_model.nees(e, P))), rel=1e-12)
        passed += c.passed
        assert error_model.consistency(e, P / 4, confidence).verdict == "too confident"
        assert error_model.consistency(e, 4 * P, confidence).verdict == "too cautious"
    assert abs(passed / 200 - confidence) < 0.05
    for anees, verdict in ((1.0, "consistent"), (0.5, "consistent"), (2.0, "consistent"),
                           (2.0 + 1e-12, "too confident"), (0.5 - 1e-12, "too cautious")):
        c = error_model.Consistency(n, anees, 0.5, 2.0, confidence)
        assert c.verdict == verdict and c.passed == (verdict == "consistent")


def test_the_fit_recovers_the_parameters_of_its_own_model_and_keeps_the_fixed_ones():
    """Errors drawn from P(p_true): the ML fit (over log p) lands near p_true; a parameter masked
    fixed keeps its given value; one whose likelihood wants 0 ends at exactly 0 (the lower bound
    snapped). Kills the exp / log of the search variable, the mask, and the snap's comparison."""
    rng = np.random.default_rng(2)
    n = 600
    B = bases(rng, n, 3)
    p_true = np.array([0.4, 1.5, 0.0])
    L = np.linalg.cholesky(error_model.covariances(p_true, B))
    e = np.einsum("nij,nj->ni", L, rng.normal(size=(n, 3)))
    p = error_model.fit(e, B, [1.0, 1.0, 0.5])
    np.testing.assert_allclose(p[:2], p_true[:2], rtol=0.15)
    assert p[2] == 0.0 or p[2] < 0.02
    fixed = error_model.fit(e, B, [1.0, 0.7, 0.0], free=[True, False, False])
    assert fixed[1] == 0.7 and fixed[2] == 0.0
    assert fixed[0] > p_true[0]                     # the fixed, too small second term is made up by the first
    # the fitted optimum is no worse than the truth and better than a far start
    assert error_model.nll(p, e, B) <= error_model.nll(p_true, e, B) + 1e-6
    assert error_model.nll(p, e, B) < error_model.nll([1.0, 1.0, 0.5], e, B)
    # errors of exactly zero: every free parameter's likelihood wants 0, each ends at exactly 0 (the lower
    # bound snapped), a fixed one keeps its value
    zero = error_model.fit(np.zeros((n, 3)), B, [1.0, 0.7, 0.5], free=[True, False, True])
    assert list(zero) == [0.0, 0.7, 0.0]


class _Run:
    def __init__(self, seed, name="square_cw"):
        self.seed, self.name = seed, name


def test_the_analysis_fits_on_even_seeds_tests_on_odd_and_chooses_by_classes_then_consistency_then_nll():
    """split: even seeds fit, odd seeds test; choose: the most consistent manoeuvre classes, then
    consistent held out, then the lower held-out NLL."""
    runs = [_Run(s) for s in (4, 7, 0, 3, 10, 1)]
    fit_idx, test_idx = analysis.split(runs)
    assert list(fit_idx) == [0, 2, 4] and list(test_idx) == [1, 3, 5]

    def result(classes_ok: int, passed: bool, nll: float):
        ok = error_model.Consistency(3, 1.0, 0.5, 2.0, 0.95)
        bad = error_model.Consistency(3, 3.0, 0.5, 2.0, 0.95)
        per = {f"c{i}": ok if i < classes_ok else bad for i in range(3)}
        return analysis.Result(None, np.zeros(3), nll, ok if passed else bad, ok, ok, per_class=per)

    a, b, c = result(2, False, 5.0), result(1, True, 1.0), result(2, True, 9.0)
    assert a.consistent_classes == 2 and b.consistent_classes == 1
    assert analysis.choose([a, b, c]) is c                 # two classes, and consistent overall
    assert analysis.choose([a, b]) is a                    # classes first
    d = result(2, True, 3.0)
    assert analysis.choose([c, d]) is d                    # then the lower NLL


def test_a_umbmark_squares_return_error_is_the_same_in_the_start_frame_whatever_the_start_heading():
    """UMBmark's return error (true - odometry) is given in the start frame: the kinematic world with
    a radius and track error, no noise, is the same square turned, so the start-frame error of a
    square started at heading 0, 1 and -2.5 rad is one vector. Kills the rotation's ``-s * d[0]`` ->
    ``-s * d[-1]`` (the heading error in the y term: invisible at a start heading of 0)."""
    from wcnav.calibration import umbmark
    from wcnav.config import load_scenario
    errors = []
    for th0 in (0.0, 1.0, -2.5):
        sc = load_scenario("paper-fig3", {"obstacles": [], "chair.errors.left_radius_scale": 1.01,
                                          "chair.errors.right_radius_scale": 0.995, "chair.errors.track_scale": 1.02,
                                          "start": {"x": 0.0, "y": 0.0, "theta": th0}, "time_limit": 200.0})
        errors.append(umbmark.square_run(sc, "cw", 1.0, 0, "kinematic", (1.0, 1.0, 1.0), {}).error)
    assert np.abs(errors[0][:2]).min() > 1e-4 and abs(errors[0][2]) > 1e-3     # a real error to turn
    np.testing.assert_allclose(errors[1], errors[0], atol=1e-9)
    np.testing.assert_allclose(errors[2], errors[0], atol=1e-9)


def test_the_odometry_checks_defaults_are_valid_values_of_their_own_fields():
    """Every default of ``wcnav odometry``'s configuration passes its own field's validation (pydantic
    does not check defaults): the default configuration, dumped and read back, is itself. Kills a default
    moved out of its field's range (``arc_speeds`` 0.2 -> -0.8 for a list of positive floats)."""
    from wcnav.calibration.odometry.config import OdometryConfig, load_config
    for cfg in (OdometryConfig(), load_config(None, {})):      # the model's own defaults, the shipped file's
        assert OdometryConfig.model_validate(cfg.model_dump()) == cfg
