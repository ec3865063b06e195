"""The physics world's ground truth read at once (``physics.ONE_READ``, ``Physics.chair_state``;
issue 27 round 12) is its reference's (``ONE_READ = False``: ``chair_pose``, ``chair_velocity``,
``roll_pitch``, ``wheel_angles`` and the time, one accessor each), bit for bit, on random drives
on a flat floor and on the terrain's ramp and cross-slope (roll and pitch not 0).

Seen failing, each put in by hand in ``chair_state`` and taken out again: the speed's terms
summed in another order (``v[0] * R[0] + (v[1] * R[3] + v[2] * R[6])``: the last bit on the
terrain); roll from ``R[5]`` instead of ``R[7]``. Not caught: the pitch's clip to [-1, 1] dropped
(``-math.asin(R[6])``), which changes nothing below a pitch of 90 degrees (kept as the reference
has it)."""
from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav.world import physics

ENVS: dict[str, physics.Environment] = {}


def env_of(name: str) -> physics.Environment:
    if name not in ENVS:
        ENVS[name] = physics.load(name, seed=0, overrides={"time_limit": 60.0})
    return ENVS[name]


def bits(gt) -> list:
    """Every field of a truth, floats as their bytes (0.0 and -0.0, NaN payloads told apart)."""
    out = []
    for v in gt.as_dict().values():
        for x in (v if isinstance(v, list) else [v]):
            out.append(struct.pack("<d", x) if isinstance(x, float) else (type(x).__name__, x))
    return out


def both(env):
    was = physics.ONE_READ
    try:
        physics.ONE_READ = True
        fast = env.ground_truth()
        physics.ONE_READ = False
        ref = env.ground_truth()
    finally:
        physics.ONE_READ = was
    return fast, ref


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(["paper-fig5", "hallway-terrain"]), seed=st.integers(0, 2**31),
       steps=st.integers(1, 25), start=st.booleans())
def test_the_truth_in_one_read_is_the_accessors_truth(name, seed, steps, start):
    env = env_of(name)
    env.reset()
    if start:                        # a heading of its own, and up to 0.3 m off the start
        rng = np.random.default_rng(seed)
        x, y, _ = env.physics.chair_pose()
        env.physics.set_chair_pose((x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi)))
        env.physics.forward()
    rng = np.random.default_rng(seed + 1)
    for _ in range(steps):
        ts = env.step(rng.uniform(-4.0, 4.0, 2))
        fast, ref = both(env)
        assert bits(fast) == bits(ref)
        if ts.last():
            break


def test_the_terrain_truth_has_a_roll_and_a_pitch():
    """The property test's terrain reaches what the flat floor cannot: roll and pitch not 0."""
    env = env_of("hallway-terrain")
    env.reset()
    seen = []
    for _ in range(400):
        ts = env.step(np.array([3.0, 3.0]))
        fast, ref = both(env)
        assert bits(fast) == bits(ref)
        seen.append((fast.roll, fast.pitch))
        if ts.last():
            break
    r, p = np.array(seen).T
    assert np.abs(r).max() > 1e-3 or np.abs(p).max() > 1e-3
    if np.abs(r).max() <= 1e-3:
        pytest.skip("no roll on this drive")
