"""A scenario: the world, the agent, when an episode ends, the pass criteria and the metrics'
parameters; and the scenario families a seed generates."""
from __future__ import annotations

from typing import Annotated, Literal, cast

from pydantic import ConfigDict, Field, field_validator, model_validator

from wcnav import geometry
from wcnav.config import people as walking
from wcnav.config.agent import AgentSettings
from wcnav.config.base import MAX_SEED, NonNeg, PosFloat, Strict, Vec2
from wcnav.config.world import Chair, Floor, Obstacle, Person, PhysicsSettings, Pose, Sensors, Target


def _judges(metric: str, compare: str, than: str | None = None) -> dict:
    """A criterion's row of the criteria table (:data:`CRITERIA`): the metric it judges and how —
    ``"true"`` (the metric must be true), ``"max"`` (at most the bound), ``"min"`` (at least the
    bound), ``"below"`` (less than the metric ``than``)."""
    return {"judges": {"metric": metric, "compare": compare, **({"than": than} if than else {})}}


class PassCriteria(Strict):
    """Every criterion judges one metric, named in its meaning (the criteria table of
    docs/results.md); a criterion whose metric is missing ("not available") or not a finite
    number ("not finite") fails."""
    reach_target: bool | None = Field(True, description="must reach the target (reached_target)",
                                      json_schema_extra=_judges("reached_target", "true"))
    max_collisions: Annotated[int, Field(ge=0, le=2**31)] | None = Field(
        0, description="collisions allowed", json_schema_extra=_judges("collisions", "max"))
    min_clearance: float | None = Field(None, description="m, smallest min_clearance_m allowed",
                                        json_schema_extra=_judges("min_clearance_m", "min"))
    max_collisions_people: Annotated[int, Field(ge=0, le=2**31)] | None = Field(
        None, description="collisions with people allowed (unset: max_collisions)",
        json_schema_extra=_judges("collisions_people", "max"))
    max_est_final_error: NonNeg | None = Field(None, description="m, largest est_final_error_m allowed",
                                               json_schema_extra=_judges("est_final_error_m", "max"))
    max_est_rmse: NonNeg | None = Field(None, description="m, largest est_rmse_m allowed",
                                        json_schema_extra=_judges("est_rmse_m", "max"))
    max_time_to_target: PosFloat | None = Field(None, description="s, largest time_to_target_s allowed",
                                                json_schema_extra=_judges("time_to_target_s", "max"))
    est_beats_odometry: bool | None = Field(None, description="est_rmse_m < odom_rmse_m",
                                            json_schema_extra=_judges("est_rmse_m", "below", "odom_rmse_m"))
    # navigation metrics (docs/metrics.md)
    min_spl: Annotated[float, Field(ge=0, le=1)] | None = Field(None, description="smallest spl allowed",
                                                                 json_schema_extra=_judges("spl", "min"))
    max_danger_time_frac: Annotated[float, Field(ge=0, le=1)] | None = Field(
        None, description="largest fraction of steps closer than metrics.safety_distance",
        json_schema_extra=_judges("danger_time_frac", "max"))
    max_mean_abs_accel: NonNeg | None = Field(None, description="m/s^2, mean_abs_accel_mps2",
                                              json_schema_extra=_judges("mean_abs_accel_mps2", "max"))
    max_rms_jerk: NonNeg | None = Field(None, description="m/s^3, rms_jerk_mps3",
                                        json_schema_extra=_judges("rms_jerk_mps3", "max"))
    max_cmd_speed_tv: NonNeg | None = Field(None, description="m/s, cmd_speed_tv_mps",
                                            json_schema_extra=_judges("cmd_speed_tv_mps", "max"))
    max_cmd_yaw_rate_tv: NonNeg | None = Field(None, description="rad/s, cmd_yaw_rate_tv_rps",
                                               json_schema_extra=_judges("cmd_yaw_rate_tv_rps", "max"))
    max_curvature_p95: NonNeg | None = Field(None, description="1/m, curvature_p95_per_m",
                                             json_schema_extra=_judges("curvature_p95_per_m", "max"))
    max_total_turn: NonNeg | None = Field(None, description="deg, total_turn_deg",
                                          json_schema_extra=_judges("total_turn_deg", "max"))


