"""Dead reckoning and the odometry error models of the filter's prediction (eqs. 3 and 17).

The motion model has three parts (docs/odometry.md has the equations, the calibration and the
validation against physics):

* **Systematic** (:class:`Systematic`): Borenstein's corrections (Borenstein & Feng, IEEE T-RA
  12(6) 1996) r_L' = c_L r, r_R' = c_R r, b' = E_b b, and optionally a **rate-dependent
  effective track** b_eff(omega, u) = b' / g(|omega|, |u|): tyre scrub and caster drag make the
  chair turn less than eq. (3) says, the more so the faster it turns and drives. g is bilinear
  on a table of (yaw rate, speed) knots, calibrated by the extended UMBmark
  (:mod:`wcnav.calibration.umbmark`). It is applied to the measured wheel increments
  (:meth:`Systematic.correct`), so every estimator fed by :meth:`Odometry.observe` uses it.
* **Integration** (:func:`motion`): eq. (3) (``"euler"``, heading at the step's start) or the
  exact arc of constant curvature (``"arc"``): the chord ds sinc(dtheta/2) along the mid-step
  heading theta + dtheta/2.
* **Noise**: per wheel (:class:`WheelNoise`, the default): var(ds_i) = a |ds_i| + b ds_i^2 +
  floor^2, plus optional rotation terms c |ds_R - ds_L| + d (ds_R - ds_L)^2 on the wheels'
  difference (scrub); or Thrun's odometry model (:class:`ThrunNoise`; Thrun, Burgard & Fox,
  *Probabilistic Robotics*, 2005, Table 5.6), whose alphas are coefficients of VARIANCES (AMCL
  once passed them as standard deviations, ros-planning/navigation#20).

Both noise models predict the covariance of the pose error to first order
(:func:`propagate_covariance`): P' = F P F^T + G Q G^T with F, G from :func:`motion_jacobians`
and Q linear in the parameters, so the evaluation fits them to physics by maximum likelihood.

An estimator's prediction uses, per control step: ``dl, dr, dt = odometry.observe(...)`` (the
corrected increments), ``motion(pose, dl, dr, track, integration)``,
``motion_jacobians(pose, dl, dr, track, integration)`` and ``noise.covariance(dl, dr, track)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic
from numpy.typing import ArrayLike

from wcnav.agent.draws import bit_source, standard_normal
from wcnav.agent.kinematics import step, wrap, wrap_one

if TYPE_CHECKING:
    from wcnav import config

INTEGRATIONS = ("euler", "arc")


def hat_weights(x, knots) -> np.ndarray:
    """Weights of linear interpolation at ``x`` on ``knots`` (clamped outside): (len(x), len(knots))."""
    x = np.atleast_1d(np.asarray(x, float))
    k = np.asarray(knots, float)
    w = np.zeros((len(x), max(len(k), 1)))
    if len(k) <= 1:
        w[:, 0] = 1.0
        return w
    xc = np.clip(x, k[0], k[-1])
    j = np.clip(np.searchsorted(k, xc, side="right") - 1, 0, len(k) - 2)
    t = (xc - k[j]) / (k[j + 1] - k[j])
    rows = np.arange(len(x))
    w[rows, j] = 1.0 - t
    w[rows, j + 1] += t
    return w


@dataclass(frozen=True)
class Systematic:
    """Systematic odometry model: Borenstein's corrections, the effective track, the integration.

    ``track_factors[i][j]`` = b_eff / b' at yaw rate ``track_rates[i]`` and speed
    ``track_speeds[j]`` (one column when ``track_speeds`` is empty); the rotation gain
    g = b' / b_eff is interpolated bilinearly in |omega| and |u| (clamped outside the knots), where
    omega = (ds_R - ds_L) / (b' T) and u = (ds_R + ds_L) / (2 T) are what the wheels measured.
    No factors: the paper's constant track b'."""
    left_radius_scale: float = 1.0
    right_radius_scale: float = 1.0
    track_scale: float = 1.0
    track_rates: tuple = ()
    track_speeds: tuple = ()
    track_factors: tuple = ()
    integration: str = "euler"

    @classmethod
    def from_config(cls, mm) -> Systematic:
        """From a ``config.MotionModel`` (None: the nominal chair)."""
        if mm is None:
            return cls()
        return cls(mm.left_radius_scale, mm.right_radius_scale, mm.track_scale, tuple(mm.track_rates),
                   tuple(mm.track_speeds), tuple(tuple(r) for r in mm.track_factors), mm.integration)

    @property
    def scales(self) -> tuple[float, float, float]:
        return self.left_radius_scale, self.right_radius_scale, self.track_scale

    @property
    def rate_dependent(self) -> bool:
        return len(self.track_factors) > 0

    def weights(self, rate, speed) -> np.ndarray:
        """Bilinear weights of the table's knots at (|rate|, |speed|): (len(rate), n_rates * n_speeds)."""
        wr = hat_weights(np.abs(rate), self.track_rates)
        wu = hat_weights(np.abs(speed), self.track_speeds)
        return (wr[:, :, None] * wu[:, None, :]).reshape(len(wr), -1)

    def gain(self, rate, speed) -> np.ndarray:
        """g = b' / b_eff at the wheel-measured yaw rate and speed (1 without a table)."""
        if not self.rate_dependent:
            return np.ones(np.shape(np.atleast_1d(rate)))
        g = 1.0 / np.asarray(self.track_factors, float).reshape(-1)
        return self.weights(rate, speed) @ g

    def correct(self, d_left, d_right, dt, track: float):
        """The wheel increments with the rotation corrected for the effective track: the sum is
        kept, the difference multiplied by g, so that eq. (3) with ``track`` (b') turns by
        (ds_R - ds_L) / b_eff. Arrays or floats; unchanged without a table."""
        if not self.rate_dependent:
            return d_left, d_right
        dl, dr = np.asarray(d_left, float), np.asarray(d_right, float)
        dt = np.maximum(np.asarray(dt, float), 1e-9)
        diff, ds = dr - dl, 0.5 * (dr + dl)
        g = self.gain(diff / (track * dt), ds / dt).reshape(np.shape(diff))
        diff = diff * g
        out = ds - 0.5 * diff, ds + 0.5 * diff
        return (float(out[0]), float(out[1])) if np.ndim(d_left) == 0 else out


def motion(pose, d_left, d_right, track: float, integration: str = "euler") -> np.ndarray:
    """One odometry step: eq. (3) (``"euler"``: kinematics.step, heading at the step's start) or
    the exact arc (``"arc"``): x' = x + ds sinc(dth/2) cos(th + dth/2), same for y with sin,
    th' = th + dth (ds = (dR + dL)/2, dth = (dR - dL)/b). Not wrapped."""
    if integration != "arc":
        return step(pose, d_left, d_right, track)
    pose = np.asarray(pose, dtype=float)
    ds = 0.5 * (np.asarray(d_right) + np.asarray(d_left))
    dth = (np.asarray(d_right) - np.asarray(d_left)) / track
    chord = ds * np.sinc(dth / (2.0 * np.pi))          # np.sinc(x) = sin(pi x) / (pi x)
    h = pose[..., 2] + 0.5 * dth
    out = np.empty(np.broadcast_shapes(pose.shape, np.shape(ds) + (3,)))
    out[..., 0] = pose[..., 0] + chord * np.cos(h)
    out[..., 1] = pose[..., 1] + chord * np.sin(h)
    out[..., 2] = pose[..., 2] + dth
    return out


def _sinc_half(dth: float) -> tuple[float, float]:
    """k = sin(u)/u and dk/d(dth) at u = dth/2 (series near 0)."""
    u = 0.5 * dth
    if abs(u) < 1e-4:
        return 1.0 - u * u / 6.0, 0.5 * (-u / 3.0)
    return math.sin(u) / u, 0.5 * (u * math.cos(u) - math.sin(u)) / (u * u)


def motion_jacobians(pose, d_left, d_right, track: float, integration: str = "euler"):
    """F = d pose'/d pose and G = d pose'/d (dL, dR) of :func:`motion`."""
    th = float(pose[2])
    ds, dth = 0.5 * (d_left + d_right), (d_right - d_left) / track
    if integration == "arc":
        k, dk = _sinc_half(dth)
        h = th + 0.5 * dth
    else:
        k, dk, h = 1.0, 0.0, th
    c, s = math.cos(h), math.sin(h)
    F = np.array([[1.0, 0.0, -ds * k * s], [0.0, 1.0, ds * k * c], [0.0, 0.0, 1.0]])
    half = 0.5 if integration == "arc" else 0.0
    G_sth = np.array([[k * c, ds * (dk * c - half * k * s)],          # d pose' / d (ds, dth)
                      [k * s, ds * (dk * s + half * k * c)],
                      [0.0, 1.0]])
    J = np.array([[0.5, 0.5], [-1.0 / track, 1.0 / track]])         # d (ds, dth) / d (dL, dR)
    return F, G_sth @ J


class Odometry:
    """Wheel displacements from tick increments, corrected by the systematic model and integrated
    by :func:`motion`.

    ``scales``: a :class:`Systematic`, or (left radius, right radius, track) scales — Borenstein's
    corrections c_L, c_R, E_b applied to the nominal values ((1, 1, 1): the nominal chair)."""

    def __init__(self, pose, wheel_radius: float, track: float, ticks_per_rev: int,
                 scales: Systematic | tuple[float, float, float] = (1.0, 1.0, 1.0)):
        self.model = scales if isinstance(scales, Systematic) else Systematic(*map(float, scales))
        self.radius = float(wheel_radius)
        self.track = float(track) * self.model.track_scale
        self.m_per_tick = 2.0 * math.pi * self.radius / ticks_per_rev
        self._m_per_tick = np.array([self.m_per_tick * self.model.left_radius_scale,
                                     self.m_per_tick * self.model.right_radius_scale])
        self.reset(pose)

    @property
    def metres_per_tick(self) -> np.ndarray:
        """[left, right] m per encoder tick with the radius corrections."""
        return self._m_per_tick.copy()

    def reset(self, pose: ArrayLike, ticks: ArrayLike | None = None) -> None:
        self.pose = np.array(pose, dtype=float)
        self._ticks = None if ticks is None else np.asarray(ticks, dtype=np.int64).copy()
        self._time: float | None = None

    @property
    def started(self) -> bool:
        return self._time is not None

    def observe(self, timestep, start) -> tuple[float, float, float]:
        """Dead reckoning over one dm_env time step: the corrected (d_left, d_right) and dt. A
        FIRST step (or the first call) restarts at ``start`` with the current ticks as the zero."""
        obs = timestep.observation
        t = float(obs["time"])
        if timestep.first() or self._time is None:
            self.reset(start, obs["encoders"])
            self._time = t
        dt = max(t - self._time, 1e-9)
        self._time = t
        d_left, d_right = self.model.correct(*self.increments(obs["encoders"]), dt, self.track)
        self.update(d_left, d_right)
        return d_left, d_right, dt

    def increments(self, ticks) -> tuple[float, float]:
        """Left and right wheel displacements (m) since the previous call (radius corrections only)."""
        ticks = np.asarray(ticks, dtype=np.int64)
        if self._ticks is None:
            self._ticks = ticks.copy()
        d = (ticks - self._ticks) * self._m_per_tick
        self._ticks = ticks.copy()
        return float(d[0]), float(d[1])

    def update(self, d_left: float, d_right: float) -> np.ndarray:
        if self.model.integration != "arc" and isinstance(d_left, float) and isinstance(d_right, float):
            # eq. (3) and wrap in plain floats: numpy's arithmetic on 0-d arrays, the same values
            x, y, th = (float(v) for v in self.pose)
            ds = 0.5 * (d_right + d_left)
            a = (th + (d_right - d_left) / self.track + math.pi) % (2.0 * math.pi) - math.pi
            self.pose = np.array([x + ds * math.cos(th), y + ds * math.sin(th),
                                  a + 2.0 * math.pi if a <= -math.pi else a])
            return self.pose
        self.pose = motion(self.pose, d_left, d_right, self.track, self.model.integration)
        self.pose[2] = wrap(self.pose[2])
        return self.pose


def scales(motion_model) -> Systematic:
    """The :class:`Systematic` model of a ``config.MotionModel`` (or None: the nominal chair)."""
    return Systematic.from_config(motion_model)


def dead_reckon(increments, pose0, track: float, integration: str = "euler") -> np.ndarray:
    """Poses (N + 1, 3) after each of ``increments`` (N, 2) from ``pose0`` (theta wrapped)."""
    out = np.empty((len(increments) + 1, 3))
    out[0] = pose0
    pose = np.array(pose0, float)
    for i, (dl, dr) in enumerate(np.asarray(increments, float)):
        pose = motion(pose, dl, dr, track, integration)
        pose[2] = wrap(pose[2])
        out[i + 1] = pose
    return out


@intrinsic
def sincos(typingctx, x):
    """(cos x, sin x) by one call of libm's ``sincos``: the values of its ``cos`` and ``sin`` (glibc
    computes all three by the same reduction and polynomials; tests/test_motion_fused.py checks ==
    on 10^7 headings), in about 60 % of their two calls' time."""
    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [dbl, dbl.as_pointer(),
                                                                                            dbl.as_pointer()]),
                                            "sincos")
        s, c = cgutils.alloca_once(builder, dbl), cgutils.alloca_once(builder, dbl)
        builder.call(fn, [args[0], s, c])
        return context.make_tuple(builder, signature.return_type, [builder.load(c), builder.load(s)])
    return types.UniTuple(types.float64, 2)(types.float64), codegen


