"""The navigator's step outside the filter, round 9 (issue 27): each restructured path against the
arithmetic it replaced, to the bit. Each test names the bug it was seen to catch."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import wcnav
from wcnav import geometry
from wcnav.agent import dvz, echoes
from wcnav.config import load_scenario

_SPEEDS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@pytest.fixture(scope="module")
def nav():
    """A paper navigator (no monitor, no arbiter: ``_command`` is the wheel limit alone)."""
    return wcnav.make_agent(load_scenario("paper-fig5"), seed=0)


def _numpy_command(nav, v_left, v_right, limit):
    """``Navigator._command``'s limit as it was (numpy on the pair): (wheel speeds, rim speeds, u, r)."""
    with np.errstate(invalid="ignore", over="ignore"):
        w = np.array([v_left, v_right]) / nav.radius
        lim = min(nav.max_wheel, limit or nav.max_wheel)
        peak = float(np.max(np.abs(w)))
        if peak > lim:
            w *= lim / peak
        wheels = w * nav.radius
        u, r = 0.5 * (wheels[1] + wheels[0]), (wheels[1] - wheels[0]) / nav.track
    return w, wheels, u, r


def _same(a, b) -> bool:
    return np.asarray(a, float).tobytes() == np.asarray(b, float).tobytes()


@settings(max_examples=600, deadline=None)
@given(_SPEEDS, _SPEEDS, st.one_of(st.none(), st.floats(0.0, 20.0)))
@example(math.nan, 100.0, None)
@example(100.0, math.nan, None)
@example(-1e300, 1e300, 0.5)
@example(3.0, -3.0, None)
def test_the_commands_wheel_limit_in_floats_is_numpys(nav, v_left, v_right, limit):
    """``Navigator._command`` in plain floats (round 9) is the numpy pair it replaced: the wheel
    speeds it returns, the rim speeds ``wheels`` and (u, r), to the bit — a NaN too, which np.max
    propagates to the peak (no scaling). Caught: the peak as ``al if al >= ar else ar`` (a NaN
    left wheel and a fast right one: the right scaled, numpy scales neither), and the scale
    applied as ``wl * lim / peak`` (a last-bit change)."""
    want_w, want_wheels, want_u, want_r = _numpy_command(nav, v_left, v_right, limit)
    with np.errstate(invalid="ignore", over="ignore"):
        got = nav._command(v_left, v_right, limit)
    assert _same(got, want_w) and _same(nav.wheels, want_wheels)
    assert _same([nav.u, nav.r], [want_u, want_r])


def _points(max_side=60):
    coords = st.floats(-5.0, 5.0, allow_nan=False, width=64)
    return st.integers(0, max_side).flatmap(lambda n: st.tuples(
        hnp.arrays(np.float64, n, elements=coords), hnp.arrays(np.float64, n, elements=coords)))


def _reference_bins(px, py, n):
    rho, beta = np.full(n, np.inf), dvz._sector_centres(n).copy()
    dvz._nearest_per_sector(px, py, rho, beta)
    return rho, beta


@settings(max_examples=400, deadline=None)
@given(_points(), st.integers(1, 180), st.integers(0, 2 ** 32 - 1))
def test_points_behind_skipped_bin_as_the_reference(pts, n, seed):
    """``dvz._nearest_ahead`` (the fused DVZ call's binning, round 9: no trigonometry for points
    clearly behind) gives ``_nearest_per_sector``'s rho and beta for any points and sector count,
    among them points just behind the axle's line whose bearing rounds to -pi/2 (sector 0 for
    every count) or +pi/2 (the last sector for some counts), and inf/NaN. Caught: skipping every
    x < 0 (the point (-1e-20, -1) lost from sector 0), and the test ``-x > BEHIND * y`` without
    abs (every point behind with y < 0 skipped: that point lost too)."""
    px, py = (np.array(a, float) for a in pts)
    rng = np.random.default_rng(seed)
    k = len(px)
    tiny = -10.0 ** rng.uniform(-300, -7, 6)              # just behind: bearings that round to +-pi/2
    edge = np.concatenate([tiny, tiny, [-0.0, -0.0, -1.0, -math.inf, math.nan, -1e-7, -2e-6]])
    side = np.concatenate([np.ones(6), -np.ones(6), [1.0, -1.0, 0.0, 2.0, 1.0, 1.0, -1.0]])
    side *= rng.uniform(0.1, 5.0, len(side))
    px, py = np.concatenate([px, edge]), np.concatenate([py, side])
    order = rng.permutation(len(px)) if k else np.arange(len(px))
    px, py = np.ascontiguousarray(px[order]), np.ascontiguousarray(py[order])
    want_rho, want_beta = _reference_bins(px, py, n)
    rho, beta = np.full(n, np.inf), dvz._sector_centres(n).copy()
    dvz._nearest_ahead(px, py, rho, beta)
    assert _same(rho, want_rho) and _same(beta, want_beta)


