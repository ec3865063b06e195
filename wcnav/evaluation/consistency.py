"""Filter consistency: does the estimator's covariance describe its actual error?

Bar-Shalom, Li & Kirubarajan, "Estimation with Applications to Tracking and Navigation" (2001),
sec. 5.4: the normalized estimation error squared of step k is
``NEES_k = e_k^T P_k^-1 e_k`` with ``e_k = x_hat_k - x_k`` (x, y, theta; theta wrapped to
[-pi, pi)) and P_k the covariance the estimator reports. For a consistent estimator NEES_k is
chi-square distributed with n = 3 degrees of freedom, so

- ``*_nees_in_95_frac``: the fraction of steps with NEES_k inside the two-sided 95 % interval of
  chi2(3), [0.216, 9.348], is about 0.95 (lower: the filter is over- or under-confident);
- ``*_anees`` = mean_k NEES_k / n is about 1; over N steps, N n ANEES ~ chi2(N n) when the errors
  are independent, hence the 95 % bounds of :func:`anees_bounds`. Within one run successive
  errors are correlated, so the bounds are a guide, not a test, for a real filter.

Steps whose covariance is not finite or not positive definite are left out.
"""
from __future__ import annotations

import numpy as np

DIM = 3
LEVEL = 0.95


def chi2_interval(dof: float, level: float = LEVEL) -> tuple[float, float]:
    """Two-sided ``level`` interval of the chi-square distribution with ``dof`` degrees of freedom."""
    from scipy.stats import chi2
    lo, hi = chi2.ppf([(1 - level) / 2, (1 + level) / 2], dof)
    return float(lo), float(hi)


def anees_bounds(n_steps: int, dim: int = DIM, level: float = LEVEL) -> tuple[float, float]:
    """95 % bounds of the ANEES of ``n_steps`` independent consistent steps."""
    lo, hi = chi2_interval(n_steps * dim, level)
    return lo / (n_steps * dim), hi / (n_steps * dim)


def nees(est, cov, truth) -> np.ndarray:
    """NEES of each step (NaN where the covariance is unusable)."""
    est, truth = np.asarray(est, float).reshape(-1, DIM), np.asarray(truth, float).reshape(-1, DIM)
    cov = np.asarray(cov, float).reshape(-1, DIM, DIM)
    e = est - truth
    e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
    out = np.full(len(e), np.nan)
    for k in range(len(e)):
        if not np.all(np.isfinite(cov[k])):
            continue
        try:
            c = np.linalg.cholesky(cov[k])          # P = C C^T; NEES = |C^-1 e|^2
        except np.linalg.LinAlgError:
            continue
        z = np.linalg.solve(c, e[k])
        out[k] = float(z @ z)
    return out


def names(prefix: str) -> list[str]:
    return [f"{prefix}_anees", f"{prefix}_nees_in_95_frac"]


def metrics(prefix: str, est, cov, truth) -> dict:
    """``<prefix>_anees`` and ``<prefix>_nees_in_95_frac`` (empty without usable covariances)."""
    q = nees(est, cov, truth)
    q = q[np.isfinite(q)]
    if not len(q):
        return {}
    lo, hi = chi2_interval(DIM)
    return {f"{prefix}_anees": float(np.mean(q)) / DIM,
            f"{prefix}_nees_in_95_frac": float(np.mean((q >= lo) & (q <= hi)))}