@numba.njit(cache=True)
def heading_trig(poses, cs):
    """``cs`` (2, N) := the cosines and sines of the headings of ``poses`` (N, 3) (:func:`sincos`)."""
    for i in range(poses.shape[0]):
        cs[0, i], cs[1, i] = sincos(poses[i, 2])


@numba.njit(cache=True)
def _move_wheels(particles, cs, d, std, z, track, out):
    """Eq. (3) for each particle with its own wheel displacements d + z * std; ``cs`` holds the
    cosines and sines of the particles' headings (:func:`heading_trig`) on entry, of the moved
    particles' on exit."""
    for i in range(particles.shape[0]):
        dl = d[0] + z[i, 0] * std[0]
        dr = d[1] + z[i, 1] * std[1]
        ds = 0.5 * (dr + dl)
        th = particles[i, 2]
        out[i, 0] = particles[i, 0] + ds * cs[0, i]
        out[i, 1] = particles[i, 1] + ds * cs[1, i]
        out[i, 2] = wrap_one(th + (dr - dl) / track)
        cs[0, i] = math.cos(out[i, 2])
        cs[1, i] = math.sin(out[i, 2])


@numba.njit(cache=True)
def _move_wheels_drawn(particles, cs, d_left, d_right, std_left, std_right, track, src, out):
    """:func:`_move_wheels` drawing its normals itself, left then right a particle (the order of
    ``standard_normal((N, 2))``'s rows) from the bit generator at ``src`` (:mod:`wcnav.agent.draws`),
    the moved headings' cosines and sines by :func:`sincos`: the same particles and draws, bit for bit,
    in one pass (tests/test_motion_fused.py)."""
    for i in range(particles.shape[0]):
        dl = d_left + standard_normal(src) * std_left
        dr = d_right + standard_normal(src) * std_right
        ds = 0.5 * (dr + dl)
        th = particles[i, 2]
        out[i, 0] = particles[i, 0] + ds * cs[0, i]
        out[i, 1] = particles[i, 1] + ds * cs[1, i]
        out[i, 2] = wrap_one(th + (dr - dl) / track)
        cs[0, i], cs[1, i] = sincos(out[i, 2])


