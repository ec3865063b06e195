"""The agent's compiled step (issue 27, round 3) gives what its numpy references give, bit for bit:
the collision monitor's sweep, the echo memories (what a reading sees through, one point per
cell, the DVZ's recent echoes), the odometry's scalar eq. (3) and the capped clearance; and a
closed-loop run with every compiled part on is the run with every reference on, step by step.
Each test compares with ``==`` on states taken from a real clutter room (docs/history/performance-rounds.md,
"Round 3 (2026-12-23): the agent's step").
"""
import math

import numba
import numpy as np
import pytest

import wcnav
from wcnav import geometry
from wcnav.agent import echoes, particle_filter, perception, safety
from wcnav.agent.kinematics import wrap
from wcnav.agent.odometry import Odometry, motion
from wcnav.config import load_scenario
from wcnav.geometry import kernels


def _clutter_agent(steps: int = 120, seed: int = 0):
    """A clutter room's navigator after ``steps`` closed-loop kinematic steps, with its world."""
    sc = load_scenario("clutter", seed=seed)
    env, agent = wcnav.load(sc, engine="kinematic", seed=seed), wcnav.make_agent(sc, seed=seed)
    ts = env.reset()
    for _ in range(steps):
        ts = env.step(agent(ts))
        if ts.last():
            break
    return sc, agent


def test_compiled_sweep_is_the_numpy_sweep():
    """Caught (each planted once): the map's clearance cap at 0 (every shape beyond the
    footprint's own radius skipped: hits missed); a remembered point skipped within half the
    margin of the footprint; the sweep's samples as k * horizon / n (not linspace's k * step);
    the memory's start distance taken at the current sample. (A cap at the margin alone is a
    real bug this test does not see: it adds a hit only when the start is within epsilon
    beyond the margin.)"""
    sc, agent = _clutter_agent()
    mon = agent.monitor
    rng = np.random.default_rng(0)
    odom = agent.odometry.pose
    cases = []
    for k in range(1500):
        u, r = rng.uniform(-0.5, 1.0), rng.uniform(-1.5, 1.5) * (rng.random() > 0.2)
        est = agent.estimate + rng.normal(0.0, [0.8, 0.8, 1.0])
        mem = np.column_stack([odom[0] + rng.normal(0.0, 1.0, k % 40), odom[1] + rng.normal(0.0, 1.0, k % 40),
                               np.zeros(k % 40)])
        cases.append((u, r, rng.uniform(0.3, 2.0), est, rng.uniform(0.0, 0.1), mem))

    def sweep(compiled):
        old, safety.COMPILED_SWEEP = safety.COMPILED_SWEEP, compiled
        try:
            out = []
            for u, r, horizon, est, infl, mem in cases:
                mon.memory = mem
                out.append(mon.time_to_collision(u, r, horizon, est, odom, infl))
            return np.array(out)
        finally:
            safety.COMPILED_SWEEP = old

    want, got = sweep(False), sweep(True)
    assert np.array_equal(got, want)
    assert 200 < np.isfinite(want).sum() < 1400          # hits and free sweeps, both


def test_capped_clearance_is_the_clearance_below_the_cap():
    """Caught: the shapes' bound without the polygon's radius (near shapes skipped); the circles'
    bound without their radius."""
    sc = load_scenario("clutter", seed=3)
    world = geometry.Map.from_obstacles(sc.obstacles)
    local = geometry.footprint_polygon(sc.chair.footprint)
    lo, hi = np.array(world.bounds()).reshape(2, 2).T
    rng = np.random.default_rng(1)
    for _ in range(3000):
        x, y, th = rng.uniform(lo[0] - 0.5, hi[0] + 0.5), rng.uniform(lo[1] - 0.5, hi[1] + 0.5), rng.uniform(-4, 4)
        c, s = math.cos(th), math.sin(th)
        poly = np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])
        cap = rng.choice([0.05, 0.2, 1.0])
        want = kernels.clearance_at(local, x, y, th, world.rect_polygons, world.circles)
        got = kernels.clearance_below(poly, world.rects, world.rect_polygons, world.circles, cap)
        assert got == want if want < cap else got >= cap


