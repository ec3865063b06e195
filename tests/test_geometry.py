"""The ray caster and clearance against shapely, an oracle no one here wrote."""
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon

from wcnav import config, geometry


def random_map(rng, n_rect=6, n_circ=4):
    obs = []
    for _ in range(n_rect):
        if rng.random() < 0.5:
            a = rng.uniform(-8, 8, 2)
            b = a + rng.uniform(-4, 4, 2)
            obs.append(config.Wall(start=tuple(a), end=tuple(b), thickness=float(rng.uniform(0.05, 0.4))))
        else:
            obs.append(config.Box(center=tuple(rng.uniform(-8, 8, 2)), size=tuple(rng.uniform(0.2, 2.0, 2)),
                                  yaw=float(rng.uniform(-math.pi, math.pi))))
    for _ in range(n_circ):
        obs.append(config.Cylinder(center=tuple(rng.uniform(-8, 8, 2)), radius=float(rng.uniform(0.1, 1.0))))
    return obs


def shapely_shapes(world):
    return [Polygon(p) for p in world.rect_polygons], [(c[0], c[1], c[2]) for c in world.circles]


def oracle_range(polys, circles, x0, y0, a, max_range):
    """Nearest hit along the ray: shapely intersections for polygons, shapely projection for circles."""
    origin = Point(x0, y0)
    end = (x0 + max_range * math.cos(a), y0 + max_range * math.sin(a))
    ray = LineString([(x0, y0), end])
    best = max_range
    for poly in polys:
        if poly.covers(origin):
            return 0.0
        hit = ray.intersection(poly)
        if not hit.is_empty:
            best = min(best, origin.distance(hit))
    far = LineString([(x0, y0), (x0 + 100 * max_range * math.cos(a), y0 + 100 * max_range * math.sin(a))])
    for cx, cy, r in circles:
        c = Point(cx, cy)
        if origin.distance(c) <= r:
            return 0.0
        t = far.project(c)                       # along-ray position of the closest approach
        perp = far.distance(c)                   # its distance to the centre
        if perp <= r and 0.0 < t:
            t_hit = t - math.sqrt(r * r - perp * perp)
            if 0.0 <= t_hit <= max_range:
                best = min(best, t_hit)
    return best


@pytest.mark.parametrize("seed", range(6))
def test_ray_cast_agrees_with_shapely(seed):
    rng = np.random.default_rng(seed)
    world = geometry.Map.from_obstacles(random_map(rng))
    polys, circles = shapely_shapes(world)
    poses = np.column_stack([rng.uniform(-9, 9, 40), rng.uniform(-9, 9, 40), rng.uniform(-math.pi, math.pi, 40)])
    ox, oy, ang = rng.uniform(-0.5, 0.8, 9), rng.uniform(-0.4, 0.4, 9), rng.uniform(-math.pi, math.pi, 9)
    got = world.cast(poses, ox, oy, ang, 6.0)
    for i, (x, y, th) in enumerate(poses):
        c, s = math.cos(th), math.sin(th)
        for j in range(len(ox)):
            x0, y0 = x + c * ox[j] - s * oy[j], y + s * ox[j] + c * oy[j]
            assert got[i, j] == pytest.approx(oracle_range(polys, circles, x0, y0, th + ang[j], 6.0), abs=1e-9)


