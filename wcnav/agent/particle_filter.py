"""Particle filter localization (paper sec. 4, eqs. 15-23).

Particles x^i = (x, y, theta) start around the believed pose (eq. 16), move by the encoder
displacements plus sampled wheel noise through eq. (17), and are weighted by the sonar readings
against ranges cast in the known map (eqs. 18-19): p(y^j | x^i) = exp(-e^2 / 2 sigma^2). The
sensors are combined by the paper's sum (eq. 20) or by the product of standard Bayes; or, for real
sonars, each reading's likelihood is Thrun's beam mixture (Probabilistic Robotics, Table 6.1:
hit, short, max, rand), combined by product, optionally without the readings that are most
probably short (an obstacle the map does not know: ``beam.short_gate``), unless the gate would leave
out most of the recent readings (``beam.skip_error_threshold``: then it is judged wrong and every
reading is used, as ROS AMCL's beam skipping does). With ``free_space`` set, the
map prior p(x | m) weighs each update too: a particle whose footprint overlaps the known map is
impossible (weight 0; Probabilistic Robotics, sec. 5.6). Only readings taken
since the last update are used (``range_age``: a sensor that did not fire leaves the weights
alone). Weights are normalized (eq. 21) and resampled by residual resampling (eqs. 22-23) when N_eff = 1/sum w^2 falls
below N_th. Weights are kept as logarithms so that products do not underflow.
"""
from __future__ import annotations

import copy
import math
from collections import deque

import numba
import numpy as np

from wcnav import geometry
from wcnav.agent.erfc import erfc
from wcnav.agent.kinematics import wrap, wrap_one
from wcnav.agent.odometry import heading_trig, noise_model


def residual_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Eqs. (22)-(23): floor(N w^i) copies of each particle, then N - sum floor(N w^i) multinomial
    draws with probabilities (N w^i - floor(N w^i)) / N_bar.

    The deterministic copies are those of ``filterpy.monte_carlo.residual_resample`` (checked in
    the tests); the draws come from ``rng`` so that runs are reproducible, and the residual is
    N w - floor(N w) as eq. (23) says (filterpy 2.0.0 subtracts the counts from w itself)."""
    w = np.asarray(weights, dtype=float)
    n = len(w)
    copies = np.floor(n * w).astype(np.int64)
    idx = np.repeat(np.arange(n), copies)
    rest = n - len(idx)
    if rest > 0:
        residual = n * w - copies
        cdf = np.cumsum(residual)
        cdf /= cdf[-1]
        cdf[-1] = 1.0
        idx = np.concatenate([idx, np.searchsorted(cdf, rng.random(rest))])
    return idx


@numba.njit(cache=True)
def _weigh(ranges, pred, sigma, product, log_w, w):
    """Eqs. (18)-(20) added to the log-weights, which are then shifted to a maximum of 0;
    ``w = exp(log_w)``; returns the shift. Sensors are summed in order (as numpy does for rows of < 8)."""
    mx = -np.inf
    for i in range(pred.shape[0]):
        acc = 0.0
        for j in range(pred.shape[1]):
            e = (ranges[j] - pred[i, j]) / sigma                       # eq. (18)
            log_p = -0.5 * e * e                                       # eq. (19)
            term = log_p if product else math.exp(log_p)
            acc = term if j == 0 else acc + term
        log_w[i] += acc if product else math.log(acc + 1e-300)        # eq. (20) or Bayes
        mx = max(mx, log_w[i])
    for i in range(pred.shape[0]):
        log_w[i] -= mx
        w[i] = math.exp(log_w[i])
    return mx


@numba.njit(cache=True, inline="always")
def _hit_mass(zs, sigma, max_range):
    """1 / eta of p_hit on [0, z_max] (Table 6.1), (erf((z_max - z*) / (sigma sqrt 2)) + erf(z* / (sigma sqrt 2))) / 2,
    as 1 - (erfc(.) + erfc(.)) / 2 by :func:`wcnav.agent.erfc.erfc` (no libm call; 1.0 exactly where both
    arguments are 6 or more). Within about an ulp of libm's erf difference it replaced (issue 27, round 9:
    results change in the last bits; tests/test_erfc.py)."""
    r = sigma * math.sqrt(2.0)
    return 1.0 - 0.5 * (erfc((max_range - zs) / r) + erfc(zs / r))


@numba.njit(cache=True, inline="always")
def _beam_parts(z, zs, z_hit, z_short, z_max, z_rand, sigma, lam, max_range):
    """Table 6.1: p(z | z*) = z_hit p_hit + z_short p_short + z_max p_max + z_rand p_rand, with p_max a
    unit mass at z_max and the others densities on [0, z_max): a max-range reading has the same
    likelihood z_max at every pose (it carries no information; cf. ROS AMCL, which also adds p_hit
    there). Returns (p, z_short p_short): the mixture and its short term."""
    at_max = z >= max_range
    p = z_max if at_max else z_rand / max_range
    short = 0.0
    if not at_max:
        e = (z - zs) / sigma
        mass = _hit_mass(zs, sigma, max_range)                              # eta of p_hit on [0, z_max]
        if mass > 0.0:
            p += z_hit * math.exp(-0.5 * e * e) / (sigma * math.sqrt(2.0 * math.pi) * mass)
        if z_short != 0.0 and z <= zs and zs > 0.0:       # without a short component its term is 0
            short = z_short * lam * math.exp(-lam * z) / (1.0 - math.exp(-lam * zs))   # eta: 1 on [0, z*]
            p += short
    return p, short


@numba.njit(cache=True, inline="always")
def _beam_p(z, zs, z_hit, z_short, z_max, z_rand, sigma, lam, max_range):
    """Table 6.1's mixture p(z | z*) (:func:`_beam_parts`)."""
    return _beam_parts(z, zs, z_hit, z_short, z_max, z_rand, sigma, lam, max_range)[0]


