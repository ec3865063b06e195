"""Dead reckoning from encoder ticks with the chair's *nominal* wheel radius and track (eq. 3),
and the per-wheel motion-noise model that the particle filter's prediction (eq. 17) samples."""
from __future__ import annotations

import math

import numpy as np

from wcnav.agent.kinematics import step, wrap


class Odometry:
    """Wheel displacements from tick increments, integrated by eq. (3)."""

    def __init__(self, pose, wheel_radius: float, track: float, ticks_per_rev: int):
        self.radius = float(wheel_radius)
        self.track = float(track)
        self.m_per_tick = 2.0 * math.pi * self.radius / ticks_per_rev
        self.reset(pose)

    def reset(self, pose, ticks=None):
        self.pose = np.array(pose, dtype=float)
        self._ticks = None if ticks is None else np.asarray(ticks, dtype=np.int64).copy()

    def increments(self, ticks) -> tuple[float, float]:
        """Left and right wheel displacements (m) since the previous call."""
        ticks = np.asarray(ticks, dtype=np.int64)
        if self._ticks is None:
            self._ticks = ticks.copy()
        d = (ticks - self._ticks) * self.m_per_tick
        self._ticks = ticks.copy()
        return float(d[0]), float(d[1])

    def update(self, d_left: float, d_right: float) -> np.ndarray:
        self.pose = step(self.pose, d_left, d_right, self.track)
        self.pose[2] = wrap(self.pose[2])
        return self.pose


class WheelNoise:
    """Per-wheel displacement noise: var(ds_i) = a |ds_i| + b ds_i^2 + floor^2.

    The variance grows linearly with the distance a wheel rolls (non-systematic error, a random
    walk in distance) plus a term proportional to its square (slip scales with speed)."""

    def __init__(self, a: float, b: float, floor_std: float):
        self.a, self.b, self.floor = float(a), float(b), float(floor_std)

    def sample(self, d_left: float, d_right: float, n: int, rng: np.random.Generator):
        d = np.array([d_left, d_right])
        std = np.sqrt(self.a * np.abs(d) + self.b * d * d + self.floor ** 2)
        noisy = d[None, :] + rng.standard_normal((n, 2)) * std[None, :]
        return noisy[:, 0], noisy[:, 1]
