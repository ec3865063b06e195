"""The map's helpers (wcnav.geometry.map) against shapely, an oracle no one here wrote: a
rectangle's corners, a footprint placed at a pose, the map's bounds, point distances, the batched
clearances, and which obstacles a known-only map keeps. Written against the mutation audit of
``geometry`` (docs/testing.md); each test names the mutants it was seen to kill."""
import math

import numpy as np
import pytest
import shapely
from shapely import affinity
from shapely.geometry import Point, Polygon, box
from test_geometry import random_map

from wcnav import config, geometry
from wcnav.geometry import kernels


def shapely_obstacle(ob):
    if ob.kind == "cylinder":
        return Point(ob.center).buffer(ob.radius, quad_segs=256)
    (cx, cy), (hx, hy), yaw = ob.rectangle()
    return affinity.rotate(box(cx - hx, cy - hy, cx + hx, cy + hy), yaw, origin=(cx, cy), use_radians=True)


@pytest.mark.parametrize("seed", range(4))
def test_a_rectangles_corners_are_shapelys_rotated_box_counter_clockwise(seed):
    """rect_vertices: the box rotated about its centre by yaw, corners counter-clockwise starting at
    (-hx, -hy). Kills a sign of the rotation matrix, a corner's half extent and the centre's offset."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        cx, cy = rng.uniform(-5, 5, 2)
        hx, hy = rng.uniform(0.05, 2, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        v = geometry.rect_vertices(cx, cy, hx, hy, yaw)
        want = affinity.rotate(box(cx - hx, cy - hy, cx + hx, cy + hy), yaw, origin=(cx, cy), use_radians=True)
        got = Polygon(v)
        assert got.is_valid and got.exterior.is_ccw
        assert got.symmetric_difference(want).area < 1e-9
        c, s = math.cos(yaw), math.sin(yaw)
        np.testing.assert_allclose(v[0], [cx - c * hx + s * hy, cy - s * hx - c * hy], atol=1e-12)


def test_a_footprint_placed_at_a_pose_is_shapelys_rotation_then_translation():
    """footprint_polygon's corners (x_min, y_min) .. counter-clockwise, and transform: rotate by theta
    about the chair's origin, then move to (x, y). Kills the rotation's sign and the translation."""
    rng = np.random.default_rng(1)
    fp = (-0.3, 0.9, -0.35, 0.4)
    poly = geometry.footprint_polygon(fp)
    assert Polygon(poly).exterior.is_ccw
    assert Polygon(poly).equals(box(fp[0], fp[2], fp[1], fp[3]))
    for _ in range(100):
        pose = (*rng.uniform(-4, 4, 2), rng.uniform(-math.pi, math.pi))
        got = Polygon(geometry.transform(poly, pose))
        want = affinity.translate(affinity.rotate(box(fp[0], fp[2], fp[1], fp[3]), pose[2], origin=(0, 0),
                                                  use_radians=True), pose[0], pose[1])
        assert got.symmetric_difference(want).area < 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_the_maps_bounds_are_shapelys(seed):
    """Map.bounds (x_min, x_max, y_min, y_max) of rectangles and circles: shapely's bounds of their
    union (circles by a fine buffer). Kills ``c - r`` / ``c + r`` swapped or signed wrong, and min/max."""
    rng = np.random.default_rng(seed)
    obs = random_map(rng)
    world = geometry.Map.from_obstacles(obs)
    x0, y0, x1, y1 = shapely.union_all([shapely_obstacle(o) for o in obs]).bounds
    np.testing.assert_allclose(world.bounds(), (x0, x1, y0, y1), atol=1e-6)
    circles = geometry.Map.from_obstacles([o for o in obs if o.kind == "cylinder"])
    cx0, cy0, cx1, cy1 = shapely.union_all([shapely_obstacle(o) for o in obs if o.kind == "cylinder"]).bounds
    np.testing.assert_allclose(circles.bounds(), (cx0, cx1, cy0, cy1), atol=1e-6)
    assert geometry.Map.from_obstacles([]).bounds() == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_point_distances_are_shapelys_and_zero_inside(seed):
    """points_distance / point_distance / contains_point: shapely's distance to the obstacles' union
    (0 inside). Kills mutants of the point-polygon distance (the edge's projection clamp, the inside
    test) and of the circle term (``d - r``)."""
    rng = np.random.default_rng(seed)
    obs = random_map(rng)
    world = geometry.Map.from_obstacles(obs)
    union = shapely.union_all([shapely_obstacle(o) for o in obs])
    pts = rng.uniform(-10, 10, (400, 2))
    got = world.points_distance(pts)
    want = np.array([union.distance(Point(p)) for p in pts])
    np.testing.assert_allclose(got, want, atol=1e-5)
    inside = want == 0.0
    assert inside.any() and (~inside).any()
    for p, d in zip(pts[:60], want[:60]):
        assert world.point_distance(*p) == pytest.approx(d, abs=1e-5)
        assert world.contains_point(*p) == (d == 0.0)


def test_batched_clearances_are_the_single_clearance_and_shapelys():
    """Map.clearances(poly, poses) equals Map.clearance at each pose, and shapely's distance of the
    placed polygon to the obstacles (0 on contact)."""
    rng = np.random.default_rng(5)
    obs = random_map(rng)
    world = geometry.Map.from_obstacles(obs)
    union = shapely.union_all([shapely_obstacle(o) for o in obs])
    poly = geometry.footprint_polygon((-0.3, 0.9, -0.35, 0.35))
    poses = np.column_stack([rng.uniform(-9, 9, (150, 2)), rng.uniform(-math.pi, math.pi, 150)])
    batch = world.clearances(poly, poses)
    for pose, c in zip(poses, batch):
        assert c == world.clearance(poly, pose)
        assert c == pytest.approx(union.distance(Polygon(geometry.transform(poly, pose))), abs=1e-5)
    assert (batch == 0.0).any() and (batch > 0.0).any()


def test_a_known_only_map_keeps_the_known_obstacles_rectangles_first():
    """from_obstacles(known_only=True) and shape_obstacles: the known obstacles only, the map's
    rectangles then its circles, in the order given (the order a ConeView's shapes have)."""
    obs = [config.Cylinder(center=(0, 0), radius=0.2),
           config.Box(center=(1, 0), size=(0.2, 0.4), known=False),
           config.Wall(start=(0, 2), end=(3, 2), thickness=0.1),
           config.Cylinder(center=(4, 0), radius=0.3, known=False),
           config.Box(center=(2, -1), size=(0.5, 0.5))]
    assert geometry.shape_obstacles(obs) == [obs[1], obs[2], obs[4], obs[0], obs[3]]
    assert geometry.shape_obstacles(obs, known_only=True) == [obs[2], obs[4], obs[0]]
    m = geometry.Map.from_obstacles(obs, known_only=True)
    assert m.rects.shape == (2, kernels.RECT_COLS) and m.circles.shape == (1, 3)
    np.testing.assert_array_equal(m.circles, [[0.0, 0.0, 0.2]])
    np.testing.assert_allclose(m.rects[:, :2], [[1.5, 2.0], [2.0, -1.0]])
    np.testing.assert_allclose(m.rects[:, 2:4], [[1.5, 0.05], [0.25, 0.25]])
    every = geometry.Map.from_obstacles(obs)
    assert every.rects.shape[0] == 3 and every.circles.shape[0] == 2


@pytest.mark.parametrize("seed", range(3))
def test_grid_distances_among_many_small_shapes_are_shapelys(seed):
    """kernels.grid_distance (the route's and the SPL's grid) skips a rectangle whose lower bound
    (centre distance less circumradius) exceeds the nearest so far: among many small boxes, close
    to each other and to the grid points (offsets below 1 m, where a wrong bound bites), every value
    is shapely's distance to the union. Kills the bound's ``(py - cy) ** 2`` -> ``** 1``."""
    rng = np.random.default_rng(seed)
    obs = [config.Box(center=tuple(rng.uniform(0, 3, 2)), size=tuple(rng.uniform(0.05, 0.3, 2)),
                      yaw=float(rng.uniform(-math.pi, math.pi))) for _ in range(25)]
    obs += [config.Cylinder(center=tuple(rng.uniform(0, 3, 2)), radius=float(rng.uniform(0.05, 0.2)))
            for _ in range(3)]
    world = geometry.Map.from_obstacles(obs)
    union = shapely.union_all([shapely_obstacle(o) for o in obs])
    cell, nx, ny = 0.05, 61, 61
    got = kernels.grid_distance(0.0, 0.0, cell, nx, ny, world.rect_polygons, world.circles)
    gx, gy = np.meshgrid(cell * np.arange(nx), cell * np.arange(ny))
    want = shapely.distance(union, shapely.points(gx.ravel(), gy.ravel())).reshape(ny, nx)
    np.testing.assert_allclose(got, want, atol=2e-5)      # the circles' buffer: 256 segments a quarter
    np.testing.assert_array_equal(got, world.points_distance(np.column_stack([gx.ravel(), gy.ravel()]))
                                  .reshape(ny, nx))
