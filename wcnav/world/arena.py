"""The physics world of a scenario, built with PyMJCF: floor, friction patches, obstacles, the
target marker and the wheelchair (``models/wheelchair/wheelchair.xml``) with its *true* wheel
radii and track (``chair.errors``) and the scenario's sonar layout.

Obstacles have the geometry of :meth:`wcnav.geometry.Map.from_obstacles` (a wall is a box of
length |end - start| and width ``thickness`` with flat ends), standing on the floor.

Geom groups (sonar rays see group 0 only):

=====  ==========================================
group  geoms
=====  ==========================================
0      obstacles (walls, boxes, cylinders) and people (mocap bodies ``person_<i>``, a
       cylinder each, moved by :mod:`wcnav.world.people`)
1      floor, friction patches and terrain (:mod:`wcnav.world.terrain`: ramps, cross-slopes,
       thresholds, surfaces)
2      chair visuals (no contact)
3      chair collision geoms
4      sonar probes (a tiny sphere at each sensor, no mass, no contact: the exact cone's
       nearest points by ``mj_geomDistance``)
=====  ==========================================

Contact friction is decided by the floor (priority 1) and the patches (priority 2), never by a
max with the tyre's: a patch's friction really replaces the floor's under the wheels. A patch is
a 1 mm mat, so a wheel on it does not also touch the floor (contact penetration is ~0.1 mm).

:func:`xml` is :func:`build`'s text, with the chair's part (most of the PyMJCF work) made once
per process for each chair, sonar layout, timestep and occupant: tests/test_arena_text.py checks
that the bytes and the compiled MjModel are :func:`build`'s.
"""
from __future__ import annotations

import math

import numpy as np
from dm_control import mjcf

from wcnav import paths
from wcnav.config import Scenario
from wcnav.world import terrain

CHAIR_XML = "wheelchair/wheelchair.xml"
OBSTACLE_GROUP, FLOOR_GROUP, CHAIR_VISUAL_GROUP, CHAIR_GROUP = 0, 1, 2, 3
SONAR_GEOMGROUP = (1, 0, 0, 0, 0, 0)      # what the ultrasonic rays can see
SONAR_PROBE_GROUP = 4                      # massless, contactless spheres at the sensors (mj_geomDistance)
PROBE_RADIUS = 1e-4                        # m
MODEL_AXLE_HEIGHT = 0.17                   # base height in wheelchair.xml (nominal wheel radius)
PATCH_THICKNESS = 0.001                    # m
TORSIONAL_FRICTION, ROLLING_FRICTION = 0.005, 0.002  # m, of every floor contact (README)
WHEELS = ("left", "right")
PERSON_HEIGHT = 1.7                        # m, a person's cylinder (1 cm above the floor)


def chair_path():
    return paths.models_dir() / CHAIR_XML


def sonar_site_name(sensor: int, ray: int) -> str:
    return f"sonar{sensor}_{ray}"


def sonar_probe_name(sensor: int) -> str:
    return f"sonar{sensor}_probe"


def ray_offsets(cone_half_angle: float, rays_per_cone: int) -> np.ndarray:
    """Ray bearings within a cone, as in :class:`wcnav.geometry.Sonar`."""
    if rays_per_cone == 1:
        return np.zeros(1)
    return np.linspace(-cone_half_angle, cone_half_angle, rays_per_cone)


def yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def chair_model(scenario: Scenario) -> mjcf.RootElement:
    """wheelchair.xml with the scenario's nominal geometry, true errors and sonar layout."""
    chair = mjcf.from_path(str(chair_path()))
    c, e = scenario.chair, scenario.chair.errors
    base = chair.find("body", "base")
    chair.find("joint", "root").remove()          # the free joint goes on the attachment frame
    # nominal axle height = nominal wheel radius; everything else keeps its height above the floor
    dz = MODEL_AXLE_HEIGHT - c.wheel_radius
    base.pos = [0.0, 0.0, c.wheel_radius]
    wheel_bodies = {chair.find("body", f"{s}_wheel") for s in WHEELS}
    for el in list(base.geom) + list(base.site) + [b for b in base.body if b not in wheel_bodies]:
        el.pos = np.asarray(el.pos if el.pos is not None else np.zeros(3), float) + [0, 0, dz]
    # true radii and track (the agent believes the nominal ones)
    track = c.track * e.track_scale
    for side, sign, scale in (("left", 1.0, e.left_radius_scale), ("right", -1.0, e.right_radius_scale)):
        r = c.wheel_radius * scale
        chair.find("body", f"{side}_wheel").pos = [0.0, sign * track / 2, r - c.wheel_radius]
        geom = chair.find("geom", f"{side}_wheel")
        geom.size = [r, chair.default.find("default", "drive_wheel").geom.size[1]]
        chair.find("actuator", f"{side}_motor").ctrlrange = [-c.max_wheel_speed, c.max_wheel_speed]
    # collision envelope = the footprint the geometry clearance uses
    x0, x1, y0, y1 = c.footprint
    bumper = chair.find("geom", "bumper")
    bumper.pos = [(x0 + x1) / 2, (y0 + y1) / 2, bumper.pos[2]]
    bumper.size = [(x1 - x0) / 2, (y1 - y0) / 2, bumper.size[2]]
    _sonar_sites(chair, base, scenario)
    return chair


def _sonar_sites(chair: mjcf.RootElement, base, scenario: Scenario) -> None:
    for site in list(base.site):
        if site.name.startswith("sonar"):
            site.remove()
    s = scenario.sensors
    z = s.height - scenario.chair.wheel_radius
    offsets = ray_offsets(s.cone_half_angle, s.rays_per_cone)
    for i, sensor in enumerate(s.layout):
        for k, off in enumerate(offsets):
            a = sensor.bearing + off
            base.add("site", name=sonar_site_name(i, k), dclass="sonar",
                     pos=[sensor.x, sensor.y, z], zaxis=[math.cos(a), math.sin(a), 0.0])
        base.add("geom", name=sonar_probe_name(i), type="sphere", size=[PROBE_RADIUS], pos=[sensor.x, sensor.y, z],
                 contype=0, conaffinity=0, group=SONAR_PROBE_GROUP, mass=0.0, rgba=[0, 0, 0, 0])


def _floor_friction(mu: float) -> list[float]:
    return [mu, TORSIONAL_FRICTION, ROLLING_FRICTION]


