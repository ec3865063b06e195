"""Angle wrapping and the inverse kinematics (eq. 3), as properties."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav.agent import kinematics

angles = st.floats(-1e4, 1e4, allow_nan=False)
speeds = st.floats(-3, 3, allow_nan=False)


@given(angles)
def test_wrap_is_in_range_and_equivalent(a):
    w = kinematics.wrap(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(st.one_of(angles, st.floats(-5 * math.pi, 5 * math.pi),
                 st.sampled_from([0.0, -0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi,
                                  math.nextafter(math.pi, 4), math.nextafter(-math.pi, -4)])))
@settings(deadline=None)          # the first call compiles
def test_compiled_wrap_is_bit_for_bit_the_numpy_wrap(a):
    """Also within a few turns, where wrap_one skips the fmod (caught: skipped for |a + pi| < 4 pi)."""
    assert math.copysign(1, kinematics.wrap_one(a)) == math.copysign(1, kinematics.wrap(a))
    assert kinematics.wrap_one(a) == kinematics.wrap(a)
    assert -math.pi < kinematics.wrap_one(a) <= math.pi


@given(speeds, speeds, st.floats(0.2, 1.0))
def test_inverse_undoes_forward(vl, vr, track):
    u, r = kinematics.forward(vl, vr, track)
    vl2, vr2 = kinematics.inverse(u, r, track)
    assert math.isclose(vl, vl2, abs_tol=1e-12) and math.isclose(vr, vr2, abs_tol=1e-12)


@given(speeds, speeds)
def test_step_is_eq3(dl, dr):
    pose = np.array([1.0, -2.0, 0.3])
    x, y, th = kinematics.step(pose, dl, dr, 0.56)
    assert math.isclose(x, 1.0 + (dl + dr) / 2 * math.cos(0.3), abs_tol=1e-12)
    assert math.isclose(y, -2.0 + (dl + dr) / 2 * math.sin(0.3), abs_tol=1e-12)
    assert math.isclose(th, 0.3 + (dr - dl) / 0.56, abs_tol=1e-12)