@pytest.mark.parametrize("kind", ["wall", "box", "cylinder"])
@pytest.mark.parametrize("gap", [-1e-6, 1e-6])
def test_obstacles_at_the_edge_of_the_range_are_seen_or_not_as_shapely_says(kind, gap):
    """The caster skips shapes farther than the maximum range from a ray's origin; one just
    inside the range must still be hit, one just beyond must not be (shapely decides)."""
    max_range, d, yaw = 4.0, 4.0 + gap, 0.3
    ux, uy = math.cos(yaw), math.sin(yaw)
    if kind == "wall":     # perpendicular to the ray, its near face at d
        cx, cy = (d + 0.05) * ux, (d + 0.05) * uy
        ob = config.Wall(start=(cx - 2 * uy, cy + 2 * ux), end=(cx + 2 * uy, cy - 2 * ux), thickness=0.1)
    elif kind == "box":
        ob = config.Box(center=((d + 0.5) * ux, (d + 0.5) * uy), size=(1.0, 1.0), yaw=yaw)
    else:
        ob = config.Cylinder(center=((d + 0.4) * ux, (d + 0.4) * uy), radius=0.4)
    world = geometry.Map.from_obstacles([ob])
    polys, circles = shapely_shapes(world)
    got = world.cast(np.array([[0.0, 0.0, yaw]]), np.zeros(3), np.zeros(3), np.array([-1e-3, 0.0, 1e-3]), max_range)
    for j, a in enumerate([-1e-3, 0.0, 1e-3]):
        want = oracle_range(polys, circles, 0.0, 0.0, yaw + a, max_range)
        assert got[0, j] == pytest.approx(want, abs=1e-9)
    assert (got[0, 1] < max_range) == (gap < 0)


def test_sonar_reads_the_nearest_ray_of_each_cone():
    sc = config.load_scenario("paper-fig5", {"sensors.cone": "rays"})
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles)
    poses = np.array([[2.0, 1.5, 0.8], [-3.0, -2.0, 1.9], [7.0, 9.5, 0.3]])
    readings = sonar.read(world, poses)
    rays = world.cast(poses, sonar.ray_x, sonar.ray_y, sonar.ray_angle, sonar.max_range)
    for s in range(sonar.n):
        np.testing.assert_array_equal(readings[:, s], rays[:, sonar.group == s].min(axis=1))
    assert np.all(readings <= sonar.max_range) and np.any(readings < sonar.max_range)


@pytest.mark.parametrize("seed", range(4))
def test_clearance_agrees_with_shapely(seed):
    rng = np.random.default_rng(100 + seed)
    world = geometry.Map.from_obstacles(random_map(rng))
    polys, circles = shapely_shapes(world)
    fp = geometry.footprint_polygon((-0.30, 0.75, -0.33, 0.33))
    everything = shapely.union_all(polys + [Point(cx, cy).buffer(r, quad_segs=256) for cx, cy, r in circles])
    for _ in range(60):
        pose = (rng.uniform(-9, 9), rng.uniform(-9, 9), rng.uniform(-math.pi, math.pi))
        chair = Polygon(geometry.transform(fp, pose))
        d_poly = min([chair.distance(p) for p in polys], default=math.inf)
        d_circ = min([max(chair.distance(Point(cx, cy)) - r, 0.0) for cx, cy, r in circles], default=math.inf)
        assert world.clearance(fp, pose) == pytest.approx(min(d_poly, d_circ), abs=1e-9)
        # and the collision verdict agrees with shapely's (polygonised) intersection test
        assert (world.clearance(fp, pose) == 0.0) == chair.intersects(everything) or \
            abs(chair.distance(everything)) < 1e-3


def test_point_inside_and_outside():
    world = geometry.Map.from_obstacles([config.Cylinder(center=(0.0, 0.0), radius=1.0),
                                         config.Box(center=(5.0, 0.0), size=(2.0, 1.0), yaw=0.5)])
    assert world.contains_point(0.5, 0.5) and world.contains_point(5.0, 0.2)
    assert not world.contains_point(3.0, 3.0)
    assert world.point_distance(3.0, 0.0) == pytest.approx(Polygon(world.rect_polygons[0]).distance(Point(3.0, 0.0)))


def test_reading_a_subset_of_sensors_equals_those_columns_of_the_full_read():
    sc = config.load_scenario("paper-fig5")
    sonar = geometry.Sonar.from_config(sc.sensors)
    world = geometry.Map.from_obstacles(sc.obstacles)
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-6, 9, 200), rng.uniform(-6, 11, 200), rng.uniform(-3, 3, 200)])
    full = sonar.read(world, poses)
    for mask in ([True, False, True, False], [False, False, False, True], [True, True, True, True]):
        np.testing.assert_array_equal(sonar.read(world, poses, sensors=np.array(mask)), full[:, mask])