@numba.njit(cache=True)
def _beam_terms(ranges, pred, w, z_hit, z_short, z_max, z_rand, sigma, lam, max_range):
    """P_short (k,): the belief's probability that reading j is short,
    sum_i w^i z_short p_short(z_j | z*_ij) / p(z_j | z*_ij) (Table 6.1's terms)."""
    n, k = pred.shape
    p_short = np.zeros(k)
    for i in range(n):
        for j in range(k):
            p, short = _beam_parts(ranges[j], pred[i, j], z_hit, z_short, z_max, z_rand, sigma, lam, max_range)
            if p > 0.0:
                p_short[j] += w[i] * short / p
    return p_short


def gate_on(beam) -> bool:
    """Whether the short-reading gate can leave a reading out: P_short <= 1, and 0 without a short
    component, so ``short_gate`` = 1 or ``z_short`` = 0 keeps every reading (and costs nothing)."""
    return beam.short_gate < 1.0 and beam.z_short > 0.0


@numba.njit(cache=True)
def _shift_to_max(log_w, w, mx):
    """The log-weights shifted by their maximum ``mx`` (to 0), ``w = exp(log_w)``; returns ``mx``."""
    for i in range(log_w.shape[0]):
        log_w[i] -= mx
        w[i] = math.exp(log_w[i])
    return mx


@numba.njit(cache=True)
def _weigh_beam(ranges, pred, z_hit, z_short, z_max, z_rand, sigma, lam, max_range, gated, log_w, w):
    """Table 6.1 per reading, product over the sensors, without the readings ``gated`` leaves out
    (the short-reading gate's: :meth:`ParticleFilter.update`), added to the log-weights (shifted to
    a maximum of 0); on exit ``w = exp(log_w)``; returns the shift."""
    n, k = pred.shape
    mx = -np.inf
    for i in range(n):
        acc = 0.0
        for j in range(k):
            if not gated[j]:
                acc += math.log(_beam_p(ranges[j], pred[i, j], z_hit, z_short, z_max, z_rand, sigma, lam,
                                        max_range) + 1e-300)
        log_w[i] += acc
        mx = max(mx, log_w[i])
    return _shift_to_max(log_w, w, mx)


@numba.njit(cache=True)
def _weigh_beam_blur(ranges, narrow, wide, z_hit, z_short, z_max, z_rand, sigma, lam, max_range, gated, log_w, w):
    """:func:`_weigh_beam` with each reading's likelihood the mean of Table 6.1 at the expected
    ranges of the narrowed and the widened cone, (p(z | z*_narrow) + p(z | z*_wide)) / 2: the
    cone's half-angle uncertain by +-edge_blur, integrated by a two-point rule
    (:meth:`ParticleFilter.update`)."""
    n, k = narrow.shape
    mx = -np.inf
    for i in range(n):
        acc = 0.0
        for j in range(k):
            if not gated[j]:
                p = _beam_p(ranges[j], narrow[i, j], z_hit, z_short, z_max, z_rand, sigma, lam, max_range)
                if wide[i, j] != narrow[i, j]:
                    p = 0.5 * (p + _beam_p(ranges[j], wide[i, j], z_hit, z_short, z_max, z_rand, sigma, lam,
                                           max_range))
                acc += math.log(p + 1e-300)
        log_w[i] += acc
        mx = max(mx, log_w[i])
    return _shift_to_max(log_w, w, mx)


