"""The MJCF wheelchair (models/wheelchair): loads, steps, and matches its model card and config."""
import math

import mujoco
import numpy as np
import pytest

from wcnav import paths
from wcnav.config import Chair, Sensors, load_scenario
from wcnav.world import arena

MODEL = paths.models_dir() / "wheelchair"


@pytest.fixture(scope="module")
def scene():
    m = mujoco.MjModel.from_xml_path(str(MODEL / "scene.xml"))
    return m, mujoco.MjData(m)


def test_scene_steps_under_random_controls_without_warning(scene):
    m, d = scene
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T
    for _ in range(20):                       # 20 x 0.1 s of random in-range commands
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, 50)
    assert not d.warning.number.any()
    assert np.isfinite(d.qpos).all()


def test_mass_envelope_and_integrator(scene):
    m, _ = scene
    base = m.body("base").id
    assert m.body_subtreemass[base] == pytest.approx(180.0)        # 100 kg chair + 80 kg occupant
    assert m.body("occupant").mass[0] == pytest.approx(80.0)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    c = Chair()
    assert m.geom("left_wheel").size[0] == pytest.approx(c.wheel_radius)
    assert m.body("left_wheel").pos[1] - m.body("right_wheel").pos[1] == pytest.approx(c.track)
    assert m.actuator_ctrlrange[0, 1] == pytest.approx(c.max_wheel_speed)
    # ISO 7176-5 envelope: length <= 1.2 m, width <= 0.7 m (the bumper is the footprint)
    x0, x1, y0, y1 = c.footprint
    assert x1 - x0 <= 1.2 and y1 - y0 <= 0.7
    np.testing.assert_allclose(m.geom("bumper").size[:2], [(x1 - x0) / 2, (y1 - y0) / 2])


def test_default_sonar_sites_match_config_layout():
    """wheelchair.xml's own sites are what arena.py would build from the default Sensors."""
    m = mujoco.MjModel.from_xml_path(str(MODEL / "wheelchair.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    s = Sensors()
    offsets = arena.ray_offsets(s.cone_half_angle, s.rays_per_cone)
    for i, sensor in enumerate(s.layout):
        for k, off in enumerate(offsets):
            site = m.site(arena.sonar_site_name(i, k))
            np.testing.assert_allclose(site.pos, [sensor.x, sensor.y, s.height - 0.17], atol=1e-9)
            z = d.site_xmat[site.id].reshape(3, 3)[:, 2]
            a = sensor.bearing + off
            np.testing.assert_allclose(z, [math.cos(a), math.sin(a), 0.0], atol=1e-6)
    n_sonar = sum(m.site(j).name.startswith("sonar") for j in range(m.nsite))
    assert n_sonar == len(s.layout) * s.rays_per_cone


def test_rays_never_see_the_chair(scene):
    """Rays cast from every sonar site with the sonar geomgroup see nothing on an empty floor,
    although the chair's own geoms (bumper, wheels: child bodies) surround the sites."""
    m, d = scene
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    group = np.array(arena.SONAR_GEOMGROUP, np.uint8)
    gid = np.zeros(1, np.int32)
    for j in range(m.nsite):
        if m.site(j).name.startswith("sonar"):
            z = d.site_xmat[j].reshape(3, 3)[:, 2]
            assert mujoco.mj_ray(m, d, d.site_xpos[j], z, group, 1, -1, gid) == -1
            backwards = mujoco.mj_ray(m, d, d.site_xpos[j], -z, None, 1, -1, gid)
            assert backwards >= 0           # without the group filter the chair is in the way


def test_friction_patch_replaces_floor_contact():
    sc = load_scenario("paper-fig3", {"obstacles": [], "floor.patches": [
        {"center": [0.0, 0.0], "size": [3.0, 3.0], "friction": 0.2}]})
    mj = arena.build(sc)
    m = mujoco.MjModel.from_xml_string(mj.to_xml_string())
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 200)
    names = {(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[:d.ncon]}
    assert names and all("patch_0" in pair for pair in names)
    assert all(c.friction[0] == pytest.approx(0.2) for c in d.contact[:d.ncon])


def test_arena_applies_true_errors_nominal_geometry_and_sensor_layout():
    over = {"chair.wheel_radius": 0.2, "sensors.height": 0.5, "sensors.rays_per_cone": 3,
            "sensors.layout": [{"name": "front", "x": 0.7, "y": 0.0, "bearing": 0.0}]}
    for overrides in ({}, over):
        sc = load_scenario("paper-fig5", overrides)
        c, e = sc.chair, sc.chair.errors
        m = mujoco.MjModel.from_xml_string(arena.build(sc).to_xml_string())
        d = mujoco.MjData(m)
        mujoco.mj_step(m, d, 250)
        left, right = m.geom("wheelchair/left_wheel"), m.geom("wheelchair/right_wheel")
        assert left.size[0] == pytest.approx(c.wheel_radius * e.left_radius_scale)
        assert right.size[0] == pytest.approx(c.wheel_radius * e.right_radius_scale)
        dy = d.xpos[m.body("wheelchair/left_wheel").id] - d.xpos[m.body("wheelchair/right_wheel").id]
        assert np.linalg.norm(dy[:2]) == pytest.approx(c.track * e.track_scale, abs=1e-4)
        base = m.body("wheelchair/base").id
        assert d.xpos[base, 2] == pytest.approx(c.wheel_radius, abs=1e-3)     # level on the floor
        assert abs(d.xmat[base, 6]) < 1e-3 and abs(d.xmat[base, 7]) < 1e-3
        sonar = [j for j in range(m.nsite) if m.site(j).name.startswith("wheelchair/sonar")]
        assert len(sonar) == len(sc.sensors.layout) * sc.sensors.rays_per_cone
        assert all(d.site_xpos[j, 2] == pytest.approx(sc.sensors.height, abs=2e-3) for j in sonar)
        assert not d.warning.number.any()


def test_the_default_occupant_is_the_models_and_changing_it_scales_the_inertia(scene):
    """wheelchair.xml defines the occupant; the [physics.disturbances] defaults are its values, so
    a default scenario leaves the model's occupant alone, and another mass scales its inertia."""
    from wcnav.config import Disturbances
    m, _ = scene
    d = mujoco.MjData(m)                        # the initial pose: base level, axle at 0.17 m
    mujoco.mj_forward(m, d)
    occ, base = m.body("occupant").id, m.body("base").id
    dflt = Disturbances()
    assert dflt.occupant_mass == m.body_mass[occ]
    com_above_floor = d.xipos[occ] - d.xpos[base] + [0.0, 0.0, arena.MODEL_AXLE_HEIGHT]
    assert np.allclose(dflt.occupant_com, com_above_floor, atol=1e-9)
    sc = load_scenario("paper-fig3", {"physics.disturbances.occupant_mass": 120.0})
    model = mujoco.MjModel.from_xml_string(arena.build(sc).to_xml_string(), arena.build(sc).get_assets())
    i = model.body("wheelchair/occupant").id
    assert model.body_mass[i] == pytest.approx(120.0)
    assert np.allclose(model.body_inertia[i], m.body_inertia[occ] * 120.0 / 80.0)