def test_compiled_echo_memories_are_the_numpy_ones():
    """Caught: the shortcut's range test 5 cm short (points the reading does see through kept);
    the newest point of a cell replaced by the oldest."""
    sc = load_scenario("clutter", seed=0)
    sonar = geometry.Sonar.from_config(sc.sensors)
    rng = np.random.default_rng(2)
    erased = 0
    for k in range(400):
        pts = rng.uniform(-1.0, 4.5, (int(rng.integers(0, 300)), 2))
        if k % 3 == 0 and len(pts):                       # points at a reading's range, on its axis
            j = int(rng.integers(0, sonar.n))
            pts[:5] = np.column_stack([sonar.x[j] + 1.9 * math.cos(sonar.bearing[j]),
                                       sonar.y[j] + 1.9 * math.sin(sonar.bearing[j])])[:1]
        ranges = np.where(rng.random(sonar.n) < 0.2, sonar.max_range, rng.uniform(0.0, sonar.max_range, sonar.n))
        ranges[rng.integers(0, sonar.n)] = 2.0
        fresh = rng.random(sonar.n) < 0.8
        m = int(rng.integers(1, 300))
        mem = np.column_stack([rng.normal(0.0, 0.2, (m, 2)), np.arange(float(m))])
        got = []
        for compiled in (False, True):
            echoes.COMPILED = compiled
            try:
                got.append((echoes.seen_through(sonar, pts, ranges, fresh, 0.1, 0.5),
                            echoes.newest_per_cell(mem, 0.05)))
            finally:
                echoes.COMPILED = True
        assert np.array_equal(got[0][0], got[1][0]) and np.array_equal(got[0][1], got[1][1])
        erased += int(got[0][0].sum())
    assert erased > 1000


def test_the_monitors_memory_in_one_pass_is_erase_then_remember():
    """echoes.remember_arcs (the navigator's monitor memory, one compiled pass) against its
    reference, the numpy steps it replaces: seen_through, arc_points with the layers behind,
    CollisionMonitor.remember with the cell and the caps, on a random drive. Caught (each planted
    once): the erasure's margin 5 cm wide; the arcs in sensor-first order (the layers
    inside); the cap keeping the oldest points."""
    sc = load_scenario("clutter", seed=0)
    sonar = geometry.Sonar.from_config(sc.sensors)
    mon = safety.CollisionMonitor(sc.chair.footprint, geometry.Map.from_obstacles([]),
                                  sc.agent.safety.model_copy(update={"memory_points": 90}))
    rng = np.random.default_rng(11)
    memory, pose, longest, erased, cells = np.zeros((0, 3)), np.zeros(3), 0, 0, 0
    for k in range(800):
        ranges = np.where(rng.random(sonar.n) < 0.3, sonar.max_range, rng.uniform(0.1, sonar.max_range, sonar.n))
        fresh = rng.random(sonar.n) < 0.8
        keep = fresh & (rng.random(sonar.n) < 0.6)
        behind = echoes.depths(0.3, 0.1) if k % 3 == 0 else ()
        cell = 0.0 if k % 4 == 0 else 0.05
        pose = pose + rng.normal(0.0, [0.04, 0.04, 0.08])
        t = 0.1 * k
        mon.memory = memory.copy()
        if len(mon.memory):
            seen = echoes.seen_through_numpy(sonar, mon._chair_points(pose), ranges, fresh, 0.1, 0.5)
            erased += int(seen.sum())
            mon.memory = mon.memory[~seen]
        n_before = len(mon.memory)
        mon.remember(echoes.arc_points(sonar, ranges, keep, behind), pose, t, cell=cell)
        want = mon.memory
        got = echoes.remember_arcs(memory, sonar, pose, ranges, fresh, keep, behind, t, cell, 0.1, 0.5,
                                   mon.cfg.memory_time, mon.cfg.memory_radius, mon.cfg.memory_points)
        assert got.shape == want.shape and np.array_equal(got, want), k
        cells += cell > 0.0 and len(want) < n_before + len(echoes.arc_points(sonar, ranges, keep, behind))
        memory = want
        longest = max(longest, len(memory))
    assert longest == 90 and erased > 200 and cells > 50       # the cap, the erasure, points forgotten


@numba.njit(cache=False)   # fresh: numba caches do not see a change of echoes.py
def _seen_through_every_angle(pts, sx, sy, bearing, half, max_range, ranges, fresh, margin, edge_range, out):
    """echoes.seen_through_into as it was before issue 27's round 6: every angle and edge range computed."""
    for j in range(sx.shape[0]):
        if not fresh[j]:
            continue
        cb, sb = math.cos(bearing[j]), math.sin(bearing[j])
        for q in range(pts.shape[0]):
            if out[q]:
                continue
            dx, dy = pts[q, 0] - sx[j], pts[q, 1] - sy[j]
            rho = math.hypot(dx, dy)
            if rho >= ranges[j] - margin or dx * cb + dy * sb <= 0.0:
                continue
            off = abs((math.atan2(dy, dx) - bearing[j] + math.pi) % (2.0 * math.pi) - math.pi)
            free = min(ranges[j], max_range * edge_range ** ((min(off, half) / half) ** 2)) - margin
            if off <= half and rho < free:
                out[q] = True