@numba.njit(cache=True)
def _move_wheels_general(particles, d, std, z, track, gain, arc, out):
    """:func:`motion` for each particle with wheel displacements d + z[:, :2] * std[:2], the
    difference noise z[:, 2] * std[2] split between the wheels (std[2] = 0: no third column used)
    and the particle's own track factor: its turn is multiplied by ``gain[i]`` (empty: 1)."""
    for i in range(particles.shape[0]):
        dl = d[0] + z[i, 0] * std[0]
        dr = d[1] + z[i, 1] * std[1]
        if std[2] > 0.0:
            dl -= 0.5 * z[i, 2] * std[2]
            dr += 0.5 * z[i, 2] * std[2]
        ds = 0.5 * (dr + dl)
        dth = (dr - dl) / track
        if gain.shape[0] > 0:
            dth *= gain[i]
        th = particles[i, 2]
        h, k = th, 1.0
        if arc:
            h = th + 0.5 * dth
            u = 0.5 * dth
            k = 1.0 - u * u / 6.0 if abs(u) < 1e-4 else math.sin(u) / u
        out[i, 0] = particles[i, 0] + ds * k * math.cos(h)
        out[i, 1] = particles[i, 1] + ds * k * math.sin(h)
        out[i, 2] = wrap_one(th + dth)