def blurred_cones(sonar, blur: float):
    """The sonar's cone narrowed and widened by ``blur`` (rad): the two cones of the soft edge
    (``beam.edge_blur``), or None when it is off (0) or the sonar is not the ultrasonic echo model
    (an ideal cone's edge is sharp)."""
    if blur <= 0.0 or getattr(sonar, "echo", None) is None:
        return None
    narrow, wide = copy.copy(sonar), copy.copy(sonar)
    narrow.half_angle = max(sonar.half_angle - blur, 1e-6)
    wide.half_angle = min(sonar.half_angle + blur, 0.5 * math.pi - 1e-6)
    return narrow, wide


def short_probability(z: np.ndarray, z_star: np.ndarray, weights: np.ndarray, beam, max_range: float) -> np.ndarray:
    """The gate's P_short of each reading (:func:`_beam_terms`, the filter's kernel): ``z`` (k,),
    ``z_star`` (P, k) the expected ranges of P particles of normalized ``weights`` (P,)."""
    z = np.asarray(z, float)
    z_star = np.ascontiguousarray(np.asarray(z_star, float).reshape(-1, len(z)))
    return _beam_terms(z, z_star, np.asarray(weights, float), beam.z_hit, beam.z_short, beam.z_max, beam.z_rand,
                       beam.sigma_hit, beam.lambda_short, max_range)


def beam_density(z: np.ndarray, z_star: np.ndarray, beam, max_range: float) -> np.ndarray:
    """Table 6.1 for arrays of readings ``z`` and expected ranges ``z_star`` (the filter's kernel)."""
    z, z_star = np.broadcast_arrays(np.asarray(z, float), np.asarray(z_star, float))
    out = np.empty(z.shape)
    for idx in np.ndindex(z.shape):
        out[idx] = _beam_p(z[idx], z_star[idx], beam.z_hit, beam.z_short, beam.z_max, beam.z_rand,
                           beam.sigma_hit, beam.lambda_short, max_range)
    return out


@numba.njit(cache=True)
def _normalize(log_w, log_sum, w) -> int:
    """Eq. (21) in logs: log_w -= log(sum w); w = exp(log_w). Returns the (first) largest weight."""
    best = 0
    for i in range(log_w.shape[0]):
        log_w[i] -= log_sum
        w[i] = math.exp(log_w[i])
        if w[i] > w[best]:
            best = i
    return best


# The update's fused path (issue 27, round 7): the beam likelihood with one log a particle, the
# normalization (eq. 21), N_eff and the normalized weights in one compiled call, and the mean estimate
# with its covariance in one pass (:func:`_moments`). False: the reference calls (a sum of logs, numpy's
# sums, BLAS dots), which these differ from in the last bits only (tests/test_pf_fused.py).
FUSED = True
FOLD = 1e-150     # a likelihood product leaving [FOLD, 1 / FOLD] is folded into the sum of logs


@numba.njit(cache=True)
def _normalized(log_w, w, mx):
    """The log-weights shifted by ``mx`` (to 0), then eq. (21) in logs, log_w -= log(sum w), w = exp(log_w);
    returns (log sum w before eq. 21, the first largest weight, N_eff = 1 / sum w^2, w / sum w)."""
    n = log_w.shape[0]
    s = 0.0
    for i in range(n):
        log_w[i] -= mx
        s += math.exp(log_w[i])
    log_sum = math.log(s)
    best = 0
    s1 = s2 = 0.0
    for i in range(n):
        log_w[i] -= log_sum
        w[i] = math.exp(log_w[i])
        s1 += w[i]
        s2 += w[i] * w[i]
        if w[i] > w[best]:
            best = i
    wn = np.empty(n)
    for i in range(n):
        wn[i] = w[i] / s1
    return log_sum, best, 1.0 / s2, wn