def test_seen_through_skips_only_points_provably_out_of_the_cone():
    """The compiled seen_through's shortcut (a point whose cosine to the axis is below cos(alpha +
    1e-6) is out of the cone, its angle not computed) erases what the kernel computing every
    angle erases, on points crowded at the cones' edges (within 1e-12 to 1e-5 rad of them) and
    at the erasing range. Caught (each planted once): the slack 0 (edge points whose computed
    angle is within the cone skipped); the slack's sign reversed."""
    sc = load_scenario("clutter", seed=0)
    sonar = geometry.Sonar.from_config(sc.sensors)
    rng = np.random.default_rng(8)
    erased = edge = 0
    for k in range(300):
        j = rng.integers(0, sonar.n, 400)
        side = rng.choice([-1.0, 1.0], 400)
        eps = side * rng.choice([0.0, 1e-12, 1e-10, 1e-8, 1e-7, 1e-6, 3e-6, 1e-5, 0.1], 400) * rng.choice([-1, 1], 400)
        ang = sonar.bearing[j] + side * sonar.half_angle + eps
        rho = rng.uniform(0.05, 2.5, 400)
        pts = np.column_stack([sonar.x[j] + rho * np.cos(ang), sonar.y[j] + rho * np.sin(ang)])
        ranges = np.where(rng.random(sonar.n) < 0.2, sonar.max_range, rng.uniform(0.2, sonar.max_range, sonar.n))
        fresh = rng.random(sonar.n) < 0.9
        args = (sonar.x, sonar.y, sonar.bearing, sonar.half_angle, sonar.max_range, ranges, fresh, 0.1, 0.5)
        got = echoes.seen_through(sonar, pts, ranges, fresh, 0.1, 0.5)
        want = np.zeros(len(pts), bool)
        _seen_through_every_angle(pts, *args, want)
        assert np.array_equal(got, want), k
        erased += int(want.sum())
        edge += int((want & (np.abs(eps) <= 1e-8)).sum())
    assert erased > 5000 and edge > 1000


@pytest.mark.parametrize("name, overrides", [("paper-fig5", {}), ("clutter", {"sensors.cone": "rays"})])
def test_compiled_blocked_test_is_the_numpy_one(name, overrides):
    """navigator._blocked (the way ahead closed? one compiled pass) against Navigator._blocked's
    numpy reference, on random readings crowded at the corridor's and the stop clearance's edges
    and at the maximum range. Caught (each planted once): a cone counted in the corridor when one
    of its rays is (all: any); the maximum range's test dropped (no echo counted as near: a
    reading at the maximum range closed the way of a chair whose front it reaches)."""
    from wcnav.agent import navigator
    agent = wcnav.make_agent(load_scenario(name, overrides), seed=0)
    sonar, rng = agent.sonar, np.random.default_rng(9)
    seen = {True: 0, False: 0}
    chair = agent.front, agent.half_width
    for k in range(6000):
        # every fifth, a chair whose front and corridor every ray reaches: the range test decides
        agent.front, agent.half_width = (10.0, 10.0) if k % 5 == 4 else chair
        ranges = rng.uniform(0.0, 1.2 * sonar.max_range, sonar.n)
        ranges[rng.random(sonar.n) < 0.2] = sonar.max_range
        if k % 3 == 0:                   # at the stop clearance: x - front = stop_clearance on the axis
            j = int(rng.integers(0, sonar.n))
            ranges[j] = ((agent.front + agent.cfg.dvz.stop_clearance - sonar.x[j]) / math.cos(sonar.bearing[j])
                         + rng.choice([0.0, 1e-12, -1e-12, 1e-3]))
        want = None
        for compiled in (False, True):
            navigator.COMPILED_BLOCKED = compiled
            try:
                got = agent._blocked(ranges)
            finally:
                navigator.COMPILED_BLOCKED = True
            assert want is None or got == want, k
            want = got
        seen[want] += 1
    assert min(seen.values()) > 500