_NO_GAIN = np.empty(0)

# The per-wheel model's common case (no rotation terms, no track factors, eq. 3) in one compiled pass
# that draws its own normals (issue 27, round 10: :func:`_move_wheels_drawn`); False: the reference,
# numpy's draws into an array, then :func:`_move_wheels`. The same particles and generator state.
FUSED = True


class WheelNoise:
    """Per-wheel displacement noise: var(ds_i) = a |ds_i| + b ds_i^2 + floor^2, independent per
    wheel, plus rotation terms on the wheels' difference D = ds_R - ds_L:
    var(D)_extra = c |D| + d D^2 (split +-1/2 between the wheels: heading noise only), plus a
    track factor constant over a run, 1 + e with e ~ N(0, track_std^2), multiplying every turn.

    a: a random walk in distance rolled (Chong & Kleeman, ICRA 1997; Borenstein's non-systematic
    errors); b: slip growing with speed; c, d: scrub, growing with the rotation; track_std: the
    floor's and load's share of the effective track, which does not average out within a run."""

    n_params = 6          # (a, b, floor^2, c, d, track_std^2): the covariance is linear in them

    def __init__(self, a: float, b: float, floor_std: float, rotation=(0.0, 0.0), track_std: float = 0.0):
        self.a, self.b, self.floor = float(a), float(b), float(floor_std)
        self.c, self.d = (float(v) for v in rotation)
        self.track_std = float(track_std)
        self._src_of: np.random.Generator | None = None
        self._src = np.empty(0, np.intp)

    def _source(self, rng: np.random.Generator) -> np.ndarray:
        """``rng``'s bit generator addresses (:func:`wcnav.agent.draws.bit_source`), kept with ``rng``."""
        self._src, self._src_of = bit_source(rng), rng
        return self._src

    def __getstate__(self) -> dict:
        """A copy (pickle, deepcopy) forgets the addresses: they are this process's and this generator's."""
        state = self.__dict__.copy()
        state["_src_of"], state["_src"] = None, np.empty(0, np.intp)
        return state

    @property
    def params(self) -> np.ndarray:
        return np.array([self.a, self.b, self.floor ** 2, self.c, self.d, self.track_std ** 2])

    def draw_gains(self, n: int, rng) -> np.ndarray:
        """Each particle's own track factor 1 + e (none without ``track_std``: no draw)."""
        return 1.0 + self.track_std * rng.standard_normal(n) if self.track_std > 0.0 else _NO_GAIN

    def move(self, particles, d_left, d_right, track, rng, integration: str = "euler", gains=_NO_GAIN,
             trig=None) -> np.ndarray:
        """Eq. (17): each particle moves by its own wheel displacements, ds_i plus a normal draw
        with the variance above (:func:`motion`, compiled), its turn times its ``gains`` factor.
        Without rotation terms, gains and with eq. (3) the draws and arithmetic are the original
        ones, bit for bit. ``trig`` (2, N): the cosines and sines of the particles' headings
        (:func:`heading_trig`), if at hand; overwritten with those of the moved particles'."""
        dl, dr = float(d_left), float(d_right)
        f2 = self.floor ** 2
        out = np.empty_like(particles)
        D = dr - dl
        sd = math.sqrt(self.c * abs(D) + self.d * D * D)
        simple = sd == 0.0 and integration != "arc" and len(gains) == 0
        if simple and trig is None:
            trig = np.empty((2, len(particles)))
            heading_trig(particles, trig)
        if simple and FUSED:
            # var(ds_i) in floats: the arithmetic of the arrays' below (a |d| + b d d + floor^2), without their cost
            std_l = math.sqrt(self.a * abs(dl) + self.b * dl * dl + f2)
            std_r = math.sqrt(self.a * abs(dr) + self.b * dr * dr + f2)
            src = self._src if self._src_of is rng else self._source(rng)
            _move_wheels_drawn(particles, trig, dl, dr, std_l, std_r, track, src, out)
            return out
        d = np.array([dl, dr])
        std = np.sqrt(self.a * np.abs(d) + self.b * d * d + f2)
        if simple:
            _move_wheels(particles, trig, d, std, rng.standard_normal((len(particles), 2)), track, out)
            return out
        z = rng.standard_normal((len(particles), 3 if sd > 0.0 else 2))
        _move_wheels_general(particles, d, np.array([std[0], std[1], sd]), z, track, np.asarray(gains, float),
                             integration == "arc", out)
        if trig is not None:
            heading_trig(out, trig)
        return out

    @staticmethod
    def basis(d_left: float, d_right: float) -> np.ndarray:
        """Q (in (dl, dr)) per unit parameter: shape (6, 2, 2) for (a, b, floor^2, c, d,
        track_std^2); the track factor is not a per-step noise (zero here; see
        :func:`covariance_basis`)."""
        d = np.array([d_left, d_right])
        D = d[1] - d[0]
        anti = 0.25 * np.array([[1.0, -1.0], [-1.0, 1.0]])
        return np.stack([np.diag(np.abs(d)), np.diag(d * d), np.eye(2), abs(D) * anti, D * D * anti,
                         np.zeros((2, 2))])

    def covariance(self, d_left: float, d_right: float, track: float = 0.0) -> np.ndarray:
        """Q (2 x 2, in (dl, dr)) of this step."""
        return np.einsum("k,kij->ij", self.params, self.basis(d_left, d_right))

    @staticmethod
    def jacobians(pose, d_left, d_right, track, integration: str = "euler"):
        """F = d pose'/d pose and G = d pose'/d (dl, dr) (:func:`motion_jacobians`)."""
        return motion_jacobians(pose, d_left, d_right, track, integration)


