"""Field-standard metrics against oracles no one here wrote: evo (its Python API and its command
line, on the TUM files ``wcnav export`` writes) for every trajectory metric it defines, shapely
and a brute-force grid relaxation for the shortest path, an analytic tangent-arc-tangent length,
plain numpy for SPL and the comfort metrics, filterpy and chi-square draws for NEES/ANEES."""
from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import wcnav
from wcnav import cli, geometry
from wcnav import logs as L
from wcnav.agent.kinematics import wrap
from wcnav.config import Cylinder, Wall
from wcnav.logs import reader
from wcnav.metrics import consistency, localization, navigation

evo = pytest.importorskip("evo")
from evo import main_ape, main_rpe  # noqa: E402
from evo.core import metrics as evo_metrics  # noqa: E402
from evo.core.trajectory import PosePath3D  # noqa: E402
from evo.core.units import Unit  # noqa: E402
from evo.tools import file_interface  # noqa: E402

PR = evo_metrics.PoseRelation
REL = 1e-9


@pytest.fixture(scope="module", params=["kinematic", "physics"])
def run(request, tmp_path_factory):
    """A whole paper-fig3 run of each engine (it reaches the target after 6 m: pairs 5 m apart
    exist), its log exported to TUM files."""
    out = tmp_path_factory.mktemp(request.param)
    result = wcnav.run("paper-fig3", engine=request.param, seed=0, out=out / "run", plot=False,
                       log_particles="none")
    assert result["metrics"]["reached_target"] and result["metrics"]["path_length_m"] > 5.5
    assert cli.main(["export", str(out / "run" / "run.mcap"), "--format", "tum", "--out", str(out / "tum")]) == 0
    log = reader.read(out / "run" / "run.mcap", topics=[L.AGENT_STATE, L.GROUND_TRUTH, L.OBSERVATION])
    return {"dir": out, "tum": out / "tum", "result": result, "log": log, "trace": log.trace().arrays()}


def _evo_values(tum: Path, name: str, key: str) -> dict:
    ref = file_interface.read_tum_trajectory_file(tum / "truth.tum")
    est = file_interface.read_tum_trajectory_file(tum / name)

    def ape(rel, **kw):
        return main_ape.ape(copy.deepcopy(ref), copy.deepcopy(est), rel, **kw).stats

    def rpe(rel, d, all_pairs):
        return main_rpe.rpe(copy.deepcopy(ref), copy.deepcopy(est), rel, delta=d, delta_unit=Unit.meters,
                            all_pairs=all_pairs, pairs_from_reference=True).stats

    trans = ape(PR.translation_part)
    out = {f"{key}_ape_trans_rmse_m": trans["rmse"], f"{key}_ape_trans_mean_m": trans["mean"],
           f"{key}_ape_trans_max_m": trans["max"], f"{key}_ape_rot_rmse_deg": ape(PR.rotation_angle_deg)["rmse"],
           f"{key}_rpe_trans_1m_rmse_m": rpe(PR.translation_part, 1.0, False)["rmse"],
           f"{key}_rpe_rot_1m_rmse_deg": rpe(PR.rotation_angle_deg, 1.0, False)["rmse"]}
    if key == "odom":
        out["odom_ape_trans_rmse_origin_m"] = ape(PR.translation_part, align_origin=True)["rmse"]
    for d in localization.DRIFT_DISTANCES:
        out[f"{key}_drift_pct_{d:g}m"] = 100.0 * rpe(PR.translation_part, d, True)["mean"] / d
        out[f"{key}_rot_drift_deg_per_m_{d:g}m"] = rpe(PR.rotation_angle_deg, d, True)["mean"] / d
    return out


@pytest.mark.parametrize("track", [("odometry.tum", "odom"), ("estimate.tum", "est")])
def test_every_evo_metric_in_result_json_agrees_with_evo_on_the_exported_files(run, track):
    name, key = track
    ours = run["result"]["metrics"]
    want = _evo_values(run["tum"], name, key)
    assert set(want) <= set(ours)
    for k, v in want.items():
        assert ours[k] == pytest.approx(float(v), rel=REL, abs=0), k
    # the former RMSE keeps its meaning: it is evo's APE translation RMSE
    assert ours[f"{key}_rmse_m"] == pytest.approx(want[f"{key}_ape_trans_rmse_m"], rel=REL)
    assert ours["path_length_m"] == pytest.approx(
        file_interface.read_tum_trajectory_file(run["tum"] / "truth.tum").path_length, rel=REL)