def test_sectors_and_deformation_in_one_call_are_the_two_calls():
    """dvz.bins_and_deformation (the navigator's one compiled call) against polar_bins then
    deformation, every field with ``==``, on random scans (points behind the chair, at inf, NaN,
    none) at random speeds and sector counts. Caught (each planted once): the sector centres
    filled in place (the cached centres of the next scan wrong); the zone sized for the speed's
    square root."""
    from wcnav.agent import dvz
    p = load_scenario("paper-fig5").agent.dvz
    rng = np.random.default_rng(12)
    intruded = 0
    for k in range(3000):
        q = p.model_copy(update={"sectors": int(rng.choice([p.sectors, 7, 31, 128]))})
        m = int(rng.integers(0, 60))
        px, py = rng.uniform(-1.0, 3.0, m), rng.uniform(-2.0, 2.0, m)
        if m and k % 5 == 0:
            px[rng.integers(0, m)], py[rng.integers(0, m)] = np.inf, np.nan
        u = float(rng.uniform(0.0, 1.0))
        rho, beta = dvz.polar_bins(px, py, q.sectors)
        want = dvz.deformation(rho, beta, u, q)
        got_rho, got_beta, got = dvz.bins_and_deformation(px, py, u, q)
        assert np.array_equal(got_rho, rho) and np.array_equal(got_beta, beta)
        edges = np.linspace(-math.pi / 2, math.pi / 2, q.sectors + 1)        # an empty sector: its centre
        empty = ~np.isfinite(got_rho)
        assert np.array_equal(got_beta[empty], (0.5 * (edges[:-1] + edges[1:]))[empty])
        assert got.zone == want.zone
        for f in ("beta", "d_h", "d", "intruded"):
            assert np.array_equal(getattr(got, f), getattr(want, f)), (k, f)
        for f in ("I", "J_u", "J_theta", "F", "G"):
            assert getattr(got, f) == getattr(want, f), (k, f)
        intruded += int(want.intruded.any())
    assert intruded > 1000


def test_recent_unseen_echoes_are_recent_echoes_then_seen_through():
    """perception.recent_unseen_echoes (the DVZ's memory and the erasure in one compiled call)
    against recent_echoes then seen_through and the rows dropped, on a random drive. Caught (each
    planted once): the erasure judged by the readings of every sensor (fresh ignored); the rows
    kept where seen (the mask inverted)."""
    sc = load_scenario("clutter", seed=0)
    sonar = geometry.Sonar.from_config(sc.sensors)
    rng = np.random.default_rng(13)
    memory, pose, erased, longest = np.zeros((0, 4)), np.zeros(3), 0, 0
    for k in range(800):
        ranges = np.where(rng.random(sonar.n) < 0.3, sonar.max_range, rng.uniform(0.2, sonar.max_range, sonar.n))
        fresh = rng.random(sonar.n) < 0.7
        echo = (ranges < sonar.max_range) & fresh
        explained = rng.random(sonar.n) < 0.5
        pose = pose + rng.normal(0.0, [0.05, 0.05, 0.1])
        mem, lx, ly = perception.recent_echoes(memory, sonar, ranges, echo, explained, pose, 0.05 * k, 6.0, 2.5,
                                               most=6)
        seen = echoes.seen_through(sonar, np.column_stack([lx, ly]), ranges, fresh, 0.1, 0.5)
        want = mem[~seen], lx[~seen], ly[~seen]
        got = perception.recent_unseen_echoes(memory, sonar, ranges, echo, explained, pose, 0.05 * k, 6.0, 2.5,
                                              fresh, 0.1, 0.5, most=6)
        for a, b in zip(got, want):
            assert np.array_equal(a, b), k
        erased += int(seen.sum())
        memory = want[0]
        longest = max(longest, len(memory))
    assert erased > 200 and longest == 6


def test_compiled_recent_echoes_are_the_numpy_ones():
    """Caught: the oldest `most` kept instead of the newest; the radius test on the squared distance."""
    sc = load_scenario("clutter", seed=0)
    sonar = geometry.Sonar.from_config(sc.sensors)
    rng = np.random.default_rng(5)
    memory, pose, longest = np.zeros((0, 4)), np.zeros(3), 0
    for k in range(600):
        ranges = np.where(rng.random(sonar.n) < 0.3, sonar.max_range, rng.uniform(0.2, sonar.max_range, sonar.n))
        echo = (ranges < sonar.max_range) & (rng.random(sonar.n) < 0.8)
        explained = rng.random(sonar.n) < 0.5
        pose = pose + rng.normal(0.0, [0.05, 0.05, 0.1])  # a drive: the memory fills up, then ages and leaves
        out = []
        for compiled in (False, True):
            perception.COMPILED = compiled
            try:
                out.append(perception.recent_echoes(memory, sonar, ranges, echo, explained, pose, 0.05 * k, 6.0,
                                                    2.5, most=60))
            finally:
                perception.COMPILED = True
        for a, b in zip(*out):
            assert np.array_equal(a, b)
        memory = out[0][0]
        longest = max(longest, len(memory))
    assert longest == 60                                  # the cap was reached