def decompose(d_left: float, d_right: float, track: float, integration: str = "euler") -> tuple[float, float, float]:
    """rot1, trans, rot2 of one step (Thrun's decomposition). Eq. (3) translates along the
    heading, then turns: rot1 = 0, trans = |ds|, rot2 = dth. The exact arc is rot1 = rot2 = dth/2
    and trans = |ds| sinc(dth/2), the chord. Driving backwards adds pi to rot1 (and takes it
    from rot2)."""
    ds = 0.5 * (d_left + d_right)
    dth = (d_right - d_left) / track
    if integration == "arc":
        k, _ = _sinc_half(dth)
        rot1, trans = 0.5 * dth, abs(ds) * k
    else:
        rot1, trans = 0.0, abs(ds)
    if ds < 0.0:
        rot1 += math.pi
    return rot1, trans, dth - rot1


class ThrunNoise:
    """Thrun, Burgard & Fox, Table 5.6: noise on (rot1, trans, rot2); the alphas scale VARIANCES.

    For a reversing step rot1 = pi; like AMCL the rotation noise uses the smaller of |rot| and
    |pi - |rot|| so that driving backwards is not a half turn. ``floor_std`` = (m, rad) adds a
    constant variance to trans and to each rotation (particle diversity when stopped).
    ``track_std``: a per-particle track factor 1 + e multiplying every turn, as in
    :class:`WheelNoise`."""

    n_params = 7          # (a1, a2, a3, a4, floor_trans^2, floor_rot^2, track_std^2)

    def __init__(self, alpha, floor_std=(0.0, 0.0), track_std: float = 0.0):
        self.alpha = np.asarray(alpha, dtype=float)
        self.floor = np.asarray(floor_std, dtype=float)
        self.track_std = float(track_std)

    @property
    def params(self) -> np.ndarray:
        return np.concatenate([self.alpha, self.floor ** 2, [self.track_std ** 2]])

    def draw_gains(self, n: int, rng) -> np.ndarray:
        """Each particle's own track factor 1 + e (none without ``track_std``: no draw)."""
        return 1.0 + self.track_std * rng.standard_normal(n) if self.track_std > 0.0 else _NO_GAIN

    @staticmethod
    def _rot_size(rot):
        r = np.abs(wrap(rot))
        return np.minimum(r, np.pi - r)

    @classmethod
    def basis(cls, d_left: float, d_right: float, track: float, integration: str = "euler") -> np.ndarray:
        """Diagonal Q in (rot1, trans, rot2) per unit parameter: shape (7, 3, 3) (the track
        factor is not a per-step noise: zero here, see :func:`covariance_basis`)."""
        rot1, trans, rot2 = decompose(d_left, d_right, track, integration)
        r1, r2 = float(cls._rot_size(rot1)), float(cls._rot_size(rot2))
        t2 = trans * trans
        B = np.zeros((7, 3, 3))
        B[0] = np.diag([r1 * r1, 0.0, r2 * r2])          # a1: rotation from rotation
        B[1] = np.diag([t2, 0.0, t2])                    # a2: rotation from translation
        B[2] = np.diag([0.0, t2, 0.0])                   # a3: translation from translation
        B[3] = np.diag([0.0, r1 * r1 + r2 * r2, 0.0])    # a4: translation from rotation
        B[4] = np.diag([0.0, 1.0, 0.0])
        B[5] = np.diag([1.0, 0.0, 1.0])
        return B

    def covariance(self, d_left, d_right, track, integration: str = "euler") -> np.ndarray:
        """Q (3 x 3, in (rot1, trans, rot2)) of this step."""
        return np.einsum("k,kij->ij", self.params, self.basis(d_left, d_right, track, integration))

    def variances(self, d_left, d_right, track, integration: str = "euler") -> np.ndarray:
        return self.covariance(d_left, d_right, track, integration).diagonal()

    def move(self, particles, d_left, d_right, track, rng, integration: str = "euler", gains=_NO_GAIN,
             trig=None) -> np.ndarray:
        """Table 5.6: x' = x + trans^ cos(th + rot1^), th' = th + rot1^ + rot2^; with ``gains``,
        each particle's step is decomposed with its own turn gain * dth. ``trig``: as
        :meth:`WheelNoise.move` (overwritten with the moved particles' cosines and sines)."""
        rot1, trans, rot2 = decompose(d_left, d_right, track, integration)
        std = np.sqrt(self.variances(d_left, d_right, track, integration))    # variances -> std (navigation#20)
        e = rng.standard_normal((len(particles), 3)) * std[None, :]
        if len(gains):
            ds, dth = 0.5 * (d_left + d_right), (d_right - d_left) / track * np.asarray(gains)
            if integration == "arc":
                rot1, trans = 0.5 * dth, abs(ds) * np.sinc(dth / (2.0 * np.pi))
            else:
                rot1 = np.zeros_like(dth)
            rot1 = rot1 + (math.pi if ds < 0.0 else 0.0)
            rot2 = dth - rot1
        r1, t, r2 = rot1 - e[:, 0], trans - e[:, 1], rot2 - e[:, 2]
        out = np.empty_like(particles)
        h = particles[:, 2] + r1
        out[:, 0] = particles[:, 0] + t * np.cos(h)
        out[:, 1] = particles[:, 1] + t * np.sin(h)
        out[:, 2] = wrap(h + r2)
        if trig is not None:
            heading_trig(out, trig)
        return out

    @staticmethod
    def jacobians(pose, d_left, d_right, track, integration: str = "euler"):
        """F = d pose'/d pose and G = d pose'/d (rot1, trans, rot2)."""
        rot1, trans, _ = decompose(d_left, d_right, track, integration)
        h = pose[2] + rot1
        c, s = math.cos(h), math.sin(h)
        F = np.array([[1.0, 0.0, -trans * s], [0.0, 1.0, trans * c], [0.0, 0.0, 1.0]])
        G = np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])
        return F, G


