"""Deformable Virtual Zone obstacle avoidance (paper sec. 3, eqs. 4-14).

The undeformed zone is an ellipse rigidly attached to the chair (gamma = 0), sized by the linear
speed u (eq. 5): c_x = lambda u^2 + c_x^min, c_y = k c_x, a_x = m c_x, a_y = 0 with k = sqrt(5)/3
and m = -2/3. Its boundary distance d_h(beta) along bearing beta is the positive root of
A d^2 + B d + C = 0 (eqs. 6-8, with the paper's sign of B: the centre sits -a_x ahead).

Each sonar echo becomes an obstacle point about the axle midpoint; the navigator also keeps recent
echoes for a few seconds, so that an obstacle that slides out of the front cones beside the chair
still deforms the zone. The front half plane is cut into equal bearing sectors, each holding its
nearest point (rho_j, beta_j); d_j = min(rho_j, d_h) (eq. 9). The intrusion (eq. 10) is the
quadrature I = sum_j w_j (d_h(beta_j) - d_j) / d_j with w_j = pi / n_sectors, d_j floored at ``min_distance``
and I capped at ``max_intrusion`` (the paper's bounded intrusion).

Jacobians (derived in docs/paper-notes.md, checked against finite differences in the tests):
  dd_h/dp = -(A_p d_h^2 + B_p d_h + C_p) / (2 A d_h + B)        (implicit differentiation)
  J_u     = sum_intruded w_j (dd_h/dc_x * 2 lambda u) / d_j      (total derivative in c_x)
  J_theta = sum_intruded w_j (-dd_h/dbeta) / d_j                 (zone rotated against a fixed scan)
  F       = sum_intruded w_j d_h cos(beta_j) / d_j^2             (eq. 12: forward motion)
Control law (eq. 14): u_dot = -K_u J_u I - F u / J_u,  r = -K_r J_theta I, so that
V_I = I^2/2 has V_I_dot = -I^2 (K_u J_u^2 + K_r J_theta^2) <= 0.
J_u = 2 lambda u G with G = sum w_j (dd_h/dc_x)/d_j, so F u / J_u = F / (2 lambda G): the
singularity at u = 0 cancels analytically; at G = 0 (nothing intrudes) the law is inactive.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from wcnav.agent.perception import MOST_ECHOES, median_filter, recent_unseen_kernel


@dataclass(frozen=True)
class Zone:
    cx: float
    cy: float
    ax: float
    ay: float = 0.0

    @classmethod
    def for_speed(cls, u: float, p) -> Zone:
        """Eq. (5)."""
        cx = p.lambda_cx * u * u + p.cx_min
        return cls(cx=cx, cy=p.cy_ratio * cx, ax=p.ax_ratio * cx, ay=0.0)


def _abc(beta, z: Zone):
    """Eq. (8) with gamma = 0."""
    cb, sb = np.cos(beta), np.sin(beta)
    A = (z.cy * cb) ** 2 + (z.cx * sb) ** 2
    B = 2.0 * (z.ax * cb * z.cy ** 2 + z.ay * sb * z.cx ** 2)
    C = (z.ax * z.cy) ** 2 + (z.ay * z.cx) ** 2 - z.cx ** 2 * z.cy ** 2
    return A, B, C


def d_h(beta, z: Zone):
    """Eq. (7): distance from the chair to the zone boundary along bearing beta."""
    A, B, C = _abc(beta, z)
    return (-B + np.sqrt(B * B - 4.0 * A * C)) / (2.0 * A)


def d_h_partials(beta, z: Zone, dcy_dcx: float, dax_dcx: float, day_dcx: float = 0.0):
    """(d_h, dd_h/dc_x total, dd_h/dbeta) by implicit differentiation of eq. (6)."""
    cb, sb = np.cos(beta), np.sin(beta)
    A, B, C = _abc(beta, z)
    d = (-B + np.sqrt(B * B - 4.0 * A * C)) / (2.0 * A)
    denom = 2.0 * A * d + B
    cx, cy, ax, ay = z.cx, z.cy, z.ax, z.ay
    # partial derivatives of A, B, C in each zone parameter
    A_cx, A_cy, A_ax, A_ay = 2 * cx * sb ** 2, 2 * cy * cb ** 2, 0.0, 0.0
    B_cx, B_cy = 4 * ay * sb * cx, 4 * ax * cb * cy
    B_ax, B_ay = 2 * cb * cy ** 2, 2 * sb * cx ** 2
    C_cx, C_cy = 2 * ay ** 2 * cx - 2 * cx * cy ** 2, 2 * ax ** 2 * cy - 2 * cx ** 2 * cy
    C_ax, C_ay = 2 * ax * cy ** 2, 2 * ay * cx ** 2
    A_t = A_cx + dcy_dcx * A_cy + dax_dcx * A_ax + day_dcx * A_ay
    B_t = B_cx + dcy_dcx * B_cy + dax_dcx * B_ax + day_dcx * B_ay
    C_t = C_cx + dcy_dcx * C_cy + dax_dcx * C_ax + day_dcx * C_ay
    dd_dcx = -(A_t * d * d + B_t * d + C_t) / denom
    A_b = 2.0 * (cx * cx - cy * cy) * sb * cb
    B_b = 2.0 * (-ax * sb * cy ** 2 + ay * cb * cx ** 2)
    dd_db = -(A_b * d * d + B_b * d) / denom
    return d, dd_dcx, dd_db


def polar_bins(px, py, n_bins: int):
    """Discretise the front half plane into ``n_bins`` bearing sectors; each holds its nearest
    point (rho, beta), or rho = inf at the sector's centre bearing when it is empty."""
    rho, beta = np.full(n_bins, np.inf), _sector_centres(n_bins).copy()
    _nearest_per_sector(np.asarray(px, float), np.asarray(py, float), rho, beta)
    return rho, beta


