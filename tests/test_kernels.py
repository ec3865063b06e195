"""The compiled kernels of issue 27 give the values of the numpy formulations they replaced, bit
for bit (the golden traces depend on it): each test computes the same thing the numpy way —
numpy's own functions (``np.median``, ``np.linspace``, ``np.sum``, ``Map.points_distance``) or the
module's kept numpy reference — on random inputs and compares with ``==``, not a tolerance.
"""
import heapq
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from wcnav import geometry
from wcnav.agent import dvz, perception, route, safety
from wcnav.config import load_scenario
from wcnav.geometry import kernels
from wcnav.world import mjc


def test_pairwise_sum_is_numpys_sum():
    """Caught: a plain running sum (differs from np.sum from 8 elements on)."""
    rng = np.random.default_rng(0)
    for n in (1, 5, 8, 9, 18, 23, 64, 100):
        for _ in range(200):
            a = rng.normal(size=n) * 10.0 ** rng.uniform(-3, 3, n)
            assert dvz._pairwise_sum(a) == np.sum(a)


def _deformation_numpy(rho, beta, u, p):
    z = dvz.Zone.for_speed(u, p)
    dh, dd_dcx, dd_db = dvz.d_h_partials(beta, z, p.cy_ratio, p.ax_ratio)
    d = np.minimum(np.maximum(rho, p.min_distance), dh)
    intruded = rho < dh
    w = math.pi / len(beta)
    I_raw = float(np.sum(np.where(intruded, w * (dh - d) / d, 0.0)))
    G = float(np.sum(np.where(intruded, w * dd_dcx / d, 0.0)))
    J_theta = float(np.sum(np.where(intruded, -w * dd_db / d, 0.0)))
    F = float(np.sum(np.where(intruded, w * dh * np.cos(beta) / (d * d), 0.0)))
    return dh, d, intruded, min(I_raw, p.max_intrusion), 2.0 * p.lambda_cx * u * G, J_theta, F, G


@pytest.mark.parametrize("sectors", [18, 7, 36])
def test_compiled_deformation_is_the_numpy_formula(sectors):
    """Caught: B_t's terms summed in another order; A**2 as pow; J_theta's sign on the sum."""
    p = load_scenario("clutter", seed=0).agent.dvz.model_copy(update={"sectors": sectors})
    rng = np.random.default_rng(sectors)
    for _ in range(500):
        rho, beta = dvz.polar_bins(rng.uniform(-1, 3, 8), rng.uniform(-3, 3, 8), sectors)
        u = rng.uniform(0.0, 1.2)
        got = dvz.deformation(rho, beta, u, p)
        want = _deformation_numpy(rho, beta, u, p)
        for g, w in zip((got.d_h, got.d, got.intruded, got.I, got.J_u, got.J_theta, got.F, got.G), want):
            assert np.array_equal(np.asarray(g), np.asarray(w))


def test_median_filter_is_np_median():
    """Caught: the even-count median as the lower middle value; the ring written before the count."""
    rng = np.random.default_rng(1)
    for window in (1, 2, 3, 4, 5):
        f = perception.RangePerception(4, "median", window)
        hist = [[] for _ in range(4)]
        for _ in range(60):
            r = np.round(rng.uniform(0.2, 3.0, 4), rng.integers(1, 4))       # ties happen
            fresh = rng.random(4) < 0.7
            out = f(r, fresh)
            for j in range(4):
                if fresh[j]:
                    hist[j] = (hist[j] + [r[j]])[-window:]
                want = float(np.median(hist[j])) if hist[j] else r[j]
                assert out[j] == want