@numba.njit(cache=True)
def _update_beam(ranges, pred, z_hit, z_short, z_max, z_rand, sigma, lam, max_range, gated, log_w, w):
    """:func:`_weigh_beam` with one log a particle — the product of its readings' likelihoods, folded into
    the sum of logs whenever it would leave [FOLD, 1 / FOLD] (no underflow for any number of sensors) —
    then :func:`_normalized`; returns (shift, log sum w, best, N_eff, w / sum w)."""
    n, k = pred.shape
    mx = -np.inf
    for i in range(n):
        acc = 0.0
        prod = 1.0
        for j in range(k):
            if not gated[j]:
                p = _beam_p(ranges[j], pred[i, j], z_hit, z_short, z_max, z_rand, sigma, lam, max_range) + 1e-300
                if p < FOLD or p > 1.0 / FOLD:
                    acc += math.log(p)
                else:
                    prod *= p
                    if prod < FOLD or prod > 1.0 / FOLD:
                        acc += math.log(prod)
                        prod = 1.0
        log_w[i] += acc + math.log(prod)
        mx = max(mx, log_w[i])
    log_sum, best, n_eff, wn = _normalized(log_w, w, mx)
    return mx, log_sum, best, n_eff, wn


# the fused update and the position of its (particles, sensors) cast: a column slice of the cast's
# buffer (numba layout 'A') while some sensor has no reading, the whole buffer ('C') when all have
# (the suite's warm server loads both, wcnav.execution.warm)
CAST_ARGUMENT = (_update_beam, 1)


@numba.njit(cache=True)
def _moments(p, w, cs):
    """The weighted mean (x, y, circular theta) and :meth:`ParticleFilter.covariance` in one call: one
    pass for the means, one for the sums about them (the estimate's means are the covariance's)."""
    mx = my = ms = mc = 0.0
    for i in range(p.shape[0]):
        mx += w[i] * p[i, 0]
        my += w[i] * p[i, 1]
        ms += w[i] * cs[1, i]
        mc += w[i] * cs[0, i]
    th = math.atan2(ms, mc)
    out = np.zeros((3, 3))
    for i in range(p.shape[0]):
        e0, e1, e2 = p[i, 0] - mx, p[i, 1] - my, wrap_one(p[i, 2] - th)
        out[0, 0] += w[i] * e0 * e0
        out[0, 1] += w[i] * e0 * e1
        out[0, 2] += w[i] * e0 * e2
        out[1, 1] += w[i] * e1 * e1
        out[1, 2] += w[i] * e1 * e2
        out[2, 2] += w[i] * e2 * e2
    out[1, 0], out[2, 0], out[2, 1] = out[0, 1], out[0, 2], out[1, 2]
    est = np.empty(3)
    est[0], est[1], est[2] = mx, my, th
    return est, out


@numba.njit(cache=True)
def _covariance(p, w, cs):
    """:meth:`ParticleFilter.covariance` alone (:func:`_moments`' second result); ``cs`` the cosines
    and sines of the headings (:func:`~wcnav.agent.odometry.heading_trig`)."""
    return _moments(p, w, cs)[1]


def free_space_polygon(footprint, margin: float) -> np.ndarray:
    """The footprint rectangle (x_min, x_max, y_min, y_max) shrunk by ``margin`` on every side, as
    the CCW polygon the map prior of :meth:`ParticleFilter.update` tests."""
    x0, x1, y0, y1 = (float(v) for v in footprint)
    if x1 - x0 <= 2.0 * margin or y1 - y0 <= 2.0 * margin:
        raise ValueError(f"agent.localization.free_space: {margin:g} m would shrink the footprint "
                         f"{x1 - x0:g} m x {y1 - y0:g} m to nothing")
    return geometry.footprint_polygon((x0 + margin, x1 - margin, y0 + margin, y1 - margin))


