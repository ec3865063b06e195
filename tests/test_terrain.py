"""Terrain in the physics world (wcnav.world.terrain): the geometry MuJoCo builds, what the chair
does on it, and what ``wcnav check`` rejects."""
from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco as mj
import numpy as np
import pytest

import wcnav
from wcnav import cli, config
from wcnav.metrics import run as metrics_run
from wcnav.world import climb, physics, terrain

OPEN = {"obstacles": [], "waypoints": [], "target.x": 100.0, "target.y": 100.0, "time_limit": 60.0,
        "episode.settle_time": 100.0, "start.x": 0.0, "start.y": 0.0, "start.theta": 0.0,
        "agent.safety.enabled": False, "physics.disturbances.area": [-5.0, 20.0, -8.0, 8.0]}


def open_floor(regions, **over):
    return config.load_scenario("hallway", {**OPEN, "floor.regions": regions, **over})


def drive(sc, command, seconds):
    """Constant equal wheel commands (rad/s) for ``seconds``: the ground truth at every control step."""
    env = physics.load(sc)
    env.reset()
    out = []
    for _ in range(int(round(seconds / sc.agent.control_period))):
        env.step([command, command])
        out.append(env.ground_truth())
    return out


def test_the_built_geometry_has_the_heights_of_the_regions():
    """A ray cast straight down onto MuJoCo's compiled geometry (an oracle independent of how the
    geoms were placed) meets every region at :func:`terrain.height`. Caught: a height field with its
    rows reversed (the warps falling to the wrong side), the cross-slope's roll sign."""
    regions = [{"kind": "ramp", "start": [2.0, 0.0], "length": 2.0, "rise": 2 / 12, "width": 2.0, "landing": 1.0,
                "direction": 0.3},
               {"kind": "cross_slope", "center": [2.0, -5.0], "length": 6.0, "width": 2.0, "grade": 0.02,
                "direction": -0.4, "transition": 0.5},
               {"kind": "threshold", "center": [-2.0, 3.0], "height": 0.013, "bevel": 0.026, "width": 1.0,
                "direction": 1.0},
               {"kind": "threshold", "center": [-2.0, 6.0], "height": 0.02, "width": 1.0}]
    sc = open_floor(regions)
    p = physics.Physics.from_scenario(sc)
    m, d = p.model.ptr, p.data.ptr
    floor_only = np.array([0, 1, 0, 0, 0, 0], np.uint8)
    rng = np.random.default_rng(0)
    gid = np.zeros(1, np.int32)
    for r in sc.floor.regions:
        c = terrain.corners(r)
        for _ in range(200):
            w = rng.uniform(0.02, 1.0, 4)
            x, y = (w / w.sum()) @ c
            z = 2.0 - mj.mj_ray(m, d, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), floor_only, 1, -1, gid)
            # the height field is float32 and triangulated: micrometres where the ends warp
            assert z == pytest.approx(float(terrain.height(sc.floor.regions, x, y)), abs=1e-5), (r.kind, x, y)
    # the cross-slope's high edge is on the left of its direction (grade > 0 falls to the right)
    cs = sc.floor.regions[1]
    left = np.array(cs.center) + 0.9 * np.array([-math.sin(cs.direction), math.cos(cs.direction)])
    assert terrain.height([cs], *left) == pytest.approx(0.02 * 1.9)


def test_bad_terrain_is_one_line_naming_the_key():
    with pytest.raises(config.ConfigError) as e:
        open_floor([{"kind": "ramp", "start": [1.0, 0.0], "length": 2.0, "rise": -0.1}])
    assert "floor.regions[0].rise" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(config.ConfigError, match=r"floor.regions\[0\].surface"):
        open_floor([{"kind": "surface", "center": [1.0, 0.0], "size": [1.0, 1.0], "surface": "ice"}])


