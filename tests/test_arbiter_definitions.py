"""The turn arbiter (wcnav.agent.arbiter) against its module docstring, case by case (issue 29's
mutation audit): the events it logs name the sides it means."""
import math

from wcnav.agent.arbiter import TurnArbiter


def test_every_event_names_the_side_it_is_about():
    """Holding, releasing because the controller's own way is free, forcing and releasing after
    ``hold``: each event names the held side, and a release for a free way names that (the other)
    side. Mutant caught: the release's ``_name(-self.held)`` -> ``_name(+self.held)`` ("left is free"
    while holding left)."""
    a = TurnArbiter(hold=1.0)
    assert a.side("blocked", 0.0, wanted=+0.4) == 1.0
    assert a.take_events() == ["turn: left (blocked)"]
    assert a.command(0.0, -0.5, 0.1, free=lambda s: s < 0) == (0.0, -0.5)       # a right pivot, free: released
    assert a.take_events() == ["turn: released left (blocked; right is free)"]
    assert a.side("escape", 0.2, wanted=-0.2) == -1.0
    assert a.command(0.0, 0.5, 0.3, free=lambda s: s > 0) == (0.0, 0.5)
    assert a.take_events() == ["turn: right (escape)", "turn: released right (escape; left is free)"]
    a.side("blocked", 0.4, wanted=+1.0)
    a.force(-1.0, "escape", 0.5)
    assert a.take_events() == ["turn: left (blocked)", "turn: forced right (escape: left not free)",
                               "turn: right (escape)"]
    a.release_if_over(1.5)
    assert a.held == -1.0                                  # 1.0 s after the last reason: not yet over
    a.release_if_over(1.51)
    assert a.held == 0.0 and a.take_events() == ["turn: released right (escape)"]


def test_a_command_at_exactly_the_pivot_speed_is_driven_and_straightened_not_pivoted():
    """The definition: a turn on the spot is ``|u| < pivot_speed``; at exactly ``pivot_speed``
    (either direction) the command drives, and a turn against the held side is straightened
    (r = 0), never turned the held way round. Mutant caught (whole-module audit, round 6):
    ``abs(u) < pivot_speed`` -> ``<=``."""
    for u in (0.05, -0.05):
        a = TurnArbiter()
        a.side("blocked", 0.0, wanted=+1.0)
        assert a.command(u, -0.5, 0.1, free=lambda s: False, pivot_speed=0.05) == (u, 0.0)
        assert a.command(0.5 * u, -0.5, 0.1, free=lambda s: False, pivot_speed=0.05) == (0.0, 0.5)


def test_no_preferred_side_is_the_left_whatever_the_zeros_sign():
    """``wanted`` = 0 has no side: the arbiter takes the left (+1) — for ``-0.0`` too (a negated zero
    yaw rate), which ``math.copysign`` alone would call right. Mutant caught (round 6):
    ``wanted != 0.0`` -> ``wanted <= 0.0`` (copysign(1, -0.0) = -1)."""
    for zero in (0.0, -0.0):
        a = TurnArbiter()
        assert a.side("blocked", 0.0, wanted=zero) == 1.0 and a.held == 1.0
    b = TurnArbiter()
    assert b.side("blocked", 0.0, wanted=-0.0, free=lambda s: s < 0) == -1.0      # left not free: the other


def test_a_standalone_arbiter_holds_as_long_as_the_scenarios_default_turn_hold():
    """``TurnArbiter()``'s ``hold`` is the scenario's default ``agent.safety.turn_hold`` (the
    config's field), and a side is released just after it, not before. Mutant caught (round 6):
    the default ``hold=1.5`` -> ``2.5``."""
    from wcnav.config.agent import Safety

    hold = Safety.model_fields["turn_hold"].default
    a = TurnArbiter()
    assert a.hold == hold
    a.side("blocked", 0.0, wanted=+1.0)
    a.release_if_over(hold)
    assert a.held == 1.0
    a.release_if_over(hold + 1e-6)
    assert a.held == 0.0


