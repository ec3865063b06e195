"""What the navigator's obstacle perception takes from the sonar (docs/sensors.md, "A navigator
that survives them").

``paper``: every reading as it comes (the paper; one outlier can switch the chair into avoidance
or stop it, one dropout can hide an obstacle). ``median``: each sensor's reading is the median of
its last ``window`` fresh readings (a sensor that did not fire keeps its history), so that a
single outlier or a single dropout never reaches the DVZ or the blocked test, at the cost of
``(window - 1) / 2`` readings of delay when an obstacle really appears or disappears.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wcnav.agent.echoes import seen_through_into

# the newest echoes the DVZ memory keeps (recent_echoes, recent_unseen_echoes)
MOST_ECHOES = 400


class RangePerception:
    """Per-sensor range filter: ``__call__(ranges, fresh) -> ranges`` for the DVZ and the blocked test."""

    def __init__(self, n_sensors: int, mode: str = "median", window: int = 3):
        self.mode = mode
        self.window = int(window)
        self.n = n_sensors
        self.reset()

    def reset(self) -> None:
        self._history = np.full((self.window, self.n), np.nan)
        self._count = np.zeros(self.n, np.int64)

    def ring(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """The filter's state for a compiled caller (:func:`wcnav.agent.dvz.perceive_zone`): each
        sensor's ring of readings and its count (updated in place), and whether it is the median."""
        return self._history, self._count, self.mode != "paper"

    def __call__(self, ranges, fresh=None) -> np.ndarray:
        ranges = np.asarray(ranges, float)
        if self.mode == "paper":
            return ranges
        fresh = np.ones(self.n, bool) if fresh is None else np.asarray(fresh, bool)
        out = ranges.copy()
        median_filter(ranges, fresh, self._history, self._count, out)
        return out