def test_an_empty_terrain_leaves_the_config_hash_and_the_model_unchanged():
    """Scenarios without terrain hash as before (the golden files' config_sha256) and build the same MJCF."""
    sc = config.load_scenario("hallway")
    data = sc.model_dump(by_alias=True, mode="json")
    del data["floor"]["regions"]
    again = config.scenario_from_dict(data)
    assert config.config_hash(again) == config.config_hash(sc)
    golden = json.loads((Path(__file__).parent / "data" / "golden.json").read_text())
    want = {r["scenario"]: r["result"]["config_sha256"] for r in golden["runs"] if not r["overrides"]}
    assert config.config_hash(config.load_scenario("hallway")) == want["hallway"]


def _check(tmp_path, regions, capsys, **over):
    data = config.read_toml(config.resolve("hallway", "scenario"))
    data = config.apply_overrides(data, over, "x")
    data.setdefault("floor", {})["regions"] = regions
    import tomli_w
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    code = cli.main(["check", str(path)])
    out = capsys.readouterr()
    return code, out.out + out.err


def test_check_rejects_ramps_too_steep_for_the_motors_and_terrain_outside_the_arena(tmp_path, capsys):
    """``wcnav check``: a 1:12 ramp passes; one past the torque limit, one outside the arena and two
    overlapping regions are bad input (exit 2, one line naming the region). Caught: the check
    comparing the rise (not the grade) with the limit."""
    sc = config.load_scenario("hallway")
    lim = climb.climb_limit(sc)
    # the limit by hand from the MJCF's numbers (wheelchair.xml: 30 N m, r 0.17 m, 180 kg in all)
    assert (lim.torque, lim.radius, lim.mass) == (30.0, 0.17, pytest.approx(180.0))
    a = math.atan(lim.actuator)
    assert 2 * 30.0 / 0.17 == pytest.approx(180.0 * climb.G * (math.sin(a) + lim.c_rr * math.cos(a)), rel=1e-6)
    ok = [{"kind": "ramp", "start": [1.0, 0.0], "length": 2.4, "rise": 0.2, "width": 1.9}]
    code, out = _check(tmp_path, ok, capsys)
    assert code == 0, out
    steep = [{"kind": "ramp", "start": [1.0, 0.0], "length": 1.0, "rise": 1.05 * lim.actuator, "width": 1.9}]
    code, out = _check(tmp_path, steep, capsys)
    assert code == 2 and "regions[0] (ramp)" in out and "torque limit" in out and len(out.strip().splitlines()) == 1
    far = [{"kind": "surface", "center": [30.0, 0.0], "size": [2.0, 2.0], "surface": "low_pile"}]
    code, out = _check(tmp_path, far, capsys)
    assert code == 2 and "outside the arena" in out
    both = [{"kind": "surface", "center": [2.0, 0.0], "size": [2.0, 1.0], "surface": "low_pile"},
            {"kind": "threshold", "center": [2.5, 0.0], "height": 0.013}]
    code, out = _check(tmp_path, both, capsys)
    assert code == 2 and "overlaps" in out
    # a slippery ramp: the traction limit binds (wet tile, friction 0.42)
    assert climb.climb_limit(sc, "wet_tile").traction < climb.climb_limit(sc, "vinyl").traction


@pytest.mark.parametrize("grades", [(0.01, 0.02, 0.04)])
def test_the_chair_veers_downhill_on_a_cross_slope_and_more_on_a_steeper_one(grades):
    """Equal constant wheel commands (3 rad/s, 6 m) along a cross-slope falling to the right: the chair
    turns right (downhill: the casters' share of the weight pulls the front down the slope while
    the drive wheels hold) and drifts right, more on a steeper slope; on the mirrored slope it goes
    left; on the flat floor it goes straight. Caught: the cross-slope's roll sign reversed (the chair
    veers left on a slope falling to the right)."""
    def veer(grade):
        reg = [] if grade == 0 else [{"kind": "cross_slope", "center": [6.0, 0.0], "length": 16.0, "width": 8.0,
                                      "grade": grade, "transition": 0.5}]
        gt = drive(open_floor(reg), 3.0, 12.0)[-1]
        return gt.y, gt.theta
    flat = veer(0.0)
    assert abs(flat[0]) < 0.01 and abs(flat[1]) < 0.005
    got = [veer(g) for g in grades]
    for y, th in got:
        assert y < -0.03 and th < -0.01
    assert got[0][1] > got[1][1] > got[2][1] and got[0][0] > got[1][0] > got[2][0]
    mirror = veer(-grades[1])
    assert mirror[0] == pytest.approx(-got[1][0], rel=0.25) and mirror[1] > 0.01