def _table() -> dict[str, dict[str, str]]:
    out = {}
    for name, f in PassCriteria.model_fields.items():
        extra = cast(dict[str, dict[str, str]], f.json_schema_extra or {})
        if "judges" not in extra:            # a criterion that judges nothing would never fail
            raise TypeError(f"PassCriteria.{name}: declare the metric it judges "
                            "(json_schema_extra=_judges(metric, compare))")
        out[name] = dict(extra["judges"])
    return out


# the criteria table, from the schema: criterion -> {"metric", "compare"[, "than"]}
CRITERIA: dict[str, dict[str, str]] = _table()
NAVIGATION_CRITERIA = ("min_spl", "max_danger_time_frac", "max_mean_abs_accel", "max_rms_jerk",
                       "max_cmd_speed_tv", "max_cmd_yaw_rate_tv", "max_curvature_p95", "max_total_turn")


class MetricsParams(Strict):
    """Parameters of the navigation metrics (docs/metrics.md)."""
    safety_distance: NonNeg = Field(0.2, description="m; danger_time_frac counts the steps with clearance below this")
    pivot_speed: NonNeg = Field(0.05, description="m/s; slower steps are pivot turns, left out of curvature_p95_per_m")
    path_cell: PosFloat = Field(0.05, description="m, grid cell of the shortest path behind spl")


class EpisodeSettings(Strict):
    """When an episode ends (docs/results.md, "When an episode ends"): at a collision (if
    ``end_on_collision``), when the agent declares arrival (then once the chair is at rest), when
    the chair has stood still for ``settle_time`` after moving, or at ``time_limit``."""
    end_on_collision: bool = Field(True, description="a collision ends the episode")
    settle_time: PosFloat = Field(2.0, description="s at rest after moving that end the episode (settled); "
                                  "also the longest wait for rest after the agent declares arrival")
    wait_near: NonNeg = Field(0.0, description="m; a chair at rest with a person's disc nearer its footprint than "
                              "this is waiting, not settled (0: never; hallway-people sets 1.2; docs/people.md)")
    rest_speed: PosFloat = Field(0.01, description="m/s; at rest: true |v| at most this ...")
    rest_yaw_rate: PosFloat = Field(0.02, description="rad/s ... and true |omega| at most this")


class Generator(Strict):
    """Random scenario families: a seed derives the obstacle field."""
    kind: Literal["clutter", "doorways", "hallway-people", "crossing", "crowd"] = Field(
        description="the family; hallway-people also sets the wait at the wall where the scenario leaves it "
                    "unset (agent.lane, agent.dvz.pivot_limit, episode.wait_near: docs/people.md)")
    room: tuple[PosFloat, PosFloat] = Field((10.0, 10.0), description="m, room size (clutter)")
    obstacles: Annotated[int, Field(ge=0, le=10_000)] = Field(8, description="number of obstacles (clutter)")
    size_range: tuple[PosFloat, PosFloat] = Field((0.3, 0.8), description="m, obstacle size range")
    keep_clear: PosFloat = Field(1.2, description="m kept free around start and target")
    doors: Annotated[int, Field(ge=1, le=1000)] = Field(3, description="door openings (doorways)")
    door_width: PosFloat = Field(0.9, description="m, clear width between the frames (doorways)")
    door_frame: NonNeg = Field(0.05, description="m across the corridor of each of a door's two jambs (doorways; 0: none)")
    unknown_fraction: Annotated[float, Field(ge=0, le=1)] = Field(
        0.0, description="fraction of the generated obstacles (not walls) unknown to the agent's map")
    people: Annotated[int, Field(ge=0, le=1000)] | None = Field(
        None, description="pedestrians (hallway-people, crossing, crowd; unset: the family's default)")
    behaviour: Literal["scripted", "social"] | None = Field(
        None, description="the generated pedestrians' behaviour (unset: scripted)")
    detour: bool | None = Field(
        None, description="the generated social pedestrians go round the chair (people's detour; unset: off)")


ROUTE_CELL = 0.1       # m, the cell of the agent's route grid (agent/route.py's default)