def disturbance_area(scenario: Scenario) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the rough floor and the random patches."""
    d = scenario.physics.disturbances
    if d.area is not None:
        return d.area
    pts = [(scenario.start.x, scenario.start.y), (scenario.target.x, scenario.target.y), *scenario.waypoints]
    for ob in scenario.obstacles:
        pts += [ob.start, ob.end] if ob.kind == "wall" else [ob.center]
    p = np.asarray(pts, float)
    m = 3.0
    return (float(p[:, 0].min() - m), float(p[:, 0].max() + m), float(p[:, 1].min() - m), float(p[:, 1].max() + m))


def rough_floor(scenario: Scenario, rng: np.random.Generator):
    """Heights in [0, 1] on a grid of spacing ~length/3: white noise smoothed by a Gaussian of
    the correlation length, normalized (min 0, max 1). Returns (heights (nrow, ncol), area)."""
    from scipy.ndimage import gaussian_filter
    d = scenario.physics.disturbances
    x0, x1, y0, y1 = disturbance_area(scenario)
    spacing = max(d.roughness_length / 3.0, max(x1 - x0, y1 - y0) / 1000.0)
    ncol, nrow = int(math.ceil((x1 - x0) / spacing)) + 1, int(math.ceil((y1 - y0) / spacing)) + 1
    z = gaussian_filter(rng.standard_normal((nrow, ncol)), d.roughness_length / spacing / 2.0, mode="wrap")
    z = (z - z.min()) / max(z.max() - z.min(), 1e-12)
    return z, (x0, x1, y0, y1)


def _disturbances(wb, arena, scenario: Scenario, seed: int) -> None:
    """physics.disturbances: rough floor (heightfield), random friction patches, occupant."""
    d = scenario.physics.disturbances
    if d.roughness_height > 0.0:
        z, (x0, x1, y0, y1) = rough_floor(scenario, np.random.default_rng([seed, 0x4F1E]))
        arena.asset.add("hfield", name="rough_floor", nrow=z.shape[0], ncol=z.shape[1],
                        size=[(x1 - x0) / 2, (y1 - y0) / 2, d.roughness_height, 0.01],
                        elevation=np.round(z, 5).ravel().tolist())
        wb.add("geom", name="rough_floor", type="hfield", hfield="rough_floor",
               pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0], group=FLOOR_GROUP, condim=6, priority=1,
               friction=_floor_friction(scenario.floor.friction), rgba=[0.5, 0.5, 0.45, 1])
    if d.random_patches > 0:
        rng = np.random.default_rng([seed, 0xF11C])
        x0, x1, y0, y1 = disturbance_area(scenario)
        h = PATCH_THICKNESS / 2
        for i in range(d.random_patches):
            size = rng.uniform(*d.patch_size, 2)
            mu = rng.uniform(*d.patch_friction)
            c = rng.uniform([x0, y0], [x1, y1])
            wb.add("geom", name=f"random_patch_{i}", type="box", pos=[c[0], c[1], h],
                   size=[size[0] / 2, size[1] / 2, h], group=FLOOR_GROUP, condim=6, priority=2,
                   friction=_floor_friction(mu), rgba=[0.3, 0.5, 0.8, 0.6])


def _occupant(chair: mjcf.RootElement, scenario: Scenario, seed: int) -> None:
    """Occupant mass and CoM (physics.disturbances), with their per-seed spread, relative to the
    model's occupant (wheelchair.xml: its mass, diagonal inertia and CoM are the one definition;
    the inertia scales with the mass)."""
    d = scenario.physics.disturbances
    body = chair.find("body", "occupant")
    inertial = body.inertial
    mass0, inertia0 = float(inertial.mass), np.asarray(inertial.diaginertia, float)
    # the model's CoM above the floor, to the nm: the file's numbers, not their floating-point sum
    com0 = np.round(np.asarray(chair.find("body", "base").pos, float) + body.pos
                    + (0.0 if inertial.pos is None else inertial.pos), 9)
    spread = d.occupant_mass_std > 0 or any(d.occupant_com_std)
    if d.occupant_mass == mass0 and np.array_equal(d.occupant_com, com0) and not spread:
        return
    rng = np.random.default_rng([seed, 0x0CC0])
    mass = max(d.occupant_mass + rng.standard_normal() * d.occupant_mass_std, 1.0)
    com = np.asarray(d.occupant_com) + rng.standard_normal(3) * np.asarray(d.occupant_com_std)
    inertial.mass = mass
    inertial.diaginertia = (inertia0 * mass / mass0).tolist()
    inertial.pos = (com - com0).tolist()


def build(scenario: Scenario, pose=None, seed: int = 0) -> mjcf.RootElement:
    """The arena MJCF with the chair attached at ``pose`` (default: the scenario start).

    The chair's reference point (axle midpoint) is placed over (x, y) with heading theta.
    ``seed`` draws the disturbances of ``physics.disturbances`` (none by default)."""
    arena = _world(scenario, seed)
    x, y, th = (scenario.start.x, scenario.start.y, scenario.start.theta) if pose is None else pose
    chair = chair_model(scenario)
    _occupant(chair, scenario, seed)
    _attach(arena, chair, [x, y, 0.0], yaw_quat(th))
    return arena


def _header(scenario: Scenario, model: str) -> mjcf.RootElement:
    """A root with the arena's compiler, option and visual settings (nothing else)."""
    arena = mjcf.RootElement(model=model)
    arena.compiler.angle = "radian"
    arena.compiler.autolimits = True
    arena.option.integrator = "implicitfast"
    arena.option.timestep = scenario.physics.timestep
    arena.visual.headlight.ambient = [0.3, 0.3, 0.3]
    arena.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    return arena


