"""Consistency of an estimator's covariance: the normalized estimation error squared (NEES).

NEES_k = e_k^T P_k^-1 e_k, e_k = estimate - truth (x, y, theta; the heading wrapped), P_k the
covariance the estimator reports (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
Tracking and Navigation*, 2001, sec. 5.4). For a consistent estimator NEES_k ~ chi-square(3):
the fraction of steps inside the two-sided 95 % interval is about 0.95, and the average NEES / 3
(ANEES) about 1, within :func:`anees_bounds` if the steps were independent. Steps without a
finite, positive-definite covariance are left out.
"""
from __future__ import annotations

import numpy as np
from scipy.special import gammaincinv

from wcnav.agent.kinematics import wrap

DIM = 3
LEVEL = 0.95


def chi2_interval(dof: float, level: float = LEVEL) -> tuple[float, float]:
    """The two-sided ``level`` interval of chi-square(dof)."""
    return chi2_quantile((1.0 - level) / 2.0, dof), chi2_quantile((1.0 + level) / 2.0, dof)


def chi2_quantile(p: float, dof: float) -> float:
    """The ``p`` quantile of chi-square(dof), 2 P^-1(dof/2, p) with P the regularized lower incomplete
    gamma function: ``scipy.stats.chi2.ppf``'s own formula, through ``scipy.special`` alone (a run
    does not import ``scipy.stats``: 67 MB of the process, docs/performance.md)."""
    return float(2.0 * gammaincinv(dof / 2.0, p))


def anees_bounds(n_steps: int, dim: int = DIM, level: float = LEVEL) -> tuple[float, float]:
    """The ``level`` interval of the ANEES of ``n_steps`` independent consistent steps."""
    lo, hi = chi2_interval(n_steps * dim, level)
    return lo / (n_steps * dim), hi / (n_steps * dim)


def nees(est, cov, truth) -> np.ndarray:
    """NEES per step (NaN where the covariance is not usable)."""
    e = np.asarray(est, float).reshape(-1, DIM) - np.asarray(truth, float).reshape(-1, DIM)
    e[:, 2] = wrap(e[:, 2])
    P = np.asarray(cov, float).reshape(-1, DIM, DIM)
    out = np.full(len(e), np.nan)
    ok = np.isfinite(P).all(axis=(1, 2)) & np.isfinite(e).all(axis=1)
    try:                               # all at once (LAPACK per matrix, as below); else one by one
        L = np.linalg.cholesky(P[ok])
        z = np.linalg.solve(L, e[ok][:, :, None])[:, :, 0]
        out[ok] = (z[:, 0] * z[:, 0] + z[:, 1] * z[:, 1]) + z[:, 2] * z[:, 2]
        return out
    except np.linalg.LinAlgError:
        pass
    for k in range(len(e)):
        if not (np.all(np.isfinite(P[k])) and np.all(np.isfinite(e[k]))):
            continue
        try:
            L = np.linalg.cholesky(P[k])
        except np.linalg.LinAlgError:
            continue
        z = np.linalg.solve(L, e[k])
        out[k] = float(z @ z)
    return out


def metrics(prefix: str, est, cov, truth) -> dict:
    """``<prefix>_anees`` and ``<prefix>_nees_in_95_frac``; empty without a usable step."""
    q = nees(est, cov, truth)
    q = q[np.isfinite(q)]
    if not len(q):
        return {}
    lo, hi = chi2_interval(DIM)
    return {f"{prefix}_anees": float(np.mean(q) / DIM),
            f"{prefix}_nees_in_95_frac": float(np.mean((q >= lo) & (q <= hi)))}