def bins_and_deformation(px, py, u: float, p) -> tuple[np.ndarray, np.ndarray, Deformation]:
    """:func:`polar_bins` of the points (px, py) into ``p.sectors`` sectors and their
    :func:`deformation` at speed u, in one compiled call when there are at most 128 sectors
    (a sector's rho is never NaN: no test for it): (rho, beta, deformation), the same values."""
    n = p.sectors
    if n > 128 or not FUSED:
        rho, beta = polar_bins(px, py, n)
        return rho, beta, deformation(rho, beta, u, p)
    z = Zone.for_speed(u, p)
    rho, beta = _empty_sectors(n).copy(), _sector_centres(n).copy()
    out = _bins_deform(np.asarray(px, float), np.asarray(py, float), rho, beta, *_zone_terms(z, p))
    return rho, beta, _deformation_of(z, beta, u, p, *out)


@numba.njit(cache=True)
def _bins_deform(px, py, rho, beta, cx, cy, ax, ay, cx2, cy2, C, C_t, dcy, dax, day, min_distance):
    """:func:`_nearest_ahead` (:func:`_nearest_per_sector`'s sectors) then :func:`_deform`."""
    _nearest_ahead(px, py, rho, beta)
    return _deform(rho, beta, cx, cy, ax, ay, cx2, cy2, C, C_t, dcy, dax, day, min_distance)


def perceive_zone(raw, fresh, perception, expected, explained_tol: float, memory, sonar, pose, t: float, u: float,
                  p, margin: float, edge_range: float, off_map: bool):
    """The navigator's step from the sonar readings to the deformed zone in one compiled call
    (:func:`zone_step`): (perceived ranges, explained, DVZ memory, rho, beta, deformation at u)."""
    x, y, th = np.asarray(pose, float).tolist()
    z = Zone.for_speed(u, p)
    history, count, median = perception.ring()
    out = zone_step(np.asarray(raw, float), np.asarray(fresh, np.bool_), history, count, median, expected,
                    explained_tol, memory, sonar.x, sonar.y, sonar.bearing, sonar.half_angle, sonar.max_range,
                    x, y, math.cos(th), math.sin(th), t, p.memory_time, p.memory_radius, MOST_ECHOES, margin,
                    edge_range, off_map, _sector_centres(p.sectors), *_zone_terms(z, p))
    ranges, explained, mem, rho, beta = out[:5]
    return ranges, explained, mem, rho, beta, _deformation_of(z, beta, u, p, *out[5:])


