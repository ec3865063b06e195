"""The control step outside the agent, round 8 (issue 27): each compiled or restructured path
against the reference it replaced (the flags back to it), to the bit. Each test names the bug it
was seen to catch."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from wcnav.agent import fault
from wcnav.config import load_scenario
from wcnav.world import sensors

_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(st.sampled_from([np.float64, np.float32]), hnp.array_shapes(min_dims=1, max_dims=2, max_side=40),
                  elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
       st.booleans())
def test_the_compiled_finiteness_is_numpys(a, transpose):
    """``fault._finite`` (the boundary's check of every telemetry array, each step) is
    ``np.isfinite(a).all()`` for any float array, strided too. Caught: the loop stopping one
    element short (a NaN in the last particle passed), and ``isfinite`` read as ``not isnan``
    (an inf passed)."""
    a = a.T if transpose else a
    assert fault._finite(a) == bool(np.isfinite(a).all())


def test_a_non_finite_telemetry_value_is_a_fault_at_any_position():
    """The check itself, compiled and reference: a NaN or inf anywhere in any array field ends
    the episode as agent_error, a float32 array too; huge finite values (whose sum overflows) do
    not. Caught with the planted bugs above (the last particle's NaN passed)."""
    from wcnav import Telemetry
    rng = np.random.default_rng(3)
    good = dict(estimate=np.zeros(3), estimate_cov=np.eye(3), odometry=np.zeros(3),
                particles=rng.random((50, 3)), weights=np.full(50, 0.02), zone=rng.random((7, 2)))
    try:
        for compiled in (True, False):
            fault.COMPILED_FINITE = compiled
            fault.check_telemetry(Telemetry(**good), 1, None)
            huge = {**good, "particles": np.full((50, 3), 1e308)}
            with np.errstate(over="ignore"):                # (the reference's sum overflows)
                fault.check_telemetry(Telemetry(**huge), 1, None)
            for name, value in good.items():
                for bad in (math.nan, math.inf, -math.inf):
                    for where in (0, -1):
                        v = np.array(value, dtype=np.float32 if name == "zone" else np.float64)
                        v.reshape(-1)[where] = bad
                        with pytest.raises(fault.AgentFault) as e:
                            fault.check_telemetry(Telemetry(**{**good, name: v}), 4, None)
                        assert e.value.field == f"telemetry.{name}" and "not finite" in str(e.value)
    finally:
        fault.COMPILED_FINITE = True


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.float64, st.integers(0, 12), elements=st.one_of(
           _FLOATS, st.sampled_from([0.0, -0.0, 0.5, 1.0, 3.0, 2.9999999999999996, math.inf, -math.inf, math.nan]))),
       st.floats(0.0, 1.0), st.sampled_from([3.0, 1.0, 0.5]), st.integers(0, 2**32 - 1))
def test_the_compiled_noise_is_numpys_to_the_bit(true, std, max_range, seed):
    """``noisy_ranges`` compiled after its draws (``_noisy``) gives numpy's values to the bit
    (signed zeros and NaN included) and leaves the random stream where numpy's leaves it.
    Caught: ``true <= max_range`` for ``<`` (an echo at max range made noisy), and the clip's
    lower bound written as ``x if x > 0 else 0`` (a -0.0 made 0.0, where numpy's clip keeps it:
    the kernel's first version, found by this test)."""
    got_rng, want_rng = np.random.default_rng(seed), np.random.default_rng(seed)
    try:
        sensors.COMPILED_NOISE = True
        got = sensors.noisy_ranges(true, got_rng, std, max_range)
        sensors.COMPILED_NOISE = False
        want = sensors.noisy_ranges(true, want_rng, std, max_range)
    finally:
        sensors.COMPILED_NOISE = True
    assert got.dtype == want.dtype and got.shape == want.shape
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))
    assert got_rng.random() == want_rng.random()


def test_the_compiled_noise_handles_the_edges_as_numpy():
    """The values a random draw rarely makes: an echo whose noisy value is exactly -0.0, 0, NaN
    (infinite noise), -inf, and a reading exactly at max range. Caught: the clip's lower bound as
    ``x if x > 0 else 0`` (-0.0 made 0.0), and ``x if x > 0 or x != x else 0`` likewise."""
    true = np.array([0.0, -0.0, 1.0, -np.inf, 3.0, np.nan, 2.5, np.inf])
    try:
        for seed in range(12):
            for std in (0.0, 1.0, np.inf):
                outs = []
                for compiled in (True, False):
                    sensors.COMPILED_NOISE = compiled
                    with np.errstate(invalid="ignore"):    # (-inf + inf in the reference)
                        outs.append(sensors.noisy_ranges(true, np.random.default_rng(seed), std, 3.0))
                assert np.array_equal(outs[0], outs[1], equal_nan=True), (seed, std)
                assert np.array_equal(np.signbit(outs[0]), np.signbit(outs[1])), (seed, std)
    finally:
        sensors.COMPILED_NOISE = True


_ACTIONS = st.lists(st.one_of(st.floats(-20.0, 20.0), st.sampled_from([0.0, -0.0, math.nan, math.inf, -math.inf])),
                    min_size=2, max_size=2)


@pytest.fixture(scope="module")
def worlds():
    import wcnav
    sc = load_scenario("paper-fig3", None, seed=0)
    out = {}
    for engine in ("physics", "kinematic"):
        env = wcnav.load(sc, engine=engine, seed=0)
        env.reset()
        out[engine] = env
    return sc.chair.max_wheel_speed, out


@settings(max_examples=100, deadline=None)
@given(_ACTIONS)
def test_both_worlds_command_the_clipped_action(worlds, action):
    """The action each world commands is ``np.clip(action, -w, w)`` to the bit, whether it is
    within the limit (no clip called) or not (NaN kept, -0.0 kept). Caught: the clip skipped
    (an action beyond the limit commanded as it is)."""
    w, envs = worlds
    want = np.clip(np.asarray(action, float), -w, w)
    phys = envs["physics"]
    phys.task.before_step(action, phys.physics)
    got = np.array(phys.physics.data.ctrl[:2])
    assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))
    kin = envs["kinematic"]
    kin._reset_next = False
    with np.errstate(invalid="ignore"):          # (a NaN or inf command's encoder ticks)
        kin.step(list(action))
    got = kin._wheel_speed
    assert np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got), np.signbit(want))
    kin.reset()