def test_the_documented_evo_commands_reproduce_the_numbers(run, tmp_path):
    """docs/metrics.md gives evo commands: run two of them as a user would, read evo's results."""
    ours = run["result"]["metrics"]
    bindir = Path(sys.executable).parent
    tum = run["tum"]
    cases = [(["evo_ape", "tum", tum / "truth.tum", tum / "odometry.tum", "--align_origin"], "rmse",
              ours["odom_ape_trans_rmse_origin_m"]),
             (["evo_rpe", "tum", tum / "truth.tum", tum / "estimate.tum", "-d", "5", "-u", "m", "--all_pairs",
               "--pairs_from_reference"], "mean", ours["est_drift_pct_5m"] * 5 / 100)]
    for i, (cmd, stat, value) in enumerate(cases):
        res = tmp_path / f"r{i}.zip"
        cmd = [str(bindir / cmd[0])] + [str(c) for c in cmd[1:]] + ["--save_results", str(res), "--no_warnings"]
        subprocess.run(cmd, check=True, capture_output=True)
        assert file_interface.load_res_file(res).stats[stat] == pytest.approx(value, rel=REL, abs=0)


def test_the_log_and_trace_npz_keep_what_every_metric_needs(run):
    """Recomputed from trace.npz the metrics are result.json's exactly; from the MCAP log too, but
    for the time steps (integer nanoseconds there) in the finite differences."""
    from wcnav.metrics import run as metrics
    res = run["result"]["metrics"]
    sc = run["log"].scenario()
    z = dict(np.load(run["dir"] / "run" / "trace.npz"))
    again = metrics.field_metrics(z, sc, res["reached_target"])
    assert len(again) == 30 and again == {k: res[k] for k in again}
    from_log = metrics.field_metrics(run["trace"], sc, res["reached_target"])
    assert from_log.keys() == again.keys()
    assert all(from_log[k] == pytest.approx(v, rel=1e-9) for k, v in again.items())
    # the particle filter's covariance is kept: the consistency metrics are recomputed from it
    assert run["result"]["unavailable"] == [] and np.isfinite(z["estimate_cov"]).all()
    assert consistency.metrics("est", z["estimate"], z["estimate_cov"], z["truth"]) == \
        {k: res[k] for k in ("est_anees", "est_nees_in_95_frac")}
    assert z["action"].shape == (len(z["t"]), 2)


def test_tum_files_hold_every_step_at_full_precision(run):
    a = run["trace"]
    for name, field in (("truth.tum", "truth"), ("odometry.tum", "odom"), ("estimate.tum", "estimate")):
        rows = [line.split() for line in (run["tum"] / name).read_text().splitlines() if not line.startswith("#")]
        assert len(rows) == len(a["t"]) and all(len(r) == 8 for r in rows)
        m = np.array(rows, float)
        assert np.array_equal(m[:, 0], a["t"]) and np.array_equal(m[:, 1:3], a[field][:, :2])
        assert np.all(m[:, 3:6] == 0.0)
        assert np.allclose(np.linalg.norm(m[:, 4:], axis=1), 1.0, rtol=0, atol=1e-15)
        yaw = 2 * np.arctan2(m[:, 6], m[:, 7])
        assert np.allclose(wrap(yaw - a[field][:, 2]), 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("content", [None, b"", b"not an mcap file"])
def test_export_of_a_bad_file_is_one_line_and_exit_2(tmp_path, capsys, content):
    p = tmp_path / "x.mcap"
    if content is not None:
        p.write_bytes(content)
    assert cli.main(["export", str(p), "--format", "tum", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0]


# --------------------------------------------------------------------------- evo on random tracks
def _track(draw_steps, rng):
    """A planar track with stops (repeated poses) and headings far beyond +-pi."""
    n = len(draw_steps)
    v = np.array(draw_steps)
    th = np.cumsum(rng.normal(0, 0.3, n)) + rng.uniform(-10, 10)
    x = np.cumsum(v * np.cos(th))
    y = np.cumsum(v * np.sin(th))
    return np.column_stack([x, y, th])


def _evo_path(p):
    q = np.column_stack([np.cos(p[:, 2] / 2), np.zeros(len(p)), np.zeros(len(p)), np.sin(p[:, 2] / 2)])
    return PosePath3D(np.column_stack([p[:, :2], np.zeros(len(p))]), q)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0.25, 0.5, 1.0, 1.5, 2.5]), min_size=1, max_size=12))