def test_route_grid_distances_and_segments_are_numpys():
    """Caught: a pruning bound without the margin (skips a shape at equal distance); the grid's
    points as x0 + j * cell computed as arange(x0, ..., cell) (other bits). A segment clears by its
    samples exactly when ``need`` is at least a step (every clearance the navigator plans with: the
    route is the same to the bit); below, the exact distance (shapely's) must also exceed
    max(need - step/2, need/2) (issue 29's corner pinch)."""
    for seed in range(4):
        sc = load_scenario("clutter", seed=seed)
        m = geometry.Map.from_obstacles(sc.obstacles, known_only=True)
        x0, _, y0, _ = m.bounds()
        nx, ny, cell = 60, 55, 0.1
        gx, gy = np.meshgrid(x0 - 1 + cell * np.arange(nx), y0 - 1 + cell * np.arange(ny))
        want = m.points_distance(np.column_stack([gx.ravel(), gy.ravel()])).reshape(ny, nx)
        assert np.array_equal(kernels.grid_distance(x0 - 1, y0 - 1, cell, nx, ny, m.rect_polygons, m.circles), want)
        rng = np.random.default_rng(seed)
        for _ in range(100):
            a, b = rng.uniform(-4, 4, 2), rng.uniform(-4, 4, 2)
            if rng.random() < 0.3:
                k = int(rng.random() < 0.5)
                b[k] = a[k]                  # numpy's zero-step branch: a horizontal or a vertical segment
            n = max(2, int(math.ceil(math.dist(a, b) / 0.05)) + 1)
            least = float(m.points_distance(np.linspace(a, b, n)).min())
            seg = LineString([a, b])
            exact = min([seg.distance(Polygon(p)) for p in m.rect_polygons]
                        + [max(seg.distance(Point(c[:2])) - c[2], 0.0) for c in m.circles])
            for need in (least, np.nextafter(least, -1.0), 0.3):
                # the samples, and below a step (0.1) the exact distance too (issue 29's corner pinch)
                want = least > need and (need >= 0.1 or exact > max(need - 0.025, need / 2))
                assert route._segment_clears(a[0], a[1], b[0], b[1], 0.05, need, m.rect_polygons,
                                             m.circles) == want


def _dijkstra_heapq(free, weight, s, g):
    steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, math.sqrt(2.0)),
             (1, -1, math.sqrt(2.0)), (-1, 1, math.sqrt(2.0)), (-1, -1, math.sqrt(2.0))]
    ny, nx = free.shape
    dist = np.full(free.shape, np.inf)
    parent = -np.ones(free.shape + (2,), dtype=np.int64)
    dist[s] = 0.0
    todo = [(0.0, s)]
    while todo:
        d, (i, j) = heapq.heappop(todo)
        if (i, j) == g:
            break
        if d > dist[i, j]:
            continue
        for di, dj, step in steps:
            a, b = i + di, j + dj
            if not (0 <= a < ny and 0 <= b < nx and free[a, b]):
                continue
            w = step * 0.5 * (weight[i, j] + weight[a, b])
            if d + w < dist[a, b]:
                if di and dj and not (free[i + di, j] and free[i, j + dj]):
                    continue
                dist[a, b] = d + w
                parent[a, b] = (i, j)
                heapq.heappush(todo, (d + w, (a, b)))
    return dist, parent


def test_compiled_dijkstra_is_heapqs():
    """Caught: ties broken by cell in column-major order (another of the equal-cost routes)."""
    rng = np.random.default_rng(2)
    for _ in range(30):
        free = rng.random((25, 30)) < 0.8
        weight = np.round(rng.uniform(1.0, 3.0, free.shape), 1)        # many equal costs
        s, g = (1, 1), (23, 28)
        free[s] = free[g] = True
        d1, p1 = route._dijkstra(free, weight, *s, *g)
        d2, p2 = _dijkstra_heapq(free, weight, s, g)
        assert np.array_equal(d1, d2) and np.array_equal(p1, p2)