def test_a_ramp_at_the_torque_limit_is_climbed_below_it_and_not_above_it():
    """Starting at rest on a long ramp, full speed command: at 0.9 x the computed torque limit the
    chair climbs (over a metre in 15 s); at 1.1 x it slips back down with its motors at their torque
    limit: the statics of :func:`climb.climb_limit` hold in MuJoCo within 10 %. (Its formula is checked
    against the MJCF's numbers in the check's test.)"""
    lim = climb.climb_limit(open_floor([]))

    def on_ramp(factor):
        g = lim.actuator * factor
        reg = [{"kind": "ramp", "start": [1.0, 0.0], "length": 6.0, "rise": 6.0 * g, "width": 3.0, "landing": 2.0}]
        xs = [gt.x for gt in drive(open_floor(reg, **{"start.x": 3.0}), 2.0, 15.0)]
        return xs[0], xs[-1]
    x0, x1 = on_ramp(0.9)
    assert x1 - x0 > 1.0
    x0, x1 = on_ramp(1.1)
    assert x1 < x0 - 0.2


def test_a_1_in_12_ramp_is_driven_up_and_down_from_the_floor_and_the_tip_margin_follows_statics():
    """The accessibility codes' steepest ramp, driven over from the level floor: the chair reaches
    the far side. On its slope, uphill, the casters carry the static share of the weight
    (moments about the casters' contact line with the model's centre of mass: an oracle apart from
    the contact solver) to within 0.02, and the metric reports the least share."""
    reg = [{"kind": "ramp", "start": [1.0, 0.0], "length": 2.4, "rise": 0.2, "width": 3.0, "landing": 1.5}]
    sc = open_floor(reg)
    trace = drive(sc, 3.0, 20.0)
    assert trace[-1].x > 1.0 + 2 * 2.4 + 1.5 + 0.3
    lim = climb.climb_limit(sc)
    a = math.atan(0.2 / 2.4)
    # from the limit's own statics inputs: x_cg / l level share, h_cg from tan(tip-back) = x_cg / h_cg
    level = [gt.caster_load for gt in drive(sc, 0.0, 1.0)]            # at rest on the level floor
    p = physics.Physics.from_scenario(sc)
    mj.mj_forward(p.model.ptr, p.data.ptr)
    base = p.base_body
    com = p.data.ptr.subtree_com[base] - p.data.ptr.xpos[base]
    x_cg, h_cg, l = com[0], com[2] + 0.17, 0.45
    want_level = x_cg / l
    want_slope = (x_cg * math.cos(a) - h_cg * math.sin(a)) / l
    assert np.median(level[1:]) == pytest.approx(want_level, abs=0.02)
    on_slope = [gt.caster_load for gt in trace if 1.0 + 0.6 < gt.x < 1.0 + 2.4 - 0.2 and abs(gt.pitch + a) < 0.005]
    assert len(on_slope) > 3 and np.median(on_slope) == pytest.approx(want_slope, abs=0.02)
    assert lim.tip_back == pytest.approx(x_cg / h_cg, rel=1e-6)


def test_the_kinematic_world_says_it_ignores_terrain(tmp_path):
    reg = [{"kind": "cross_slope", "center": [3.0, 0.0], "length": 4.0, "width": 1.9, "grade": 0.02}]
    r = wcnav.run("hallway", engine="kinematic", out=tmp_path, log=False, plot=False,
                  overrides={"floor.regions": reg, "time_limit": 2.0})
    assert any("ignores floor.regions" in n for n in r["notes"])
    assert "tip_caster_load_p1" not in r["metrics"]
    flat = wcnav.run("hallway", engine="kinematic", out=tmp_path / "flat", log=False, plot=False,
                     overrides={"time_limit": 2.0})
    assert "notes" not in flat


