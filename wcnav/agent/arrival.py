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
"""
from __future__ import annotations

import math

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

    def withhold(self, t: float, position_std: float, sonar, known, estimate) -> tuple[float, list[str]]:
        """The yaw rate (rad/s) while arrival is withheld at ``t``, and the events: ``turn_rate``
        towards the landmark heading the short way round, 0 (hold still) within 0.1 rad of it, with
        no landmark, and from ``lost_time`` after the first withholding on (lost)."""
        events = []
        if self.since is None:
            self.since = t
            self.heading = landmark_heading(sonar, known, estimate)
            events.append(f"arrival withheld: position std {position_std:.2f} m > tolerance "
                          f"{self.tolerance:.2f} m" + (", turning to a landmark" if self.heading is not None
                                                       else ", no landmark in sonar range"))
        if t - self.since >= self.lost_time:
            if not self.lost:
                self.lost = True
                events.append(f"lost: position std {position_std:.2f} m after {self.lost_time:g} s; "
                              "arrival not declared")
            return 0.0, events
        if self.heading is None:
            return 0.0, events
        err = math.remainder(self.heading - float(estimate[2]), 2.0 * math.pi)
        return (0.0 if abs(err) < 0.1 else math.copysign(self.turn_rate, err)), events

    def clear(self) -> None:
        """The estimate is certain again, or no longer at the target."""
        self.since, self.heading = None, None
