"""The beam model's hit normalizer without libm (issue 27, round 9: results may change in the last bits):
``wcnav.agent.erfc.erfc`` against a 70-digit erfc computed here by another formula (the positive series
of erf, in ``decimal``) and against scipy, and ``particle_filter._hit_mass`` against the libm erf
difference it replaced and the 70-digit value. The bounds are the ones the module states.
"""
import math
from decimal import Decimal, localcontext

import numba
import numpy as np
import pytest
import scipy.special

from wcnav.agent import erfc as erfc_module
from wcnav.agent import particle_filter

ULP_1 = 2.0 ** -52          # one ulp of 1 (as of every value in [1, 2))


def _pi() -> Decimal:
    """pi by Machin's formula, 16 atan(1/5) - 4 atan(1/239), at the context's precision."""
    def atan_inv(n):
        s, k, p, eps = Decimal(0), 0, Decimal(n), Decimal(10) ** -75
        while True:
            t = 1 / ((2 * k + 1) * p)
            if t < eps:
                return s
            s, k, p = s + (t if k % 2 == 0 else -t), k + 1, p * n * n
    return 16 * atan_inv(5) - 4 * atan_inv(239)


def exact_erfc(x: float) -> Decimal:
    """erfc(x) to 70 digits: 1 - 2/sqrt(pi) exp(-x^2) sum_n 2^n |x|^(2n+1) / (2n+1)!!, every term positive
    (no libm, no table); 2 - erfc(-x) for x < 0; 0 beyond 8 (erfc(8) = 1e-29: the series would cancel)."""
    if abs(x) > 8.0:
        return Decimal(0) if x > 0 else Decimal(2)
    with localcontext() as ctx:
        ctx.prec = 70
        d = abs(Decimal(repr(float(x))))
        t, s, n = d, Decimal(0), 0
        while t > s * Decimal(10) ** -72:
            s += t
            n += 1
            t = t * 2 * d * d / (2 * n + 1)
        if not _PI:
            _PI.append(_pi())
        v = 1 - 2 / _PI[0].sqrt() * (-d * d).exp() * s
        return v if x >= 0 else 2 - v


_PI: list = []


@numba.njit
def _erfc_of(xs):
    out = np.empty(xs.shape)
    for i in range(xs.shape[0]):
        out[i] = erfc_module.erfc(xs[i])
    return out


def _grid():
    """Every interval's ends and centre, its neighbours, and 2000 uniform points of [0, 6) (6: not X_MAX)."""
    h = erfc_module.STEP
    ks = np.arange(round(6.0 / h))
    edges = np.concatenate([ks * h, (ks + 0.5) * h, np.nextafter((ks + 1) * h, 0.0), np.nextafter(ks * h, 1.0)])
    return np.concatenate([edges, np.random.default_rng(4).uniform(0.0, 6.0, 2000)])


def test_erfc_is_the_70_digit_erfc_to_an_ulp_of_one():
    """On [0, 6): absolute error at most one ulp of 1 (2.2e-16), relative error below 2e-14; at 6 and
    beyond, 0 (the true value below 2.2e-17); below 0, 2 - erfc(-x) to an ulp of 2. Caught (each planted
    once): the Taylor centre at k h instead of (k + 1/2) h; the recurrence's -2 g_{n-1} as +2 g_{n-1};
    Estrin's a[6] and a[7] swapped; X_MAX 5.5 (erfc(5.5) = 7e-15 taken as 0)."""
    xs = _grid()
    want = np.array([float(exact_erfc(x)) for x in xs])
    got = _erfc_of(xs)
    assert np.max(np.abs(got - want)) <= ULP_1
    assert np.max(np.abs(got - want) / want) < 2e-14
    beyond = np.array([6.0, 6.5, 27.0, 1e300, math.inf])
    assert np.all(_erfc_of(beyond) == 0.0) and float(exact_erfc(6.0)) < 0.25 * ULP_1
    np.testing.assert_allclose(_erfc_of(-xs), 2.0 - want, rtol=0, atol=2 * ULP_1)
    assert np.all(_erfc_of(-beyond) == 2.0)


def test_erfc_is_scipys_on_a_dense_grid():
    """Two million points of [-7, 7] against scipy.special.erfc: within two ulps of 1 everywhere (its own
    error included), the relative error below 3e-14 within 6 (scipy's own is up to 8e-15 there). Caught
    (each planted once): X_MAX 5.5; Estrin's a[6] and a[7] swapped."""
    xs = np.linspace(-7.0, 7.0, 2_000_001)
    got, want = _erfc_of(xs), scipy.special.erfc(xs)
    assert np.max(np.abs(got - want)) <= 2 * ULP_1
    inside = np.abs(xs) < 6.0
    assert np.max(np.abs(got - want)[inside] / want[inside]) < 3e-14


@pytest.mark.parametrize("sigma", [0.01, 0.15, 0.5])
def test_hit_mass_is_the_erf_difference_to_rounding(sigma):
    """``_hit_mass`` against (erf((z_max - z*) / r) - erf(-z* / r)) / 2, r = sigma sqrt 2, with libm's erf (the
    code it replaced) and with the 70-digit erfc: within 1.5 ulps of 1 of each, and 1.0 exactly, as libm
    gives, wherever both arguments are 6 or more; z* over [-0.5, z_max + 0.5] (the cast gives
    [0, z_max]). Caught (each planted once): 1 + (erfc + erfc) / 2; erfc((z* - z_max) / r) for
    erfc((z_max - z*) / r); r = sigma (no sqrt 2)."""
    max_range = 4.0
    r = sigma * math.sqrt(2.0)
    zs = np.concatenate([np.linspace(-0.5, max_range + 0.5, 20001), 6.0 * r * np.array([1.0, -1.0]),
                         max_range - 6.0 * r * np.array([1.0, -1.0])])
    got = np.array([particle_filter._hit_mass(z, sigma, max_range) for z in zs])
    libm = np.array([0.5 * (math.erf((max_range - z) / r) - math.erf(-z / r)) for z in zs])
    assert np.max(np.abs(got - libm)) <= 1.5 * ULP_1
    exact = [float(1 - (exact_erfc((max_range - z) / r) + exact_erfc(z / r)) / 2) for z in zs[::10]]
    assert np.max(np.abs(got[::10] - np.array(exact))) <= 1.5 * ULP_1
    both = ((max_range - zs) / r >= 6.0) & (zs / r >= 6.0)
    assert np.all(got[both] == 1.0) and np.all(libm[both] == 1.0)
    assert both.sum() > 100 or 12.0 * r > max_range          # sigma 0.5: no z* is 6 r from both ends
