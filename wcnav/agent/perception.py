"""What the navigator's obstacle perception takes from the sonar (docs/sensors.md, "A navigator
that survives them").

``paper``: every reading as it comes (the paper; one outlier can switch the chair into avoidance
or stop it, one dropout can hide an obstacle). ``median``: each sensor's reading is the median of
its last ``window`` fresh readings (a sensor that did not fire keeps its history), so that a
single outlier or a single dropout never reaches the DVZ or the blocked test, at the cost of
``(window - 1) / 2`` readings of delay when an obstacle really appears or disappears.
"""
from __future__ import annotations

import numpy as np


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

    def __call__(self, ranges, fresh=None) -> np.ndarray:
        ranges = np.asarray(ranges, float)
        if self.mode == "paper":
            return ranges
        fresh = np.ones(self.n, bool) if fresh is None else np.asarray(fresh, bool)
        for j in np.flatnonzero(fresh):
            self._history[self._count[j] % self.window, j] = ranges[j]
            self._count[j] += 1
        out = ranges.copy()
        for j in range(self.n):
            k = min(int(self._count[j]), self.window)
            if k > 0:
                h = self._history[:, j]
                out[j] = float(np.median(h[~np.isnan(h)]))
        return out