def test_a_point_just_behind_on_the_right_is_in_the_first_sector():
    """The case the threshold is for, by hand: (-1e-20, -1) bears atan2 = -pi/2 exactly, so the
    reference bins it in sector 0 for every sector count; the skip must keep it. Caught: skipping
    every x < 0."""
    for n in (1, 18, 180):
        rho, beta = np.full(n, np.inf), dvz._sector_centres(n).copy()
        dvz._nearest_ahead(np.array([-1e-20]), np.array([-1.0]), rho, beta)
        assert rho[0] == 1.0 and beta[0] == -math.pi / 2


def test_the_fused_dvz_call_starts_each_step_with_empty_sectors():
    """``bins_and_deformation`` copies its cached empty sectors (round 9): a step with no points
    after one with points reads every sector empty (rho inf at the sector's centre). Caught:
    the cached ``_empty_sectors`` row passed to the kernel without ``.copy()`` (the last step's
    points stayed in the zone)."""
    p = load_scenario("paper-fig5").agent.dvz
    rho, beta, df = dvz.bins_and_deformation(np.array([0.5, 0.4]), np.array([0.0, 0.1]), 0.3, p)
    assert np.isfinite(rho).sum() == 2
    rho, beta, df = dvz.bins_and_deformation(np.zeros(0), np.zeros(0), 0.3, p)
    assert np.isinf(rho).all() and _same(beta, dvz._sector_centres(p.sectors)) and df.I == 0.0


def test_the_arcs_cached_offsets_and_layers_stay_the_formulas():
    """``echoes.arc_offsets`` and ``remember_arcs``' layers are computed once per cone and setting
    (round 9); a caller changing what it was given does not change the next step's. Caught:
    ``arc_offsets`` returning the cached row itself (a caller's ``+=`` moved every later arc)."""
    sc = load_scenario("clutter", seed=3)
    sonar = geometry.Sonar.from_config(sc.sensors)
    k = len(sonar.ray_x) // sonar.n
    formula = sonar.half_angle * (2.0 * np.arange(k) + 1.0 - k) / k
    a = echoes.arc_offsets(sonar)
    assert _same(a, formula)
    a += 1.0
    assert _same(echoes.arc_offsets(sonar), formula)
    assert _same(echoes._offsets(float(sonar.half_angle), k), formula)
    assert echoes.depths(0.25, 0.1) == echoes.depths.__wrapped__(0.25, 0.1) == (0.1, 0.2)
    assert _same(echoes._layers((0.1, 0.2)), [0.0, 0.1, 0.2])


def test_the_telemetrys_zone_is_the_column_stack():
    """``Navigator.telemetry``'s zone written into one array (round 9) is
    ``column_stack([d cos beta, d sin beta])`` of the deformation, along a closed loop. Caught:
    the columns' cos and sin swapped."""
    sc = load_scenario("clutter", {"time_limit": 6.0}, seed=2)
    env, agent = wcnav.load(sc, engine="kinematic", seed=2), wcnav.make_agent(sc, seed=2)
    ts, steps = env.reset(), 0
    while not ts.last():
        a = agent(ts)
        df = agent.deformation
        want = np.column_stack([df.d * np.cos(df.beta), df.d * np.sin(df.beta)])
        assert _same(agent.telemetry().zone, want)
        ts, steps = env.step(a), steps + 1
    assert steps > 30