def test_a_pivot_against_the_held_side_keeps_the_controllers_yaw_rate_magnitude():
    """Turned the held way round: r -> held * |r| for every |r| (not only 0.5, where 1 - 0.5 is
    0.5), on either held side. Mutant caught (round 6): ``self.held * abs(r)`` -> ``self.held - abs(r)``."""
    for wanted, r in ((+1.0, -0.3), (+1.0, -0.8), (-1.0, 0.2), (-1.0, 1.1)):
        a = TurnArbiter()
        a.side("blocked", 0.0, wanted=wanted)
        assert a.command(0.0, r, 0.1, free=lambda s: False) == (0.0, wanted * abs(r))


def test_a_fresh_arbiter_takes_the_wanted_sign_for_every_wanted_turn():
    """No side held: ``side`` returns the sign of ``wanted`` (free), for -1 and +1 themselves as for
    any other rate. Mutant caught (round 6): ``wanted != 0.0`` -> ``wanted != -1.0`` (a wanted -1
    taken as no preference: left)."""
    for wanted in (-1.0, -0.3, 0.3, 1.0, -2.0):
        assert TurnArbiter().side("blocked", 0.0, wanted=wanted) == math.copysign(1.0, wanted)


def test_forcing_overrules_the_held_side_either_way_and_the_held_side_itself_is_no_event():
    """``force`` with the other side releases the held one and holds the forced side, said once,
    from left to right as from right to left; forcing the side already held changes nothing (no
    event, the first reason kept). Mutants caught (round 6): ``side != self.held`` -> ``side <
    self.held`` (right to left not forced), -> ``side <= self.held`` (the held side "forced") and
    ``self.held and`` -> ``or`` (a "forced" event with nothing held)."""
    a = TurnArbiter()
    a.side("blocked", 0.0, wanted=-1.0)
    a.take_events()
    a.force(+1.0, "escape", 0.1)
    assert a.held == 1.0 and a.reason == "escape"
    assert a.take_events() == ["turn: forced left (escape: right not free)", "turn: left (escape)"]
    for side in (+1.0, -1.0):
        b = TurnArbiter()
        b.side("blocked", 0.0, wanted=side)
        b.take_events()
        b.force(side, "escape", 0.1)
        assert b.held == side and b.reason == "blocked" and b.take_events() == []
    c = TurnArbiter()                                       # nothing held: forcing is holding, no overrule
    c.force(-1.0, "escape", 0.0)
    assert c.held == -1.0 and c.take_events() == ["turn: right (escape)"]


def test_a_persisting_reason_keeps_the_held_side_hold_seconds_past_its_last_time():
    """``persist`` at t moves the release to t + hold (while a side is held). Mutant caught
    (round 6): ``if self.held`` -> ``if not self.held`` in ``persist`` (released ``hold`` after the
    first request instead)."""
    a = TurnArbiter(hold=1.0)
    a.side("blocked", 0.0, wanted=+1.0)
    a.persist("blocked", 2.0)
    a.release_if_over(2.9)
    assert a.held == 1.0
    a.release_if_over(3.01)
    assert a.held == 0.0


def test_the_free_test_is_asked_about_a_side_plus_or_minus_one():
    """``free`` is asked about a side, +1 (left) or -1 (right) — the class's convention — whatever
    the wanted rate or the controller's yaw rate. Mutant caught (round 6): the pivot's
    ``free(math.copysign(1.0, r))`` -> ``copysign(2.0, r)`` in ``command`` (a callback that reads
    the side as a value saw 2)."""
    asked: list[float] = []

    def free(s: float) -> bool:
        asked.append(s)
        return s < 0

    a = TurnArbiter()
    a.side("blocked", 0.0, wanted=0.37, free=free)              # left not free: right
    a.command(0.0, 0.8, 0.1, free=free)                         # a left pivot against the held right
    b = TurnArbiter()
    b.side("blocked", 0.0, wanted=1.3)
    b.command(0.0, -0.25, 0.1, free=free)                       # a right pivot against the held left
    assert asked and set(asked) <= {1.0, -1.0} and set(asked) == {1.0, -1.0}


def test_a_command_without_a_yaw_rate_is_not_against_the_held_side():
    """r = 0 turns neither way: it passes untouched (a slow forward speed kept), and a free way does
    not release the held side. Mutant caught (round 6): ``r * self.held < 0.0`` -> ``<=`` (a slow
    straight command stopped, or the side released as if turning against it)."""
    a = TurnArbiter()
    a.side("blocked", 0.0, wanted=+1.0)
    a.take_events()
    assert a.command(0.03, 0.0, 0.1, free=lambda s: False) == (0.03, 0.0)
    assert a.command(0.0, 0.0, 0.1, free=lambda s: True) == (0.0, 0.0)
    assert a.held == 1.0 and a.take_events() == []


