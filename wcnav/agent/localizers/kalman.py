"""Kalman-filter localizers on filterpy: the EKF and the UKF on the pose x = (x, y, theta).

Both use the particle filter's models (docs/estimators.md):

* prediction from the encoder increments through eq. (3), with the covariance of the motion
  model of ``[agent.localization.motion_model]`` (:class:`wcnav.agent.localizers.dead_reckoning.Prediction`);
  the start is the believed pose with covariance diag(``init_std``^2) (eq. 16's spread);
* update from each echo y^j against the known map: z_j = h_j(x) + v, v ~ N(0, range_std^2), h
  the ray-cast reading of eq. (18) (:class:`wcnav.agent.range_model.RangeModel`). range_std
  (0.3 m) is wider than the particle filter's sigma (0.15 m): a unimodal filter must also cover
  its linearization across the cone's rays and surfaces. Max-range readings (no echo) are not
  used, as in the filter's default ``update_on = "detections"``;
* gating: an echo is used only if its expected reading is an echo too and its squared
  Mahalanobis distance y_j^2 / S_jj (S = H P H^T + R, or its unscented estimate) is within the
  chi-square(1) quantile ``gate_probability``; the used echoes then update the state jointly.

filterpy 2.0.0's classes are used as they are, with three work-arounds (each tested):

* ``ExtendedKalmanFilter.predict`` propagates the mean linearly (F x + B u); the documented hook
  ``predict_x`` is overridden with eq. (3);
* a scalar ``R`` becomes ``eye(dim_z) * R`` with the ``dim_z`` given at construction, which for
  a measurement of another length broadcasts R over the whole of S (off-diagonal too): R is
  always passed as a matrix of the right size;
* ``UnscentedKalmanFilter.update`` uses the sigma points of the last ``predict``: before the
  first predict they are zeros. The sigma points are recomputed from (x, P) before each update.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from typing import TYPE_CHECKING, Any, Self

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter, unscented_transform
from numpy.typing import ArrayLike, NDArray

from wcnav import geometry
from wcnav.agent.kinematics import wrap
from wcnav.agent.localizers.dead_reckoning import Prediction
from wcnav.agent.localizers.kalman_params import KalmanParams
from wcnav.agent.protocol import AgentSpec, Array, LocalizerTelemetry
from wcnav.agent.range_model import RangeModel

if TYPE_CHECKING:
    from wcnav import config


def residual_x(a: ArrayLike, b: ArrayLike) -> Array:
    """a - b on (x, y, theta) with the heading difference wrapped (circular theta)."""
    d = np.subtract(a, b)
    d[2] = wrap(d[2])
    return d


def state_add(x: ArrayLike, dx: ArrayLike) -> Array:
    out = np.add(x, dx)
    out[2] = wrap(out[2])
    return out


def state_mean(sigmas: ArrayLike, Wm: Array) -> Array:
    """Weighted mean of sigma points, the heading as the circular mean atan2(sum w sin, sum w cos)."""
    s = np.asarray(sigmas, float)
    return np.array([Wm @ s[:, 0], Wm @ s[:, 1], math.atan2(Wm @ np.sin(s[:, 2]), Wm @ np.cos(s[:, 2]))])


class _EKF(ExtendedKalmanFilter):  # type: ignore[misc]   # filterpy has no type information
    prediction: Prediction
    x: Array

    def predict_x(self, u: tuple[float, float] = (0.0, 0.0)) -> None:
        """filterpy's hook for a nonlinear motion (its default is F x + B u): eq. (3)."""
        d_left, d_right = u
        self.x = self.prediction.mean(self.x, d_left, d_right)