@pytest.fixture(scope="module")
def clutter_nav():
    """A clutter room's navigator (monitor, arc echoes and DVZ memory on) after 120 kinematic steps."""
    sc = load_scenario("clutter", seed=0)
    env, agent = wcnav.load(sc, engine="kinematic", seed=0), wcnav.make_agent(sc, seed=0)
    ts = env.reset()
    for _ in range(120):
        ts = env.step(agent(ts))
    assert agent._fusable and agent.door is None
    return agent


def _zone_state(nav, rng, n_mem):
    """A random DVZ memory about the chair (odometry frame: x, y, time, explained) and filter ring."""
    x, y, _ = nav.odometry.pose
    t = 30.0
    mem = np.column_stack([x + rng.uniform(-3.0, 3.0, n_mem), y + rng.uniform(-3.0, 3.0, n_mem),
                           t - rng.uniform(0.0, 2.0 * nav.cfg.dvz.memory_time, n_mem),
                           rng.integers(0, 2, n_mem).astype(float)])
    hist = rng.uniform(0.1, nav.sonar.max_range + 1.0, nav.perception._history.shape)
    hist[rng.random(hist.shape) < 0.2] = np.nan
    return t, mem, hist, rng.integers(0, 5, nav.sonar.n)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 60), st.booleans(), st.booleans(),
       st.floats(0.0, 1.2))
def test_the_zone_in_one_call_is_the_python_steps(clutter_nav, seed, n_mem, off_map, paper, u):
    """``dvz.perceive_zone`` (round 10: the median, the explained test, the DVZ memory and what the
    readings see through, the sectors and the deformation in one compiled call) against the
    navigator's Python steps it replaces (``Navigator._zone_points`` then
    ``dvz.bins_and_deformation``), for random readings (max range, beyond it, a NaN), fresh masks,
    expected readings, memories and filter rings, in a lane (off-map points only) or not, median
    or raw: every output and the filter's ring to the bit. Caught: the explained test without the
    fresh raw reading; the echoes without ``fresh``; ``off_map`` ignored; the ring not updated."""
    nav = clutter_nav
    rng = np.random.default_rng(seed)
    n, top = nav.sonar.n, nav.sonar.max_range
    raw = rng.choice([rng.uniform(0.05, top), top, top + 0.5, np.nan], size=n, p=[0.7, 0.15, 0.1, 0.05])
    raw = np.where(np.isnan(raw), rng.uniform(0.05, top, n), raw) if seed % 3 else raw
    fresh = rng.random(n) < 0.7
    expected = rng.uniform(0.05, top, n)
    t, mem, hist, count = _zone_state(nav, rng, n_mem)
    p, sc, per = nav.cfg.dvz, nav.cfg.safety, nav.perception
    lanes, mode = nav._lanes, per.mode
    try:
        per.mode = "paper" if paper else "median"
        nav._lanes = {(float(nav.target[0]), float(nav.target[1])): None} if off_map else {}
        assert nav._in_lane == off_map
        nav._memory, per._history, per._count = mem.copy(), hist.copy(), count.copy()
        read = nav.sonar.read
        nav.sonar.read = lambda *a: (expected,)
        try:
            px, py = nav._zone_points(raw, fresh, t, None)
        finally:
            nav.sonar.read = read
        want = (nav._ranges, nav._explained, nav._memory, per._history, per._count,
                *dvz.bins_and_deformation(px, py, u, p))
        per._history, per._count = hist.copy(), count.copy()
        got = (*dvz.perceive_zone(raw, fresh, per, expected, sc.explained, mem.copy(), nav.sonar,
                                  nav.odometry.pose, t, u, p, sc.carve_margin, sc.carve_edge_range, off_map),)
        got = got[:3] + (per._history, per._count) + got[3:]
    finally:
        nav._lanes, per.mode = lanes, mode
    for a, b in zip(got[:7], want[:7]):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    dg, dw = got[7], want[7]
    for f in ("beta", "d_h", "d", "intruded"):
        assert np.asarray(getattr(dg, f)).tobytes() == np.asarray(getattr(dw, f)).tobytes(), f
    assert dg.zone == dw.zone
    assert _same([dg.I, dg.J_u, dg.J_theta, dg.F, dg.G], [dw.I, dw.J_u, dw.J_theta, dw.F, dw.G])
