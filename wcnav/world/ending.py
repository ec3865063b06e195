"""When an episode ends, on the world's side: the rules that need the truth (docs/results.md).

Both worlds end an episode, after a control step, at the first of: ``"diverged"`` (physics: a
MuJoCo warning), ``"collision"`` (a rising edge of chair-obstacle contact, if
``[episode] end_on_collision``), ``"settled"`` (the true chair has been at rest for
``settle_time`` after it first moved; a chair that stands within ``[episode] wait_near`` of a person
is *waiting*, not settled: its count starts again) and ``"time_limit"``. Entering the target's tolerance disk
ends nothing: the reward marks it (1.0 on every control step that ends with the true chair inside
the disk, else 0.0). The agent's declared arrival (``Telemetry.arrived``) is telemetry, which a
world never sees: the rollout ends the episode on it (:mod:`wcnav.execution.rollout`).

At rest: true ``|v| <= rest_speed`` and ``|omega| <= rest_yaw_rate``.
"""
from __future__ import annotations

import math


def at_rest(v: float, omega: float, episode) -> bool:
    """The chair is at rest (``episode`` is the scenario's ``[episode]`` table)."""
    return abs(v) <= episode.rest_speed and abs(omega) <= episode.rest_yaw_rate


def inside_target(x: float, y: float, target) -> bool:
    """The chair's reference point is within the target's tolerance disk."""
    return math.hypot(x - target.x, y - target.y) <= target.tolerance


class Settling:
    """"Stood still for ``settle_time`` after moving", on the true motion once per control step."""

    def __init__(self, episode):
        self.episode = episode
        self.reset()

    def reset(self) -> None:
        self.moved = False
        self.still_since: float | None = None

    def update(self, t: float, v: float, omega: float, people_clearance: float = math.inf) -> bool:
        """Feed the true speeds at time ``t`` (s) and the true clearance (m) between the chair's
        footprint and the nearest person (inf: none); True once the chair has settled. Standing
        within ``wait_near`` of a person is waiting for them: the count starts again."""
        if not at_rest(v, omega, self.episode):
            self.moved, self.still_since = True, None
            return False
        if people_clearance < self.episode.wait_near:
            self.still_since = None
            return False
        if not self.moved:
            return False
        if self.still_since is None:
            self.still_since = t
        return t - self.still_since >= self.episode.settle_time - 1e-9