class _Localizer(ABC):
    """What the EKF and the UKF share: gating, lost detection, telemetry."""

    kf: Any                          # filterpy's filter (made by ``_make``; filterpy has no type information)

    def __init__(self, localization: config.Localization, params: KalmanParams | None, pose0: ArrayLike,
                 track: float, sonar: geometry.Sonar, known_map: geometry.Map) -> None:
        self.cfg = localization
        self.params = params or KalmanParams()
        self.prediction = Prediction(localization, track)
        self.ranges = RangeModel(sonar, known_map, self.params.jacobian)
        self.sigma = float(self.params.range_std)
        self.gate = self.params.gate
        self.reset(pose0)

    @classmethod
    def from_spec(cls, spec: AgentSpec, params: KalmanParams | None = None) -> Self:
        """The localizer of an :class:`~wcnav.agent.protocol.AgentSpec` (its known map and sonar)."""
        start = np.array([spec.start.x, spec.start.y, spec.start.theta])
        return cls(spec.agent.localization, params, start, spec.chair.track,
                   geometry.Sonar.from_config(spec.sensors), geometry.Map.from_obstacles(spec.known_map))

    def reset(self, pose0: ArrayLike, rng: np.random.Generator | None = None) -> None:
        """Start at ``pose0`` with covariance diag(init_std^2); ``rng`` is not used (no draws)."""
        self._make(np.array(pose0, dtype=float), np.diag(np.square(np.asarray(self.cfg.init_std, float))))
        self.updated = False
        self.echoes = self.used = self.gated = 0
        self.nis = math.nan
        self._window: deque[tuple[int, int]] = deque(maxlen=self.params.lost_window)    # (echoes, gated) per step with echoes
        self.lost = False
        self.events: list[str] = []

    def update(self, ranges: Array, fresh: NDArray[np.bool_] | None = None) -> bool:
        """Gate each echo, then one update with those inside the gate. False: no echo used.
        ``fresh``: the readings taken since the last update (Localizer protocol; default all)."""
        self.events = []
        z = np.asarray(ranges, float)
        echo = z < self.ranges.max_range
        if fresh is not None:
            echo &= np.asarray(fresh, bool)
        self.echoes = int(echo.sum())
        self.updated = False
        self.used, self.gated, self.nis = 0, self.echoes, math.nan
        if not self.echoes:
            return False
        zp, S_diag, modelled = self._expected(echo)
        y = z[echo] - zp
        d2 = np.where(modelled, y * y / np.where(modelled, S_diag, 1.0), np.inf)
        ok = d2 <= self.gate
        self.used = int(ok.sum())
        self.gated = self.echoes - self.used
        if self.used:
            use = echo.copy()
            use[echo] = ok
            self._update(z[use], use)
            self.P = 0.5 * (self.P + self.P.T)
            self.nis = float(self.kf.y @ self.kf.SI @ self.kf.y)
            self.updated = True
        self._window.append((self.echoes, self.gated))
        lost = (len(self._window) == self._window.maxlen and
                sum(g for _, g in self._window) > self.params.lost_fraction * sum(e for e, _ in self._window))
        if lost != self.lost:
            self.events.append("localization lost" if lost else "localization recovered")
            self.lost = lost
        return self.updated

    @property
    def x(self) -> Array:
        x: Array = self.kf.x
        return x

    @property
    def P(self) -> Array:
        P: Array = self.kf.P
        return P

    @P.setter
    def P(self, value: Array) -> None:
        self.kf.P = value

    def estimate(self) -> Array:
        return np.array(self.kf.x, dtype=float).reshape(3)

    def covariance(self) -> Array:
        return np.array(self.kf.P, dtype=float)

    def scalars(self) -> dict[str, float]:
        out = {"echoes": float(self.echoes), "echoes_used": float(self.used),
               "echoes_gated": float(self.gated), "lost": float(self.lost)}
        if self.updated:
            out["nis"] = self.nis                  # of the last update (scalars are finite)
        return out

    def telemetry(self) -> LocalizerTelemetry:
        """The localizer's part of the agent's Telemetry (the Localizer protocol)."""
        return LocalizerTelemetry(estimate_cov=self.covariance(), scalars=self.scalars(), events=tuple(self.events))

    @abstractmethod
    def _make(self, x0: Array, P0: Array) -> None:
        raise NotImplementedError

    @abstractmethod
    def predict(self, d_left: float, d_right: float) -> None:
        raise NotImplementedError

    @abstractmethod
    def _expected(self, echo: NDArray[np.bool_]) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Expected readings, their innovation variances S_jj and whether each is modelled (an echo)."""
        raise NotImplementedError

    @abstractmethod
    def _update(self, z: Array, use: NDArray[np.bool_]) -> None:
        raise NotImplementedError

    def _R(self, n: int) -> Array:
        return np.eye(n) * self.sigma ** 2      # a matrix: filterpy's scalar R is eye(dim_z) * R


class EKFLocalizer(_Localizer):
    """``filterpy.kalman.ExtendedKalmanFilter`` with eq. (3) and the range model's H."""

    _cache: tuple[tuple[bytes, bytes], Array, Array] | None

    def _make(self, x0: Array, P0: Array) -> None:
        self.kf = _EKF(dim_x=3, dim_z=1)
        self.kf.prediction = self.prediction
        self.kf.x = x0
        self.kf.P = P0
        self._cache = None

    def predict(self, d_left: float, d_right: float) -> None:
        x = self.kf.x
        self.kf.F = self.prediction.jacobian(x, d_left, d_right)    # at the prior mean
        self.kf.Q = self.prediction.noise(x, d_left, d_right)
        self.kf.predict(u=(d_left, d_right))

    def _jac(self, x: Array, sensors: NDArray[np.bool_]) -> tuple[Array, Array]:
        key = (x.tobytes(), sensors.tobytes())
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, *self.ranges.jacobian(x, sensors))
        return self._cache[1], self._cache[2]

    def _hx(self, x: Array, sensors: NDArray[np.bool_]) -> Array:
        return self._jac(x, sensors)[0]

    def _H(self, x: Array, sensors: NDArray[np.bool_]) -> Array:
        return self._jac(x, sensors)[1]

    def _expected(self, echo: NDArray[np.bool_]) -> tuple[Array, Array, NDArray[np.bool_]]:
        h, H = self._jac(self.kf.x, echo)
        S = np.einsum("ij,jk,ik->i", H, self.kf.P, H) + self.sigma ** 2
        return h, S, (h > 0.0) & (h < self.ranges.max_range)

    def _update(self, z: Array, use: NDArray[np.bool_]) -> None:
        self.kf.update(z, HJacobian=self._H, Hx=self._hx, R=self._R(len(z)), args=(use,), hx_args=(use,))
        self.kf.x[2] = wrap(self.kf.x[2])