def test_scalar_odometry_is_eq3_and_wrap():
    """Caught: the heading wrapped before adding the turn; the wrap's -pi edge left at -pi."""
    odo = Odometry([0.0, 0.0, 0.0], 0.17, 0.56, 4096)
    rng = np.random.default_rng(6)
    for k in range(20000):
        pose = np.array([rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-3.2, 3.2)])
        if k % 50 == 0:
            pose[2] = math.pi * (1 if k % 100 else -1)
        dl, dr = float(rng.normal(0.0, 0.02)), float(rng.normal(0.0, 0.02))
        if k % 70 == 0:
            dl, dr = 0.0, 0.0
        want = motion(pose, dl, dr, odo.track)
        want[2] = wrap(want[2])
        odo.pose = pose.copy()
        assert np.array_equal(odo.update(dl, dr), want)


@pytest.mark.parametrize("seed", [100, 104])
def test_closed_loop_compiled_agent_is_the_reference_agent(seed):
    """A kinematic closed loop in a clutter room with a third of the obstacles unknown (the monitor,
    its memory and the re-planner's at work) with the compiled sweep, echo memories and recent
    echoes, the fused memories and DVZ call, the zone's step in one call (round 10), the fuzzy inference
    and the blocked test against their references: every action and telemetry equal. Caught: the newest
    point of a cell replaced by the oldest (the sweep's and the recent echoes' mutants above do
    not change these two runs: their own tests catch them)."""
    from wcnav.agent import dvz, fuzzy, navigator
    flags = [(safety, "COMPILED_SWEEP"), (echoes, "COMPILED"), (echoes, "FUSED"), (perception, "COMPILED"),
             (perception, "FUSED"), (dvz, "FUSED"), (fuzzy, "COMPILED"), (navigator, "COMPILED_BLOCKED"),
             (navigator, "FUSED_STEP")]

    def run(compiled):
        old = [getattr(m, f) for m, f in flags]
        for m, f in flags:
            setattr(m, f, compiled)
        try:
            sc = load_scenario("clutter", {"time_limit": 30.0, "generator.unknown_fraction": 0.333}, seed=seed)
            env, agent = wcnav.load(sc, engine="kinematic", seed=seed), wcnav.make_agent(sc, seed=seed)
            ts, rows, remembered = env.reset(), [], 0
            while True:
                a = agent(ts)
                tel = agent.telemetry()
                rows.append((np.asarray(a).tolist(), tel.estimate.tolist(), tel.mode, tel.events,
                             sorted(tel.scalars.items()), np.asarray(tel.weights).tolist()[:50]))
                remembered += len(agent.monitor.memory) > 0
                if ts.last() or agent.done:
                    return rows, remembered
                ts = env.step(a)
        finally:
            for (m, f), v in zip(flags, old):
                setattr(m, f, v)

    want, remembered = run(False)
    got, _ = run(True)
    assert got == want
    assert len(want) > 100 and remembered > 50            # the memories were at work


@numba.njit(cache=False)   # fresh: numba caches do not see a change of kernels.py
def _ray_rect_both_slabs(lx, ly, ldx, ldy, hx, hy, best):
    """The slab test as it was before issue 27's round 3: both slabs' divisions always done."""
    if kernels._receding(ly, ldy, hy) or kernels._receding(lx, ldx, hx):
        return best
    tmin, tmax = kernels._slab(ly, ldy, hy, -np.inf, np.inf)
    if tmin > tmax:
        return best
    tmin, tmax = kernels._slab(lx, ldx, hx, tmin, tmax)
    if tmax < tmin or tmax < 0.0:
        return best
    t = tmin if tmin > 0.0 else 0.0
    return t if t < best else best


@numba.njit(cache=False)   # fresh: numba caches do not see a change of kernels.py
def _both_ray_tests(rays, out):
    for i in range(rays.shape[0]):
        r = rays[i]
        out[i, 0] = kernels._ray_rect_local(r[0], r[1], r[2], r[3], r[4], r[5], r[6])
        out[i, 1] = _ray_rect_both_slabs(r[0], r[1], r[2], r[3], r[4], r[5], r[6])


def _random_rays(rng, n):
    """Rays (lx, ly) + t (ldx, ldy) in a rectangle's frame with half sizes (hx, hy): 5 % along each
    axis (a direction component 0), 5 % from a face's line; and the draw that chose the axis ones."""
    n = 400000
    lx, ly = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    ldx, ldy = np.cos(ang), np.sin(ang)
    axis = rng.random(n)
    ldx[axis < 0.05], ldy[(axis > 0.05) & (axis < 0.1)] = 0.0, 0.0          # rays along an axis
    hx, hy = rng.uniform(0.0, 1.5, n), rng.uniform(0.0, 1.5, n)
    edge = rng.random(n) < 0.05
    lx[edge] = hx[edge] * rng.choice([-1.0, 1.0], edge.sum())              # origins on a face's line
    return lx, ly, ldx, ldy, hx, hy, axis


