"""The turn arbiter (wcnav.agent.arbiter) against its module docstring, case by case (issue 29's
mutation audit): the events it logs name the sides it means."""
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
