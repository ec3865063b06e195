"""When an episode ends (docs/results.md, "When an episode ends"), as a table (issue 29): every
combination of the agent's arrival, the chair at rest, the time limit, a collision and a
divergence, on one step and across steps, through the real rollout loop
(wcnav.execution.rollout) with a scripted world and agent; and the world's settling rule
(wcnav.world.ending) at and around its thresholds.

The expected reasons are the documented precedence, written out per row: a divergence raises; a
collision outranks a declared arrival; an arrival outranks the world's ``settled`` and
``time_limit`` on the same step; after a declaration the agent keeps control until the true chair
is at rest, at most ``settle_time`` after the declaration (on its own clock); without an
``ending`` (a replay) the episode ends at the declaration.
"""
import dataclasses
import itertools

import dm_env
import numpy as np
import pytest

from wcnav import config
from wcnav.agent.protocol import Telemetry
from wcnav.execution.rollout import Diverged, rollout
from wcnav.world import ending
from wcnav.world.truth import GroundTruth

DT = 0.1
EPISODE = config.EpisodeSettings()              # settle_time 2 s, rest_speed 0.01 m/s, rest_yaw_rate 0.02 rad/s
MOVING, RESTING = (0.3, 0.0), (0.0, 0.0)


@dataclasses.dataclass
class Step:
    """What the scripted world and agent do at one control step (observation time k * DT)."""
    arrived: bool = False            # the agent's telemetry says arrived
    rest: bool = False               # the true chair is at rest at this step's truth
    world: str | None = None         # the world ends its episode here: settled, time_limit, collision, diverged
    nan: bool = False                # the truth is non-finite


class ScriptWorld:
    """A dm_env world that plays a script: step k's timestep is LAST when script[k].world is set."""

    def __init__(self, script):
        self.script, self.k = script, 0

    def _ts(self):
        s = self.script[self.k]
        obs = {"time": np.float64(self.k * DT)}
        if s.world is None:
            return dm_env.restart(obs) if self.k == 0 else dm_env.transition(0.0, obs)
        return dm_env.termination(0.0, obs)

    def reset(self):
        self.k = 0
        return self._ts()

    def step(self, action):
        self.k += 1
        assert self.k < len(self.script), "the rollout stepped past the end of the script"
        return self._ts()

    def ground_truth(self):
        s = self.script[self.k]
        v, omega = RESTING if s.rest else MOVING
        x = float("nan") if s.nan else 0.3 * self.k * DT
        return GroundTruth(x=x, y=0.0, theta=0.0, v=v, omega=omega, in_contact=s.world == "collision",
                           collisions=int(s.world == "collision"), clearance=1.0, min_clearance=1.0,
                           max_wheel_slip=0.0, termination=s.world, time=self.k * DT, wheel_angles=(0.0, 0.0),
                           divergence="a MuJoCo warning" if s.world == "diverged" else None)


class ScriptAgent:
    def __init__(self, world):
        self.world = world

    def reset(self):
        pass

    def __call__(self, ts):
        return np.zeros(2)

    def telemetry(self):
        return Telemetry(arrived=self.world.script[self.world.k].arrived)


def play(script, end=EPISODE):
    """(reason, steps) of the rollout of a script."""
    world = ScriptWorld(script)
    ep = rollout(world, ScriptAgent(world), ending=end)
    assert ep.final_truth.termination == ep.stop
    return ep.stop, ep.steps


WORLD_ENDS = [None, "settled", "time_limit", "collision", "diverged"]


@pytest.mark.parametrize("arrived,rest,world", list(itertools.product([False, True], [False, True], WORLD_ENDS)))
def test_one_step_every_combination(arrived, rest, world):
    """Everything happens on the third step (after two steps of driving). Bugs caught: an arrival
    outranking a collision; the world's settled/time_limit outranking an arrival on the same step;
    the declaration ending the episode before the chair is at rest."""
    script = [Step(), Step(), Step(arrived=arrived, rest=rest, world=world)] + [Step()] * 40
    script += [Step(world="time_limit")]
    if world == "diverged":
        with pytest.raises(Diverged):
            play(script)
        return
    reason, steps = play(script)
    if world == "collision":
        want = ("collision", 3)
    elif arrived and (world is not None or rest):
        want = ("arrived", 3)
    elif world is not None:
        want = (world, 3)
    elif arrived:                                     # not at rest: goes on until settle_time after it
        want = ("arrived", 3 + round(EPISODE.settle_time / DT))
    else:                                             # nothing ends it here: the world's time limit will
        want = ("time_limit", len(script))
    assert (reason, steps) == want


