"""The complementary error function without a libm call (issue 27, round 9): the normalizer of the beam
model's hit component (Probabilistic Robotics, Table 6.1: eta of p_hit on [0, z_max], two erfs a reading).

On each of the 96 intervals [k h, (k + 1) h) of [0, 6), h = 1/16, erfc is its Taylor polynomial of
degree 11 about the interval's centre c. Its coefficients follow from erfc'(x) = -2/sqrt(pi) g(x),
g(x) = exp(-x^2), whose own Taylor coefficients g_n satisfy g' = -2 x g:

    g_0 = exp(-c^2),  g_1 = -2 c g_0,  (n + 1) g_{n+1} = -2 c g_n - 2 g_{n-1};
    a_0 = erfc(c),    a_{n+1} = -2/sqrt(pi) g_n / (n + 1).

The table is built at import from libm's ``erfc`` and ``exp`` at the 96 centres; the polynomial is
evaluated by Estrin's scheme (a chain of four multiply-adds, not Horner's eleven). Beyond 6, erfc is
taken as 0 (erfc(6) = 2.2e-17, below half an ulp of 1, the normalizer's scale); below 0, as
2 - erfc(-x). Measured against a 70-digit reference (the positive series of erf; tests/test_erfc.py):
on [0, 6) the absolute error is at most 2.3e-16 (one ulp of 1; glibc's erf, two ``exp`` calls beyond
1.25, is within about one ulp too) and the relative error below 2e-14 (libm's erfc at the centres:
glibc's is itself 5e-15 off near 5.9).
"""
from __future__ import annotations

import math

import numba
import numpy as np

STEP = 0.0625         # h: the intervals' width
DEGREE = 11           # of the Taylor polynomials
X_MAX = 6.0           # the table's end: erfc(6) = 2.2e-17, below half an ulp of 1


def taylor_table(step: float = STEP, degree: int = DEGREE, x_max: float = X_MAX) -> np.ndarray:
    """(intervals, degree + 1): erfc's Taylor coefficients about each interval's centre c, by the
    recurrence of the module's docstring."""
    m = int(round(x_max / step))
    table = np.empty((m, degree + 1))
    for k in range(m):
        c = (k + 0.5) * step
        g = [math.exp(-c * c), -2.0 * c * math.exp(-c * c)]
        for n in range(1, degree - 1):
            g.append((-2.0 * c * g[n] - 2.0 * g[n - 1]) / (n + 1))
        table[k, 0] = math.erfc(c)
        table[k, 1:] = [-2.0 / math.sqrt(math.pi) * g[n] / (n + 1) for n in range(degree)]
    return table


_TABLE = taylor_table()
_INV_STEP = 1.0 / STEP


@numba.njit(cache=True, inline="always")
def erfc_pos(x):
    """erfc(x) for 0 <= x < X_MAX: the table's polynomial by Estrin's scheme (a dependency chain of four
    multiply-adds, not Horner's eleven)."""
    k = int(x * _INV_STEP)
    s = x - (k + 0.5) * STEP
    a = _TABLE[k]
    s2 = s * s
    s4 = s2 * s2
    q0 = (a[0] + a[1] * s) + (a[2] + a[3] * s) * s2
    q1 = (a[4] + a[5] * s) + (a[6] + a[7] * s) * s2
    q2 = (a[8] + a[9] * s) + (a[10] + a[11] * s) * s2
    return q0 + (q1 + q2 * s4) * s4


@numba.njit(cache=True, inline="always")
def erfc(x):
    """erfc(x) for every x: :func:`erfc_pos`, 0 for x >= X_MAX (erfc(6) = 2e-17, below half an ulp of
    1), and 2 - erfc(-x) for x < 0."""
    if x >= X_MAX:
        return 0.0
    if x >= 0.0:
        return erfc_pos(x)
    return 2.0 - erfc_pos(-x) if x > -X_MAX else 2.0