def test_slab_entry_first_is_both_slabs():
    """The ray-rectangle test that stops at a slab's entry beyond the best range gives the full
    test's range. Caught: the y slab's entry taken as its exit for ld > 0; the early stop at an
    entry beyond half the best range."""
    rng = np.random.default_rng(7)
    lx, ly, ldx, ldy, hx, hy, _ = _random_rays(rng, 400000)
    best = rng.choice([4.0, 1.0, 0.3], len(lx))
    rays = np.column_stack([lx, ly, ldx, ldy, hx, hy, best])
    out = np.empty((len(lx), 2))
    _both_ray_tests(rays, out)
    assert np.array_equal(out[:, 0], out[:, 1])
    assert 0.1 < np.mean(out[:, 0] < best) < 0.9                            # hits and misses


@numba.njit(cache=False, error_model="numpy")   # the branch-free tests divide by 0 and discard it
def _first_hits_both_ways(rays, out):
    for i in range(rays.shape[0]):
        lx, ly, ldx, ldy, hx, hy = rays[i, :6]
        out[i, 0] = kernels._ray_rect_local(lx, ly, ldx, ldy, hx, hy, np.inf)
        out[i, 1] = kernels._rect_first_hit(lx, ly, ldx, ldy, hx, hy)
        out[i, 2] = kernels._ray_circle(lx, ly, ldx, ldy, hx, np.inf)
        out[i, 3] = kernels._circle_first_hit(lx, ly, ldx, ldy, hx)


def test_branch_free_first_hits_are_the_ray_tests():
    """The shape-by-shape cast's first hits without a branch (issue 27, round 8:
    ``kernels._rect_first_hit``, ``_circle_first_hit``) are the reference ray tests' (``_ray_rect_local``,
    ``_ray_circle``), with ``==``: random rays about rectangles and circles, origins inside, rays along
    an axis (a slab's quotient by 0) and origins on a face's line. Caught (each planted once): a slab
    along its axis taken as the whole line whether the origin is inside it or not; an origin inside
    read as its negative entry (the clamp to 0 dropped); a circle's ray leaving it (b >= 0) read as
    a hit."""
    lx, ly, ldx, ldy, hx, hy, axis = _random_rays(np.random.default_rng(17), 400000)
    ldx[(axis > 0.1) & (axis < 0.12)] = -0.0                                 # and along -0
    out = np.empty((len(lx), 4))
    _first_hits_both_ways(np.column_stack([lx, ly, ldx, ldy, hx, hy]), out)
    assert np.array_equal(out[:, 1], out[:, 0])
    assert np.array_equal(out[:, 3], out[:, 2])
    for t in (out[:, 0], out[:, 2]):
        assert 0.05 < np.mean(t == 0.0) < 0.5 and 0.1 < np.mean(np.isinf(t)) < 0.9   # inside, hits and misses


@pytest.mark.parametrize("name, seed", [("clutter", 0), ("paper-fig5", 0), ("hallway", 0), ("clutter", 7)])
def test_culled_cone_is_the_cone(name, seed):
    """The particle filter's cast with each sensor's shapes culled to those the cloud can read
    (kernels.cone_culled) reads what the full loop (kernels.cone) reads, for the filter's own
    clouds and wider ones, some partly inside obstacles. Caught: the behind test without the
    origins' spread radius; the range test without it; the spread of the axes not counted (a
    cone turned away from the mean axis culls what it sees). Since round 8 of issue 27 the culled
    cast goes shape by shape (every part of a shape's reading computed, none skipped): caught
    there, the -alpha edge ray cast along +alpha; a circle's in-sector test on the vector from it."""
    sc = load_scenario(name, seed=seed)
    world = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
    sonar = geometry.Sonar.from_config(sc.sensors)
    x0, x1, y0, y1 = world.bounds()
    rng = np.random.default_rng(8)
    for k in range(120):
        centre = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-4, 4))
        spread = (0.02, 0.1, 0.5, 2.0)[k % 4]
        n = int(rng.choice([32, 200, 1000]))
        poses = centre + rng.normal(0.0, [spread, spread, spread], (n, 3))
        cols = [np.ascontiguousarray(poses[:, i]) for i in range(3)]
        want, got = np.empty((n, sonar.n)), np.empty((n, sonar.n))
        args = (sonar.x, sonar.y, sonar.bearing, sonar.half_angle, world.rects, world.circles, sonar.max_range)
        kernels.cone(*cols, *args, want)
        kernels.cone_culled(*cols, *args, got)
        assert np.array_equal(got, want)
    assert sonar.read(world, poses).tolist() == want.tolist()                # the filter's path
    assert sonar.read(world, poses, trig=_trig(poses)).tolist() == want.tolist()   # with its headings' trig


