"""Sensor models shared by both worlds: encoder quantization and ultrasonic range noise."""
from __future__ import annotations

import math

import numpy as np


def encoder_ticks(wheel_angle: np.ndarray, ticks_per_rev: int) -> np.ndarray:
    """Cumulative ticks of an incremental encoder: floor(angle / 2pi * ticks_per_rev)."""
    return np.floor(np.asarray(wheel_angle) * (ticks_per_rev / (2.0 * math.pi))).astype(np.int64)


def noisy_ranges(true: np.ndarray, rng: np.random.Generator, std: float, max_range: float) -> np.ndarray:
    """Echoes get Gaussian noise, clipped to [0, max_range]; no echo reads ``max_range``.

    One normal draw per sensor every time, echo or not, so the random stream does not depend
    on what the sensors see."""
    noise = rng.standard_normal(true.shape) * std
    echo = true < max_range
    return np.where(echo, np.clip(true + noise, 0.0, max_range), max_range)