def test_dijkstra_takes_the_cheapest_path_where_the_heap_order_matters():
    """A 4 x 4 grid worked by hand: from (2, 1) to (1, 2) the diagonal costs
    sqrt(2) * (4 + 2) / 2 = 4.243, the way round through (2, 2) costs (4 + 1) / 2 + (1 + 2) / 2 = 4.0
    (scipy's Dijkstra on the same 8-connected graph agrees). A heap that pops out of order takes the
    goal off at 4.243 first. Mutant caught: the sift-down's child ``2 * k + 1`` -> ``2 * k ** 1``
    (children 2k, 2k + 1: found by a search of 20 000 small random grids, where it changed the cost
    grid in 4 %, the goal's path in 3 and its cost in one — not equivalent)."""
    from scipy.sparse import lil_matrix
    from scipy.sparse.csgraph import dijkstra
    free = np.array([[1, 1, 1, 0], [1, 1, 1, 0], [1, 1, 1, 1], [1, 0, 1, 1]], bool)
    weight = np.array([[6.0, 4.0, 1.0, 7.0], [8.0, 6.0, 2.0, 4.0], [1.0, 4.0, 1.0, 6.0], [4.0, 2.0, 3.0, 4.0]])
    dist, parent = route._dijkstra(free, weight, 2, 1, 1, 2)
    assert dist[1, 2] == 4.0 and tuple(parent[1, 2]) == (2, 2) and tuple(parent[2, 2]) == (2, 1)
    ny, nx = free.shape
    graph = lil_matrix((ny * nx, ny * nx))
    for i, j in np.argwhere(free):
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            a, b = i + di, j + dj
            if not (0 <= a < ny and 0 <= b < nx and free[a, b]):
                continue
            if not (di and dj) or (free[i + di, j] and free[i, j + dj]):      # no diagonal squeeze
                graph[i * nx + j, a * nx + b] = math.hypot(di, dj) * 0.5 * (weight[i, j] + weight[a, b])
    assert dijkstra(graph.tocsr(), indices=2 * nx + 1)[1 * nx + 2] == pytest.approx(4.0, abs=1e-12)
    rng = np.random.default_rng(7)                       # and heapq's cost grid on small grids, goal anywhere
    for _ in range(200):
        ny, nx = rng.integers(2, 9, 2)
        free = rng.random((ny, nx)) < rng.uniform(0.5, 1.0)
        weight = np.round(rng.uniform(1.0, rng.uniform(1.01, 10.0), free.shape), 0)
        cells = np.argwhere(free)
        if len(cells) < 2:
            continue
        s, g = (tuple(int(v) for v in cells[rng.integers(len(cells))]) for _ in range(2))
        d1, p1 = route._dijkstra(free, weight, *s, *g)
        d2, p2 = _dijkstra_heapq(free, weight, s, g)
        assert np.array_equal(d1, d2) and np.array_equal(p1, p2)


def test_memory_sweep_is_the_numpy_sweep():
    """Caught: the start distance taken from the current sample instead of the first."""
    sc = load_scenario("clutter", seed=0)
    mon = safety.CollisionMonitor(sc.chair.footprint, geometry.Map.from_obstacles([]), sc.agent.safety)
    cfg = mon.cfg
    rng = np.random.default_rng(3)
    for _ in range(300):
        p = rng.uniform(-1.5, 1.5, (20, 2))
        rel = safety.arc(rng.uniform(-0.3, 1.0), rng.uniform(-1, 1), np.linspace(0.0, 2.0, 15))
        c, s = np.cos(rel[:, 2]), np.sin(rel[:, 2])
        qx, qy = p[None, :, 0] - rel[:, None, 0], p[None, :, 1] - rel[:, None, 1]
        local = np.stack([c[:, None] * qx + s[:, None] * qy, -s[:, None] * qx + c[:, None] * qy], axis=-1)
        d = safety.rect_distance(local, mon.rect)
        hits = (d < cfg.margin) & (d < d[0][None, :] - cfg.epsilon)
        want = hits.any(axis=1)
        got, inside = np.zeros(len(rel), bool), np.zeros(len(rel), bool)
        safety._memory_hits(p, rel, c, s, mon.rect, cfg.margin, cfg.epsilon, got, inside)
        assert np.array_equal(got, want)
        assert np.array_equal(inside, (hits & (d[0][None, :] < cfg.margin)).any(axis=1))


def test_compiled_echoes_are_the_numpy_echoes():
    """Caught: the first of equal minima replaced by the last; the beam range of NaN off-axis
    angles not taken as on-axis."""
    from wcnav.world import sensors
    sc = load_scenario("hallway", {"sensors.ultrasonic.multipath_rate": 0.5})
    world = geometry.Map.from_obstacles(sc.obstacles)
    sonar = geometry.Sonar.from_config(sc.sensors)
    crit = [sc.sensors.ultrasonic.critical_angle[ob.surface] for ob in geometry.shape_obstacles(sc.obstacles)]
    us = sensors.UltrasonicSonar(sc.sensors, crit, sc.sensors.cone_half_angle)
    rng = np.random.default_rng(4)
    for k in range(400):
        pose = [sc.start.x + rng.uniform(-1, 4), sc.start.y + rng.uniform(-1, 1), rng.uniform(-3, 3)]
        v = sonar.view(world, pose)
        if k % 2:
            v = geometry.ConeView(np.where(np.isfinite(v.near), v.near, rng.uniform(0, 4, v.near.shape)),
                                  rng.uniform(-0.6, 0.6, v.near.shape), v.near_pt, v.edge, v.origin, v.axis)
        for mp in (None, rng.random((us.n, 2)) < 0.5):
            r1, p1 = us.echoes(v, mp)
            r2, p2 = us.echoes_numpy(v, mp)
            assert np.array_equal(r1, r2) and np.array_equal(p1, p2)