def _trig(poses):
    """The cosines and sines (2, N) of the headings of ``poses``, by numpy."""
    return np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])


@pytest.mark.parametrize("name, seed, overrides", [("paper-fig5", 0, {}), ("clutter", 0, {}),
                                                   ("doorways", 7, {"sensors.model": "ultrasonic"})])
def test_the_filters_shared_trig_is_numpys(name, seed, overrides):
    """The particle filter takes each particle's cos and sin once (its motion model, the cast, the
    estimate and the covariance share them, ParticleFilter._heading_trig): at every step of a
    closed loop (resampling included) they are np.cos / np.sin of the particles' headings, and the
    reference estimate (``particle_filter.FUSED`` off) is the formula of before (w @ np.sin(th),
    w @ np.cos(th)), bit for bit; the fused one (round 7) within 1e-12 of it. Caught (each
    planted once): the trig not gathered with the particles at resampling; gathered without
    np.ascontiguousarray (its rows strided: BLAS sums a strided dot in another order, paper-fig5's
    heading 1 ulp off at step 13); the moved particles' trig taken before their heading is wrapped
    (a heading past pi: the same cos and sin but for rounding)."""
    sc = load_scenario(name, overrides, seed=seed)
    env, agent = wcnav.load(sc, engine="kinematic", seed=seed), wcnav.make_agent(sc, seed=seed)
    ts, resampled = env.reset(), 0
    for _ in range(200):
        ts = env.step(agent(ts))
        pf = agent.pf
        p = pf.particles
        assert np.array_equal(pf._heading_trig(), _trig(p))
        w = pf.weights
        want = np.array([w @ p[:, 0], w @ p[:, 1], np.arctan2(w @ np.sin(p[:, 2]), w @ np.cos(p[:, 2]))])
        particle_filter.FUSED = False             # the reference estimate: the formula, bit for bit
        try:
            assert np.array_equal(pf.estimate(w), want)
        finally:
            particle_filter.FUSED = True
        got = pf.estimate(w)                      # the fused one (round 7): within rounding
        assert np.abs(got[:2] - want[:2]).max() <= 1e-12 and abs(wrap(got[2] - want[2])) <= 1e-12
        resampled += pf.resampled
        if ts.last():
            break
    assert resampled > 3


def _filter_clouds(name: str, seed: int, steps: int, every: int):
    """The particle filter's clouds of a kinematic closed loop with the ultrasonic sonar (the filter
    expects its echoes, as in physics), every ``every`` steps; with the filter's echo sonar and map."""
    sc = load_scenario(name, {"sensors.model": "ultrasonic"}, seed=seed)
    env, agent = wcnav.load(sc, engine="kinematic", seed=seed), wcnav.make_agent(sc, seed=seed)
    loc = agent.localizer
    assert loc.sonar.echo is not None
    ts, clouds = env.reset(), []
    for k in range(steps):
        ts = env.step(agent(ts))
        if k % every == 0:
            clouds.append(loc.pf.particles.copy())
        if ts.last():
            break
    return loc.sonar, loc.known_map, clouds