def test_a_non_finite_truth_raises_on_its_step_whatever_else_happens():
    for arrived, rest, world in itertools.product([False, True], [False, True], [None, "settled", "collision"]):
        with pytest.raises(Diverged, match="t=0.200"):
            play([Step(), Step(), Step(arrived=arrived, rest=rest, world=world, nan=True)] + [Step()] * 5)


SETTLE_STEPS = round(EPISODE.settle_time / DT)       # 20


@pytest.mark.parametrize("later,want", [
    # then at rest at step 5: ends there
    ({5: Step(arrived=True, rest=True)}, ("arrived", 6)),
    # never at rest: ends settle_time after the declaration (step 2 + 20), by the declaration's clock
    ({}, ("arrived", 2 + SETTLE_STEPS + 1)),
    # a collision before rest outranks the declaration
    ({7: Step(arrived=True, world="collision")}, ("collision", 8)),
    # the time limit before rest: the declaration stands
    ({7: Step(arrived=True, world="time_limit")}, ("arrived", 8)),
    # the world settles (at rest) before the agent's wait is over: the declaration stands
    ({9: Step(arrived=True, rest=True, world="settled")}, ("arrived", 10)),
    # the declaration withdrawn on the next steps counts all the same (the first one is kept)
    ({3: Step(), 4: Step(), 6: Step(rest=True)}, ("arrived", 7)),
    # ... and its clock is the first declaration's
    ({k: Step() for k in range(3, 30)}, ("arrived", 2 + SETTLE_STEPS + 1)),
])
def test_across_steps_after_a_declaration(later, want):
    """The agent declares at step 2 (t = 0.2 s) while the chair still moves. Bugs caught: the wait
    measured from t = 0 instead of the declaration (ends at step 20), the first declaration
    forgotten when the telemetry changes, a later collision losing to the earlier declaration."""
    script = [Step(), Step(), Step(arrived=True)] + [Step(arrived=True) for _ in range(40)]
    script += [Step(world="time_limit")]
    for k, step in later.items():
        script[k] = step
    assert play(script) == want


def test_without_an_ending_the_episode_ends_at_the_declaration():
    """A replay (ending=None) stops at the declaring step, at rest or not."""
    for rest in (False, True):
        script = [Step(), Step(), Step(), Step(arrived=True, rest=rest)] + [Step()] * 30
        assert play(script, end=None) == ("arrived", 4)
    assert play([Step(), Step(world="time_limit")], end=None) == ("time_limit", 2)


def test_an_episode_that_nothing_ends_stops_only_at_the_world_end():
    script = [Step()] * 12 + [Step(world="time_limit")]
    assert play(script) == ("time_limit", 13)


# ------------------------------------------------------------------ the world's rule on the truth

@pytest.mark.parametrize("v,omega,rest", [
    (0.0, 0.0, True), (0.01, 0.0, True), (-0.01, 0.0, True), (0.0, 0.02, True), (0.0, -0.02, True),
    (0.01, 0.02, True), (0.0101, 0.0, False), (-0.0101, 0.0, False), (0.0, 0.0201, False),
    (0.0, -0.0201, False), (0.005, 0.5, False), (0.5, 0.005, False),
])
def test_at_rest_needs_both_speed_and_yaw_rate_within_their_thresholds(v, omega, rest):
    """Bugs caught: the yaw-rate threshold ignored (a chair pivoting on the spot 'at rest'), the
    speed compared without its absolute value (reversing 'at rest'), '<' at the threshold."""
    assert ending.at_rest(v, omega, EPISODE) is rest


