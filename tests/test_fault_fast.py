"""The boundary's fast telemetry check (``fault.FAST_TELEMETRY``, issue 27 round 12) decides as the
field-by-field checks do (its reference, ``FAST_TELEMETRY = False``): the same telemetry passes, or
the same :class:`AgentFault` (field, step, value) is raised, on random telemetries built from the
shipped agents' usual form with one thing or more made wrong.

Seen failing, each put in by hand and taken out again: the weights' length not compared with the
particles' (``wts.shape == ps[:1]`` -> ``len(wts.shape) == 1``: a (9,) weights beside 10 particles
passed); the zone left out of the compiled finiteness (``and _finite(zone)`` removed: a NaN in the
zone passed); the scalars' sum test removed (an inf scalar passed); the stand-ins for absent
particles taken when the weights are given (``par is None and wts is None`` -> ``par is None``: a
weights array of any shape passed beside no particles)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav import Telemetry
from wcnav.agent import fault
from wcnav.agent.fault import AgentFault, check_telemetry

FIELDS = ("estimate", "estimate_cov", "odometry", "particles", "weights", "zone")
SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, 1.5])


@st.composite
def telemetries(draw):
    n = draw(st.integers(0, 12))
    m = draw(st.integers(0, 6))
    arrays = {"estimate": np.zeros(3), "estimate_cov": np.eye(3), "odometry": np.ones(3),
              "particles": np.zeros((n, 3)), "weights": np.full(n, 1.0 / max(n, 1)), "zone": np.zeros((m, 2))}
    broken = draw(st.sets(st.sampled_from(FIELDS), max_size=2))     # most telemetries near the usual form
    for name in FIELDS:
        a = arrays[name]
        kind = draw(st.sampled_from(["value", "shape", "dtype", "layout", "list", "none"])) if name in broken else "ok"
        if kind == "value" and a.size:
            a = a.copy()
            a.flat[draw(st.integers(0, a.size - 1))] = draw(SPECIAL)
        elif kind == "shape":
            a = draw(st.sampled_from([a.ravel(), a[..., None], np.zeros(a.shape[:-1] + (a.shape[-1] + 1,)),
                                      np.zeros((a.shape[0] + 1,) + a.shape[1:])]))
        elif kind == "dtype":
            a = a.astype(draw(st.sampled_from([np.float32, np.int64, ">f8", np.float16, object])))
        elif kind == "layout":
            a = np.asfortranarray(np.repeat(a, 2, axis=0)[::2]) if a.ndim else a
        elif kind == "list":
            a = a.tolist()
        elif kind == "none":
            a = None
        arrays[name] = a
    usual = draw(st.booleans())
    values = (st.floats(allow_nan=True, allow_infinity=True) if usual else
              st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 3), st.booleans(),
                        st.sampled_from([1e308, np.float64(2.0), "x"])))
    scalars = draw(st.dictionaries(st.sampled_from(["u", "r", "N_eff", "lost"] + ([] if usual else [3])), values,
                                   max_size=4))
    mode = draw(st.sampled_from(["goal", None] if usual else ["goal", None, 7, np.str_("avoid")]))
    events = draw(st.sampled_from([(), ("a",), ("a", "b")] if usual else [["a", "b"], ("a", 1), "ab", ("a",)]))
    arrived = draw(st.sampled_from([None, True, False] if usual else [np.bool_(True), 1, "yes", True]))
    return Telemetry(**arrays, mode=mode, events=events, scalars=scalars, arrived=arrived)


FAST_TAKEN = []


def decision(tel, step, first):
    try:
        return ("passed", check_telemetry(tel, step, first) is tel)
    except AgentFault as e:
        return ("fault", e.stop, e.field, e.step, e.value)


def reference_decision(tel, step, first):
    """:func:`decision` by the field-by-field checks alone (``FAST_TELEMETRY = False``)."""
    was = fault.FAST_TELEMETRY
    try:
        fault.FAST_TELEMETRY = False
        return decision(tel, step, first)
    finally:
        fault.FAST_TELEMETRY = was


@settings(max_examples=600, deadline=None)
@given(tel=telemetries(), step=st.integers(0, 5),
       first=st.sampled_from([None, set(), {"estimate", "odometry"}, {"estimate_cov", "zone", "mode"}]))
def test_the_fast_check_decides_as_the_field_by_field_checks(tel, step, first):
    was = fault.FAST_TELEMETRY
    try:
        fault.FAST_TELEMETRY = False
        want = decision(tel, step, first)
        fault.FAST_TELEMETRY = True
        got = decision(tel, step, first)
        FAST_TAKEN.append(fault._usual(tel))
    finally:
        fault.FAST_TELEMETRY = was
    assert got == want


def test_the_random_telemetries_took_the_fast_path_often():
    """(After the test above, in this module's order:) the examples reach the fast path's own case
    and its fall-backs both."""
    if len(FAST_TAKEN) < 100:
        pytest.skip("the property test did not run first")
    assert 0.1 < sum(FAST_TAKEN) / len(FAST_TAKEN) < 0.9


@pytest.mark.parametrize("field", FIELDS)
def test_a_non_finite_value_of_the_usual_telemetry_is_the_agents_error(field):
    """The usual form (every array given, float64) with one NaN: the fast path does not let it pass."""
    arrays = {"estimate": np.zeros(3), "estimate_cov": np.eye(3), "odometry": np.ones(3),
              "particles": np.zeros((10, 3)), "weights": np.full(10, 0.1), "zone": np.zeros((4, 2))}
    tel = Telemetry(**arrays, mode="goal", scalars={"u": 0.1})
    assert fault._usual(tel)                       # the fast path's own case
    arrays[field] = arrays[field].copy()
    arrays[field].flat[-1] = np.nan
    with pytest.raises(AgentFault, match="is not finite") as e:
        check_telemetry(Telemetry(**arrays, mode="goal", scalars={"u": 0.1}), 2, None)
    assert e.value.field == f"telemetry.{field}"


@pytest.mark.parametrize("absent", [("particles", "weights"), ("zone",), ("particles", "weights", "zone")])
def test_a_telemetry_without_particles_or_zone_takes_the_fast_path_and_decides_the_same(absent):
    """A Kalman filter's telemetry (no particles, no weights) and a first step's (no zone) are the
    fast path's too; with a NaN in the estimate, the same fault as the reference's."""
    arrays = {"estimate": np.zeros(3), "estimate_cov": np.eye(3), "odometry": np.ones(3),
              "particles": np.zeros((10, 3)), "weights": np.full(10, 0.1), "zone": np.zeros((4, 2))}
    for name in absent:
        arrays[name] = None
    tel = Telemetry(**arrays, mode="goal", scalars={"u": 0.1})
    assert fault._usual(tel)
    assert check_telemetry(tel, 1, {"estimate"}) is tel
    arrays["estimate"] = np.array([0.0, np.nan, 0.0])
    bad = Telemetry(**arrays, mode="goal", scalars={"u": 0.1})
    want = reference_decision(bad, 1, None)
    assert decision(bad, 1, None) == want and want[0] == "fault"


@pytest.mark.parametrize("weights", [np.array([0.5, np.nan]), np.zeros((2, 2)), np.zeros(3, np.float32), [0.5, 0.5]])
def test_weights_without_particles_are_checked_as_the_reference_checks_them(weights):
    """Weights given without particles are not the Kalman filter's form: the stand-ins are not
    taken, and the decision is the reference's."""
    tel = Telemetry(estimate=np.zeros(3), estimate_cov=np.eye(3), odometry=np.ones(3), weights=weights,
                    zone=np.zeros((4, 2)), mode="goal", scalars={"u": 0.1})
    assert decision(tel, 1, None) == reference_decision(tel, 1, None)
