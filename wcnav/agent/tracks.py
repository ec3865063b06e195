"""Tracks of the echoes the map does not explain, for the collision monitor (wcnav.agent.safety):
an addition to the paper (issue 31, docs/people.md "moving echoes").

The monitor's memory holds echoes as points standing still; a person walking at the chair's
corner at ~2 m/s relative is then predicted where it was seen, and met before the monitor
slows down. The tracker follows what moves. It knows nothing of people (the agent is told
nothing of them): its input is each control step's fresh unexplained readings, as the points on
their cones' axes, in the odometry frame (where the memory lives: the chair's own motion is
not an echo's).

- **Model** (one per track): a constant-velocity Kalman filter, state s = (x, y, v_x, v_y),
  s' = F s with F = [[I, dt I], [0, I]], process noise the white-acceleration (continuous
  Wiener) model of spectral density q, Q = q [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]]; an echo z
  = H s + w, H = [I 0], w ~ N(0, σ² I) (Bar-Shalom, Li & Kirubarajan, *Estimation with
  Applications to Tracking and Navigation*, 2001, sec. 6.3.2 and 5.2).
- **Association** (nearest neighbour with a gate): each step the tracks are predicted to t, and
  each, in order of its best match, takes the unused echo of least Mahalanobis distance
  d² = ν' S⁻¹ ν (ν = z − H s, S = H P H' + σ² I) if d² < ``gate`` (chi-square, 2 degrees of
  freedom: 9.21 is its 99 % point); an echo no track takes starts a track at rest with velocity
  std ``speed_std``.
- **Forgetting**: a track without an echo for ``lost`` s is dropped, and the monitor sees only
  tracks updated this step — a person who walked out of the cones is not predicted on from where
  it was last seen (the memory of echoes forgets them by being seen through, wcnav.agent.echoes).
- **Moving**: a track with at least ``confirm`` echoes whose speed is at least ``min_speed`` and
  at least ``significance`` times its speed's std. Anything else — every static obstacle, whose
  estimate stays near 0 — is left to the memory, as before the tracks existed.

The sweep (:func:`relative_positions`) then places each moving track, a disc of ``radius`` about
its echo, at p + v τ (current chair frame) at each sample τ of the command's arc.
"""
from __future__ import annotations

import math

import numpy as np


def transition(dt: float) -> np.ndarray:
    """F of the constant-velocity model over dt (module docstring)."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, q: float) -> np.ndarray:
    """Q of the white-acceleration model of spectral density q (m²/s³) over dt (module docstring)."""
    a, b, c = dt ** 3 / 3.0, dt ** 2 / 2.0, dt
    return q * np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, c, 0.0], [0.0, b, 0.0, c]])


def predict(s: np.ndarray, P: np.ndarray, dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """The tracks' states (N, 4) and covariances (N, 4, 4) predicted by dt."""
    F = transition(dt)
    return s @ F.T, F @ P @ F.T + process_noise(dt, q)


