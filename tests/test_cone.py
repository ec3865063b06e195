"""The exact sonar cone (wcnav.geometry): against a dense-ray reference and shapely's sector
intersection, in the kinematic world's kernel and in MuJoCo (mj_geomDistance + edge rays)."""
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon
from test_geometry import random_map

from wcnav import config, geometry

DENSE = 2001


def random_poses(rng, n):
    return np.column_stack([rng.uniform(-9, 9, n), rng.uniform(-9, 9, n), rng.uniform(-math.pi, math.pi, n)])


@pytest.mark.parametrize("seed", range(5))
def test_exact_cone_against_a_dense_ray_reference(seed):
    """Dense rays can only miss the nearest point (they read >= the cone), and by little: 2001
    rays over 45 deg are 0.4 mrad apart. The 7-ray cone misses much more."""
    rng = np.random.default_rng(seed)
    world = geometry.Map.from_obstacles(random_map(rng))
    s = config.Sensors()
    exact = geometry.Sonar.from_config(s)
    dense = geometry.Sonar(s.layout, s.max_range, s.cone_half_angle, DENSE, cone="rays")
    poses = random_poses(rng, 400)
    a, b = exact.read(world, poses), dense.read(world, poses)
    assert np.all(a <= b + 1e-12)
    assert np.max(b - a) < 2e-3
    assert np.mean(a < s.max_range) > 0.2                     # the maps are seen
    seven = geometry.Sonar(s.layout, s.max_range, s.cone_half_angle, 7, cone="rays").read(world, poses)
    assert np.all(a <= seven + 1e-12)


def sector(x0, y0, a, half, r, n=512):
    arc = [(x0 + r * math.cos(a + t), y0 + r * math.sin(a + t)) for t in np.linspace(-half, half, n)]
    return Polygon([(x0, y0), *arc])


@pytest.mark.parametrize("seed", range(3))
def test_exact_cone_is_the_distance_to_the_obstacles_inside_the_sector(seed):
    """shapely: the distance from the sensor to (sector n union of the obstacles); circles are
    1024-gons, the sector's arc a 512-gon (beyond the range either way)."""
    rng = np.random.default_rng(50 + seed)
    world = geometry.Map.from_obstacles(random_map(rng))
    s = config.Sensors()
    sonar = geometry.Sonar.from_config(s)
    shapes = shapely.union_all([Polygon(p) for p in world.rect_polygons] +
                               [Point(c[0], c[1]).buffer(c[2], quad_segs=256) for c in world.circles])
    seen = 0
    for pose in random_poses(rng, 60):
        got = sonar.read(world, pose)[0]
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        for j in range(sonar.n):
            x0 = pose[0] + c * sonar.x[j] - sn * sonar.y[j]
            y0 = pose[1] + sn * sonar.x[j] + c * sonar.y[j]
            if shapes.covers(Point(x0, y0)):
                assert got[j] == 0.0
                continue
            part = shapes.intersection(sector(x0, y0, pose[2] + sonar.bearing[j], s.cone_half_angle, 2 * s.max_range))
            want = min(Point(x0, y0).distance(part), s.max_range) if not part.is_empty else s.max_range
            assert got[j] == pytest.approx(want, abs=2e-5)
            seen += want < s.max_range
    assert seen > 20


def test_cone_view_gives_the_reading_and_the_parts():
    rng = np.random.default_rng(9)
    world = geometry.Map.from_obstacles(random_map(rng))
    sonar = geometry.Sonar.from_config(config.Sensors())
    for pose in random_poses(rng, 100):
        v = sonar.view(world, pose)
        np.testing.assert_allclose(v.ideal(sonar.max_range), sonar.read(world, pose)[0], rtol=0, atol=1e-12)
        e = v.edge[:, :, geometry.EDGE_T]
        hit = np.isfinite(e)
        assert np.all(v.edge[:, :, geometry.EDGE_INCIDENCE][hit] <= math.pi / 2 + 1e-12)


def test_exact_cone_in_mujoco_agrees_with_the_kinematic_kernel():
    """MuJoCo on its own geometry (probe sphere + mj_geomDistance, mj_multiRay edge rays)."""
    from wcnav.world import physics
    rng = np.random.default_rng(4)
    obstacles = [o for o in random_map(rng, n_rect=5, n_circ=3)]
    sc = config.load_scenario("paper-fig3", {"obstacles": [o.model_dump() for o in obstacles],
                                             "start": {"x": 20.0, "y": 20.0}, "target": {"x": 21.0, "y": 20.0}})
    env = physics.load(sc, seed=0)
    env.reset()
    ph = env.physics
    world = geometry.Map.from_obstacles(sc.obstacles)
    sonar = geometry.Sonar.from_config(sc.sensors)
    order = geometry.shape_obstacles(sc.obstacles)
    perm = [order.index(ob) for ob in sc.obstacles]         # physics shape q = kinematic shape perm[q]
    n_seen = 0
    for pose in random_poses(rng, 150):
        ph.set_chair_pose(pose)
        ph.forward()
        truth = ph.chair_pose()
        if world.points_distance(sonar.view(world, truth).origin).min() <= 1e-3:
            continue                     # MuJoCo's rays do not see a shape from inside it
        got, want = ph.sonar_ranges(), sonar.read(world, truth)[0]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
        n_seen += int(np.sum(want < sonar.max_range))
        vp, vk = ph.cone_view(), sonar.view(world, truth)
        np.testing.assert_allclose(vp.near, vk.near[:, perm], rtol=0, atol=1e-6)
        ek, ep = vk.edge[:, :, geometry.EDGE_T], vp.edge[:, :, geometry.EDGE_T]
        np.testing.assert_allclose(ep, ek, rtol=0, atol=1e-6)
        hit = np.isfinite(ek) & (ek > 0)
        np.testing.assert_allclose(vp.edge[:, :, geometry.EDGE_INCIDENCE][hit],
                                   vk.edge[:, :, geometry.EDGE_INCIDENCE][hit], atol=1e-5)
    assert n_seen > 50
