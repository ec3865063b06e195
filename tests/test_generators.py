"""Random scenario families: same seed same room; start and target clear and connected (checked
with shapely's free-space polygon, independently of the generator's own grid search)."""
import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from wcnav import config, geometry


@pytest.mark.parametrize("family", ["clutter", "doorways"])
def test_same_seed_same_room_and_different_seeds_differ(family):
    a = config.load_scenario(family, seed=3)
    b = config.load_scenario(family, seed=3)
    c = config.load_scenario(family, seed=4)
    assert a.obstacles == b.obstacles and a.obstacles != c.obstacles
    assert config.config_hash(a) == config.config_hash(b)


@pytest.mark.parametrize("family", ["clutter", "doorways"])
@pytest.mark.parametrize("seed", range(8))
def test_start_and_target_are_clear_and_connected(family, seed):
    sc = config.load_scenario(family, seed=seed)
    world = geometry.Map.from_obstacles(sc.obstacles)
    half = 0.33
    blobs = [Polygon(p).buffer(half) for p in world.rect_polygons]
    blobs += [Point(cx, cy).buffer(r + half) for cx, cy, r in world.circles]
    x0, x1, y0, y1 = world.bounds()
    free = shapely.box(x0, y0, x1, y1).difference(shapely.union_all(blobs))
    start, target = Point(sc.start.x, sc.start.y), Point(sc.target.x, sc.target.y)
    parts = list(getattr(free, "geoms", [free]))
    holding = [i for i, p in enumerate(parts) if p.contains(start)]
    assert holding, "start is not clear"
    assert parts[holding[0]].contains(target), "target is not reachable from the start"
    fp = geometry.footprint_polygon(sc.chair.footprint)
    assert world.clearance(fp, (sc.start.x, sc.start.y, sc.start.theta)) > 0


def test_a_loaded_generated_scenario_is_not_generated_twice():
    import wcnav
    sc = config.load_scenario("clutter", seed=2)
    env = wcnav.load(sc, engine="kinematic", seed=2)
    assert len(env.scenario.obstacles) == len(sc.obstacles)
    assert np.array_equal(env.map.circles, geometry.Map.from_obstacles(sc.obstacles).circles)


def test_unknown_fraction_hides_obstacles_from_the_map_without_moving_them():
    base = config.load_scenario("clutter", seed=7)
    hidden = config.load_scenario("clutter", {"generator.unknown_fraction": 0.5}, seed=7)
    assert [o.model_dump(exclude={"known"}) for o in base.obstacles] == \
           [o.model_dump(exclude={"known"}) for o in hidden.obstacles]
    unknown = [o for o in hidden.obstacles if not o.known]
    assert 0 < len(unknown) < len(hidden.obstacles)
    assert all(o.kind != "wall" for o in unknown)
    assert all(o.known for o in base.obstacles)