@numba.njit(cache=True)
def zone_step(raw, fresh, history, count, median, expected, explained_tol, memory, sx, sy, bearing, half, max_range,
              x, y, c, s, t, memory_time, memory_radius, most, margin, edge_range, off_map, centres,
              cx, cy, ax, ay, cx2, cy2, C, C_t, dcy, dax, day, min_distance):
    """The navigator's per-step perception of the zone in one compiled call (round 10), the same
    values as its Python steps one after the other (``Navigator._zone_points``): the
    perceived readings (the median of each sensor's last fresh readings, with ``median``; else
    the raw ones), which of them the map explains (the perceived or the fresh raw reading within
    ``explained_tol`` of the ``expected`` one), the DVZ's memory with the fresh echoes added and
    what they see through dropped (:func:`wcnav.agent.perception.recent_unseen_echoes`; with
    ``off_map`` only the points the map does not explain enter the zone), and their sectors and
    deformation (:func:`bins_and_deformation`, eqs. 9-12). Returns (ranges, explained, memory,
    rho, beta, d_h, d, intruded, I_raw, G, J_theta, F)."""
    n = raw.shape[0]
    ranges = raw.copy()
    if median:
        median_filter(raw, fresh, history, count, ranges)
    explained = np.empty(n, np.bool_)
    echo = np.empty(n, np.bool_)
    for j in range(n):
        e = expected[j] - explained_tol
        explained[j] = ranges[j] >= e or (fresh[j] and raw[j] >= e)
        echo[j] = ranges[j] < max_range and fresh[j]
    mem, lx, ly = recent_unseen_kernel(memory, sx, sy, bearing, ranges, echo, explained, x, y, c, s, t, memory_time,
                                       memory_radius, most, half, max_range, fresh, margin, edge_range)
    if off_map:
        keep = mem[:, 3] == 0.0
        lx, ly = lx[keep], ly[keep]
    k = centres.shape[0]
    rho, beta = np.full(k, np.inf), centres.copy()
    dh, d, intruded, I_raw, G, J_theta, F = _bins_deform(lx, ly, rho, beta, cx, cy, ax, ay, cx2, cy2, C, C_t,
                                                         dcy, dax, day, min_distance)
    return ranges, explained, mem, rho, beta, dh, d, intruded, I_raw, G, J_theta, F


# polar_bins and deformation in one compiled call (bins_and_deformation); False: one after the other
FUSED = True


@functools.cache
def _empty_sectors(n_bins: int) -> np.ndarray:
    """rho of sectors with no point yet (copied by :func:`bins_and_deformation`)."""
    return np.full(n_bins, np.inf)


@functools.cache
def _sector_centres(n_bins: int) -> np.ndarray:
    edges = np.linspace(-math.pi / 2, math.pi / 2, n_bins + 1)
    return 0.5 * (edges[:-1] + edges[1:])


# a point this far behind the axle's line, |x| > BEHIND |y| with x < 0, bears beyond +-pi/2 by more
# than atan(BEHIND) ~ 1e-6 rad: no sector's, for any count of sectors up to 180 (eq. 10's front half)
BEHIND = 1e-6


@numba.njit(cache=True)
def _nearest_ahead(px, py, rho, beta):
    """:func:`_nearest_per_sector`, its hypot and atan2 left out for the points clearly behind the
    chair (``BEHIND``): the same sectors, rho and beta (a point just behind, whose bearing rounds
    to +-pi/2, is still binned as there; tests/test_navigator_step.py)."""
    n_bins = rho.shape[0]
    for i in range(px.shape[0]):
        x, y = px[i], py[i]
        if x < 0.0 and -x > BEHIND * abs(y):
            continue
        r = math.hypot(x, y)
        b = math.atan2(y, x)
        k = math.floor((b + math.pi / 2) / (math.pi / n_bins))
        if 0 <= k < n_bins and math.isfinite(r) and r < rho[k]:
            rho[k], beta[k] = r, b


