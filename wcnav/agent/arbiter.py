"""The turn arbiter: one owner of every turn decision (an addition to the paper, docs/paper-notes.md).

Three layers of the navigator may want the chair to turn: the DVZ's blocked pivot (the way ahead
is closed: stop and turn on the spot), the collision monitor's escape (the command's sweep meets
an obstacle: turn on the spot where the sweep is free) and the controller's own command (fuzzy
go-to-goal, eq. 1, or the DVZ law, eq. 14). Left to themselves they choose their sides
independently — the DVZ away from the obstacle, the monitor towards the free sweep, the controller
towards the target — and a chair facing an obstacle head-on turns left, then right, then left
until the time limit (paper-fig3, physics, seed 0, before this module).

The arbiter holds one side, and the reason it was chosen. The first layer that needs a turn on
the spot asks :meth:`side`: the side it wants if that turn is free (the monitor says whether a
pivot's sweep is), else the other if that one is free, else the one it wants. From then on every
layer turns that way: the blocked pivot and the monitor's escape take the held side, and a
command of the controller that turns against it is straightened (r = 0; its speed is kept, and
the monitor still checks it) — or, if it is a turn on the spot whose own way is not free, turned
the held way round, the long way to the heading the controller wants — while any reason persists and for ``hold``
seconds after the last one ended. The reasons are "blocked" (the DVZ's blocked test) and "escape" (the monitor did not
pass the command). Only the monitor can overrule the held side, when neither it nor backing up
is free (a forced reversal, an event): safety before consistency.

With ``safety.free_way`` (an option, off) the navigator lets go of the held side (:meth:`release`)
when the straightened command would not pass the monitor untouched and the controller's own would:
straight on is then where the obstacle is, and the chair went forward, was backed up, and went
forward again until the time limit (clutter-unknown 6056, 6280, docs/paper-notes.md).

With ``safety.own_reason`` (an option, off) the monitor's not passing a command renews "escape"
only when the command it judged is the controller's own: its refusal of this arbiter's
straightening is the arbiter's own doing, and renewing on it made the hold last for ever
(clutter-unknown 12022: straightened, slowed, backed up, straightened again every 2.1 s).
With ``safety.side_recheck`` (an option, off) a layer asking :meth:`side` with a freedom test while
a side is held gets the other side when the held one's turn is not free and the other's is: the
DVZ's blocked pivot held to a side the monitor refuses backs up, drives on, and is blocked again
(clutter-unknown 12002); with ``safety.side_recheck_once`` at most once per hold (the switches of
paper-fig3 physics seed 3, every 0.6-2 s, brought back the head-on dither).
"""
from __future__ import annotations

import math
from collections.abc import Callable


class TurnArbiter:
    """The held turn side (+1 left, -1 right, 0 none), its reason and its release (module docstring)."""

    def __init__(self, hold: float = 1.5, recheck: bool = False, once: bool = False):
        self.hold = float(hold)
        self.recheck, self.once = bool(recheck), bool(once)
        self.reset()

    def reset(self) -> None:
        self.held = 0.0
        self.reason: str | None = None
        self._last_reason_time = -math.inf
        self.events: list[str] = []
        self._holds = 0                 # sides taken so far (``_hold``), and the hold a switch was made in
        self._switched_in = -1

    def side(self, reason: str, t: float, wanted: float, free: Callable[[float], bool] | None = None) -> float:
        """The side (+-1) of a turn on the spot asked for ``reason`` at time ``t``: the held side if
        there is one, else ``wanted``'s sign if that turn is ``free`` (no test: free), else the other
        side if it is free, else ``wanted``'s. With ``recheck`` (``safety.side_recheck``) the held side
        is kept only while its turn is free or the other's is not: else the other is taken (an event)."""
        self._last_reason_time = t
        if self.held:
            if (self.recheck and free is not None and not (self.once and self._switched_in == self._holds)
                    and not free(self.held) and free(-self.held)):
                self._switched_in = self._holds
                self.events.append(f"turn: switched to {_name(-self.held)} ({reason}: {_name(self.held)} not free)")
                self.held, self.reason = -self.held, reason
            return self.held
        want = math.copysign(1.0, wanted) if wanted != 0.0 else 1.0
        pick = want
        if free is not None and not free(want) and free(-want):
            pick = -want
        self._hold(pick, reason)
        return pick

    def force(self, side: float, reason: str, t: float) -> None:
        """The monitor took ``side`` because the held one was not free (nor backing up)."""
        self._last_reason_time = t
        if self.held and side != self.held:
            self.events.append(f"turn: forced {_name(side)} ({reason}: {_name(self.held)} not free)")
            self.held, self.reason = 0.0, None
        if not self.held:
            self._hold(side, reason)

    def persist(self, reason: str, t: float) -> None:
        """``reason`` still holds at ``t`` (keeps the held side)."""
        if self.held:
            self._last_reason_time = t

    def release(self, why: str) -> None:
        """Let go of the held side at once (``why`` in the event)."""
        if self.held:
            self.events.append(f"turn: released {_name(self.held)} ({self.reason}; {why})")
            self.held, self.reason = 0.0, None

    def release_if_over(self, t: float) -> None:
        """Release the held side when no reason has held for ``hold`` seconds."""
        if self.held and t - self._last_reason_time > self.hold + 1e-9:
            self.events.append(f"turn: released {_name(self.held)} ({self.reason})")
            self.held, self.reason = 0.0, None

    def command(self, u: float, r: float, t: float, free: Callable[[float], bool] | None = None,
                pivot_speed: float = 0.05) -> tuple[float, float]:
        """The controller's command through the held side: a turn against it is straightened; a
        turn on the spot against it (|u| < ``pivot_speed``) goes the held way round while the
        controller's way is not ``free`` (that reason persists), and is the controller's once it is
        (the reason has ended: the side is released)."""
        if self.held and r * self.held < 0.0:
            if abs(u) < pivot_speed:
                if free is not None and free(math.copysign(1.0, r)):
                    self.events.append(f"turn: released {_name(self.held)} ({self.reason}; "
                                       f"{_name(-self.held)} is free)")
                    self.held, self.reason = 0.0, None
                    return u, r
                self._last_reason_time = t
                return 0.0, self.held * abs(r)
            return u, 0.0
        return u, r

    def _hold(self, side: float, reason: str) -> None:
        self._holds += 1
        self.held, self.reason = side, reason
        self.events.append(f"turn: {_name(side)} ({reason})")

    def take_events(self) -> list[str]:
        ev, self.events = self.events, []
        return ev


def _name(side: float) -> str:
    return "left" if side > 0 else "right"
