"""The differential-drive unicycle of the paper, eq. (3), and its inverse."""
from __future__ import annotations

import math
from typing import Any, overload

import numba
import numpy as np
from numpy.typing import NDArray


@overload
def wrap(angle: float) -> float: ...
@overload
def wrap(angle: NDArray[Any]) -> NDArray[np.float64]: ...
def wrap(angle: float | NDArray[Any]) -> float | NDArray[np.float64]:
    """Wrap angles to (-pi, pi]: the one wrap of wcnav (the paper's headings, eq. 3, and the
    metrics' heading errors)."""
    a = np.remainder(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    a = np.where(a <= -np.pi, a + 2.0 * np.pi, a)
    return a if a.ndim else float(a)


@numba.njit(cache=True)
def wrap_one(angle: float) -> float:
    """:func:`wrap` of one angle in compiled code, bit for bit (numpy's remainder: the fmod,
    moved to the divisor's sign)."""
    b = 2.0 * math.pi
    a = angle + math.pi
    mod = a if -b < a < b else np.fmod(a, b)     # fmod(a, b) is a itself when |a| < b (C99 7.12.10.1)
    if mod == 0.0:
        mod = 0.0
    elif mod < 0.0:
        mod += b
    a = mod - math.pi
    return a + b if a <= -math.pi else a


def step(pose: np.ndarray, d_left, d_right, track: float) -> np.ndarray:
    """Eq. (3) with wheel displacements d = T*V: x += (dR+dL)/2 cos(th), th += (dR-dL)/L.

    ``pose`` is (..., 3); the displacements broadcast against ``pose[..., 0]``."""
    pose = np.asarray(pose, dtype=float)
    ds = 0.5 * (d_right + d_left)
    out = np.empty(np.broadcast_shapes(pose.shape, np.shape(ds) + (3,)))
    out[..., 0] = pose[..., 0] + ds * np.cos(pose[..., 2])
    out[..., 1] = pose[..., 1] + ds * np.sin(pose[..., 2])
    out[..., 2] = pose[..., 2] + (d_right - d_left) / track
    return out


def forward(v_left: float, v_right: float, track: float) -> tuple[float, float]:
    """Wheel rim speeds (m/s) -> linear speed u (m/s) and yaw rate r (rad/s)."""
    return 0.5 * (v_right + v_left), (v_right - v_left) / track


def inverse(u: float, r: float, track: float) -> tuple[float, float]:
    """Linear speed u and yaw rate r -> wheel rim speeds: V_L = u - rL/2, V_R = u + rL/2."""
    return u - 0.5 * r * track, u + 0.5 * r * track
