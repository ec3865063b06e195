"""The world a scenario describes: poses, the target, obstacles, floor, the true chair and its
sensors, and the physics world's settings (units and defaults in each field's description)."""
from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from wcnav.config.base import NonNeg, PosFloat, Strict, Vec2
from wcnav.config.terrain import Region

# an encoder's resolution: at most 2^20 ticks per revolution keeps the tick counts of any run
# (int64) and their conversion to radians (float64, exact below 2^53) far from overflow
MAX_TICKS_PER_REV = 2**20


class Pose(Strict):
    x: float = Field(0.0, description="m, world frame")
    y: float = Field(0.0, description="m, world frame")
    theta: float = Field(0.0, description="rad, yaw counter-clockwise from +x")


class Target(Strict):
    x: float = Field(description="m")
    y: float = Field(description="m")
    tolerance: PosFloat = Field(0.3, description="m; reached when the chair's reference point is this close")


Surface = Literal["smooth", "rough", "diffuse"]
SURFACE_DOC = ("ultrasonic echo of the surface (sensors.ultrasonic.critical_angle): smooth (painted wall, "
               "specular), rough (brick, fabric) or diffuse (always echoes)")


class Wall(Strict):
    kind: Literal["wall"] = "wall"
    start: Vec2 = Field(description="m, one end of the wall's centre line")
    end: Vec2 = Field(description="m, the other end")
    thickness: PosFloat = Field(0.1, description="m")
    height: PosFloat = Field(1.0, description="m (physics world only)")
    known: bool = Field(True, description="in the particle filter's map?")
    surface: Surface = Field("smooth", description=SURFACE_DOC)

    @model_validator(mode="after")
    def _length(self):
        if math.dist(self.start, self.end) <= 0.0:
            raise ValueError("a wall needs start != end")
        return self

    def rectangle(self) -> tuple[tuple[float, float], tuple[float, float], float]:
        """The wall as a rectangle: (centre, half extents along and across it, yaw)."""
        (x0, y0), (x1, y1) = self.start, self.end
        return ((x0 + x1) / 2, (y0 + y1) / 2), (math.dist(self.start, self.end) / 2, self.thickness / 2), \
            math.atan2(y1 - y0, x1 - x0)


