"""The motion model's fused pass (issue 27, round 10) against its reference, bit for bit.

``odometry.FUSED``: the per-wheel model's common case in one compiled pass that draws its own normals
(``wcnav.agent.draws``: numpy's ziggurat on the generator's own bit generator) and takes each moved
heading's cosine and sine by one ``sincos``. False: numpy's ``standard_normal((N, 2))`` into an array,
then ``_move_wheels`` with ``math.cos`` and ``math.sin``. Each test was seen failing on the planted bug
its docstring names (planted once, then restored)."""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav.agent import draws, odometry


@pytest.mark.parametrize("seed", [0, 1, 20261225])
def test_the_compiled_draws_are_numpys_standard_normal(seed):
    """3 x 10^6 draws == ``Generator.standard_normal``'s, and the generator is left in the same state
    (its next draw the same). Planted: the wedge's test skipped (every draw returned at its layer's
    first test); the tail's sign taken from bit 7 instead of bit 8 of ``rabs`` (the rare tail branch).
    (``rabs <= ki_double[idx]`` for ``<`` was not caught: equality has probability 2^-52 a draw.)"""
    ref, mine = np.random.default_rng(seed), np.random.default_rng(seed)
    src = draws.bit_source(mine)
    for _ in range(3):
        want = ref.standard_normal(10 ** 6)
        got = np.empty(10 ** 6)
        draws.standard_normals(src, got)
        assert np.array_equal(got, want)
    assert mine.bit_generator.state == ref.bit_generator.state
    assert mine.random() == ref.random()


@numba.njit(cache=True)
def _sincos_all(x, c, s):
    for i in range(x.shape[0]):
        c[i], s[i] = odometry.sincos(x[i])


def test_sincos_is_libms_cos_and_sin():
    """libm's ``sincos`` == its ``cos`` and ``sin`` (``math``'s) on 4 x 10^6 headings in [-pi, pi] (the
    particles'), the edges of glibc's branches (|x| near 0.855469 and 2.426265, 2^-26, 2^-27) and
    10^6 arguments up to 10^4. Planted: the tuple returned as (sin, cos)."""
    g = np.random.default_rng(3)
    edges = np.array([0.855469, 2.426265, 2.0 ** -26, 2.0 ** -27, math.pi, math.pi / 2, 0.0, 1e-300])
    near = (edges[:, None] * (1.0 + np.linspace(-1e-6, 1e-6, 2001))[None, :]).ravel()
    x = np.concatenate([g.uniform(-math.pi, math.pi, 4 * 10 ** 6), near, -near, g.uniform(-1e4, 1e4, 10 ** 6)])
    c, s = np.empty_like(x), np.empty_like(x)
    _sincos_all(x, c, s)
    assert np.array_equal(c, np.array([math.cos(v) for v in x[:200000]] + list(np.cos(x[200000:]))))
    assert np.array_equal(s, np.array([math.sin(v) for v in x[:200000]] + list(np.sin(x[200000:]))))


def _move(fused, particles, dl, dr, noise, seed, with_trig):
    odometry.FUSED = fused
    try:
        rng = np.random.default_rng(seed)
        trig = None
        if with_trig:
            trig = np.empty((2, len(particles)))
            odometry.heading_trig(particles, trig)
        out = noise.move(particles, dl, dr, 0.55, rng, "euler", trig=trig)
        return out, trig, rng.bit_generator.state, rng.random()
    finally:
        odometry.FUSED = True


wheel = st.floats(-0.3, 0.3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), dl=wheel, dr=wheel, a=st.floats(0.0, 0.05), b=st.floats(0.0, 0.2),
       floor=st.floats(0.0, 0.01), n=st.integers(1, 1200), with_trig=st.booleans())
def test_the_fused_motion_is_the_reference_bit_for_bit(seed, dl, dr, a, b, floor, n, with_trig):
    """WheelNoise.move with ``FUSED`` == without it: the moved particles, their cosines and sines, the
    generator's state after, for any increments, noise and cloud (headings all around the circle,
    near +-pi too). Planted: the right wheel drawn before the left (the draws swapped); var(ds) with
    ``b * d`` for ``b * d * d``; the floor's variance left out of the float arithmetic."""
    g = np.random.default_rng(seed ^ 0x5EED)
    p = np.column_stack([g.uniform(-5, 5, n), g.uniform(-5, 5, n), g.uniform(-math.pi, math.pi, n)])
    p[: n // 10, 2] = math.pi - g.uniform(0, 1e-9, n // 10)
    noise = odometry.WheelNoise(a, b, floor)
    want = _move(False, p, dl, dr, noise, seed, with_trig)
    got = _move(True, p, dl, dr, noise, seed, with_trig)
    assert np.array_equal(got[0], want[0])
    if with_trig:
        assert np.array_equal(got[1], want[1])
    assert got[2] == want[2] and got[3] == want[3]


def test_a_copied_noise_model_draws_from_its_own_generator():
    """The kept bit generator addresses belong to one generator: a deepcopy of the model (and of its
    filter, with a copied generator) forgets them and draws from the generator it is given. Planted:
    ``__getstate__`` removed (the copy drew from the original's generator: its state moved, the
    copy's did not)."""
    import copy
    noise = odometry.WheelNoise(0.01, 0.02, 0.001)
    p = np.zeros((50, 3))
    rng = np.random.default_rng(9)
    noise.move(p, 0.1, 0.1, 0.55, rng)
    twin, rng2 = copy.deepcopy((noise, rng))
    before = rng.bit_generator.state
    twin.move(p, 0.1, 0.1, 0.55, rng2)
    assert rng.bit_generator.state == before
    assert rng2.bit_generator.state != before