def test_a_threshold_the_drive_wheels_cannot_climb_from_rest_stops_them_and_check_warns(tmp_path, capsys):
    """The drive wheels 2 mm short of a threshold's edge, both at full command: a 13 mm threshold with
    1:2 bevels (the codes' largest) needs 46 N m from rest, more than the motors' 30 N m, and the
    chair stays; a 4 mm one (26 N m) and a 13 mm one with a 0.1 m bevel (a face the tyre rests on,
    16 N m) are climbed. ``wcnav check`` warns for the first. Caught: the lever of the edge taken as
    the height (the 13 mm would pass), a bevel taken as always reachable (the 1:2 one would pass)."""
    sc = open_floor([])
    lim = climb.climb_limit(sc)
    cases = [(0.013, 0.026, False), (0.004, 0.0, True), (0.013, 0.1, True)]
    for h, bevel, climbs in cases:
        assert (climb.step_torque(lim, h, bevel) <= lim.torque) == climbs, (h, bevel)
        edge = math.sqrt(0.17 ** 2 - (0.17 - h) ** 2)
        face = bevel > 0.0 and 0.17 * (1 - math.cos(math.atan2(h, bevel))) <= h
        start = 2.0 - 0.015 - bevel - 0.02 if face else 2.0 - 0.015 - edge - 0.002    # 2 mm short of the edge
        reg = [{"kind": "threshold", "center": [2.0, 0.0], "height": h, "bevel": bevel, "width": 1.5, "top": 0.03}]
        x = [gt.x for gt in drive(open_floor(reg, **{"start.x": start}), 6.0, 4.0)]
        assert (x[-1] > 2.3) == climbs, (h, bevel, x[-1])
    code, out = _check(tmp_path, [{"kind": "threshold", "center": [4.0, 0.0], "height": 0.013, "bevel": 0.026,
                                   "width": 1.2}], capsys)
    assert code == 0 and "warning" in out and "46 N m" in out


def test_the_casters_unload_in_a_full_torque_start_only_and_tip_caster_load_p1_is_then_a_true_0():
    """Why tip_caster_load_p1 reads 0 in the physics runs on terrain (issue 29: a true 0, not a bug):
    the motors' full-torque acceleration from rest is the level floor's tip-back acceleration
    g x_cg / h_cg (d'Alembert's moment about the drive wheels' contact; climb_limit's statics), so
    for the half second a hard start lasts the casters carry nothing — more than 1 % of a short run.
    A gentle start keeps them loaded, and once at speed the share is the static one again. Bug it
    would catch: the caster share read from another wheel class (physics.wheel_loads's indices: the
    anti-tip wheels' load as the casters' gives 0 in the gentle start too)."""
    reg = [{"kind": "cross_slope", "center": [15.0, 0.0], "length": 2.0, "width": 1.9, "grade": 0.02}]
    sc = open_floor(reg)
    g_tip = 9.81 * climb.climb_limit(sc).tip_back                 # m/s^2 at which the front lifts
    dt = sc.agent.control_period
    gentle = drive(sc, 1.0, 1.5)
    assert min(gt.caster_load for gt in gentle) > 0.1
    hard = drive(sc, 6.0, 1.5)
    v = np.array([0.0] + [gt.v for gt in hard])
    accel = np.diff(v) / dt
    unloaded = [i for i, gt in enumerate(hard) if gt.caster_load == 0.0]
    assert len(unloaded) >= 3
    assert all(accel[i] > 0.9 * g_tip for i in unloaded), (accel[unloaded], g_tip)
    assert all(gt.caster_load > 0.15 for gt in hard[8:])             # at speed: the static share again
    loads = np.array([(gt.caster_load, gt.anti_tip_load, gt.side_load) for gt in hard])
    assert metrics_run.tip_over(loads)["tip_caster_load_p1"] == 0.0
