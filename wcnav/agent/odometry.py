"""Dead reckoning and the odometry error models of the filter's prediction (eqs. 3 and 17).

Three error models (docs/odometry.md has the derivations and the physics validation):

* **Systematic** (Borenstein & Feng, IEEE T-RA 12(6) 1996): the chair's true wheel radii and
  track differ from the nominal ones. The agent applies Borenstein's corrections to its nominal
  values, r_L' = c_L r, r_R' = c_R r, b' = E_b b (``MotionModel.left/right_radius_scale``,
  ``track_scale``); UMBmark (:mod:`wcnav.evaluation.umbmark`) estimates them.
* **Per-wheel** (:class:`WheelNoise`, the default): each wheel's displacement ds_i over a step
  has variance a |ds_i| + b ds_i^2 + floor^2 — a random walk in distance rolled (a) plus a term
  growing with speed (b) (cf. Chong & Kleeman, ICRA 1997; Borenstein's "non-systematic" errors).
* **Thrun's odometry model** (:class:`ThrunNoise`; Thrun, Burgard & Fox, *Probabilistic
  Robotics*, 2005, Table 5.6 ``sample_motion_model_odometry``): the step is rot1, trans, rot2 and
  each part gets zero-mean Gaussian noise whose **variance** is
  var(rot1) = a1 rot1^2 + a2 trans^2, var(trans) = a3 trans^2 + a4 (rot1^2 + rot2^2),
  var(rot2) = a1 rot2^2 + a2 trans^2. The alphas multiply variances: the sample's standard
  deviation is the square root (AMCL once passed the variance as a standard deviation,
  ros-planning/navigation#20).

Both noise models predict the covariance of the pose error to first order
(:func:`propagate_covariance`): P' = F P F^T + G Q G^T, with Q linear in the parameters, so the
evaluation fits the parameters to physics in closed form per basis (docs/odometry.md).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wcnav.agent.kinematics import step, wrap, wrap_one


class Odometry:
    """Wheel displacements from tick increments, integrated by eq. (3).

    ``scales`` = (left radius, right radius, track) scales: Borenstein's corrections c_L, c_R,
    E_b applied to the nominal values (1, 1, 1: the nominal chair)."""

    def __init__(self, pose, wheel_radius: float, track: float, ticks_per_rev: int,
                 scales: tuple[float, float, float] = (1.0, 1.0, 1.0)):
        self.radius = float(wheel_radius)
        self.track = float(track) * scales[2]
        self.m_per_tick = 2.0 * math.pi * self.radius / ticks_per_rev
        self._m_per_tick = np.array([self.m_per_tick * scales[0], self.m_per_tick * scales[1]])
        self.reset(pose)

    def reset(self, pose, ticks=None):
        self.pose = np.array(pose, dtype=float)
        self._ticks = None if ticks is None else np.asarray(ticks, dtype=np.int64).copy()
        self._time = None

    @property
    def started(self) -> bool:
        return self._time is not None

    def observe(self, timestep, start) -> tuple[float, float, float]:
        """Dead reckoning over one dm_env time step: (d_left, d_right, dt). A FIRST step (or
        the first call) restarts at ``start`` with the current ticks as the zero."""
        obs = timestep.observation
        t = float(obs["time"])
        if timestep.first() or self._time is None:
            self.reset(start, obs["encoders"])
            self._time = t
        dt = max(t - self._time, 1e-9)
        self._time = t
        d_left, d_right = self.increments(obs["encoders"])
        self.update(d_left, d_right)
        return d_left, d_right, dt

    def increments(self, ticks) -> tuple[float, float]:
        """Left and right wheel displacements (m) since the previous call."""
        ticks = np.asarray(ticks, dtype=np.int64)
        if self._ticks is None:
            self._ticks = ticks.copy()
        d = (ticks - self._ticks) * self._m_per_tick
        self._ticks = ticks.copy()
        return float(d[0]), float(d[1])

    def update(self, d_left: float, d_right: float) -> np.ndarray:
        self.pose = step(self.pose, d_left, d_right, self.track)
        self.pose[2] = wrap(self.pose[2])
        return self.pose


def scales(motion_model) -> tuple[float, float, float]:
    """(c_L, c_R, E_b) of a ``config.MotionModel`` (or None: the nominal chair)."""
    if motion_model is None:
        return 1.0, 1.0, 1.0
    return motion_model.left_radius_scale, motion_model.right_radius_scale, motion_model.track_scale


@numba.njit(cache=True)
def _move_wheels(particles, d, std, z, track, out):
    """Eq. (3) for each particle with its own wheel displacements d + z * std."""
    for i in range(particles.shape[0]):
        dl = d[0] + z[i, 0] * std[0]
        dr = d[1] + z[i, 1] * std[1]
        ds = 0.5 * (dr + dl)
        th = particles[i, 2]
        out[i, 0] = particles[i, 0] + ds * math.cos(th)
        out[i, 1] = particles[i, 1] + ds * math.sin(th)
        out[i, 2] = wrap_one(th + (dr - dl) / track)


class WheelNoise:
    """Per-wheel displacement noise: var(ds_i) = a |ds_i| + b ds_i^2 + floor^2.

    The variance grows linearly with the distance a wheel rolls (non-systematic error, a random
    walk in distance) plus a term proportional to its square (slip scales with speed)."""

    n_params = 3          # (a, b, floor^2): Q is linear in them

    def __init__(self, a: float, b: float, floor_std: float):
        self.a, self.b, self.floor = float(a), float(b), float(floor_std)

    @property
    def params(self) -> np.ndarray:
        return np.array([self.a, self.b, self.floor ** 2])

    def move(self, particles, d_left, d_right, track, rng) -> np.ndarray:
        """Eq. (17): each particle moves by its own wheel displacements, ds_i plus a normal draw
        with the variance above (eq. 3 and :func:`wrap` as in :mod:`kinematics`, compiled)."""
        d = np.array([d_left, d_right])
        std = np.sqrt(self.a * np.abs(d) + self.b * d * d + self.floor ** 2)
        out = np.empty_like(particles)
        _move_wheels(particles, d, std, rng.standard_normal((len(particles), 2)), track, out)
        return out

    @staticmethod
    def basis(d_left: float, d_right: float) -> np.ndarray:
        """Q (in (dl, dr)) per unit parameter: shape (3, 2, 2) for (a, b, floor^2)."""
        d = np.array([d_left, d_right])
        return np.stack([np.diag(np.abs(d)), np.diag(d * d), np.eye(2)])

    @staticmethod
    def jacobians(pose, d_left, d_right, track):
        """F = d pose'/d pose and G = d pose'/d (dl, dr) of eq. (3)."""
        th = pose[2]
        ds = 0.5 * (d_left + d_right)
        c, s = math.cos(th), math.sin(th)
        F = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
        G = np.array([[0.5 * c, 0.5 * c], [0.5 * s, 0.5 * s], [-1.0 / track, 1.0 / track]])
        return F, G


def decompose(d_left: float, d_right: float, track: float) -> tuple[float, float, float]:
    """rot1, trans, rot2 of the step of eq. (3) (translate along the heading, then turn).

    Driving backwards is rot1 = pi, trans = |ds| (Thrun's decomposition)."""
    ds = 0.5 * (d_left + d_right)
    dth = (d_right - d_left) / track
    rot1 = 0.0 if ds >= 0.0 else math.pi
    return rot1, abs(ds), dth - rot1


class ThrunNoise:
    """Thrun, Burgard & Fox, Table 5.6: noise on (rot1, trans, rot2); the alphas scale VARIANCES.

    For a reversing step rot1 = pi; like AMCL the rotation noise uses the smaller of |rot| and
    |pi - |rot|| so that driving backwards is not a half turn. ``floor_std`` = (m, rad) adds a
    constant variance to trans and to each rotation (particle diversity when stopped)."""

    n_params = 6          # (a1, a2, a3, a4, floor_trans^2, floor_rot^2)

    def __init__(self, alpha, floor_std=(0.0, 0.0)):
        self.alpha = np.asarray(alpha, dtype=float)
        self.floor = np.asarray(floor_std, dtype=float)

    @property
    def params(self) -> np.ndarray:
        return np.concatenate([self.alpha, self.floor ** 2])

    @staticmethod
    def _rot_size(rot):
        r = np.abs(wrap(rot))
        return np.minimum(r, np.pi - r)

    @classmethod
    def basis(cls, d_left: float, d_right: float, track: float) -> np.ndarray:
        """Diagonal Q in (rot1, trans, rot2) per unit parameter: shape (6, 3, 3)."""
        rot1, trans, rot2 = decompose(d_left, d_right, track)
        r1, r2 = float(cls._rot_size(rot1)), float(cls._rot_size(rot2))
        t2 = trans * trans
        B = np.zeros((6, 3, 3))
        B[0] = np.diag([r1 * r1, 0.0, r2 * r2])          # a1: rotation from rotation
        B[1] = np.diag([t2, 0.0, t2])                    # a2: rotation from translation
        B[2] = np.diag([0.0, t2, 0.0])                   # a3: translation from translation
        B[3] = np.diag([0.0, r1 * r1 + r2 * r2, 0.0])    # a4: translation from rotation
        B[4] = np.diag([0.0, 1.0, 0.0])
        B[5] = np.diag([1.0, 0.0, 1.0])
        return B

    def variances(self, d_left, d_right, track) -> np.ndarray:
        return np.einsum("k,kij->ij", self.params, self.basis(d_left, d_right, track)).diagonal()

    def move(self, particles, d_left, d_right, track, rng) -> np.ndarray:
        """Table 5.6: x' = x + trans^ cos(th + rot1^), th' = th + rot1^ + rot2^."""
        rot1, trans, rot2 = decompose(d_left, d_right, track)
        std = np.sqrt(self.variances(d_left, d_right, track))      # variances -> std (navigation#20)
        e = rng.standard_normal((len(particles), 3)) * std[None, :]
        r1, t, r2 = rot1 - e[:, 0], trans - e[:, 1], rot2 - e[:, 2]
        out = np.empty_like(particles)
        h = particles[:, 2] + r1
        out[:, 0] = particles[:, 0] + t * np.cos(h)
        out[:, 1] = particles[:, 1] + t * np.sin(h)
        out[:, 2] = wrap(h + r2)
        return out

    @staticmethod
    def jacobians(pose, d_left, d_right, track):
        """F = d pose'/d pose and G = d pose'/d (rot1, trans, rot2)."""
        rot1, trans, _ = decompose(d_left, d_right, track)
        h = pose[2] + rot1
        c, s = math.cos(h), math.sin(h)
        F = np.array([[1.0, 0.0, -trans * s], [0.0, 1.0, trans * c], [0.0, 0.0, 1.0]])
        G = np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])
        return F, G