def test_settling_counts_settle_time_of_rest_after_the_first_motion():
    """Never moved: never settles. Moved, then still: settles exactly settle_time after the first
    still sample; a motion in between starts the count again. Bugs caught: settling without a
    first motion (a chair that never starts would end 'settled'), the count not reset by a motion."""
    s = ending.Settling(EPISODE)
    assert not any(s.update(0.1 * k, 0.0, 0.0) for k in range(60))          # never moved
    s = ending.Settling(EPISODE)
    s.update(0.0, 0.3, 0.0)
    s.update(0.1, 0.0, 0.0)                                                    # still from t = 0.1
    assert not s.update(0.1 + EPISODE.settle_time - 0.1, 0.0, 0.0)
    s.update(2.05, 0.0, 0.5)                                                   # pivots: not at rest
    assert not s.update(2.2, 0.0, 0.0)                                          # still again from 2.2
    assert not s.update(2.2 + EPISODE.settle_time - 0.05, 0.0, 0.0)
    assert s.update(2.2 + EPISODE.settle_time, 0.0, 0.0)
    s.reset()
    assert not s.update(10.0, 0.0, 0.0) and not s.moved


def test_inside_the_target_disk_is_the_closed_disk():
    target = config.Target(x=1.0, y=2.0, tolerance=0.5)
    assert ending.inside_target(1.0, 2.5, target) and ending.inside_target(1.3, 2.4, target)
    assert not ending.inside_target(1.0, 2.5001, target) and not ending.inside_target(0.6, 1.6, target)


class FaultyScriptAgent(ScriptAgent):
    """Drives (0.1, 0.1) and says so in its telemetry's scalars; at step ``at`` it raises or
    answers NaN."""

    def __init__(self, world, at, how):
        super().__init__(world)
        self.at, self.how = at, how

    def __call__(self, ts):
        if self.world.k == self.at:
            if self.how == "raise":
                raise ZeroDivisionError("the agent's own bug")
            return np.array([np.nan, 0.0])
        return np.full(2, 0.1)

    def telemetry(self):
        return Telemetry(scalars={"k": float(self.world.k)})


@pytest.mark.parametrize("how, stop", [("raise", "agent_crashed"), ("nan", "agent_error")])
def test_an_agent_fault_ends_the_episode_at_its_step_with_a_zero_command(how, stop):
    """docs/results.md: the agent's fault ends the episode (agent_crashed for what its code raised,
    agent_error for an action that fails the boundary's checks, outranking the world's reasons);
    the step it failed is recorded with a zero command and its last good telemetry, and the fault
    names that step. Mutants caught: the rollout's ``except AgentFault`` -> another exception
    (the fault then escapes the loop), the ``break`` after a fault -> ``continue`` (the faulted
    step recorded again and again, never ending)."""
    script = [Step()] * 5 + [Step(world="time_limit")]
    world = ScriptWorld(script)
    seen = []

    class Recorder:
        def step(self, ts, action, tel, gt):
            assert len(seen) < 3, "the rollout went on after the fault"
            seen.append((float(ts.observation["time"]), tuple(action), tel.scalars.get("k")))

    ep = rollout(world, FaultyScriptAgent(world, 2, how), [Recorder()], ending=EPISODE)
    assert ep.stop == stop and ep.final_truth.termination == stop and ep.steps == 3
    assert ep.fault is not None and ep.fault.step == 2 and ep.fault.stop == stop
    assert seen == [(0.0, (0.1, 0.1), 0.0), (DT, (0.1, 0.1), 1.0), (2 * DT, (0.0, 0.0), 1.0)]


def test_the_budget_observer_stops_only_a_run_over_its_budget():
    """BudgetObserver raises OverBudget once the wall time since ``start`` exceeds the budget
    (not on the last step, nor after an arrival): a budget no run reaches never stops the
    script, a budget of 0 s stops it at its first step. No clock is asserted: 0 s is always
    exceeded and 10^9 s never is. Mutant caught: ``elapsed > budget`` -> ``<=``."""
    from wcnav.execution.rollout import BudgetObserver, OverBudget
    script = [Step()] * 5 + [Step(world="time_limit")]
    world = ScriptWorld(script)
    ep = rollout(world, ScriptAgent(world), [BudgetObserver(1e9, "t")], ending=EPISODE)
    assert ep.stop == "time_limit" and ep.steps == 6
    world = ScriptWorld(script)
    with pytest.raises(OverBudget, match="over its wall-time budget of 0 s at t=0.0 s"):
        rollout(world, ScriptAgent(world), [BudgetObserver(0.0, "t")], ending=EPISODE)
    world = ScriptWorld([Step(arrived=True, rest=True), Step(world="time_limit")])
    assert rollout(world, ScriptAgent(world), [BudgetObserver(0.0, "t")], ending=EPISODE).stop == "arrived"


