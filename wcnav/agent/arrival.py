"""Knowing when it is lost: an addition to the paper (docs/paper-notes.md).

The paper's navigator stops when its estimate is within ``stop_radius`` of the target, whatever
the estimate is worth. In open space the sonars return no echo, the particle filter runs on
odometry alone and its cloud spreads: the chair may stop 0.4 m from the target believing it has
arrived (paper-fig3, physics, seed 1, before this module). With the check on, at the believed target arrival is declared
only when the estimate's position std (the major semi-axis of its covariance,
:func:`wcnav.agent.safety.uncertainty`) is within the target's tolerance. Otherwise the arrival
is *withheld* (an event in ``/log``, the telemetry scalar ``lost`` = 1): the chair turns on the
spot towards the nearest heading at which its sonars should see the known map (a landmark), holds
it while the filter updates, and drives on if the corrected estimate is no longer at the target.
If it is still uncertain after ``lost_time`` seconds it stops without declaring arrival, and says
so (``lost: ...``).

A belief can also be sure and wrong (among people the filter may follow a person's echo: the
spread stays small while the heading is tens of degrees off). :class:`MapAgreement` is a
consistency test of the estimate against the readings (an innovation test): of the echoes of
the last ``agreement_window`` seconds, the share that the known map explains at that step's
estimate — within ``agreement_tolerance`` of the range it expects there (the filter's expected
reading). Below ``agreement`` arrival is withheld as for the spread, and said so. Counting only
the echoes that read *farther* than the map expects (which no unknown obstacle can cause) was
tried first and missed the traced crossing seeds: a belief that followed a person explains the
person's echo by a wall and the true walls' echoes as short ones (docs/people.md).
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from wcnav import geometry


def landmark_heading(sonar: geometry.Sonar, known: geometry.Map, pose, candidates: int = 36,
                     margin: float = 0.5) -> float | None:
    """The heading nearest to ``pose``'s at which some sonar expects an echo of the known map
    (nearer than max_range - ``margin``), among ``candidates`` evenly spaced; None if there is none."""
    x, y, th = (float(v) for v in pose)
    turns = np.arange(candidates) * (2.0 * math.pi / candidates)
    turns = np.where(turns > math.pi, turns - 2.0 * math.pi, turns)
    order = np.argsort(np.abs(turns), kind="stable")
    poses = np.column_stack([np.full(candidates, x), np.full(candidates, y), th + turns[order]])
    ranges = np.asarray(sonar.read(known, poses), float).reshape(candidates, -1)
    seen = np.flatnonzero((ranges < sonar.max_range - margin).any(axis=1))
    return None if not len(seen) else float(th + turns[order][seen[0]])


class MapAgreement:
    """The share of the recent echoes the known map explains at the estimate (module docstring).
    Each step's fresh echoes and estimate are kept; the expected ranges are cast only
    when asked (at the believed target)."""

    def __init__(self, sonar: geometry.Sonar, known: geometry.Map, window: int, tolerance: float, fewest: int):
        self.sonar, self.known, self.tolerance, self.fewest = sonar, known, float(tolerance), int(fewest)
        self._steps: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=max(int(window), 1))

    def reset(self) -> None:
        self._steps.clear()

    def add(self, ranges, fresh, estimate) -> None:
        """One step's readings (``fresh``: the sensors that fired) at its estimate."""
        echo = np.asarray(fresh, bool) & (np.asarray(ranges, float) < self.sonar.max_range)
        if echo.any():
            self._steps.append((np.asarray(ranges, float)[echo], echo, np.asarray(estimate, float).copy()))

    def share(self) -> tuple[float, int]:
        """(share of the window's echoes that agree, number of echoes); (1, n) below ``fewest``."""
        n = sum(len(z) for z, _, _ in self._steps)
        if n < self.fewest:
            return 1.0, n
        poses = np.array([p for _, _, p in self._steps])
        expected = self.sonar.read(self.known, poses)
        agree = sum(int(np.sum(np.abs(z - expected[i, echo]) <= self.tolerance))
                    for i, (z, echo, _) in enumerate(self._steps))
        return agree / n, n


class ArrivalCheck:
    """Withhold arrival while the estimate is more uncertain than the tolerance (module docstring)."""

    def __init__(self, tolerance: float, lost_time: float, turn_rate: float = 0.3):
        self.tolerance, self.lost_time, self.turn_rate = float(tolerance), float(lost_time), float(turn_rate)
        self.reset()

    def reset(self) -> None:
        self.since: float | None = None
        self.heading: float | None = None
        self.lost = False

    def certain(self, position_std: float) -> bool:
        return position_std <= self.tolerance

    def withhold(self, t: float, position_std: float, sonar, known, estimate,
                 reason: str | None = None) -> tuple[float, list[str]]:
        """The yaw rate (rad/s) while arrival is withheld at ``t``, and the events: ``turn_rate``
        towards the landmark heading the short way round, 0 (hold still) within 0.1 rad of it, with
        no landmark, and from ``lost_time`` after the first withholding on (lost). ``reason``: why,
        if not the spread (the map agreement's)."""
        events = []
        why = reason or f"position std {position_std:.2f} m > tolerance {self.tolerance:.2f} m"
        if self.since is None:
            self.since = t
            self.heading = landmark_heading(sonar, known, estimate)
            events.append(f"arrival withheld: {why}" + (", turning to a landmark" if self.heading is not None
                                                       else ", no landmark in sonar range"))
        if t - self.since >= self.lost_time:
            if not self.lost:
                self.lost = True
                events.append(f"lost: {why} after {self.lost_time:g} s; arrival not declared")
            return 0.0, events
        if self.heading is None:
            return 0.0, events
        err = math.remainder(self.heading - float(estimate[2]), 2.0 * math.pi)
        return (0.0 if abs(err) < 0.1 else math.copysign(self.turn_rate, err)), events

    def clear(self) -> None:
        """The estimate is certain again, or no longer at the target."""
        self.since, self.heading = None, None