@numba.njit(cache=True)
def _nearest_per_sector(px, py, rho, beta):
    """The nearest point of each sector (the first of equals); points behind the chair are ignored."""
    n_bins = rho.shape[0]
    for i in range(px.shape[0]):
        r = math.hypot(px[i], py[i])
        b = math.atan2(py[i], px[i])
        k = math.floor((b + math.pi / 2) / (math.pi / n_bins))
        if 0 <= k < n_bins and math.isfinite(r) and r < rho[k]:
            rho[k], beta[k] = r, b


@dataclass
class Deformation:
    """Everything eqs. (9)-(14) derive from one scan at linear speed u."""
    zone: Zone
    beta: np.ndarray
    d_h: np.ndarray
    d: np.ndarray
    intruded: np.ndarray
    I: float
    J_u: float
    J_theta: float
    F: float
    G: float


@numba.njit(cache=True)
def _pairwise_sum(a) -> float:
    """``np.sum`` of a 1-D float64 array of at most 128 elements, to the bit: numpy's pairwise
    summation (sequential below 8 elements; else eight running sums combined as a tree, then
    the remainder in order)."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r = a[:8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True)
def _deform(rho, beta, cx, cy, ax, ay, cx2, cy2, C, C_t, dcy, dax, day, min_distance):
    """:func:`d_h_partials` and the sums of :func:`deformation` in one compiled pass, with
    numpy's operation order (the scalar terms computed by the caller as numpy does): the same
    values to the bit. Returns (d_h, d, intruded, I_raw, G, J_theta, F)."""
    n = beta.shape[0]
    dh, d, intruded = np.empty(n), np.empty(n), np.empty(n, np.bool_)
    t_i, t_g, t_j, t_f = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    w = math.pi / n
    for k in range(n):
        cb, sb = math.cos(beta[k]), math.sin(beta[k])
        A = (cy * cb) * (cy * cb) + (cx * sb) * (cx * sb)
        B = 2.0 * (ax * cb * cy2 + ay * sb * cx2)
        h = (-B + math.sqrt(B * B - 4.0 * A * C)) / (2.0 * A)
        denom = 2.0 * A * h + B
        A_cx, A_cy = 2 * cx * (sb * sb), 2 * cy * (cb * cb)
        B_cx, B_cy = 4 * ay * sb * cx, 4 * ax * cb * cy
        B_ax, B_ay = 2 * cb * cy2, 2 * sb * cx2
        A_t = A_cx + dcy * A_cy + dax * 0.0 + day * 0.0
        B_t = B_cx + dcy * B_cy + dax * B_ax + day * B_ay
        dd_dcx = -(A_t * h * h + B_t * h + C_t) / denom
        A_b = 2.0 * (cx * cx - cy * cy) * sb * cb
        B_b = 2.0 * (-ax * sb * cy2 + ay * cb * cx2)
        dd_db = -(A_b * h * h + B_b * h) / denom
        r = rho[k]
        dk = min(max(r, min_distance), h)
        dh[k], d[k] = h, dk
        inside = r < h
        intruded[k] = inside
        t_i[k] = w * (h - dk) / dk if inside else 0.0
        t_g[k] = w * dd_dcx / dk if inside else 0.0
        t_j[k] = -w * dd_db / dk if inside else 0.0
        t_f[k] = w * h * cb / (dk * dk) if inside else 0.0
    return dh, d, intruded, _pairwise_sum(t_i), _pairwise_sum(t_g), _pairwise_sum(t_j), _pairwise_sum(t_f)


def _zone_terms(z: Zone, p) -> tuple:
    """The scalar terms of :func:`_deform` after ``rho, beta``, computed as numpy computes them."""
    cx, cy, ax, ay = z.cx, z.cy, z.ax, z.ay
    C = (ax * cy) ** 2 + (ay * cx) ** 2 - cx ** 2 * cy ** 2
    C_cx, C_cy = 2 * ay ** 2 * cx - 2 * cx * cy ** 2, 2 * ax ** 2 * cy - 2 * cx ** 2 * cy
    C_ax, C_ay = 2 * ax * cy ** 2, 2 * ay * cx ** 2
    C_t = C_cx + p.cy_ratio * C_cy + p.ax_ratio * C_ax + 0.0 * C_ay
    return cx, cy, ax, ay, cx ** 2, cy ** 2, C, C_t, p.cy_ratio, p.ax_ratio, 0.0, p.min_distance


def _deformation_of(z: Zone, beta, u: float, p, dh, d, intruded, I_raw, G, J_theta, F) -> Deformation:
    return Deformation(z, beta, dh, d, intruded, min(I_raw, p.max_intrusion), 2.0 * p.lambda_cx * u * G,
                       J_theta, F, G)


def deformation(rho, beta, u: float, p) -> Deformation:
    """Saturation (eq. 9), intrusion (eq. 10), Jacobians and F (eqs. 11-12)."""
    z = Zone.for_speed(u, p)
    beta = np.asarray(beta, float)
    if len(beta) <= 128 and not np.isnan(rho).any():       # compiled, the same values (see _deform)
        return _deformation_of(z, beta, u, p, *_deform(np.asarray(rho, float), beta, *_zone_terms(z, p)))
    dh, dd_dcx, dd_db = d_h_partials(beta, z, p.cy_ratio, p.ax_ratio)
    d = np.minimum(np.maximum(rho, p.min_distance), dh)              # eq. (9), floored
    intruded = rho < dh
    w = math.pi / len(beta)
    I_raw = float(np.sum(np.where(intruded, w * (dh - d) / d, 0.0)))
    G = float(np.sum(np.where(intruded, w * dd_dcx / d, 0.0)))
    J_u = 2.0 * p.lambda_cx * u * G
    J_theta = float(np.sum(np.where(intruded, -w * dd_db / d, 0.0)))
    F = float(np.sum(np.where(intruded, w * dh * np.cos(beta) / (d * d), 0.0)))
    return Deformation(z, beta, dh, d, intruded, min(I_raw, p.max_intrusion), J_u, J_theta, F, G)


def control_law(df: Deformation, u: float, p) -> tuple[float, float]:
    """Eq. (14): (u_dot, r). With nothing intruding (G = 0) the law gives (0, 0)."""
    if df.G <= 0.0 or df.I <= 0.0:
        return 0.0, 0.0
    u_dot = -p.k_u * df.J_u * df.I - df.F / (2.0 * p.lambda_cx * df.G)   # F u / J_u, u cancelled
    r = -p.k_r * df.J_theta * df.I
    return u_dot, r


@numba.njit(cache=True)
def blocked(ranges, ray_x, ray_y, ray_cos, ray_sin, group, n, corridor, front, stop_clearance, max_range):
    """The navigator's blocked test (``Navigator._blocked``) in one compiled pass, with its numpy
    reference's arithmetic: a sensor blocks when every ray of its cone lies in the corridor
    (|y| < ``corridor``) and one echo comes within ``stop_clearance`` of the front."""
    k = ray_x.shape[0] // n
    whole = np.ones(n, np.bool_)
    near = np.zeros(n, np.bool_)
    for i in range(ray_x.shape[0]):
        r = ranges[i // k]                        # np.repeat's ray of each reading
        x = ray_x[i] + r * ray_cos[i]
        y = ray_y[i] + r * ray_sin[i]
        g = group[i]
        if not abs(y) < corridor:
            whole[g] = False
        if x - front < stop_clearance and r < max_range:
            near[g] = True
    for j in range(n):
        if whole[j] and near[j]:
            return True
    return False
