"""The localizer's motion gate (agent.localization.update_min, ROS AMCL's update_min_d /
update_min_a; docs/people.md): the sonar update runs at the first control step at which the
odometry has moved d or turned a since the last update, and at no other; unset, at every step
(the paper). The oracle replays the rule on the recorded odometry poses, independently."""
import math

import numpy as np
import pytest

import wcnav
from wcnav.agent.localizers.particle import ParticleLocalizer
from wcnav.agent.navigator import Navigator
from wcnav.agent.protocol import AgentSpec
from wcnav.config import load_scenario


def _updates(scenario, overrides, steps):
    """Run the paper's navigator closed loop in the kinematic world; per step: the odometry pose
    after it and whether the localizer was updated in it."""
    calls = []

    class Spy(ParticleLocalizer):
        def update(self, ranges, fresh=None):
            calls.append(True)
            return super().update(ranges, fresh)

    env = wcnav.load(scenario, engine="kinematic", seed=0, overrides=overrides)
    spec = AgentSpec.from_scenario(load_scenario(scenario, overrides, seed=0), "kinematic")
    nav = Navigator(spec, 0, localizer=Spy)
    ts = env.reset()
    poses, updated = [], []
    for _ in range(steps):
        n = len(calls)
        action = nav(ts)
        poses.append(nav.odometry_pose)
        updated.append(len(calls) > n)
        if ts.last():
            break
        ts = env.step(action)
    return np.array(poses), np.array(updated)


@pytest.mark.parametrize("scenario", ["paper-fig4", "hallway"])
def test_the_filter_is_updated_once_the_odometry_moved_or_turned_enough(scenario):
    """Seen to fail with the reference pose taken at every step (a chair creeping 3 cm a step is
    never updated again) and with 'and' for 'or' (a turn on the spot is never updated)."""
    d, a = 0.2, math.pi / 6
    poses, updated = _updates(scenario, {"agent.localization.update_min": [d, a]}, 250)
    want, ref = [], None
    for p in poses:
        due = ref is None or math.hypot(*(p[:2] - ref[:2])) >= d or abs(math.remainder(p[2] - ref[2], 2 * math.pi)) >= a
        want.append(due)
        ref = p if due else ref
    assert updated.tolist() == want
    assert 5 < updated.sum() < len(updated) / 2        # the gate acted, and the filter still ran


def test_unset_the_filter_is_updated_every_step():
    poses, updated = _updates("paper-fig4", {}, 60)
    assert updated.all()
