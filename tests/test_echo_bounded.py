"""The filter's echo cast with bounds (issue 27, round 11) against its reference, bit for bit.

``geometry.cone.BOUNDED``: a cloud's expected echoes through ``kernels.cone_echo_bounded_cs`` (its
nearest points without branches, the beam pattern's test by ``kernels.beam_bounds``, the edge rays
over the shapes within the farthest edge echo, the incidence test by cosines); False: through
``kernels.cone_echo_culled_cs``, its reference. Every reading must be ``==``. Each test was seen
failing on the planted bugs its docstring names (planted once, numba's caches cleared, restored)."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav.agent.protocol import AgentSpec
from wcnav.config import load_scenario
from wcnav.geometry import Map, Sonar, cone, kernels


def _shapes(rng, n_rects, n_circles, size):
    """Random rectangles (kernels.RECT_COLS columns) and circles in a size x size room."""
    yaw = rng.uniform(-math.pi, math.pi, n_rects)
    yaw[rng.random(n_rects) < 0.5] = 0.0                  # walls and boxes along the axes: exact ties
    rects = np.column_stack([rng.uniform(0, size, n_rects), rng.uniform(0, size, n_rects),
                             rng.uniform(0.02, 0.3 * size, n_rects), rng.uniform(0.02, 0.3 * size, n_rects),
                             np.cos(yaw), np.sin(yaw), yaw])
    circles = np.column_stack([rng.uniform(0, size, n_circles), rng.uniform(0, size, n_circles),
                               rng.uniform(0.01, 0.2 * size, n_circles)])
    return np.ascontiguousarray(rects.reshape(-1, kernels.RECT_COLS)), np.ascontiguousarray(circles.reshape(-1, 3))


def _both(px, py, pth, sx, sy, bearing, half, rects, circles, crit, max_range, edge_range, blind):
    """The reference's and the bounded kernel's readings."""
    c, s = np.cos(pth), np.sin(pth)
    args = (px, py, pth, c, s, sx, sy, bearing, half, rects, circles, crit, max_range, edge_range, blind)
    want, got = np.empty((len(px), len(sx))), np.empty((len(px), len(sx)))
    kernels.cone_echo_culled_cs(*args, want)
    kernels.cone_echo_bounded_cs(*args, kernels.beam_bounds(max_range, edge_range, half), got)
    return want, got


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n_rects=st.integers(0, 12), n_circles=st.integers(0, 6),
       n=st.sampled_from([32, 100, 1000, 1200]), spread=st.sampled_from([0.0, 0.01, 0.1, 0.5, 2.0]),
       turn=st.sampled_from([0.0, 0.05, 0.5, 3.2]), n_sensors=st.integers(1, 5),
       max_range=st.floats(0.3, 8.0), edge_range=st.sampled_from([0.0, 1e-9, 0.1, 0.5, 0.9, 0.999999, 1.0]),
       half=st.floats(0.02, 1.5), blind=st.floats(0.0, 0.3), n_crit=st.integers(0, 20))
def test_the_bounded_echo_cast_is_the_reference(seed, n_rects, n_circles, n, spread, turn, n_sensors, max_range,
                                                edge_range, half, blind, n_crit):
    """Random rooms (rectangles at any yaw or along the axes, circles), clouds of 32-1200 poses from
    one point to 2 m spread, any headings, 1-5 sensors, any range, beam pattern, half-angle and
    critical angles (some -inf, NaN, beyond 90 deg, fewer than the shapes): every reading ==. Caught:
    the edge rays over the shapes within the least (not the farthest) edge echo of the cloud; the
    incidence shortcut's test reversed (y <= cos(crit) + margin accepted); a circle's distance not
    clamped at 0 (dc - r from inside); a pose inside a shape not read 0 (the d == 0 select dropped).
    Not caught: a circle's offset without its distance factor (fx / dc for fx d / dc; the sector
    and beam tests are the same up to rounding for any positive scale)."""
    rng = np.random.default_rng(seed)
    size = 6.0
    rects, circles = _shapes(rng, n_rects, n_circles, size)
    crit = rng.uniform(-0.5, 2.0, n_crit)
    crit[rng.random(n_crit) < 0.1] = -np.inf
    crit[rng.random(n_crit) < 0.05] = np.nan
    crit[rng.random(n_crit) < 0.2] = 0.0
    centre = rng.uniform(-0.5, size + 0.5, 2)
    px = centre[0] + rng.normal(0.0, spread, n)
    py = centre[1] + rng.normal(0.0, spread, n)
    pth = rng.uniform(-math.pi, math.pi) + rng.uniform(-turn, turn, n)
    sx, sy = rng.uniform(-0.5, 0.5, n_sensors), rng.uniform(-0.4, 0.4, n_sensors)
    bearing = rng.uniform(-math.pi, math.pi, n_sensors)
    want, got = _both(px, py, pth, sx, sy, bearing, half, rects, circles, crit, max_range, edge_range, blind)
    assert np.array_equal(got, want)


def _tan2(d, max_range, edge_range, half):
    """tan^2 of the angle off the axis where the beam pattern's range max_range edge_range^((a /
    half)^2) is d: the boundary, in numpy."""
    return np.tan(half * np.sqrt(np.log(d / max_range) / np.log(edge_range))) ** 2


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), max_range=st.floats(0.3, 8.0), edge_range=st.floats(0.01, 0.99),
       half=st.floats(0.05, 1.4))
def test_beam_bounds_decide_as_the_beam_pattern(seed, max_range, edge_range, half):
    """Points off the axis within 1e-15 to 1e-2 (relative, either side) of the beam pattern's
    boundary angle at their distance, and anywhere in the sector: where ``beam_bounds`` decides, it
    decides as the reference's exact test, ``d <= max_range * edge_range ** ((atan2(lat, along) /
    half) ** 2)`` in Python's floats; and the bounded cast, on tiny circles at those points, reads
    what the reference reads. Caught: the bin of d one too far (b + 1); the bounds without their
    widening (m = 0); the near and far ends swapped."""
    rng = np.random.default_rng(seed)
    bounds = kernels.beam_bounds(max_range, edge_range, half)
    edge_beam = max_range * edge_range
    assert bounds.shape == (2, kernels.BEAM_BINS)
    per_m = bounds.shape[1] / (max_range - edge_beam)
    d = rng.uniform(edge_beam, max_range, 4000)
    d[:50] = edge_beam + (np.arange(50) // 2 + rng.choice([1e-12, -1e-12], 50)) / per_m   # the bins' ends
    d = np.clip(d, np.nextafter(edge_beam, np.inf), max_range)
    angle = np.arctan(np.sqrt(_tan2(d, max_range, edge_range, half)))
    angle = angle * (1.0 + rng.choice([-1.0, 1.0], d.size) * 10.0 ** rng.uniform(-15, -2, d.size))
    angle[2000:] = rng.uniform(0.0, half, 2000)           # and anywhere in the sector
    angle *= rng.choice([-1.0, 1.0], d.size)
    along, lat = d * np.cos(angle), d * np.sin(angle)
    decided = np.zeros(d.size, bool)
    for k in range(d.size):
        exact = d[k] <= max_range * edge_range ** ((math.atan2(lat[k], along[k]) / half) ** 2)
        b = min(max(int((d[k] - edge_beam) * per_m), 0), bounds.shape[1] - 1)
        if lat[k] * lat[k] <= bounds[0, b] * (along[k] * along[k]):
            assert exact
            decided[k] = True
        elif lat[k] * lat[k] >= bounds[1, b] * (along[k] * along[k]):
            assert not exact
            decided[k] = True
    assert decided[2000:].mean() > 0.9                    # the bounds decide most points of a sector
    # the same points as tiny circles before one sensor at the origin, axis along x
    r = 1e-7
    circles = np.column_stack([along * (d + r) / d, lat * (d + r) / d, np.full(d.size, r)])
    z = np.zeros(1)
    for k in range(0, d.size, 40):
        want, got = _both(np.zeros(40), np.zeros(40), np.zeros(40), z, z, z, half, np.empty((0, kernels.RECT_COLS)),
                          np.ascontiguousarray(circles[k:k + 40]), np.zeros(0), max_range, edge_range, 0.0)
        assert np.array_equal(got, want)


def test_the_sonar_reads_through_the_bounded_cast_or_its_reference():
    """``Sonar.read`` of a cloud with its trig at hand takes the bounded cast when
    ``cone.BOUNDED`` and the reference when not: the same readings (a real room's map). Caught: the
    sonar's bounds built from the cone's half-angle in place of the beam pattern's edge range."""
    sc = load_scenario("clutter", seed=0)
    world = Map.from_obstacles(AgentSpec.from_scenario(sc).known_map)
    critical = np.full(world.rects.shape[0] + world.circles.shape[0], 0.4)
    sonar = Sonar.from_config(sc.sensors).with_echoes(critical, 0.5, 0.15)
    rng = np.random.default_rng(3)
    x0, x1, y0, y1 = world.bounds()
    poses = np.column_stack([rng.uniform(x0, x1, 1000), rng.uniform(y0, y1, 1000), rng.uniform(-4, 4, 1000)])
    trig = np.ascontiguousarray(np.vstack([np.cos(poses[:, 2]), np.sin(poses[:, 2])]))
    got = sonar.read(world, poses, trig=trig).copy()
    try:
        cone.BOUNDED = False
        want = sonar.read(world, poses, trig=trig).copy()
    finally:
        cone.BOUNDED = True
    assert np.array_equal(got, want)
    assert (want < sonar.max_range).mean() > 0.3          # a room that echoes