class Scenario(Strict):
    name: str = Field(description="scenario name")
    description: str = Field("", description="one line")
    time_limit: PosFloat = Field(60.0, description="s of simulated time")
    episode: EpisodeSettings = Field(default_factory=EpisodeSettings, description="when an episode ends")
    start: Pose = Field(default_factory=Pose, description="believed (nominal) start pose")
    target: Target
    waypoints: list[Vec2] = Field(default_factory=list, description="m; intermediate goals visited in order before the target")
    obstacles: list[Obstacle] = Field(default_factory=list)
    people: list[Person] = Field(default_factory=list, description="pedestrians, unknown to the agent (docs/people.md)")
    floor: Floor = Field(default_factory=Floor)
    chair: Chair = Field(default_factory=Chair)
    sensors: Sensors = Field(default_factory=Sensors)
    agent: AgentSettings = Field(default_factory=AgentSettings)
    physics: PhysicsSettings = Field(default_factory=PhysicsSettings)
    kinematic_substep: PosFloat = Field(0.01, description="s, integration step of the kinematic world")
    generator: Generator | None = None
    generated_seed: Annotated[int, Field(ge=0, le=MAX_SEED)] | None = Field(None, description="set by the generator: the seed whose field this is")
    pass_: PassCriteria = Field(default_factory=PassCriteria, alias="pass")
    metrics: MetricsParams = Field(default_factory=MetricsParams, description="navigation-metric parameters")

    model_config = ConfigDict(extra="forbid", validate_assignment=True, populate_by_name=True,
                              allow_inf_nan=False)

    @model_validator(mode="after")
    def _feasible(self):
        ratio = self.agent.control_period / self.physics.timestep
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"agent.control_period ({self.agent.control_period} s) must be a whole "
                             f"multiple of physics.timestep ({self.physics.timestep} s)")
        world = geometry.Map.from_obstacles(self.obstacles)
        fp = geometry.footprint_polygon(self.chair.footprint)
        if world.contains_point(self.target.x, self.target.y):
            raise ValueError(f"target ({self.target.x}, {self.target.y}) lies inside an obstacle")
        for k, w in enumerate(self.waypoints):
            if world.contains_point(w[0], w[1]):
                raise ValueError(f"waypoints[{k}] ({w[0]}, {w[1]}) lies inside an obstacle")
        self._bounded_grids(world)
        c = float(world.clearance(fp, (self.start.x, self.start.y, self.start.theta)))
        if c <= 0.0:
            raise ValueError(f"start pose ({self.start.x}, {self.start.y}, {self.start.theta}) "
                             "overlaps an obstacle or wall")
        if self.people:
            walking.check_chair(self.people, fp, (self.start.x, self.start.y, self.start.theta))
        free = self.agent.localization.free_space
        x0, x1, y0, y1 = self.chair.footprint
        if free is not None and (x1 - x0 <= 2.0 * free or y1 - y0 <= 2.0 * free):
            raise ValueError(f"agent.localization.free_space: {free:g} m would shrink the chair's footprint "
                             f"{x1 - x0:g} m x {y1 - y0:g} m to nothing")
        return self

    @field_validator("people")
    @classmethod
    def _walkable(cls, people, info):
        if people and "obstacles" in info.data:
            walking.check(people, geometry.Map.from_obstacles(info.data["obstacles"]))
        return people

    def _bounded_grids(self, world: geometry.Map) -> None:
        """The grids this scenario's run will build are within :data:`geometry.MAX_GRID_CELLS`:
        the SPL's shortest path (metrics/navigation.py, over the map, start and target, 1 m
        around) and, with ``agent.route``, the route (agent/route.py, over the known map)."""
        ends = [(self.start.x, self.start.y), (self.target.x, self.target.y)]

        def around(m: geometry.Map, points, margin: float):
            x0, x1, y0, y1 = m.bounds() if len(m.rects) or len(m.circles) else (0.0, 0.0, 0.0, 0.0)
            xs, ys = [x0, x1] + [p[0] for p in points], [y0, y1] + [p[1] for p in points]
            return min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin
        geometry.check_grid(around(world, ends, 1.0), self.metrics.path_cell, "metrics.path_cell", "the SPL grid")
        if self.agent.route:
            known = geometry.Map.from_obstacles([o for o in self.obstacles if o.known])
            geometry.check_grid(around(known, ends + [tuple(w) for w in self.waypoints], 1.0), ROUTE_CELL,
                                "agent.route", "the route grid")