@pytest.mark.parametrize("name, seed", [("clutter", 0), ("doorways", 7), ("paper-fig3", 1)])
def test_culled_echo_is_the_echo(name, seed):
    """The filter's expected echoes with each sensor's shapes culled to those the cloud can echo
    (kernels.cone_echo_culled, the default from CULL_MIN_POSES poses) read what the loop over every
    shape (kernels.cone_echo) reads: the filter's own clouds of a closed loop, wider clouds around
    them and around random poses, some inside obstacles, every sensor or some. Since issue 27's
    round 8 the culled cast goes shape by shape and takes each cone's axis and edge directions by
    the addition formula (kernels.cone_echo takes libm's cos and sin of the angles), so the two agree
    to rounding, not bit for bit: within 1e-9 m (no echo gained or lost; measured 1.8e-13 m at most,
    4.5 % of 1.8 million readings not equal), and most readings equal. Caught (each planted once):
    the critical angles of the whole map passed with the culled shapes (a shape's index is no longer
    its angle's); the range cull without the origins' spread radius; the behind test without the
    cone's half-angle (every axis within 90 deg of the mean axis); since round 8, a rectangle's hit
    normal along y reversed; the beam pattern's range not applied beyond the edge's range."""
    sonar, world, clouds = _filter_clouds(name, seed, 160, 8)
    crit, edge_range, blind = sonar.echo
    x0, x1, y0, y1 = world.bounds()
    rng = np.random.default_rng(9)
    cases = [(c, None) for c in clouds]
    for k in range(160):
        spread = (0.02, 0.1, 0.5, 2.0)[k % 4]
        if k % 2:
            centre = clouds[k % len(clouds)].mean(axis=0)
        else:
            centre = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-4, 4)])
        n = int(rng.choice([32, 200, 1000]))
        sensors = rng.random(sonar.n) < 0.7 if k % 3 == 0 else None
        cases.append((centre + rng.normal(0.0, [spread, spread, (0.05, 0.3, 1.0, 3.0)[k % 4]], (n, 3)), sensors))
        turn = rng.uniform(1.0, 1.5)                      # headings up to 57-86 deg either side: the behind test's edge
        cases.append((centre + np.column_stack([rng.normal(0.0, 0.05, (n, 2)), rng.uniform(-turn, turn, n)]), None))
    differ = equal = total = 0
    for poses, sensors in cases:
        use = np.ones(sonar.n, bool) if sensors is None else sensors
        cols = [np.ascontiguousarray(poses[:, i]) for i in range(3)]
        args = (sonar.x[use], sonar.y[use], sonar.bearing[use], sonar.half_angle, world.rects, world.circles, crit,
                sonar.max_range, edge_range, blind)
        want, got = np.empty((len(poses), int(use.sum()))), np.empty((len(poses), int(use.sum())))
        kernels.cone_echo(*cols, *args, want)
        kernels.cone_echo_culled(*cols, *args, got)
        assert np.abs(got - want).max(initial=0.0) <= 1e-9
        equal += int((got == want).sum())
        total += got.size
        assert np.array_equal(sonar.read(world, poses, sensors=sensors), got)       # the filter's path
        assert np.array_equal(sonar.read(world, poses, sensors=sensors, trig=_trig(poses)), got)
        cone = sonar.with_cone("exact")
        cone.echo = None
        differ += int((np.abs(cone.read(world, poses, sensors=sensors) - want) > 1e-9).sum())
    assert differ > 0                                     # the echoes are not the plain cone's
    assert equal > 0.9 * total                            # rounding apart, not another formula


def test_memory_at_the_estimate_in_one_pass_is_the_two_frame_changes():
    """``echoes.odometry_to_world`` (the monitor's memory, kept in the odometry frame, placed at the
    estimate in one compiled pass) against ``CollisionMonitor._chair_points``'s numpy then
    ``Navigator._at_estimate``, and the compiled ``_chair_points`` (``echoes.to_chair``) against its
    numpy, with ``==``: a real clutter room's memory and 2000 random ones, poses near +-pi included.
    Caught: the odometry's rotation transposed (R(theta) for R(-theta)); the estimate's sine term's
    sign; the chair frame's lateral sign; the empty memory's shortcut (round 10) as ``np.empty(0)``."""
    sc = load_scenario("clutter", {"generator.unknown_fraction": 0.333}, seed=104)
    env, agent = wcnav.load(sc, engine="kinematic", seed=104), wcnav.make_agent(sc, seed=104)
    ts = env.reset()
    while len(agent.monitor.memory) < 10 and not ts.last():
        ts = env.step(agent(ts))
    rng = np.random.default_rng(5)
    cases = [(agent.monitor.memory, agent.odometry.pose, agent.estimate)]
    for k in range(2000):
        mem = np.column_stack([rng.uniform(-8, 8, (k % 40, 2)), rng.uniform(0, 30, k % 40)])
        cases.append((mem, np.array([*rng.uniform(-8, 8, 2), rng.uniform(-math.pi, math.pi)]),
                      np.array([*rng.uniform(-8, 8, 2), math.pi * (1 - 2 * (k % 2)) if k % 7 == 0
                                else rng.uniform(-math.pi, math.pi)])))
    assert len(cases[0][0]) > 0                          # the room's memory holds echoes
    for mem, odom, est in cases:
        agent.monitor.memory, agent.estimate = mem, est
        echoes.FUSED = False
        try:
            chair = agent.monitor._chair_points(odom)
            want = agent._at_estimate(chair)
        finally:
            echoes.FUSED = True
        got = echoes.odometry_to_world(mem, odom, est)
        assert got.shape == want.shape and np.array_equal(got, want)
        got = agent.monitor._chair_points(odom)
        assert got.shape == chair.shape and np.array_equal(got, chair)