@example([2.5])
@example([1.0, 1.5])
def test_all_pairs_exactly_at_the_tolerance_agree_with_evo(steps):
    """All pairs on straight tracks whose path lengths are exact binary fractions, so that a pair lies
    exactly ``delta * tol`` from ``delta`` (delta 2 m, tol 0.25: 1.5 and 2.5 m of path): evo keeps it
    (it drops a pair only beyond the tolerance), the last pose's pair included. The random tracks of
    the test below never land on the boundary. Mutants killed (the audit's round 12, each put in by
    hand and seen failing): ``ahead[k] <= delta * tol`` -> ``<``, and ``range(len(dist) - 1)`` ->
    ``range(len(dist) - 2)`` (the pair of the last step left out)."""
    x = np.concatenate([[0.0], np.cumsum(steps)])
    ref = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    pairs = localization.pairs_by_distance(ref, 2.0, all_pairs=True, tol=0.25)
    try:
        want = evo_metrics.id_pairs_from_delta(_evo_path(ref).poses_se3, 2.0, Unit.meters, 0.25, True)
    except evo_metrics.filters.FilterException:
        want = []
    assert [tuple(p) for p in pairs.tolist()] == [tuple(p) for p in want]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.sampled_from([0.0, 0.0, 0.05, 0.1, 0.2, 0.33]), min_size=20, max_size=120),
       st.integers(0, 2 ** 31))