def noise_model(localization: config.Localization) -> WheelNoise | ThrunNoise:
    """The noise model selected by a ``config.Localization`` (``motion_model.kind``)."""
    mm = localization.motion_model
    if mm.kind == "thrun":
        return ThrunNoise(mm.alpha, mm.floor_std, mm.track_std)
    return WheelNoise(localization.motion_noise[0], localization.motion_noise[1], localization.motion_floor_std,
                      mm.rotation_noise, mm.track_std)


def covariance_basis(model, increments, pose0, track, checkpoints=None, integration: str = "euler") -> np.ndarray:
    """First-order covariance of the pose after each increment, per unit noise parameter.

    ``increments`` (N, 2): wheel displacements (dl, dr) per step as the odometry measured them;
    returns B of shape (len(checkpoints) or N, n_params, 3, 3) such that the predicted
    covariance after step k is sum_j params_j B[k, j] (P_0 = 0). The propagation
    P' = F P F^T + G Q G^T is linear in Q, and Q is linear in the parameters.

    The track factor e (constant over the run) is a fourth state with
    var(e) = track_std^2 at the start: (pose, e)' = (motion, e) with d pose'/d e = the step's
    sensitivity to its turn dth times dth; the covariance stays linear in track_std^2."""
    inc = np.asarray(increments, dtype=float)
    n = len(inc)
    want = np.arange(n) if checkpoints is None else np.asarray(checkpoints, dtype=int)
    is_thrun = isinstance(model, ThrunNoise) or model is ThrunNoise
    k = ThrunNoise.n_params if is_thrun else WheelNoise.n_params
    P = np.zeros((k, 4, 4))
    P[k - 1, 3, 3] = 1.0                      # the track factor's unit variance, from the start
    pose = np.array(pose0, dtype=float)
    out = np.zeros((len(want), k, 3, 3))
    wi = {int(w): i for i, w in enumerate(want)}
    F4, G4 = np.eye(4), np.zeros((4, 3))
    for i, (dl, dr) in enumerate(inc):
        F, G = motion_jacobians(pose, dl, dr, track, integration)
        F4[:3, 3] = 0.5 * (dr - dl) * (G[:, 1] - G[:, 0])           # d pose' / d e: the turn times (1 + e)
        if is_thrun:
            F, G = ThrunNoise.jacobians(pose, dl, dr, track, integration)
            Q = ThrunNoise.basis(dl, dr, track, integration)
        else:
            Q = WheelNoise.basis(dl, dr)
        F4[:3, :3] = F
        G4[:3, :G.shape[1]] = G
        Gq = G4[:, :G.shape[1]]
        P = F4[None] @ P @ F4.T[None] + Gq[None] @ Q @ Gq.T[None]
        pose = motion(pose, dl, dr, track, integration)
        if i in wi:
            out[wi[i]] = P[:, :3, :3]
    return out


def propagate_covariance(model, increments, pose0, track, integration: str = "euler") -> np.ndarray:
    """Predicted 3x3 covariance of the pose error at the end of ``increments`` (first order)."""
    B = covariance_basis(model, increments, pose0, track, checkpoints=[len(increments) - 1],
                         integration=integration)[0]
    return np.einsum("k,kij->ij", model.params, B)