def noise_model(localization):
    """The noise model selected by a ``config.Localization`` (``motion_model.kind``)."""
    mm = localization.motion_model
    if mm.kind == "thrun":
        return ThrunNoise(mm.alpha, mm.floor_std)
    return WheelNoise(localization.motion_noise[0], localization.motion_noise[1], localization.motion_floor_std)


def covariance_basis(model, increments, pose0, track, checkpoints=None) -> np.ndarray:
    """First-order covariance of the pose after each increment, per unit noise parameter.

    ``increments`` (N, 2): wheel displacements (dl, dr) per step as the odometry measured them;
    returns B of shape (len(checkpoints) or N, n_params, 3, 3) such that the predicted
    covariance after step k is sum_j params_j B[k, j] (P_0 = 0). The propagation
    P' = F P F^T + G Q G^T is linear in Q, and Q is linear in the parameters."""
    inc = np.asarray(increments, dtype=float)
    n = len(inc)
    want = np.arange(n) if checkpoints is None else np.asarray(checkpoints, dtype=int)
    is_thrun = isinstance(model, ThrunNoise) or model is ThrunNoise
    k = ThrunNoise.n_params if is_thrun else WheelNoise.n_params
    P = np.zeros((k, 3, 3))
    pose = np.array(pose0, dtype=float)
    out = np.zeros((len(want), k, 3, 3))
    wi = {int(w): i for i, w in enumerate(want)}
    for i, (dl, dr) in enumerate(inc):
        if is_thrun:
            F, G = ThrunNoise.jacobians(pose, dl, dr, track)
            Q = ThrunNoise.basis(dl, dr, track)
        else:
            F, G = WheelNoise.jacobians(pose, dl, dr, track)
            Q = WheelNoise.basis(dl, dr)
        P = F[None] @ P @ F.T[None] + G[None] @ Q @ G.T[None]
        pose = step(pose, dl, dr, track)
        if i in wi:
            out[wi[i]] = P
    return out


def propagate_covariance(model, increments, pose0, track) -> np.ndarray:
    """Predicted 3x3 covariance of the pose error at the end of ``increments`` (first order)."""
    B = covariance_basis(model, increments, pose0, track, checkpoints=[len(increments) - 1])[0]
    return np.einsum("k,kij->ij", model.params, B)