def _attach(arena: mjcf.RootElement, chair: mjcf.RootElement, pos, quat) -> None:
    frame = arena.worldbody.attach(chair)
    frame.pos = pos
    frame.quat = quat
    frame.add("freejoint", name="chair_root")


def _world(scenario: Scenario, seed: int) -> mjcf.RootElement:
    """The arena of :func:`build` without the chair."""
    arena = _header(scenario, scenario.name.replace("/", "_") or "arena")
    wb = arena.worldbody
    wb.add("light", pos=[0, 0, 6], dir=[0, 0, -1], directional=True)

    fl = scenario.floor
    wb.add("geom", name="floor", type="plane", size=[0, 0, 0.05], group=FLOOR_GROUP, condim=6,
           priority=1, friction=_floor_friction(fl.friction), rgba=[0.55, 0.55, 0.5, 1])
    for i, p in enumerate(fl.patches):
        h = PATCH_THICKNESS / 2
        wb.add("geom", name=f"patch_{i}", type="box", pos=[p.center[0], p.center[1], h],
               size=[p.size[0] / 2, p.size[1] / 2, h], group=FLOOR_GROUP, condim=6, priority=2,
               friction=_floor_friction(p.friction), rgba=[0.3, 0.5, 0.8, 1])

    if fl.regions:
        terrain.add(arena, fl.regions, fl.friction, FLOOR_GROUP)

    _disturbances(wb, arena, scenario, seed)

    for i, ob in enumerate(scenario.obstacles):
        kw = dict(name=f"obstacle_{i}", group=OBSTACLE_GROUP, rgba=[0.7, 0.6, 0.5, 1])
        h = ob.height / 2
        if ob.kind == "cylinder":
            wb.add("geom", type="cylinder", pos=[ob.center[0], ob.center[1], h], size=[ob.radius, h], **kw)
            continue
        center, half, yaw = ob.rectangle()
        wb.add("geom", type="box", pos=[center[0], center[1], h], size=[half[0], half[1], h],
               quat=yaw_quat(yaw), **kw)

    for i, person in enumerate(scenario.people):     # mocap: moved by the task, felt by the chair's contacts
        body = wb.add("body", name=f"person_{i}", mocap=True, pos=[person.start[0], person.start[1], 0.0])
        body.add("geom", name=f"person_{i}", type="cylinder", pos=[0, 0, PERSON_HEIGHT / 2 + 0.01],
                 size=[person.radius, PERSON_HEIGHT / 2], group=OBSTACLE_GROUP, rgba=[0.9, 0.3, 0.6, 1])

    t = scenario.target
    wb.add("site", name="target", type="cylinder", pos=[t.x, t.y, 0.002], size=[t.tolerance, 0.002],
           rgba=[0.1, 0.8, 0.2, 0.4])
    return arena


# -- the arena's MJCF text with the chair's part made once per process (its edits cost more than the room's)
CACHED_CHAIR = True        # False: every text from build(...).to_xml_string() (the reference)
_CONTENT = ("default", "asset", "worldbody", "deformable", "contact", "tendon", "equality", "actuator", "sensor",
            "custom", "keyframe")    # the sections whose elements the room and the chair each add
_ROOT_DEFAULT = '    <default class="/"/>'
_FRAME = '    <body pos="0 0 0" quat="1 0 0 0" name="'    # the template chair's attachment frame
_CHAIRS: dict = {}