def test_the_filter_is_built_once_before_the_first_step(monkeypatch):
    """Caught: the navigator reset again by the rollout and by its first timestep (three filters
    drawn before step 1 — the same particles each time, three times the work); and a reset skipped
    after a step (the second episode would start from the first one's filter)."""
    import wcnav
    from wcnav.agent import particle_filter
    built = []
    init = particle_filter.ParticleFilter.__init__

    def counting(self, *a, **k):
        built.append(1)
        init(self, *a, **k)

    monkeypatch.setattr(particle_filter.ParticleFilter, "__init__", counting)
    sc = load_scenario("paper-fig5", {"time_limit": 0.5})
    env = wcnav.load(sc, engine="kinematic", seed=0)
    agent = wcnav.make_agent(sc, seed=0)
    from wcnav.execution.rollout import rollout
    rollout(env, agent)
    assert len(built) == 1
    rollout(env, agent)                              # a new episode: a new filter
    assert len(built) == 2


def _drive_physics(sc, seed, compiled, actions):
    """Every control step's truth and observation of a scripted physics drive, with the compiled
    substep loop and cone view on or off."""
    import wcnav
    from wcnav.world import physics
    old = physics.COMPILED_SUBSTEPS, physics.COMPILED_CONE
    physics.COMPILED_SUBSTEPS = physics.COMPILED_CONE = compiled
    try:
        env = wcnav.load(sc, engine="physics", seed=seed)
        env.reset()
        rows = []
        for a in actions:
            ts = env.step(a)
            rows.append((env.ground_truth().as_dict(), {k: np.asarray(v).tolist() for k, v in ts.observation.items()}))
            if ts.last():
                break
        return rows
    finally:
        physics.COMPILED_SUBSTEPS, physics.COMPILED_CONE = old


@pytest.mark.skipif(not mjc.AVAILABLE, reason="no libmujoco found")
def test_compiled_substeps_are_the_python_loop():
    """Caught: the firing test without its 1e-6 (a firing one physics step late); a step that reads
    the contact list not counted (the sonar's schedule one step behind). (The contact flag the loop
    clears over contact-free steps is cleared anyway by the step that separates: the footprint
    passes through the contact gate.)"""
    bump = [(4.0, 4.0)] * 40 + [(-3.0, -3.0)] * 8 + [(4.0, 4.0)] * 14 + [(-3.0, -3.0)] * 8 + [(3.0, 4.0)] * 14
    turn = [(-3.0, 2.0)] * 6 + bump
    for model in ("ultrasonic", "ideal"):                  # ideal: no firing brings the loop back to Python
        sc = load_scenario("clutter", {"episode.end_on_collision": False, "time_limit": 40, "sensors.model": model},
                           seed=1)
        want = _drive_physics(sc, 1, False, turn)
        got = _drive_physics(sc, 1, True, turn)
        assert got == want
        assert want[-1][0]["collisions"] >= 2              # the drive bumps more than once


@pytest.mark.skipif(not mjc.AVAILABLE, reason="no libmujoco found")
def test_compiled_cone_view_is_the_python_loop():
    """Caught: the edge rays' directions taken in the other order; the sensor mask ignored (every
    sensor computed); a shape's gap written to the row of the one before; in the one-call view
    (``_cone_view``), the origins' y taken from x, and the view left unblanked. Also a firing's
    view (``cone_view(ids=...)``, in arrays the Physics keeps and reuses) against the fresh one,
    compiled and in Python: caught, the kept arrays not blanked between firings (a sensor fired
    before still seen) and the origins written only for the fired sensors."""
    import wcnav
    from wcnav.world import physics
    for name, ov in (("clutter", {}), ("hallway", {"sensors.ultrasonic.multipath_rate": 0.5})):
        sc = load_scenario(name, ov, seed=2)
        env = wcnav.load(sc, engine="physics", seed=2)
        env.reset()
        ph = env.physics
        rng = np.random.default_rng(5)
        seen = 0
        try:
            for k in range(120):
                ph.set_chair_pose([sc.start.x + rng.uniform(-1, 4), sc.start.y + rng.uniform(-1.5, 1.5),
                                   rng.uniform(-3, 3)])
                ph.forward()
                mask = None if k % 3 == 0 else rng.random(len(sc.sensors.layout)) < 0.5
                views = []
                for compiled in (True, False):
                    physics.COMPILED_CONE = compiled
                    views.append(ph.cone_view(mask))
                    ids = np.flatnonzero(np.ones(len(sc.sensors.layout), bool) if mask is None else mask)
                    if len(ids):           # (its arrays are rewritten by the next call: compared now)
                        kept = ph.cone_view(ids=ids)
                        for f in ("near", "near_off", "near_pt", "edge", "origin", "axis"):
                            assert np.array_equal(getattr(views[-1], f), getattr(kept, f), equal_nan=True), f
                for f in ("near", "near_off", "near_pt", "edge", "origin", "axis"):
                    assert np.array_equal(getattr(views[0], f), getattr(views[1], f), equal_nan=True), f
                seen += int(np.isfinite(views[0].near).sum() + np.isfinite(views[0].edge[..., 0]).sum())
        finally:
            physics.COMPILED_CONE = mjc.AVAILABLE
        assert seen > 50                                    # the cones saw things