def test_an_agent_fault_in_reset_ends_the_episode_at_step_zero():
    """A fault in the agent's ``reset()`` ends the episode before its first action: agent_crashed,
    one step recorded (with the zero command), the fault at step 0. Mutant caught: the reset's
    ``except AgentFault`` -> another exception (the fault escapes the rollout)."""

    class BadReset(ScriptAgent):
        def reset(self):
            raise ZeroDivisionError("the agent's own bug")

    world = ScriptWorld([Step()] * 3 + [Step(world="time_limit")])
    ep = rollout(world, BadReset(world), ending=EPISODE)
    assert ep.stop == "agent_crashed" and ep.steps == 1 and ep.fault is not None and ep.fault.step == 0


def test_the_episodes_wall_time_lies_within_the_time_around_the_rollout():
    """``Episode.wall_time`` is the wall time the rollout took: between 0 and the time measured
    around the call (a bound that holds on any machine, however loaded: no speed is asserted).
    Mutant caught: ``perf_counter() - wall0`` -> ``/ wall0`` (about 1 s whatever the run took)."""
    import time
    world = ScriptWorld([Step()] * 5 + [Step(world="time_limit")])
    t0 = time.perf_counter()
    ep = rollout(world, ScriptAgent(world), ending=EPISODE)
    assert 0.0 <= ep.wall_time <= time.perf_counter() - t0


def test_the_budget_is_the_wall_time_since_start_on_any_clock_origin(monkeypatch):
    """The budget counts the wall time elapsed since ``start``, whatever the clock's origin: on a
    clock that reads 10^6 s at the start and moves 1 s a reading, a 100 s budget never stops a
    6-step script, and a 2 s budget does. No real clock is read. Mutant caught (whole-module
    audit, round 6): ``perf_counter() - self.wall0`` -> ``+ self.wall0`` (the clock's origin counted)."""
    import time

    from wcnav.execution.rollout import BudgetObserver, OverBudget
    clock = iter(range(10**6, 10**6 + 1000))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(clock)))
    script = [Step()] * 5 + [Step(world="time_limit")]
    world = ScriptWorld(script)
    assert rollout(world, ScriptAgent(world), [BudgetObserver(100.0, "t")], ending=EPISODE).stop == "time_limit"
    world = ScriptWorld(script)
    with pytest.raises(OverBudget):
        rollout(world, ScriptAgent(world), [BudgetObserver(2.0, "t")], ending=EPISODE)


class Counting:
    """An observer that counts its calls and asks the episode to end at step ``at`` (1-based)."""

    def __init__(self, at=None):
        self.at, self.calls, self.ended = at, 0, []

    def step(self, ts, action, telemetry, truth):
        self.calls += 1
        return self.at is not None and self.calls >= self.at

    def end(self, truth):
        self.ended.append(truth.termination)


def test_an_observer_that_returns_true_ends_the_episode_on_that_step_and_every_observer_sees_it():
    """An observer's ``step`` returning True ends the episode there (stop ``observer``), and the
    observers after it are still called on that step. Mutant caught (whole-module audit, round 7):
    ``bool(step(...)) or stop`` -> ``and stop`` (no observer could ever end an episode: it ran on to
    the script's time limit)."""
    world = ScriptWorld([Step()] * 10 + [Step(world="time_limit")])
    first, second = Counting(at=3), Counting()
    ep = rollout(world, ScriptAgent(world), [first, second], ending=EPISODE)
    assert (ep.stop, ep.steps) == ("observer", 3)
    assert first.calls == second.calls == 3