def _sections(text: str) -> tuple[str, dict[str, list[str]]]:
    """An MJCF text of ``to_xml_string`` split into its first line and its top-level sections' lines."""
    lines = text.splitlines()
    sections: dict[str, list[str]] = {}
    for line in lines[1:-1]:
        if line.startswith("  <") and not line.startswith("  </"):
            tag = line[3:].split(" ", 1)[0].split(">", 1)[0].rstrip("/")
            sections[tag] = []
        sections[tag].append(line)
    return lines[0], sections


def _chair_text(scenario: Scenario, seed: int) -> tuple[dict[str, list[str]], dict[str, list[str]], dict]:
    """The sections of the chair attached at the origin to a root with only the arena's header,
    those of the header alone, and the chair's assets: once per process for each chair, sensor
    layout, timestep and occupant (and seed, where the occupant's spread draws from it)."""
    d = scenario.physics.disturbances
    spread = d.occupant_mass_std > 0 or any(d.occupant_com_std)
    key = (str(chair_path()), scenario.chair.model_dump_json(), scenario.sensors.model_dump_json(),
           scenario.physics.timestep, d.occupant_mass, tuple(d.occupant_com), d.occupant_mass_std,
           tuple(d.occupant_com_std), seed if spread else None)
    hit = _CHAIRS.get(key)
    if hit is None:
        root = _header(scenario, "chair")
        header = _sections(root.to_xml_string())[1]
        chair = chair_model(scenario)
        _occupant(chair, scenario, seed)
        _attach(root, chair, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
        hit = _CHAIRS[key] = (_sections(root.to_xml_string())[1], header, root.get_assets())
        if len(_CHAIRS) > 16:
            _CHAIRS.pop(next(iter(_CHAIRS)))
    return hit


def _floats(values) -> str:
    """An array attribute as PyMJCF writes it (``np.savetxt``, ``%.17g``)."""
    return " ".join(f"{v:.17g}" for v in np.asarray(values, float))


def xml(scenario: Scenario, seed: int = 0) -> tuple[str, dict]:
    """``build(scenario, seed=seed)``'s MJCF text and assets, the same bytes: the room from PyMJCF,
    the chair's sections (:func:`_chair_text`) added after the room's in each section, its frame
    at the start pose. Where the room's text is not of the expected form, the reference."""
    if CACHED_CHAIR:
        spliced = _splice(scenario, seed)
        if spliced is not None:
            return spliced
    model = build(scenario, seed=seed)
    return model.to_xml_string(), model.get_assets()


def _splice(scenario: Scenario, seed: int) -> tuple[str, dict] | None:
    chair, header, chair_assets = _chair_text(scenario, seed)
    world = _world(scenario, seed)
    first, room = _sections(world.to_xml_string())
    out = [first]
    for tag in schema_order():
        mine, theirs = room.get(tag), chair.get(tag)
        if theirs is None:
            out += mine or []
        elif tag not in _CONTENT:          # compiler, option, visual: the header and the chair's, merged
            if mine != header.get(tag):
                return None
            out += theirs
        elif mine is None:
            out += theirs
        else:
            body = theirs[1:-1]
            if tag == "default":
                if body[:1] != [_ROOT_DEFAULT]:
                    return None
                body = body[1:]
            if tag == "worldbody":
                if not body or not body[0].startswith(_FRAME):
                    return None
                x, y, th = scenario.start.x, scenario.start.y, scenario.start.theta
                body = [f'    <body pos="{_floats([x, y, 0.0])}" quat="{_floats(yaw_quat(th))}" name="'
                        + body[0][len(_FRAME):], *body[1:]]
            if len(mine) < 2:              # a section without elements of its own (never seen)
                return None
            out += mine[:-1] + body + mine[-1:]
    out.append("</mujoco>")
    return "\n".join(out) + "\n", {**world.get_assets(), **chair_assets}


def schema_order() -> tuple[str, ...]:
    """MJCF's top-level sections in the order PyMJCF writes them."""
    from dm_control.mjcf import schema
    return tuple(schema.MUJOCO.children)