def test_mujocos_c_declarations_are_those_the_compiled_calls_use():
    """Caught: a MuJoCo release that changes one of the four functions' parameters (a compiled call
    through a stale declaration would pass its arguments in the wrong registers)."""
    import os
    import re

    import mujoco
    header = open(os.path.join(os.path.dirname(mujoco.__file__), "include", "mujoco", "mujoco.h")).read()
    want = {"mj_step1": "void mj_step1(const mjModel* m, mjData* d);",
            "mj_step2": "void mj_step2(const mjModel* m, mjData* d);",
            "mj_geomDistance": "mjtNum mj_geomDistance(const mjModel* m, mjData* d, int geom1, int geom2, "
                               "mjtNum distmax, mjtNum fromto[6]);",
            "mj_multiRay": "void mj_multiRay(const mjModel* m, mjData* d, const mjtNum pnt[3], const mjtNum* vec, "
                           "const mjtByte* geomgroup, mjtBool flg_static, int bodyexclude, int* geomid, "
                           "mjtNum* dist, mjtNum* normal, int nray, mjtNum cutoff);"}
    for name, decl in want.items():
        found = re.search(r"MJAPI\s+(\w+\s+" + name + r"\([^)]*\);)", header)
        assert found is not None, name
        assert " ".join(found.group(1).split()) == decl


def test_ground_truth_as_dict_is_dataclasses_asdict():
    """Caught: a field left out of the shallow dict (the field list taken before the people's
    fields were added); the people as tuples (the log's JSON and its schema say lists)."""
    import dataclasses

    import wcnav
    for name, engine in (("paper-fig5", "physics"), ("hallway-people", "kinematic")):
        sc = load_scenario(name, {"time_limit": 1.0}, seed=0)
        env = wcnav.load(sc, engine=engine, seed=0)
        env.reset()
        for _ in range(5):
            env.step(np.array([2.0, 2.5]))
            gt = env.ground_truth()
            want = dataclasses.asdict(gt)
            want["wheel_angles"] = list(gt.wheel_angles)
            want["people"] = [list(p) for p in gt.people]
            got = gt.as_dict()
            assert got == want and list(got) == list(want)
            assert all(type(got[k]) is type(want[k]) for k in want)


def test_firing_schedule_is_the_numpy_formula():
    """Caught: the next firing taken as the last one's (k without its + 1); the 1 ns tolerance
    dropped from the firing test; the start test ``t1 - phase >= -1e-9`` left out."""
    from wcnav.world import sensors
    for firing, rate in (("sequential", 10.0), ("simultaneous", 10.0), ("groups", 7.0)):
        sc = load_scenario("clutter", {"sensors.ultrasonic.firing": firing, "sensors.ultrasonic.rate": rate}, seed=0)
        sch = sensors.FiringSchedule(sc.sensors)
        ph, pe = sch.phase, sch.period
        rng = np.random.default_rng(6)
        times = np.concatenate([np.arange(0, 3000) * 0.002, rng.uniform(-0.05, 30, 3000)])
        for t in times:
            k = np.floor((t - ph) / pe + 1e-9) + 1.0
            assert sch.next_after(t) == float(np.min(ph + np.maximum(k, 0.0) * pe))
        for t1 in times:
            t0 = t1 - 0.002
            want = (np.floor((t1 - ph) / pe + 1e-9) > np.floor((t0 - ph) / pe + 1e-9)) & (t1 - ph >= -1e-9)
            assert np.array_equal(sch.fired(t0, t1), want)