@numba.njit(cache=True)
def median_filter(ranges, fresh, history, count, out):
    """Each fresh reading into its sensor's ring of the last ``window`` readings; then each sensor
    that has readings reads the median of them (``np.median``'s value: the middle one, or the mean
    (a + b) / 2 of the two middle ones)."""
    window, n = history.shape
    for j in range(n):
        if fresh[j]:
            history[count[j] % window, j] = ranges[j]
            count[j] += 1
    buf = np.empty(window)
    for j in range(n):
        m = 0
        for i in range(window):
            v = history[i, j]
            if not np.isnan(v):
                buf[m] = v
                m += 1
        if m == 0:
            continue
        s = np.sort(buf[:m])
        out[j] = s[m // 2] if m % 2 else (s[m // 2 - 1] + s[m // 2]) / 2.0


@numba.njit(cache=True)
def _recent_echoes(memory, sx, sy, bearing, ranges, echo, explained, x, y, c, s, t, memory_time, memory_radius,
                   most):
    """:func:`recent_echoes`, compiled."""
    n_new = 0
    for j in range(ranges.shape[0]):
        if echo[j]:
            n_new += 1
    m = memory.shape[0] + n_new
    mem = np.empty((m, 4))
    mem[:memory.shape[0]] = memory
    i = memory.shape[0]
    for j in range(ranges.shape[0]):
        if echo[j]:
            cx = sx[j] + ranges[j] * math.cos(bearing[j])
            cy = sy[j] + ranges[j] * math.sin(bearing[j])
            mem[i, 0] = x + c * cx - s * cy
            mem[i, 1] = y + s * cx + c * cy
            mem[i, 2] = t
            mem[i, 3] = 1.0 if explained[j] else 0.0
            i += 1
    keep = np.empty(m, np.bool_)
    for i in range(m):
        keep[i] = (t - mem[i, 2] <= memory_time) and (math.hypot(mem[i, 0] - x, mem[i, 1] - y) <= memory_radius)
    kept = mem[keep]
    out = kept[max(0, kept.shape[0] - most):].copy()
    lx = np.empty(out.shape[0])
    ly = np.empty(out.shape[0])
    for i in range(out.shape[0]):
        dx, dy = out[i, 0] - x, out[i, 1] - y
        lx[i] = c * dx + s * dy
        ly[i] = -s * dx + c * dy
    return out, lx, ly


def recent_echoes(memory, sonar, ranges, echo, explained, pose, t: float, memory_time: float, memory_radius: float,
                  most: int = MOST_ECHOES):
    """The DVZ's memory of echoes (rows x, y in the odometry frame, time, explained by the map) with the
    ``echo`` readings of ``ranges`` added at ``pose`` (the odometry's), then those older than
    ``memory_time`` or further than ``memory_radius`` forgotten, the newest ``most`` kept; and the
    kept points in the chair frame (x, y arrays). Compiled unless ``COMPILED`` is off (then numpy,
    the reference)."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    ranges = np.asarray(ranges, float)
    if COMPILED:
        return _recent_echoes(memory, sonar.x, sonar.y, sonar.bearing, ranges, np.asarray(echo, np.bool_),
                              np.asarray(explained, np.bool_), x, y, c, s, float(t), float(memory_time),
                              float(memory_radius), int(most))
    cx = sonar.x[echo] + ranges[echo] * np.cos(sonar.bearing[echo])
    cy = sonar.y[echo] + ranges[echo] * np.sin(sonar.bearing[echo])
    new = np.column_stack([x + c * cx - s * cy, y + s * cx + c * cy, np.full(len(cx), t), explained[echo]])
    mem = np.concatenate([memory, new])
    keep = (t - mem[:, 2] <= memory_time) & (np.hypot(mem[:, 0] - x, mem[:, 1] - y) <= memory_radius)
    mem = mem[keep][-most:]
    dx, dy = mem[:, 0] - x, mem[:, 1] - y
    return mem, c * dx + s * dy, -s * dx + c * dy


def recent_unseen_echoes(memory, sonar, ranges, echo, explained, pose, t: float, memory_time: float,
                         memory_radius: float, fresh, margin: float, edge_range: float, most: int = MOST_ECHOES):
    """:func:`recent_echoes`, then the points the ``fresh`` readings see through dropped
    (:func:`wcnav.agent.echoes.seen_through` with ``margin`` and ``edge_range``), in one compiled
    call: the same values as the two calls."""
    x, y, th = (float(v) for v in pose)
    return recent_unseen_kernel(memory, sonar.x, sonar.y, sonar.bearing, np.asarray(ranges, float),
                                 np.asarray(echo, np.bool_), np.asarray(explained, np.bool_), x, y, math.cos(th),
                                 math.sin(th), float(t), float(memory_time), float(memory_radius), int(most),
                                 sonar.half_angle, sonar.max_range, np.asarray(fresh, np.bool_), float(margin),
                                 float(edge_range))


@numba.njit(cache=True)
def recent_unseen_kernel(memory, sx, sy, bearing, ranges, echo, explained, x, y, c, s, t, memory_time, memory_radius,
                          most, half, max_range, fresh, margin, edge_range):
    """:func:`recent_unseen_echoes`, compiled."""
    mem, lx, ly = _recent_echoes(memory, sx, sy, bearing, ranges, echo, explained, x, y, c, s, t, memory_time,
                                 memory_radius, most)
    n = mem.shape[0]
    if n == 0:
        return mem, lx, ly
    pts = np.empty((n, 2))
    pts[:, 0] = lx
    pts[:, 1] = ly
    seen = np.zeros(n, np.bool_)
    seen_through_into(pts, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range, seen)
    keep = ~seen
    return mem[keep], lx[keep], ly[keep]


# the compiled recent_echoes; False: its numpy reference (tests/test_agent_kernels.py)
COMPILED = True
# recent_echoes and seen_through in one call (recent_unseen_echoes); False: one after the other
FUSED = True