def update(s: np.ndarray, P: np.ndarray, z: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """One track's state (4,) and covariance (4, 4) after the echo z (2,) of std ``sigma``."""
    S = P[:2, :2] + sigma ** 2 * np.eye(2)
    K = P[:, :2] @ np.linalg.inv(S)
    return s + K @ (z - s[:2]), P - K @ P[:2, :]


def mahalanobis2(s: np.ndarray, P: np.ndarray, z: np.ndarray, sigma: float) -> np.ndarray:
    """d² (N, M) of the echoes z (M, 2) from the tracks' predicted positions (N tracks)."""
    S = P[:, :2, :2] + sigma ** 2 * np.eye(2)
    nu = z[None, :, :] - s[:, None, :2]                      # (N, M, 2)
    return np.einsum("nmi,nij,nmj->nm", nu, np.linalg.inv(S), nu)


def associate(d2: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """(track, echo) pairs by nearest neighbour under the gate: the least d² first, each track and
    each echo used once."""
    pairs: list[tuple[int, int]] = []
    if not d2.size:
        return pairs
    order = np.argsort(d2, axis=None, kind="stable")
    used_t: set[int] = set()
    used_z: set[int] = set()
    for flat in order:
        i, j = divmod(int(flat), d2.shape[1])
        if d2[i, j] >= gate:
            break
        if i in used_t or j in used_z:
            continue
        pairs.append((i, j))
        used_t.add(i)
        used_z.add(j)
    return pairs


class Tracker:
    """Constant-velocity tracks of unexplained echoes in the odometry frame (module docstring);
    ``cfg``: ``agent.safety.tracks``."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        self.s = np.zeros((0, 4))           # x, y, v_x, v_y (odometry frame)
        self.P = np.zeros((0, 4, 4))
        self.seen = np.zeros(0)             # time of the last echo
        self.hits = np.zeros(0, int)        # echoes taken
        self.t: float | None = None

    def observe(self, points: np.ndarray, odom_pose, t: float) -> None:
        """Predict the tracks to ``t``, update them with the echoes ``points`` (chair frame at
        ``odom_pose``, (M, 2)), start tracks for the echoes left, drop the lost."""
        cfg = self.cfg
        x, y, th = odom_pose
        c, s = math.cos(th), math.sin(th)
        pts = np.asarray(points, float).reshape(-1, 2)
        z = np.column_stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]])
        if len(self.s) and self.t is not None and t > self.t:
            self.s, self.P = predict(self.s, self.P, t - self.t, cfg.accel)
        self.t = t
        taken = np.zeros(len(z), bool)
        for i, j in associate(mahalanobis2(self.s, self.P, z, cfg.sigma), cfg.gate):
            self.s[i], self.P[i] = update(self.s[i], self.P[i], z[j], cfg.sigma)
            self.seen[i] = t
            self.hits[i] += 1
            taken[j] = True
        new = z[~taken]
        if len(new):
            P0 = np.diag([cfg.sigma ** 2, cfg.sigma ** 2, cfg.speed_std ** 2, cfg.speed_std ** 2])
            self.s = np.concatenate([self.s, np.column_stack([new, np.zeros((len(new), 2))])])
            self.P = np.concatenate([self.P, np.broadcast_to(P0, (len(new), 4, 4))])
            self.seen = np.concatenate([self.seen, np.full(len(new), t)])
            self.hits = np.concatenate([self.hits, np.ones(len(new), int)])
        keep = t - self.seen <= cfg.lost
        self.s, self.P, self.seen, self.hits = self.s[keep], self.P[keep], self.seen[keep], self.hits[keep]

    def moving(self) -> np.ndarray:
        """Booleans (N,): the tracks updated at the last step that move (module docstring)."""
        cfg = self.cfg
        speed = np.hypot(self.s[:, 2], self.s[:, 3])
        # the speed's std along the velocity's direction (the covariance's velocity block)
        u = self.s[:, 2:] / np.maximum(speed, 1e-12)[:, None]
        var = np.einsum("ni,nij,nj->n", u, self.P[:, 2:, 2:], u)
        return ((self.seen == self.t) & (self.hits >= cfg.confirm) & (speed >= cfg.min_speed)
                & (speed >= cfg.significance * np.sqrt(np.maximum(var, 0.0))))

    def chair_frame(self, odom_pose) -> tuple[np.ndarray, np.ndarray]:
        """The moving tracks' positions and velocities (M, 2) each in the chair frame at ``odom_pose``."""
        m = self.moving() if len(self.s) else np.zeros(0, bool)
        x, y, th = odom_pose
        c, s = math.cos(th), math.sin(th)
        R = np.array([[c, s], [-s, c]])                          # odometry frame -> chair frame
        d = self.s[m, :2] - (x, y)
        return d @ R.T, self.s[m, 2:] @ R.T


def relative_positions(rel: np.ndarray, tau: np.ndarray, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Points moving from ``p`` (M, 2, current chair frame) at ``v`` (M, 2, m/s) in the frame of the
    footprint at each sample of a sweep (relative poses ``rel`` (K, 3) at times ``tau`` (K,)):
    (K, M, 2)."""
    q = p[None, :, :] + tau[:, None, None] * v[None, :, :] - rel[:, None, :2]
    c, s = np.cos(rel[:, 2])[:, None], np.sin(rel[:, 2])[:, None]
    return np.stack([c * q[..., 0] + s * q[..., 1], -s * q[..., 0] + c * q[..., 1]], axis=-1)