def test_rpe_and_pairs_agree_with_evo_on_random_tracks(steps, seed):
    rng = np.random.default_rng(seed)
    ref = _track(steps, rng)
    est = ref + rng.normal(0, [0.05, 0.05, 0.05], ref.shape) + np.array([0.1, -0.2, 3.0])
    for d, all_pairs in ((1.0, False), (1.0, True), (2.5, True)):
        pairs = localization.pairs_by_distance(ref, d, all_pairs=all_pairs)
        try:
            want = evo_metrics.id_pairs_from_delta(_evo_path(ref).poses_se3, d, Unit.meters, 0.1, all_pairs)
        except evo_metrics.filters.FilterException:
            want = []
        assert [tuple(p) for p in pairs.tolist()] == [tuple(p) for p in want]
        if not want:
            continue
        for rel, mine in ((PR.translation_part, 0), (PR.rotation_angle_deg, 1)):
            m = evo_metrics.RPE(rel, d, Unit.meters, 0.1, all_pairs, pairs_from_reference=True)
            m.process_data((_evo_path(ref), _evo_path(est)))
            np.testing.assert_allclose(localization.rpe(est, ref, pairs)[mine], m.error, rtol=1e-9, atol=1e-12)
    m = evo_metrics.APE(PR.rotation_angle_deg)
    m.process_data((_evo_path(ref), _evo_path(est)))
    np.testing.assert_allclose(localization.ape_rotation_deg(est, ref), m.error, rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------- shortest path / SPL
def _shapely_free(world_obstacles, grid, radius):
    import shapely
    from shapely.geometry import LineString, Point
    shapes = []
    for ob in world_obstacles:
        if ob.kind == "cylinder":
            shapes.append(Point(ob.center).buffer(ob.radius, quad_segs=256))
        else:
            shapes.append(LineString([ob.start, ob.end]).buffer(ob.thickness / 2, cap_style="flat"))
    union = shapely.union_all(shapes)
    rows, cols = grid.free.shape
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    pts = shapely.points(grid.x0 + jj.ravel() * grid.h, grid.y0 + ii.ravel() * grid.h)
    d = shapely.distance(pts, union).reshape(rows, cols)
    return d, union


def _los(free, a, b):
    """The documented line-of-sight rule, written again: 4 samples per cell, nearest cell free."""
    n = 4 * max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    t = np.arange(n + 1) / n if n else np.zeros(1)
    i = np.floor(a[0] + t * (b[0] - a[0]) + 0.5).astype(int)
    j = np.floor(a[1] + t * (b[1] - a[1]) + 0.5).astype(int)
    return bool(free[i, j].all())


def _brute_force_any_angle(free, s, g, h):
    """Shortest polyline over free cell centres whose segments have line of sight: every pair of
    free cells tried, then Bellman-Ford relaxation of the dense matrix (no queue, no library)."""
    cells = [tuple(c) for c in np.argwhere(free)]
    n = len(cells)
    w = np.full((n, n), np.inf)
    for u in range(n):
        for v in range(u + 1, n):
            if _los(free, cells[u], cells[v]):
                w[u, v] = w[v, u] = h * math.dist(cells[u], cells[v])
    dist = np.full(n, np.inf)
    dist[cells.index(s)] = 0.0
    while True:
        new = np.minimum(dist, (dist[:, None] + w).min(axis=0))
        if np.array_equal(new, dist):
            return dist[cells.index(g)]
        dist = new


@pytest.mark.parametrize("seed", range(4))
def test_shortest_path_against_a_brute_force_search_and_shapely(seed):
    rng = np.random.default_rng(seed)
    obstacles = [Wall(kind="wall", start=[0, 0], end=[4, 0], thickness=0.1),
                 Wall(kind="wall", start=[0, 3], end=[4, 3], thickness=0.1)]
    for _ in range(3):
        obstacles.append(Cylinder(kind="cylinder", center=list(rng.uniform([1, 0.8], [3, 2.2])),
                                  radius=float(rng.uniform(0.15, 0.45))))
    if seed == 3:   # a wall that cuts the strip: no path
        obstacles.append(Wall(kind="wall", start=[2.0, 0], end=[2.0, 3], thickness=0.1))
    world = geometry.Map.from_obstacles(obstacles)
    radius, cell, bounds = 0.3, 0.15, (0.0, 4.0, 0.0, 3.0)
    start, goal = np.array([0.45, 1.5]), np.array([3.6, 1.5])
    grid = navigation.occupancy(world, radius, bounds, cell)
    d, union = _shapely_free(obstacles, grid, radius)
    sure = np.abs(d - radius) > 1e-6                      # leave out cells on the boundary itself
    assert np.array_equal(grid.free[sure], (d >= radius)[sure])
    s, g = grid.index(start), grid.index(goal)
    want = _brute_force_any_angle(grid.free, s, g, cell)
    got, cells = navigation.grid_path(grid, s, g)
    if not math.isfinite(want):
        assert got == math.inf and cells is None
        length, poly = navigation.shortest_path(world, start, goal, radius, cell=cell, bounds=bounds)
        assert length == math.inf and poly is None and navigation.spl(True, 5.0, length) is None
        return
    # Theta*'s path is one of the brute force's candidates, and nearly the best one
    assert want - 1e-9 <= got <= want * 1.03
    assert all(_los(grid.free, tuple(a), tuple(b)) for a, b in zip(cells[:-1], cells[1:]))
    assert got == pytest.approx(cell * np.linalg.norm(np.diff(cells, axis=0), axis=1).sum(), rel=1e-12)
    length, poly = navigation.shortest_path(world, start, goal, radius, cell=cell, bounds=bounds)
    assert math.dist(start, goal) - 1e-12 <= length
    from shapely.geometry import LineString
    assert union.distance(LineString(poly)) >= radius - cell / math.sqrt(2) - 1e-9


def test_shortest_path_around_a_disc_is_the_tangent_arc_tangent_length():
    R, r, D = 0.5, 0.3, 3.0            # cylinder, inflation, start/goal distance from its centre
    world = geometry.Map.from_obstacles([Cylinder(kind="cylinder", center=[0.0, 0.0], radius=R)])
    h = 0.05

    def exact(a):
        return 2 * math.sqrt(D * D - a * a) + a * (math.pi - 2 * math.acos(a / D))

    length, poly = navigation.shortest_path(world, (-D, 0.0), (D, 0.0), r, cell=h)
    # a point of a free cell may be h/sqrt(2) inside the inflated disc: the length lies between
    assert exact(R + r - h / math.sqrt(2)) <= length <= exact(R + r) * 1.01
    empty = geometry.Map.from_obstacles([])
    assert navigation.shortest_path(empty, (0.0, 0.0), (3.0, 4.0), r)[0] == pytest.approx(5.0, rel=1e-12)


def test_inscribed_radius_is_the_nearest_footprint_edge():
    assert navigation.inscribed_radius((-0.30, 0.75, -0.33, 0.33)) == 0.30
    assert navigation.inscribed_radius((-0.5, 0.2, -0.4, 0.6)) == 0.2


def test_spl_definition():
    assert navigation.spl(True, 10.0, 8.0) == 0.8
    assert navigation.spl(True, 7.9, 8.0) == 1.0           # stopped inside the tolerance: capped
    assert navigation.spl(False, 8.0, 8.0) == 0.0
    assert navigation.spl(True, 8.0, math.inf) is None


def test_navigation_metrics_of_a_run_against_plain_numpy(run):
    """SPL and the comfort metrics in result.json, recomputed here from the logged messages."""
    log, m = run["log"], run["result"]["metrics"]
    sc = log.scenario()
    gt = [g for _, g in log.series(L.GROUND_TRUTH)]
    st_ = dict(log.series(L.AGENT_STATE))
    t = np.array([t for t, _ in log.series(L.GROUND_TRUTH)]) / 1e9
    v, om = np.array([g["v"] for g in gt]), np.array([g["omega"] for g in gt])
    th, xy = np.array([g["theta"] for g in gt]), np.array([[g["x"], g["y"]] for g in gt])
    clear = np.array([g["clearance"] for g in gt])
    act = np.array([st_[k]["action"] for k, _ in log.series(L.GROUND_TRUTH)])
    dt = sc.agent.control_period
    assert np.allclose(np.diff(t), dt)
    assert m["mean_abs_accel_mps2"] == pytest.approx(np.mean(np.abs(np.diff(v))) / dt, rel=1e-9)
    assert m["rms_jerk_mps3"] == pytest.approx(np.sqrt(np.mean(((v[2:] - 2 * v[1:-1] + v[:-2]) / dt ** 2) ** 2)),
                                               rel=1e-6)
    keep = np.abs(v) >= sc.metrics.pivot_speed
    assert 0 < keep.sum() < len(v)                          # the run has pivot turns to leave out
    assert m["curvature_p95_per_m"] == pytest.approx(np.quantile(np.abs(om[keep]) / np.abs(v[keep]), 0.95), rel=1e-12)
    assert m["total_turn_deg"] == pytest.approx(np.degrees(np.abs(np.diff(np.unwrap(th))).sum()), rel=1e-9)
    r, track = sc.chair.wheel_radius, sc.chair.track
    assert m["cmd_speed_tv_mps"] == pytest.approx(np.abs(np.diff(act @ [r / 2, r / 2])).sum(), rel=1e-9)
    assert m["cmd_yaw_rate_tv_rps"] == pytest.approx(np.abs(np.diff(act @ [-r / track, r / track])).sum(), rel=1e-9)
    assert m["danger_time_frac"] == np.count_nonzero(clear < sc.metrics.safety_distance) / len(clear)
    assert navigation.danger_time_frac(clear, 0.4) == np.count_nonzero(clear < 0.4) / len(clear)
    world = geometry.Map.from_obstacles(sc.obstacles)
    l, _ = navigation.shortest_path(world, xy[0], (sc.target.x, sc.target.y), navigation.inscribed_radius(sc.chair.footprint))
    p = np.hypot(*np.diff(xy, axis=0).T).sum()
    assert m["shortest_path_m"] == l and math.dist(xy[0], (sc.target.x, sc.target.y)) <= l
    assert m["reached_target"] and m["spl"] == pytest.approx(l / max(p, l), rel=1e-12) and 0 < m["spl"] <= 1


def test_navigation_criteria_in_the_verdict(run, tmp_path):
    m = run["result"]["metrics"]
    res = wcnav.run("paper-fig3", engine="kinematic", seed=0, out=tmp_path, plot=False, log=False,
                    overrides={"pass.min_spl": 0.999, "pass.max_total_turn": 1e6})
    assert [f["criterion"] for f in res["failures"]] == ["min_spl"] and not res["passed"]
    assert res["failures"][0]["bound"] == 0.999 and res["failures"][0]["value"] < 0.999
    assert m["spl"] < 0.999


# --------------------------------------------------------------------------- consistency
def _synthetic(n, rng, shrink=1.0):
    """A filter whose errors are drawn from its own covariances (random SPD, heading wrapped)."""
    a = rng.normal(0, 1, (n, 3, 3)) * np.array([0.2, 0.2, 0.05])[None, :, None]
    cov = a @ a.transpose(0, 2, 1) + np.diag([1e-3, 1e-3, 1e-4])
    err = np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(0, 1, (n, 3)))
    truth = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    est = truth + err
    est[:, 2] = (est[:, 2] + np.pi) % (2 * np.pi) - np.pi      # an estimate reported in [-pi, pi)
    return est, cov / shrink, truth, err