class ParticleFilter:
    def __init__(self, cfg, pose0, track: float, sonar, known_map, rng: np.random.Generator, footprint=None):
        """``footprint`` (the chair's, x_min, x_max, y_min, y_max in its frame): needed by the map
        prior (``cfg.free_space``), else unused."""
        self.cfg = cfg
        self.n = cfg.particles
        self.track = float(track) * cfg.motion_model.track_scale     # Borenstein's E_b correction
        self.sonar = sonar
        self.map = known_map
        self.rng = rng
        self.noise = noise_model(cfg)            # cfg.motion_model.kind: per-wheel or Thrun's
        self._pred = np.empty((self.n, sonar.n))
        self._rays = np.empty((self.n, len(sonar.ray_x)))
        self._w = np.empty(self.n)
        self._trig = np.empty((2, self.n))       # cos, sin of the particles' headings (_heading_trig)
        self._trig_of: np.ndarray | None = None
        free = getattr(cfg, "free_space", None)
        if free is not None and footprint is None:
            raise ValueError("agent.localization.free_space: the particle filter needs the chair's footprint")
        self._free_poly = None if free is None else free_space_polygon(footprint, free)
        self._blur = blurred_cones(sonar, cfg.beam.edge_blur) if cfg.likelihood == "beam" else None
        self._wide = None if self._blur is None else np.empty((self.n, sonar.n))
        self.reset(pose0)

    def reset(self, pose0):
        std = np.asarray(self.cfg.init_std, dtype=float)
        self.particles = np.asarray(pose0, float)[None, :] + self.rng.standard_normal((self.n, 3)) * std
        self.particles[:, 2] = wrap(self.particles[:, 2])
        self._trig_of = None
        self.gains = self.noise.draw_gains(self.n, self.rng)     # each particle's track factor, if any
        self.log_w = np.full(self.n, -np.log(self.n))
        self.best = 0
        self.n_eff = float(self.n)
        self.resampled = False
        self.updated = False
        self.gated = 0            # readings the short-reading gate left out of the last update
        self.gate_skipped = False  # the gate's fallback used every reading at the last update
        self._gate_history: deque[bool] = deque(maxlen=self.cfg.beam.skip_window)
        self.impossible = 0       # particles the map prior ruled out at the last update
        self.injected = 0         # particles re-drawn by augmented MCL's recovery at the last update
        self.inject_rate = 0.0    # its max(0, 1 - w_fast / w_slow) at the last update
        self.w_slow = self.w_fast = 0.0   # its likelihood averages (Table 8.3; 0: not started)
        self._forget()

    def _forget(self) -> None:
        """Drop what the fused update computed for the current weights and particles."""
        self._wn: np.ndarray | None = None      # the fused update's normalized weights, for self.log_w
        self._wn_of: np.ndarray | None = None
        self._moments_of: tuple | None = None   # (particles, weights, estimate, covariance) of _moments

    def _heading_trig(self) -> np.ndarray:
        """The cosines and sines (2, N) of the particles' headings, once per set of particles: the
        motion model, the cast, the estimate and the covariance each need them (the same values
        as ``np.cos``/``np.sin``: both are libm's; tests/test_agent_kernels.py)."""
        if self._trig_of is not self.particles:
            if self._trig.shape != (2, len(self.particles)):
                self._trig = np.empty((2, len(self.particles)))
            heading_trig(self.particles, self._trig)
            self._trig_of = self.particles
        return self._trig

    @property
    def weights(self) -> np.ndarray:
        if self._wn is not None and self._wn_of is self.log_w:
            return self._wn.copy()              # the fused update's (the same up to rounding)
        w = np.exp(self.log_w - self.log_w.max())
        return w / w.sum()

    def predict(self, d_left: float, d_right: float):
        """Eq. (17) with per-particle noise from the motion model (wcnav.agent.odometry), on the
        increments the odometry corrected (its rate-dependent track), each particle's track
        factor if the model has one, integrated by eq. (3) or the exact arc
        (``motion_model.integration``)."""
        self._forget()
        trig = self._heading_trig()              # read and overwritten: the moved particles'
        self.particles = self.noise.move(self.particles, d_left, d_right, self.track, self.rng,
                                         self.cfg.motion_model.integration, self.gains, trig)
        self._trig_of = self.particles

    def update(self, ranges: np.ndarray, fresh: np.ndarray | None = None) -> bool:
        """Eqs. (18)-(21) with the readings of ``fresh`` sensors (default: all). Returns False (and
        leaves the weights) when no reading is used."""
        ranges = np.asarray(ranges, float)
        use = ranges < self.sonar.max_range if self.cfg.update_on == "detections" else np.ones(len(ranges), bool)
        if fresh is not None:
            use &= np.asarray(fresh, bool)
        self.updated = bool(use.any())
        self.resampled = False
        self.gated = 0
        self.gate_skipped = False
        self.impossible = 0
        self.injected = 0
        self.inject_rate = 0.0
        self._forget()
        if not self.updated:
            return False
        if self._free_poly is not None:
            self._map_prior()
        if self._blur is None:
            pred = self.sonar.read(self.map, self.particles, self._rays, self._pred, sensors=use,
                                   trig=self._heading_trig())
        else:                                        # the soft edge: the narrowed and the widened cone
            trig = self._heading_trig()
            pred = self._blur[0].read(self.map, self.particles, self._rays, self._pred, sensors=use, trig=trig)
            wide = self._blur[1].read(self.map, self.particles, self._rays, self._wide, sensors=use, trig=trig)
        w = self._w
        if self.cfg.likelihood == "beam":
            b = self.cfg.beam
            gated = np.zeros(pred.shape[1], bool)
            if gate_on(b):
                w[:] = self.weights                  # the prior the gate's P_short is taken over
                p_short = _beam_terms(ranges[use], pred, w, b.z_hit, b.z_short, b.z_max, b.z_rand, b.sigma_hit,
                                      b.lambda_short, self.sonar.max_range)
                if self._blur is not None:           # over both cones
                    p_short = 0.5 * (p_short + _beam_terms(ranges[use], wide, w, b.z_hit, b.z_short, b.z_max,
                                                           b.z_rand, b.sigma_hit, b.lambda_short,
                                                           self.sonar.max_range))
                gated = p_short > b.short_gate       # Fox, Burgard & Thrun's distance filter (JAIR 11, 1999)
                if b.skip_error_threshold is not None:
                    gated = self._beam_skip(gated, b.skip_error_threshold)
            fused = FUSED and self._blur is None
            if fused:                                # eqs. (18)-(21) and N_eff in one call
                shift, log_sum, self.best, self.n_eff, self._wn = _update_beam(
                    ranges[use], pred, b.z_hit, b.z_short, b.z_max, b.z_rand, b.sigma_hit, b.lambda_short,
                    self.sonar.max_range, gated, self.log_w, w)
                self._wn_of = self.log_w
            elif self._blur is None:
                shift = _weigh_beam(ranges[use], pred, b.z_hit, b.z_short, b.z_max, b.z_rand, b.sigma_hit,
                                    b.lambda_short, self.sonar.max_range, gated, self.log_w, w)
            else:
                shift = _weigh_beam_blur(ranges[use], pred, wide, b.z_hit, b.z_short, b.z_max, b.z_rand,
                                         b.sigma_hit, b.lambda_short, self.sonar.max_range, gated, self.log_w, w)
            self.gated = int(gated.sum())
            self.updated = self.gated < len(gated)
            k = len(gated) - self.gated
        else:
            fused = False
            shift = _weigh(ranges[use], pred, self.cfg.sigma, self.cfg.likelihood == "product", self.log_w, w)
            k = pred.shape[1] if self.cfg.likelihood == "product" else 1
        if not fused:
            log_sum = np.log(w.sum())
        inject = 0.0
        if self.cfg.recovery is not None and k > 0:
            inject = self.inject_rate = self._recovery_rate(float((log_sum + shift) / k))
        if not fused:
            self.best = _normalize(self.log_w, log_sum, w)            # eq. (21)
            self.n_eff = float(1.0 / np.sum(w * w))
        if self.n_eff < self.cfg.resample_threshold * self.n or inject > 0.0:
            idx = residual_resample(w, self.rng)
            first = np.flatnonzero(idx == self.best)
            kept = self._trig_of is self.particles
            self.particles = self.particles[idx]
            if kept:                                 # the resampled particles' cosines and sines
                self._trig = np.ascontiguousarray(self._trig[:, idx])   # rows contiguous: np.sin's layout
                self._trig_of = self.particles
            if len(self.gains):
                self.gains = self.gains[idx]
            self.log_w = np.full(self.n, -np.log(self.n))
            self._forget()
            self.best = int(first[0]) if len(first) else 0
            self.resampled = True
            if inject > 0.0:
                self._inject(inject)
        return True

    def _recovery_rate(self, log_w_avg: float) -> float:
        """Augmented MCL (Probabilistic Robotics, Table 8.3): w_avg, the mean likelihood of the
        update's readings under the prior weights (here per reading, the geometric mean, as an
        update holds 1-4 of them), feeds w_slow += a_slow (w_avg - w_slow) and w_fast += a_fast
        (w_avg - w_fast); returns max(0, 1 - w_fast / w_slow), the share of particles to re-draw. The
        averages start at the first w_avg and restart after an injection (as ROS AMCL's pf.c does,
        "to avoid spiraling off into complete randomness")."""
        r = self.cfg.recovery
        w_avg = math.exp(log_w_avg)
        if self.w_slow == 0.0:
            self.w_slow = self.w_fast = w_avg
        else:
            self.w_slow += r.alpha_slow * (w_avg - self.w_slow)
            self.w_fast += r.alpha_fast * (w_avg - self.w_fast)
        return max(0.0, 1.0 - self.w_fast / self.w_slow) if self.w_slow > 0.0 else 0.0

    def _inject(self, rate: float) -> None:
        """Table 8.3's random particles after resampling, each particle with probability ``rate``
        — drawn not uniformly over the map but around the current estimate, with std
        ``recovery.spread`` (x, y, theta): the chair's start is known and its belief is wrong by a
        heading or a position near the estimate (a person's echo turned it), not kidnapped, and in
        a symmetric hall or corridor uniform draws would fall at the symmetric wrong poses as often
        as near the true one."""
        pick = self.rng.random(self.n) < rate
        m = int(pick.sum())
        self.injected = m
        if m:
            est = self.estimate()
            new = est[None, :] + self.rng.standard_normal((m, 3)) * np.asarray(self.cfg.recovery.spread, float)
            new[:, 2] = wrap(new[:, 2])
            self.particles[pick] = new
            self._trig_of = None
            self._moments_of = None
        self.w_slow = self.w_fast = 0.0

    def _beam_skip(self, gated: np.ndarray, threshold: float) -> np.ndarray:
        """The gate's fallback, after ROS AMCL's beam skipping (``beam_skip_error_threshold``: when
        more than that fraction of the beams would be skipped, the filter is judged not converged and
        every beam is used): the gate's decisions on the fresh readings join those of the readings
        before (the last ``beam.skip_window``); when more than ``threshold`` of them would be left
        out, the gate — and so the belief it is taken over — is judged wrong, and this update uses
        every reading (the ones that would correct the belief among them). Returns what to leave out."""
        self._gate_history.extend(bool(g) for g in gated)
        if sum(self._gate_history) > threshold * len(self._gate_history):
            self.gate_skipped = True
            return np.zeros_like(gated)
        return gated

    def _map_prior(self) -> None:
        """The map prior p(x | m) (Probabilistic Robotics, sec. 5.6: a pose is possible only where
        the robot does not overlap an occupied part of the map): every particle whose footprint,
        shrunk by ``cfg.free_space``, overlaps the known map gets weight 0. Left alone when it
        would leave no particle of positive weight (the map is wrong there, or the belief is)."""
        out = self.map.clearances(self._free_poly, self.particles) <= 0.0
        if out.any() and (np.isfinite(self.log_w) & ~out).any():
            self.log_w[out] = -np.inf
            self.impossible = int(out.sum())

    def estimate(self, weights: np.ndarray | None = None) -> np.ndarray:
        """Largest-weight particle (paper, sec. 5) or the weighted mean (circular in theta);
        ``weights``: :attr:`weights` if already at hand."""
        if self.cfg.estimate == "max_weight":
            return self.particles[self.best].copy()
        w = self.weights if weights is None else weights
        if FUSED:
            return self._moments(w)[0].copy()
        x, y = w @ self.particles[:, 0], w @ self.particles[:, 1]
        c, s = self._heading_trig()
        th = np.arctan2(w @ s, w @ c)
        return np.array([x, y, th])

    def covariance(self, weights: np.ndarray | None = None) -> np.ndarray:
        """Weighted particle covariance sum_i w^i e^i e^i^T, e^i = x^i - mean with the heading
        difference wrapped around the circular mean (the spread of the posterior, whichever
        ``estimate`` is reported); ``weights``: :attr:`weights` if already at hand."""
        w = self.weights if weights is None else weights
        if FUSED:
            return self._moments(w)[1].copy()
        return _covariance(self.particles, w, self._heading_trig())

    def _moments(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`_moments` of the particles under ``w``, once for the estimate and the covariance."""
        m = self._moments_of
        if m is None or m[0] is not self.particles or m[1] is not w:
            m = self._moments_of = (self.particles, w, *_moments(self.particles, w, self._heading_trig()))
        return m[2], m[3]