class UKFLocalizer(_Localizer):
    """``filterpy.kalman.UnscentedKalmanFilter`` with ``MerweScaledSigmaPoints``, circular theta
    in the sigma points (``subtract``), the means (``x_mean_fn``), the residuals and the addition."""

    def _make(self, x0: Array, P0: Array) -> None:
        p = self.params
        points = MerweScaledSigmaPoints(3, alpha=p.ukf_alpha, beta=p.ukf_beta, kappa=p.ukf_kappa,
                                        subtract=residual_x)
        self.kf = UnscentedKalmanFilter(dim_x=3, dim_z=1, dt=1.0, hx=self._hx, fx=self._fx, points=points,
                                        x_mean_fn=state_mean, residual_x=residual_x, state_add=state_add)
        self.kf.x = x0
        self.kf.P = P0

    def _fx(self, x: Array, dt: float, d_left: float, d_right: float) -> Array:
        return self.prediction.mean(x, d_left, d_right)

    def _hx(self, x: Array, sensors: NDArray[np.bool_]) -> Array:
        h: Array = self.ranges.expected(x, sensors)[0]
        return h

    def predict(self, d_left: float, d_right: float) -> None:
        self.kf.Q = self.prediction.noise(self.kf.x, d_left, d_right)
        self.kf.predict(d_left=d_left, d_right=d_right)

    def _expected(self, echo: NDArray[np.bool_]) -> tuple[Array, Array, NDArray[np.bool_]]:
        kf = self.kf
        kf.sigmas_f = kf.points_fn.sigma_points(kf.x, kf.P)   # filterpy keeps those of the last predict
        hs = self.ranges.expected(kf.sigmas_f, echo)
        zp, S = unscented_transform(hs, kf.Wm, kf.Wc, self._R(hs.shape[1]))
        modelled = np.all((hs > 0.0) & (hs < self.ranges.max_range), axis=0)
        return zp, np.diag(S), modelled

    def _update(self, z: Array, use: NDArray[np.bool_]) -> None:
        self.kf.update(z, R=self._R(len(z)), sensors=use)