def test_release_lets_go_of_either_held_side_at_once():
    """``release`` (safety.free_way's hook) lets go at once: nothing is held, the event names the side
    and why, a command against the old side passes unchanged, and the next turn on the spot is the
    wanted side again. Mutant caught (round 11's full audit, ``--fork``): the release's
    ``self.held, self.reason = 0.0, None`` -> ``1.0, None`` (left still held after letting go of right,
    or of left)."""
    for held, wanted in ((+1.0, -0.3), (-1.0, +0.3)):
        a = TurnArbiter(hold=1.0)
        assert a.side("blocked", 0.0, wanted=held) == held
        a.take_events()
        a.release("straight is not free")
        assert a.held == 0.0 and a.reason is None
        assert a.take_events() == [f"turn: released {'left' if held > 0 else 'right'} "
                                   "(blocked; straight is not free)"]
        assert a.command(0.3, -held * 0.5, 0.1) == (0.3, -held * 0.5)     # against the old side: untouched
        assert a.side("escape", 0.2, wanted=wanted) == math.copysign(1.0, wanted)
    a = TurnArbiter()
    a.release("nothing held")
    assert a.held == 0.0 and a.take_events() == []


def test_with_recheck_a_held_side_whose_turn_is_not_free_gives_way_to_the_other_only_if_that_is_free():
    """``safety.side_recheck`` (the module docstring): asked for a turn with a freedom test while a
    side is held, the arbiter keeps it while its turn is free or the other's is not, and else holds
    the other (an event naming both); without a test, or off, the held side whatever. Case by case:
    right held; right not free, left free -> left; both not free -> right kept; right free -> kept
    even if left is free and wanted. Seen failing with the switch removed (right returned: the
    blocked pivot of clutter-unknown 12002 held to a side the monitor refuses) and with the other
    side's test dropped (switched when neither is free)."""
    for recheck in (True, False):
        a = TurnArbiter(hold=1.5, recheck=recheck)
        a.side("escape", 0.0, wanted=-1.0)
        a.take_events()
        got = a.side("blocked", 0.1, wanted=-1.0, free=lambda s: s > 0)               # right not free, left free
        assert got == (1.0 if recheck else -1.0) and a.held == got
        assert a.take_events() == (["turn: switched to left (blocked: right not free)"] if recheck else [])
        b = TurnArbiter(hold=1.5, recheck=recheck)
        b.side("escape", 0.0, wanted=-1.0)
        assert b.side("blocked", 0.1, wanted=-1.0, free=lambda s: False) == -1.0      # neither free: kept
        assert b.side("blocked", 0.2, wanted=+1.0, free=lambda s: True) == -1.0       # held free: kept
        assert b.side("escape", 0.3, wanted=+1.0) == -1.0                             # no test: kept


def test_with_recheck_once_the_held_side_gives_way_at_most_once_until_released():
    """``safety.side_recheck_once``: right held; its turn refused, left free -> left; then left
    refused, right free -> left kept (once per hold; paper-fig3 physics seed 3 switched 36 times
    without it); released and a new side taken, a switch is allowed again. Seen failing with the
    per-hold check removed (switched back to right)."""
    a = TurnArbiter(hold=1.5, recheck=True, once=True)
    a.side("blocked", 0.0, wanted=-1.0)
    assert a.side("blocked", 0.1, wanted=-1.0, free=lambda s: s > 0) == 1.0       # switched once
    assert a.side("blocked", 0.2, wanted=1.0, free=lambda s: s < 0) == 1.0        # not back
    a.release("test")
    a.side("blocked", 0.3, wanted=-1.0)                                           # a new hold: right
    assert a.side("blocked", 0.4, wanted=-1.0, free=lambda s: s > 0) == 1.0       # may switch again
    b = TurnArbiter(hold=1.5, recheck=True)
    b.side("blocked", 0.0, wanted=-1.0)
    assert b.side("blocked", 0.1, wanted=-1.0, free=lambda s: s > 0) == 1.0
    assert b.side("blocked", 0.2, wanted=1.0, free=lambda s: s < 0) == -1.0       # without once: back