@pytest.mark.parametrize("world_end", ["time_limit", "collision", "settled"])
def test_every_observers_end_gets_the_final_truth_with_the_stop_reason(world_end):
    """``end(truth)`` is called once on every observer, with the truth whose ``termination`` is the
    episode's stop reason (how the log writes its last message). Mutant caught (whole-module
    audit, round 7): the ``for ob in observers`` loop of ``end`` run zero times (no log finished)."""
    world = ScriptWorld([Step()] * 4 + [Step(world=world_end)])
    obs = [Counting(), Counting()]
    ep = rollout(world, ScriptAgent(world), obs, ending=EPISODE)
    assert ep.stop == world_end
    assert [o.ended for o in obs] == [[world_end], [world_end]]


@pytest.mark.parametrize("divergence,text", [("mj_warning BADQACC at t=0.3", "mj_warning BADQACC at t=0.3"),
                                             (None, "MuJoCo warning")])
def test_a_divergence_says_what_mujoco_said_or_that_mujoco_warned(divergence, text):
    """A world that ends its episode ``diverged`` raises Diverged naming the world's own account of
    it, or "MuJoCo warning" when it gave none. Mutant caught (whole-module audit, round 7):
    ``gt.divergence or 'MuJoCo warning'`` -> ``and`` (the message said "MuJoCo warning" and lost
    the world's account: which warning, where)."""

    class Told(ScriptWorld):
        def ground_truth(self):
            gt = super().ground_truth()
            return dataclasses.replace(gt, divergence=divergence) if gt.termination == "diverged" else gt

    world = Told([Step(), Step(world="diverged")])
    with pytest.raises(Diverged, match=f"diverged \\({text}\\)$"):
        rollout(world, ScriptAgent(world), name="the-run", ending=EPISODE)


def test_an_agent_fault_raised_in_reset_without_a_step_is_placed_at_step_0():
    """A stack's own ``AgentFault`` out of ``reset()`` (it carries no step; the boundary passes it
    on as it is) is recorded at step 0, the step before the first action. Mutants caught
    (whole-module audit, round 7): ``f.at(0)`` -> ``f.at(1)`` and ``f.at(-1)``."""
    from wcnav.agent.fault import AGENT_ERROR, AgentFault

    class Refuses(ScriptAgent):
        def reset(self):
            raise AgentFault(AGENT_ERROR, "reset()", "the map is not loaded")

    world = ScriptWorld([Step()] * 3 + [Step(world="time_limit")])
    ep = rollout(world, Refuses(world), ending=EPISODE)
    assert ep.stop == AGENT_ERROR and ep.fault is not None and ep.fault.step == 0
    assert "at step 0" in ep.fault.message


def test_a_chair_standing_near_a_person_is_waiting_not_settled():
    """``[episode] wait_near`` (docs/people.md, "Waiting at the wall"): at rest with a person's disc
    nearer the footprint than wait_near the count of settle_time starts again (the chair waits for
    them); farther, or with no person (inf), the rule is the one above, to the step; at the default
    (0) a person beside the chair changes nothing. Bugs planted and seen failing: the clearance
    ignored (settles while a person stands 0.3 m off), ``<`` -> ``<=`` at the threshold, the count
    only paused (not restarted) while the person is near."""
    near = EPISODE.model_copy(update={"wait_near": 0.5})
    for episode, clearance, settles in ((near, 0.3, False), (near, 0.5, True), (near, np.inf, True),
                                        (EPISODE, 0.3, True), (EPISODE, 0.0, True)):
        s = ending.Settling(episode)
        s.update(0.0, 0.3, 0.0)
        ends = [s.update(0.1 * k, 0.0, 0.0, clearance) for k in range(1, 60)]
        assert any(ends) is settles, (episode.wait_near, clearance)
        if settles:                                       # exactly settle_time after the first still sample
            assert ends.index(True) == SETTLE_STEPS
    s = ending.Settling(near)                             # the person leaves at t = 1.0: a new count from there
    s.update(0.0, 0.3, 0.0)
    ends = [s.update(0.1 * k, 0.0, 0.0, 0.3 if k < 10 else 1.0) for k in range(1, 60)]
    assert ends.index(True) + 1 == 10 + SETTLE_STEPS