class Box(Strict):
    kind: Literal["box"] = "box"
    center: Vec2 = Field(description="m")
    size: tuple[PosFloat, PosFloat] = Field(description="m, full length along its x and y axes")
    yaw: float = Field(0.0, description="rad")
    height: PosFloat = Field(1.0, description="m (physics world only)")
    known: bool = Field(True, description="in the particle filter's map?")
    surface: Surface = Field("smooth", description=SURFACE_DOC)

    def rectangle(self) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(centre, half extents, yaw), as :meth:`Wall.rectangle`."""
        return (self.center[0], self.center[1]), (self.size[0] / 2, self.size[1] / 2), self.yaw


class Cylinder(Strict):
    kind: Literal["cylinder"] = "cylinder"
    center: Vec2 = Field(description="m")
    radius: PosFloat = Field(description="m")
    height: PosFloat = Field(1.0, description="m (physics world only)")
    known: bool = Field(True, description="in the particle filter's map?")
    surface: Surface = Field("rough", description=SURFACE_DOC + "; a cylinder is curved: rough by default")


Obstacle = Annotated[Wall | Box | Cylinder, Field(discriminator="kind")]


class Person(Strict):
    """A pedestrian (docs/people.md; the model: wcnav.world.people): a disc walking a route."""
    start: Vec2 = Field(description="m, where the person stands at t = 0")
    route: list[Vec2] = Field(min_length=1, description="m, waypoints walked in order from the start")
    repeat: Literal["once", "loop", "back-and-forth"] = Field(
        "once", description="at the last waypoint: stop, walk back to the start and round again, or walk the route back")
    speed: PosFloat | None = Field(None, description="m/s, preferred walking speed; default: drawn per seed "
                                                     "from N(1.34, 0.26) (Helbing & Molnar 1995)")
    radius: PosFloat = Field(0.25, description="m, the person's disc")
    behaviour: Literal["scripted", "social"] = Field(
        "scripted", description="scripted: walks the route, ignores the chair; social: Helbing & Molnar's social force")
    delay: NonNeg = Field(0.0, description="s standing at the start before walking")
    detour: bool | None = Field(None, description="social: aim round the chair by the tangent corner of its grown "
                                "footprint (docs/people.md, issue 31's twelfth round; measured, unset: off)")
    surface: Surface = Field("rough", description=SURFACE_DOC + "; clothing: rough")


class FrictionPatch(Strict):
    center: Vec2 = Field(description="m")
    size: tuple[PosFloat, PosFloat] = Field(description="m, full extent in x and y")
    friction: PosFloat = Field(description="sliding friction coefficient")


class Floor(Strict):
    friction: PosFloat = Field(0.9, description="sliding friction coefficient of the floor")
    patches: list[FrictionPatch] = Field(default_factory=list, description="areas of other friction")
    regions: list[Region] = Field(default_factory=list, description="terrain (physics world): ramps, cross-slopes, "
                                  "thresholds, surfaces (wcnav.world.terrain; docs/scenarios.md)")


class ChairErrors(Strict):
    """The true chair against the nominal one the agent believes (the paper's error sources)."""
    left_radius_scale: PosFloat = Field(1.0, description="true / nominal left drive-wheel radius")
    right_radius_scale: PosFloat = Field(1.0, description="true / nominal right drive-wheel radius")
    track_scale: PosFloat = Field(1.0, description="true / nominal drive-wheel track")
    encoder_ticks_per_rev: Annotated[int, Field(ge=1, le=MAX_TICKS_PER_REV)] = Field(
        2048, description="ticks per wheel revolution")
    initial_pose_std: tuple[NonNeg, NonNeg, NonNeg] = Field(
        (0.0, 0.0, 0.0), description="m, m, rad: std of the true start around the believed start")
    wheel_slip_std: NonNeg = Field(
        0.0, description="kinematic world: std of the relative rim-vs-ground speed error per wheel per step")
    track_rate_gain: NonNeg = Field(
        0.0, description="kinematic world, s/rad: effective track = track * track_scale * (1 + this * |yaw rate|) "
                         "(a synthetic scrub, to test the rate-dependent odometry model)")


class Chair(Strict):
    """Nominal geometry of a typical rear-wheel-drive power chair (see models/wheelchair/README.md)."""
    wheel_radius: PosFloat = Field(0.17, description="m, nominal drive-wheel radius")
    track: PosFloat = Field(0.56, description="m, nominal distance between the drive wheels (L)")
    max_wheel_speed: PosFloat = Field(6.0, description="rad/s, motor limit of each drive wheel")
    footprint: tuple[float, float, float, float] = Field(
        (-0.30, 0.75, -0.33, 0.33),
        description="m, chair-frame rectangle (x_min, x_max, y_min, y_max) around the axle midpoint")
    errors: ChairErrors = Field(default_factory=ChairErrors)

    @field_validator("footprint")
    @classmethod
    def _footprint(cls, fp):
        x0, x1, y0, y1 = fp
        if not x0 < x1:
            raise ValueError(f"x_min ({x0:g}) must be below x_max ({x1:g})")
        if not y0 < y1:
            raise ValueError(f"y_min ({y0:g}) must be below y_max ({y1:g})")
        if not (x0 < 0.0 < x1 and y0 < 0.0 < y1):
            raise ValueError("must contain the axle midpoint (0, 0), the chair frame's origin")
        return fp


class Sensor(Strict):
    name: str = Field(description="sensor name (log topic /sonar/<name>)")
    x: float = Field(description="m, chair frame")
    y: float = Field(description="m, chair frame")
    bearing: float = Field(description="rad, chair frame, CCW from the heading")
    rate: PosFloat | None = Field(None, description="Hz, this sensor's firing rate (ultrasonic model); "
                                                    "default sensors.ultrasonic.rate")


def paper_layout() -> list[Sensor]:
    """Four front sensors D_S1..D_S4 (paper, sec. 6), evenly covering the front half plane."""
    out = []
    for i, deg in enumerate((67.5, 22.5, -22.5, -67.5)):
        b = math.radians(deg)
        out.append(Sensor(name=f"s{i + 1}", x=round(0.60 + 0.15 * math.cos(b), 4),
                          y=round(0.30 * math.sin(b), 4), bearing=round(b, 6)))
    return out


def critical_angles() -> dict[Surface, float]:
    """The default critical angle per surface, rad: 15, 45 and 90 deg."""
    return {"smooth": 0.2618, "rough": 0.7854, "diffuse": math.pi / 2}


class Ultrasonic(Strict):
    """Parameters of the ``ultrasonic`` sonar model (docs/sensors.md: each value's source). Defaults:
    a MaxBotix LV-MaxSonar-EZ1 (MB1010) indoor sonar, datasheet values where it gives them."""
    blind_zone: NonNeg = Field(0.1524, description="m; a nearer echo reads this (MB1010: objects 0-6 in read 6 in)")
    resolution: NonNeg = Field(0.0254, description="m, reading quantum (MB1010: 1 in); 0 = continuous")
    beam_edge_range: Annotated[float, Field(gt=0, le=1)] = Field(
        0.5, description="detection range at the cone's edge / max_range; r_max(theta) = max_range * this^((theta/alpha)^2)")
    critical_angle: dict[Surface, Annotated[float, Field(ge=0, le=math.pi / 2)]] = Field(
        default_factory=lambda: critical_angles(),
        description="rad per obstacle surface: no echo from a point hit at a larger incidence (15, 45, 90 deg)")
    outlier_rate: Annotated[float, Field(ge=0, le=1)] = Field(0.02, description="probability of a reading uniform in [blind_zone, max_range]")
    dropout_rate: Annotated[float, Field(ge=0, le=1)] = Field(0.05, description="probability of a missed pulse (reads max_range)")
    multipath_rate: Annotated[float, Field(ge=0, le=1)] = Field(
        0.0, description="probability that an echo lost at oblique incidence returns after a second reflection (late)")
    crosstalk_rate: Annotated[float, Field(ge=0, le=1)] = Field(
        0.5, description="probability that a sensor hears the echo of another fired at the same instant, when earlier than its own")
    rate: PosFloat = Field(10.0, description="Hz, readings per second of each sensor (Sensor.rate overrides)")
    firing: Literal["sequential", "simultaneous", "groups"] = Field(
        "sequential", description="sensors fire one after the other (evenly spread over 1/rate), all at once, or by groups")
    groups: list[list[str]] = Field(default_factory=list, description="firing = groups: sensor names fired together, "
                                                                      "groups in sequence; default: every other sensor")


class Sensors(Strict):
    layout: list[Sensor] = Field(default_factory=paper_layout, description="the ultrasonic sensors")
    max_range: PosFloat = Field(4.0, description="m; reading when there is no echo")
    cone_half_angle: Annotated[float, Field(ge=0, lt=math.pi / 2)] = Field(
        0.3927, description="rad, half the beam width (22.5 deg: four cones tile the front)")
    cone: Literal["exact", "rays"] = Field(
        "exact", description="exact planar cone (nearest point in the sector) or the nearest of rays_per_cone rays")
    rays_per_cone: Annotated[int, Field(ge=1, le=31)] = Field(
        7, description="rays per sensor cone (cone = rays; also the arc samples of the navigator's blocked test)")
    range_noise_std: NonNeg = Field(0.01, description="m, Gaussian noise on each echo")
    height: PosFloat = Field(0.35, description="m above the floor (physics world)")
    model: Literal["ideal", "ultrasonic"] | None = Field(
        None, description="ideal (the paper: every sensor every control period, Gaussian noise) or ultrasonic "
                          "(sensors.ultrasonic); default: the world's (kinematic: ideal, physics: ultrasonic)")
    ultrasonic: Ultrasonic = Field(default_factory=Ultrasonic, description="the ultrasonic model's parameters")

    @model_validator(mode="after")
    def _names(self):
        names = [s.name for s in self.layout]
        if len(set(names)) != len(names):
            raise ValueError("sensor names must be unique")
        if not names:
            raise ValueError("at least one sensor is needed")
        for group in self.ultrasonic.groups:
            for n in group:
                if n not in names:
                    raise ValueError(f"ultrasonic.groups: no sensor named {n!r}")
        return self



class Disturbances(Strict):
    """Seeded sources of non-systematic odometry error in the physics world (docs/odometry.md).
    Every draw comes from the run's seed; all are off by default."""
    roughness_height: NonNeg = Field(0.0, description="m, peak-to-peak height of the floor bumps (a heightfield); 0 = flat")
    roughness_length: PosFloat = Field(0.15, description="m, correlation length (bump size) of the rough floor")
    area: tuple[float, float, float, float] | None = Field(
        None, description="m, (x_min, x_max, y_min, y_max) of the rough floor and random patches; "
                          "default: around start, target, waypoints and obstacles, 3 m margin")
    random_patches: Annotated[int, Field(ge=0, le=500)] = Field(0, description="number of random friction patches")
    patch_size: tuple[PosFloat, PosFloat] = Field((0.3, 1.5), description="m, range of a random patch's side")
    patch_friction: tuple[PosFloat, PosFloat] = Field((0.4, 1.0), description="range of a random patch's friction")
    caster_swivel: NonNeg = Field(0.0, description="rad; initial swivel of each caster uniform in +-this (pi: any)")
    occupant_mass: PosFloat = Field(80.0, description="kg, occupant mass (inertia scales with it)")
    occupant_com: tuple[float, float, float] = Field(
        (0.05, 0.0, 0.70), description="m, occupant CoM: ahead of the axle, left of the centre line, above the floor")
    occupant_mass_std: NonNeg = Field(0.0, description="kg, per-seed spread of the occupant mass")
    occupant_com_std: tuple[NonNeg, NonNeg, NonNeg] = Field((0.0, 0.0, 0.0), description="m, per-seed spread of the CoM")


class PhysicsSettings(Strict):
    timestep: PosFloat = Field(0.002, description="s, MuJoCo timestep")
    disturbances: Disturbances = Field(default_factory=Disturbances, description="non-systematic error sources")