def test_nees_is_filterpys_nees_with_the_heading_wrapped():
    from filterpy.stats import NEES
    rng = np.random.default_rng(1)
    est, cov, truth, err = _synthetic(200, rng)
    np.testing.assert_allclose(consistency.nees(est, cov, truth), NEES(err, np.zeros_like(err), cov), rtol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_anees_of_a_consistent_filter_is_inside_the_chi2_bounds_and_outside_when_overconfident(seed):
    n = 500
    rng = np.random.default_rng(seed)
    est, cov, truth, _ = _synthetic(n, rng)
    lo, hi = consistency.anees_bounds(n)
    m = consistency.metrics("est", est, cov, truth)
    assert lo <= m["est_anees"] <= hi
    assert abs(m["est_nees_in_95_frac"] - 0.95) < 4 * math.sqrt(0.95 * 0.05 / n)
    bad = consistency.metrics("est", est, cov / 25, truth)
    assert not lo <= bad["est_anees"] <= hi and bad["est_anees"] > hi
    assert bad["est_nees_in_95_frac"] < 0.5


def test_unusable_covariances_are_left_out():
    est, truth = np.zeros((3, 3)), np.zeros((3, 3)) + 0.1
    cov = np.stack([np.eye(3), np.zeros((3, 3)), np.full((3, 3), np.nan)])
    q = consistency.nees(est, cov, truth)
    assert q[0] == pytest.approx(0.03) and np.isnan(q[1:]).all()
    assert consistency.metrics("est", est, np.full((3, 3, 3), np.nan), truth) == {}


# --------------------------------------------------------------------------- reports and verdicts
def test_summary_shows_the_field_metrics_median_and_worst():
    from wcnav.config import Suite
    from wcnav.report import summary as report
    base = {"final_distance_m": 0.1, "collisions": 0, "min_clearance_m": 0.3}
    results = [{"scenario": "s", "engine": "kinematic", "seed": i, "passed": True, "failures": [],
                "run_id": f"s-{i}", "metrics": {**base, "spl": spl, "est_anees": an}}
               for i, (spl, an) in enumerate([(0.9, 1.1), (0.5, 0.2), (0.8, 3.0)])]
    md = report.summary_md(results, Suite(name="t", scenarios=["s"]))
    head = next(line for line in md.splitlines() if "spl (median / worst)" in line)
    row = md.splitlines()[md.splitlines().index(head) + 2]
    cells = dict(zip([c.strip() for c in head.split("|")], [c.strip() for c in row.split("|")]))
    assert cells["spl (median / worst)"] == "0.8 / 0.5"
    assert cells["est_anees (median / worst)"] == "1.1 / 0.2"       # 0.2 is farther from 1 than 3.0
    assert "danger_time_frac (median / worst)" not in head          # no run has it: no column


def test_navigation_criteria_fail_with_value_and_bound():
    from wcnav.config import CRITERIA, NAVIGATION_CRITERIA, PassCriteria
    from wcnav.metrics.run import verdict
    c = PassCriteria(reach_target=None, max_collisions=None, min_spl=0.8, max_danger_time_frac=0.05, max_rms_jerk=2.0)
    m = {"spl": 0.7, "danger_time_frac": 0.05, "rms_jerk_mps3": None}
    assert [(f["criterion"], f["value"], f["bound"]) for f in verdict(m, c)] == [("min_spl", 0.7, 0.8),
                                                                            ("max_rms_jerk", None, 2.0)]
    assert verdict({"spl": 0.9, "danger_time_frac": 0.0, "rms_jerk_mps3": 1.0}, c) == []
    assert set(NAVIGATION_CRITERIA) <= set(CRITERIA) == set(PassCriteria.model_fields)


def test_export_of_a_killed_runs_log_writes_its_prefix(run, tmp_path, capsys):
    log = run["dir"] / "run" / "run.mcap"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    assert cli.main(["export", str(cut), "--format", "tum", "--out", str(tmp_path / "tum")]) == 0
    assert "incomplete log" in capsys.readouterr().out
    full = (run["tum"] / "truth.tum").read_text().splitlines()
    part = (tmp_path / "tum" / "truth.tum").read_text().splitlines()
    assert 1 < len(part) < len(full) and part == full[:len(part)]


def test_export_skips_the_tracks_an_agent_does_not_give(tmp_path):
    wcnav.run("paper-fig3", engine="kinematic", out=tmp_path / "run", plot=False,
              overrides={"agent.kind": "agent_fixtures:blind", "time_limit": 1.0})
    assert cli.main(["export", str(tmp_path / "run" / "run.mcap"), "--out", str(tmp_path / "tum")]) == 0
    assert sorted(p.name for p in (tmp_path / "tum").iterdir()) == ["truth.tum"]
