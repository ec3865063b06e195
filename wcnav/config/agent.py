"""The ``[agent]`` table: the agent's kind and parameters, and the paper agent's control period,
motion model, localization, DVZ and collision monitor (docs/agents.md)."""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from wcnav.config.base import NonNeg, PosFloat, Strict

# --------------------------------------------------------------------------- the agent

class MotionModel(Strict):
    """Odometry error model of the filter's prediction (eq. 17; docs/odometry.md).

    ``kind = "wheel"``: per-wheel displacement noise with the variance of
    ``agent.localization.motion_noise`` and ``motion_floor_std`` (the default).
    ``kind = "thrun"``: Thrun, Burgard & Fox's odometry model (Probabilistic Robotics, Table 5.6);
    ``alpha`` are coefficients of VARIANCES, not of standard deviations (ros-planning/navigation#20).
    The scales are Borenstein's systematic corrections (UMBmark): the agent's odometry and filter use
    wheel radii ``wheel_radius * left/right_radius_scale`` and track ``track * track_scale``."""
    kind: Literal["wheel", "thrun"] = Field("wheel", description="per-wheel noise or Thrun's rot1-trans-rot2 model")
    alpha: tuple[NonNeg, NonNeg, NonNeg, NonNeg] = Field(
        (0.01, 0.0005, 0.001, 0.0001),
        description="thrun: a1 (rad^2/rad^2), a2 (rad^2/m^2), a3 (m^2/m^2), a4 (m^2/rad^2): "
                    "var(rot) = a1 rot^2 + a2 trans^2, var(trans) = a3 trans^2 + a4 (rot1^2 + rot2^2)")
    floor_std: tuple[NonNeg, NonNeg] = Field(
        (0.0005, 0.001), description="thrun: m, rad; noise floor of each step's translation and rotations")
    left_radius_scale: PosFloat = Field(1.0, description="believed / nominal left wheel radius (Borenstein c_L)")
    right_radius_scale: PosFloat = Field(1.0, description="believed / nominal right wheel radius (Borenstein c_R)")
    track_scale: PosFloat = Field(1.0, description="believed / nominal track (Borenstein E_b)")
    rotation_noise: tuple[NonNeg, NonNeg] = Field(
        (0.0, 0.0), description="wheel: (c in m, d): variance c|D| + d D^2 added to the wheels' difference D = ds_R - ds_L")
    track_std: NonNeg = Field(
        0.0, description="relative std of the effective track over a run (each particle draws its own track factor)")
    track_rates: list[NonNeg] = Field(
        [], description="rad/s, increasing: yaw-rate knots of the effective-track table (empty: constant track)")
    track_speeds: list[NonNeg] = Field(
        [], description="m/s, increasing: speed knots of the effective-track table (empty: rate only)")
    track_factors: list[list[PosFloat]] = Field(
        [], description="b_eff / (track * track_scale) at each (rate, speed) knot: one row per rate, one column per speed")
    integration: Literal["euler", "arc"] = Field(
        "euler", description="eq. (3) with the heading at the step's start, or the exact arc of each step")

    @model_validator(mode="after")
    def _table(self):
        for name in ("track_rates", "track_speeds"):
            k = getattr(self, name)
            if any(b <= a for a, b in zip(k, k[1:])):
                raise ValueError(f"{name} must be strictly increasing")
        if self.track_factors:
            cols = max(1, len(self.track_speeds))
            if len(self.track_factors) != len(self.track_rates) or any(len(r) != cols for r in self.track_factors):
                raise ValueError(f"track_factors must have {len(self.track_rates)} row(s) (track_rates) of "
                                 f"{cols} value(s) (track_speeds)")
        return self


class BeamModel(Strict):
    """Thrun's beam model of a range finder (Probabilistic Robotics, Table 6.1): a mixture of a
    Gaussian hit around the expected range, an exponential short reading, the maximum-range reading
    and a uniform random one. ``wcnav sensors`` fits it to the physics world (Table 6.2)."""
    z_hit: NonNeg = Field(0.85, description="weight of the hit component")
    z_short: NonNeg = Field(0.0, description="weight of the short (unexpected obstacle) component")
    z_max: NonNeg = Field(0.10, description="weight of the max-range (no echo) component")
    z_rand: NonNeg = Field(0.05, description="weight of the uniform component")
    sigma_hit: PosFloat = Field(0.15, description="m, std of the hit component")
    lambda_short: PosFloat = Field(1.0, description="1/m, rate of the short component")
    short_gate: Annotated[float, Field(gt=0, le=1)] = Field(
        1.0, description="drop a reading from the update when the belief's probability that it is short (an "
                         "obstacle the map does not know: the short component's share of its likelihood, averaged "
                         "over the particles' weights) exceeds this (e.g. 0.5, with z_short > 0); 1 keeps every reading")
    skip_error_threshold: Annotated[float, Field(gt=0, lt=1)] | None = Field(
        None, description="the gate's fallback (ROS AMCL's beam_skip_error_threshold): when the gate would leave out "
                          "more than this fraction of the last skip_window fresh readings, it is judged wrong (the "
                          "belief is) and the update uses every reading; unset: off")
    skip_window: Annotated[int, Field(ge=1, le=1000)] = Field(
        8, description="fresh readings (the current update's and those before) the fallback's fraction is taken over")
    edge_blur: Annotated[float, Field(ge=0, lt=0.5)] = Field(
        0.0, description="rad; with the ultrasonic expected echo (expected = sensor), a reading's likelihood is the "
                          "mean of those with the cone's half-angle narrowed and widened by this (its edge is not "
                          "sharp: an echo at the edge is expected or not within the particles' spread); 0: one sharp "
                          "cone (0.1 tried: docs/sensors.md)")

    @model_validator(mode="after")
    def _weights(self):
        total = self.z_hit + self.z_short + self.z_max + self.z_rand
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"z_hit + z_short + z_max + z_rand must be 1 (got {total:.6g})")
        return self


class Recovery(Strict):
    """Augmented MCL's recovery (Probabilistic Robotics, Table 8.3; ROS AMCL's recovery_alpha_slow /
    recovery_alpha_fast): when the short-term average of the readings' likelihood falls below the
    long-term one, particles are re-drawn, here around the estimate."""
    alpha_slow: Annotated[float, Field(gt=0, lt=1)] = Field(0.001, description="decay rate of the long-term average w_slow")
    alpha_fast: Annotated[float, Field(gt=0, lt=1)] = Field(0.1, description="decay rate of the short-term average w_fast")
    spread: tuple[PosFloat, PosFloat, PosFloat] = Field(
        (0.2, 0.2, 0.5), description="m, m, rad: std of the re-drawn particles around the estimate")

    @model_validator(mode="after")
    def _rates(self):
        if self.alpha_slow >= self.alpha_fast:
            raise ValueError("alpha_slow must be smaller than alpha_fast (Table 8.3: 0 <= a_slow << a_fast)")
        return self


# The per-wheel odometry noise (a in m, b, floor std in m per step: variance a|ds| + b ds^2 + floor^2
# of each wheel's step, eq. 17) the particle filter trusts, per floor: the maximum-likelihood fit to
# the odometry's error against contact physics by ``wcnav odometry`` on each floor's even seeds
# (suites/odometry/terrain-nominal.toml: the nominal chair; docs/odometry.md, section 7.2). A floor's name:
# the odometry as the agent has it by default (no corrections); "_calibrated": after UMBmark's
# corrections on the flat floor (an agent whose motion_model applies them); "flat_fig5_chair": the
# flat floor, uncorrected, with paper-fig5's chair errors (radii 1.004 / 0.998, track 1.02);
# "paper": wcnav's setting before (docs/paper-notes.md).
MEASURED_WHEEL_NOISE: dict[str, tuple[float, float, float]] = {
    "flat": (2.44e-11, 0.0, 1.92e-3),
    "cross_slope": (1.81e-13, 0.0, 1.82e-3),
    "ramp": (1.02e-11, 0.0, 1.84e-3),
    "high_pile": (1e-10, 0.0, 2.69e-3),
    "wet_tile": (2.48e-4, 2.79e-13, 3.58e-3),
    "flat_calibrated": (0.0, 1.85e-11, 4.74e-4),
    "cross_slope_calibrated": (3.76e-12, 0.0, 8.99e-4),
    "ramp_calibrated": (2.34e-5, 0.0, 4.78e-4),
    "high_pile_calibrated": (6.68e-13, 0.0, 1.17e-3),
    "wet_tile_calibrated": (4.46e-4, 0.0, 6.89e-6),
    "flat_fig5_chair": (8.78e-11, 0.0, 3.25e-3),
    "paper": (0.001, 0.0005, 0.001),
}
NoiseSource = Literal["flat", "cross_slope", "ramp", "high_pile", "wet_tile", "flat_calibrated",
                      "cross_slope_calibrated", "ramp_calibrated", "high_pile_calibrated", "wet_tile_calibrated",
                      "flat_fig5_chair", "paper"]


class Localization(Strict):
    """Particle filter (paper sec. 4)."""

    @model_validator(mode="before")
    @classmethod
    def _measured_noise(cls, data: Any) -> Any:
        """``motion_noise`` and ``motion_floor_std`` left unset take ``motion_noise_from``'s row of
        MEASURED_WHEEL_NOISE (an unknown name keeps the flat row here and fails as a Literal)."""
        if not isinstance(data, dict):
            return data
        a, b, f = MEASURED_WHEEL_NOISE.get(data.get("motion_noise_from", "flat"), MEASURED_WHEEL_NOISE["flat"])
        data = dict(data)
        data.setdefault("motion_noise", (a, b))
        data.setdefault("motion_floor_std", f)
        return data

    particles: Annotated[int, Field(ge=1, le=200000)] = Field(1000, description="N, eq. 16")
    init_std: tuple[NonNeg, NonNeg, NonNeg] = Field(
        (0.1, 0.1, 0.05), description="m, m, rad: spread of the initial particles (eq. 16)")
    sigma: PosFloat = Field(0.15, description="m, sigma_y of the range likelihood (eq. 19)")
    likelihood: Literal["sum", "product", "beam"] = Field(
        "beam", description="the paper's Gaussian (eq. 19) combined by sum (eq. 20) or product (Bayes), "
                               "or Thrun's beam mixture (agent.localization.beam), product")
    beam: BeamModel = Field(default_factory=lambda: BeamModel(), description="likelihood = beam: its parameters")
    estimate: Literal["max_weight", "mean"] = Field(
        "mean", description="largest-weight particle (paper) or weighted mean")
    update_on: Literal["detections", "all"] = Field(
        "detections", description="use only echoes (paper) or also max-range readings")
    expected: Literal["cone", "sensor"] = Field(
        "sensor", description="the reading a particle expects (eq. 18): the exact cone's nearest obstacle point "
                              "('cone', the paper's) or what the chair's sonar returns ('sensor': with an "
                              "ultrasonic sonar its echo loss at oblique incidence and its beam pattern, "
                              "docs/sensors.md; with an ideal sonar the cone)")
    resample_threshold: Annotated[float, Field(gt=0, le=1)] = Field(
        0.5, description="resample when N_eff < this * N (N_th)")
    motion_noise_from: NoiseSource = Field(
        "flat", description="the floor whose odometry error, measured against contact physics (wcnav odometry), "
                            "sets motion_noise and motion_floor_std when they are unset; 'paper': the setting "
                            "wcnav had before (0.001 m, 0.0005; 0.001 m), far wider (docs/odometry.md, 7.2)")
    motion_noise: tuple[NonNeg, NonNeg] = Field(
        MEASURED_WHEEL_NOISE["flat"][:2],
        description="(a in m, b): per-wheel variance a|ds| + b ds^2 of each step's displacement ds "
                    "(unset: motion_noise_from's)")
    motion_floor_std: NonNeg = Field(
        MEASURED_WHEEL_NOISE["flat"][2], description="m, per-wheel noise floor per step (unset: motion_noise_from's)")
    motion_model: MotionModel = Field(default_factory=MotionModel, description="odometry error model and corrections")
    free_space: NonNeg | None = Field(
        None, description="m; the map prior p(x | m): a particle whose footprint, shrunk by this on every side, "
                          "overlaps the known map is impossible (weight 0) at each update; unset: off")
    recovery: Recovery | None = Field(
        None, description="augmented MCL (Table 8.3): when w_fast / w_slow falls, re-draw max(0, 1 - w_fast / w_slow) "
                          "of the particles around the estimate; unset: off")
    update_min: tuple[NonNeg, NonNeg] | None = Field(
        None, description="m, rad: update the localizer with the sonar only once the odometry has moved this far or "
                          "turned this much since its last update (ROS AMCL's update_min_d, update_min_a: readings "
                          "from one place are not independent evidence); unset: every control step (the paper)")


class DVZ(Strict):
    """Deformable virtual zone (paper sec. 3, eqs. 4-14)."""
    lambda_cx: PosFloat = Field(0.5, description="s^2/m, lambda in c_x = lambda u^2 + c_x^min (eq. 5)")
    cx_min: PosFloat = Field(1.0, description="m, c_x^min (eq. 5)")
    cy_ratio: PosFloat = Field(math.sqrt(5) / 3, description="c_y / c_x (eq. 5: sqrt(5)/3)")
    ax_ratio: float = Field(-2.0 / 3.0, description="a_x / c_x (eq. 5: -2/3)")
    k_u: PosFloat = Field(0.5, description="K_u, eq. 14")
    k_r: PosFloat = Field(4.0, description="K_r, eq. 14")
    sectors: Annotated[int, Field(ge=1, le=180)] = Field(18, description="bearing sectors of the intrusion quadrature (eq. 10)")
    memory_time: NonNeg = Field(6.0, description="s an echo is remembered (in the odometry frame)")
    memory_radius: PosFloat = Field(2.5, description="m; remembered echoes farther than this are forgotten")
    min_distance: PosFloat = Field(0.05, description="m, d(alpha) is floored here so I stays bounded")
    max_intrusion: PosFloat = Field(20.0, description="upper bound on I (sec. 3.3)")
    enter: NonNeg = Field(0.05, description="switch to avoidance when I exceeds this (hysteresis)")
    leave: NonNeg = Field(0.02, description="switch back when I stays below this ...")
    leave_hold: NonNeg = Field(2.0, description="s ... for this long")
    max_wheel_speed: PosFloat = Field(3.0, description="rad/s, wheel speed limit in avoidance mode")
    max_speed: PosFloat = Field(0.5, description="m/s, linear speed limit in avoidance mode")
    max_yaw_rate: PosFloat = Field(1.0, description="rad/s, yaw-rate limit in avoidance mode")
    creep_speed: NonNeg = Field(0.3, description="m/s, least forward speed in avoidance while the front is clear")
    pivot_limit: NonNeg = Field(0.0, description="rad; > 0: on a leg along a corridor (agent.lane finds them) a "
                                                 "blocked turn on the spot stops once the goal is this far off the "
                                                 "heading (the chair stands until the way ahead is clear) instead of "
                                                 "turning it away from the goal; 0: off (the paper's; hallway-people "
                                                 "sets 1.0)")
    goal_behind: bool = Field(False, description="in avoidance with the goal more than 90 deg off the heading: eq. (14)'s "
                                                 "speed without the creep floor and the target's yaw rate unfaded (off: "
                                                 "the creep floor always; docs/people.md)")
    stop_clearance: NonNeg = Field(0.2, description="m, front clearance below which avoidance stops and turns")
    goal_fade: PosFloat = Field(0.3, description="in avoidance the go-to-goal yaw rate is added, scaled by max(0, 1 - I/goal_fade)")
    path_margin: NonNeg = Field(0.05, description="m added to the chair's half-width for the blocked-ahead test")
    min_turn_rate: NonNeg = Field(0.3, description="rad/s, turn rate when blocked ahead and J_theta ~ 0")
    perception: Literal["paper", "median"] = Field(
        "median", description="readings the DVZ and the blocked test act on: as they come (paper) or each sensor's "
                              "median of its last perception_window fresh readings (one outlier or dropout is ignored)")
    perception_window: Annotated[int, Field(ge=1, le=9)] = Field(3, description="fresh readings per sensor in the median")


class Tracks(Strict):
    """Tracks of the unexplained echoes (wcnav.agent.tracks): the collision monitor predicts the
    moving ones along their velocity over its horizon (an addition to the paper)."""
    enabled: bool = Field(False, description="track the echoes the map does not explain (odometry frame, a "
                                             "constant-velocity Kalman filter each) and sweep the moving ones moving")
    sigma: PosFloat = Field(0.1, description="m, std of an echo's position (its point on the cone's axis)")
    accel: PosFloat = Field(0.5, description="m²/s³, spectral density of a track's white acceleration")
    gate: PosFloat = Field(9.21, description="chi-square gate of an echo's Mahalanobis distance² to a track "
                                             "(2 degrees of freedom; 9.21: 99 %)")
    speed_std: PosFloat = Field(1.0, description="m/s, std of a new track's velocity (it starts at rest)")
    lost: PosFloat = Field(0.5, description="s a track is kept without an echo")
    confirm: Annotated[int, Field(ge=1, le=1000)] = Field(3, description="echoes a track needs before it moves")
    min_speed: NonNeg = Field(0.3, description="m/s; a slower track stands still (the memory's)")
    significance: NonNeg = Field(1.5, description="a track moves only when its speed is this many of its stds")
    radius: NonNeg = Field(0.1, description="m; a moving track is a disc of this radius about its echo")


class Safety(Strict):
    """Collision monitor (wcnav.agent.safety): an addition to the paper, after Nav2's collision
    monitor; ``enabled = false`` gives the paper's navigator unchanged (no monitor, turn arbiter,
    arrival check, echo memory, door behaviour or re-planning: docs/paper-notes.md)."""
    enabled: bool = Field(True, description="scale down or stop commands whose predicted sweep meets an obstacle")
    margin: NonNeg = Field(0.05, description="m kept between the footprint and any obstacle")
    horizon: PosFloat = Field(1.0, description="s a command is held for in the predicted sweep")
    time_before_collision: PosFloat = Field(
        0.5, description="s; a command whose sweep hits sooner than this is scaled by t_c / this")
    min_scale: Annotated[float, Field(ge=0, le=1)] = Field(
        0.2, description="below this scale the chair stops (and looks for a free turn on the spot)")
    turn_rate: PosFloat = Field(0.4, description="rad/s of a turn on the spot chosen by the monitor")
    turn_angle: PosFloat = Field(0.5, description="rad of a turn's sweep that must be free to take it")
    sigma_inflation: NonNeg = Field(
        2.0, description="the footprint is inflated against the known map by this many stds of the estimate")
    explained: NonNeg = Field(
        0.15, description="m; an echo within this of the known map's range (seen from the estimate) is the map's, "
                          "not remembered")
    max_inflation: NonNeg = Field(0.05, description="m, the most the footprint is inflated against the known map")
    reverse_speed: NonNeg = Field(0.1, description="m/s of the backing-up escape when no turn is free (0: never back up)")
    reverse_distance: PosFloat = Field(0.3, description="m behind the chair that must be free to back up")
    reverse_limit: NonNeg = Field(
        0.0, description="m the backing-up escape may go on once the navigator's forward command would pass, "
                         "looking for a free turn on the spot; a turn found after backing up is made in full "
                         "(turn_angle). 0 (the default): the escape ends as soon as the command passes; 0.6 "
                         "passes more clutter-unknown rooms but drove dead reckoning into walls (docs/paper-notes.md)")
    memory_time: NonNeg = Field(20.0, description="s an echo is remembered (odometry frame)")
    memory_radius: PosFloat = Field(3.0, description="m; remembered echoes farther than this are forgotten")
    memory_points: Annotated[int, Field(ge=1, le=100_000)] = Field(
        600, description="most echoes remembered (with echo_depth, raise it: its layers write several points for one)")
    resolution: PosFloat = Field(0.02, description="m the fastest footprint point moves between sweep samples")
    max_samples: Annotated[int, Field(ge=2, le=100_000)] = Field(200, description="most samples of one sweep")
    epsilon: NonNeg = Field(1e-3, description="m; closer than the margin, only a sweep that gets closer still is a hit")
    pinch: NonNeg = Field(
        0.0, description="m; on the way to the final goal, a sweep sample is a hit where a side of the footprint (its "
                         "left or right edge, which no sonar cone covers) comes nearer the known map than this, closer "
                         "than at the start, from a start clearance of at least pinch_floor: the chair does not narrow, "
                         "on a side it cannot see, a gap a person walking along the wall could stand in "
                         "(wcnav.agent.safety, docs/people.md); 0: off")
    pinch_floor: NonNeg = Field(
        0.45, description="m; pinch: a side already nearer the known map than this (no person fits there) is not held")
    pinch_lateral: bool = Field(
        False, description="pinch: a side's gap is the widest strip beside it (the side's length, pinch_floor to pinch "
                           "wide, in 6 steps) clear of the known map, so that a wall ahead of the chair is not its "
                           "side's; false: the side's distance to the map")
    wall_band: NonNeg = Field(
        0.0, description="m; within the margin of the known map, a sweep is a hit only once it comes this much closer "
                         "than the clearance the chair had when it came within the margin (a hysteresis against the "
                         "estimate's jitter, wcnav.agent.safety); 0: off")
    blocked_speed: NonNeg = Field(
        0.0, description="m/s; for replan_period s after the route is blocked by what the map does not know with no "
                         "other way, the command is slowed (u and r by one factor) so that its fastest footprint "
                         "point, |u| + |r| x the corner radius, moves at most this fast; 0: off")
    free_time: NonNeg = Field(
        0.0, description="s; a turn on the spot is a hit where its footprint's outline comes into a cell (odometry "
                         "frame) no fresh reading has seen through, and the footprint not covered, within this "
                         "many seconds: turn only where the sonar has looked (wcnav.agent.free_space); 0: off")
    arc_radius: NonNeg = Field(
        0.0, description="m; a forward command whose arc is tighter than this radius (u < |r| x arc_radius) is a hit "
                         "where its footprint's outline leaves the strip straight ahead of the footprint (beside it or "
                         "behind) into a cell (odometry frame) no fresh reading has seen through and the footprint not "
                         "covered (within free_time if set, else ever): a tight arc slides only into ground looked at "
                         "(wcnav.agent.free_space); straight and wider moves as before; 0: off")
    side_memory: bool = Field(
        False, description="a remembered echo ages (memory_time) only while it lies in a cone within the range a "
                           "reading is trusted to see there; beside and behind the chair it is kept until farther than "
                           "memory_radius (wcnav.agent.echoes.hold_unseen); false: every echo ages")
    arbiter: bool = Field(True, description="one owner of every turn decision (wcnav.agent.arbiter): the blocked pivot, "
                                            "the monitor's escape and the controller keep one side")
    turn_hold: NonNeg = Field(1.5, description="s the arbiter keeps a side after its last reason ended")
    free_way: bool = Field(
        False, description="the arbiter lets go of its held side when the command it straightened would not pass the "
                           "monitor and the controller's own command would (wcnav.agent.arbiter); false: the "
                           "straightened command goes to the monitor whatever it says")
    own_reason: bool = Field(
        False, description="the monitor's not passing a command renews the arbiter's held side (reason \"escape\") only "
                           "when the command is the controller's own, not the arbiter's straightening of it "
                           "(wcnav.agent.arbiter); false: any command the monitor does not pass renews it")
    side_recheck: bool = Field(
        False, description="the DVZ's blocked pivot keeps the arbiter's held side only while that turn on the spot is "
                           "free or the other's is not; else the other side is held (wcnav.agent.arbiter); false: the "
                           "held side whatever the monitor says of it")
    side_recheck_once: bool = Field(
        False, description="with side_recheck, the held side gives way at most once until it is released "
                           "(wcnav.agent.arbiter); false: as often as its turn is refused")
    arrival_check: bool = Field(True, description="declare arrival only while the estimate's position std is within "
                                                  "the target tolerance (wcnav.agent.arrival)")
    echoes: Literal["axis", "arc"] = Field(
        "arc", description="an unexplained echo is remembered as the point on its cone's axis (axis) or as the arc "
                           "across its cone, of the perceived reading (arc); either way a fresh reading erases what it "
                           "sees through (wcnav.agent.echoes)")
    carve_margin: NonNeg = Field(0.1, description="m; a remembered echo this much nearer than a fresh "
                                                 "reading inside its cone is erased (wcnav.agent.echoes)")
    carve_edge_range: Annotated[float, Field(gt=0, le=1)] = Field(
        0.5, description="the range a reading is trusted to see through at its cone's edge / max_range: a fresh "
                         "reading erases the remembered echoes in its cone nearer than min(reading, max_range * "
                         "this^((theta/alpha)^2)) - carve_margin (wcnav.agent.echoes; a beam is weak at its edges)")
    memory_cell: NonNeg = Field(0.05, description="m; echoes = arc: one remembered point per cell of this size")
    echo_depth: NonNeg = Field(
        0.0, description="m; echoes = arc: an unexplained echo's arc is also remembered this far behind it, in layers "
                         "echo_layer apart (an obstacle has a depth the cone does not see: wcnav.agent.echoes); 0: "
                         "the arc alone (0.3 tried, with memory_points 2400: docs/paper-notes.md)")
    echo_layer: PosFloat = Field(0.1, description="m between the layers of an echo's depth (echo_depth)")
    lost_time: PosFloat = Field(20.0, description="s arrival may stay withheld (looking for a landmark) before "
                                                  "the chair stops, lost, without declaring it")
    agreement: Annotated[float, Field(ge=0, le=1)] = Field(
        0.0, description="declare arrival only while at least this share of the recent echoes agree with the known "
                          "map at the estimate (within agreement_tolerance of its expected reading: a confidently "
                          "wrong belief, wcnav.agent.arrival); 0: off")
    agreement_window: PosFloat = Field(3.0, description="s of fresh readings the agreement is taken over")
    agreement_tolerance: PosFloat = Field(0.3, description="m an echo may differ from the map's range at the estimate "
                                                           "and still agree")
    agreement_echoes: Annotated[int, Field(ge=1, le=10_000)] = Field(
        8, description="fewest echoes in the window to judge the agreement by (fewer: not judged)")
    tracks: Tracks = Field(default_factory=Tracks, description="tracks of the unexplained echoes; the moving "
                                                               "ones are swept moving (wcnav.agent.tracks)")


class Doors(Strict):
    """Passing known doors (wcnav.agent.doors): an addition to the paper, on only with the collision
    monitor (which guards the frame the door behaviour lets the zone ignore)."""
    enabled: bool = Field(True, description="find the openings on the way in the known map and pass them on their centre line")
    max_width: PosFloat = Field(1.3, description="m; a narrower free width across the way is a door")
    approach: PosFloat = Field(1.5, description="m before the door's plane where the door behaviour starts")
    exit: PosFloat = Field(0.7, description="m after the door's plane where it ends (the chair's rear is through)")
    lookahead: PosFloat = Field(0.45, description="m; the chair steers for the centre-line point this far ahead")
    speed: PosFloat = Field(0.25, description="m/s, most forward speed through a door")
    gate: NonNeg = Field(0.25, description="m before the door's plane where the chair's front must be lined up, "
                                           "or it backs up and tries again")
    reverse_speed: PosFloat = Field(0.1, description="m/s of that backing up")
    turn_gain: PosFloat = Field(1.5, description="1/s; yaw rate per rad of bearing to the centre-line point")
    max_turn_rate: PosFloat = Field(0.6, description="rad/s, most yaw rate in a door")
    align: bool = Field(True, description="at the gate, a chair whose lateral offset fits but whose heading does "
                                          "not turns on the spot to the door's direction (off: it backs up)")
    leave: bool = Field(True, description="after a door the monitor keeps the door's margin until a turn on the "
                                          "spot either way is free by its own (or the chair is approach beyond "
                                          "the exit)")
    align_rate: NonNeg = Field(0.15, description="rad/s, least yaw rate of that turn")
    aligned: Annotated[float, Field(gt=0, le=1)] = Field(
        0.5, description="fraction of the slack the lateral offset alone must fit in for that turn (it ends "
                         "when the chair is lined up)")
    margin: NonNeg = Field(0.02, description="m the monitor keeps to the known frame in a door (and its most "
                                             "inflation); the zone ignores points beyond the half-width minus this")


class Lane(Strict):
    """Keeping to the right of a corridor (wcnav.agent.lane): an addition to the paper, off by default
    (the family hallway-people sets enabled, pursuit 1.0 and wait_gap 0.1: wcnav.config.crowds.SETTINGS)."""
    enabled: bool = Field(False, description="move each leg of the way that runs along a corridor of the known map "
                                             "to its right, so that people can pass on the left")
    wall_gap: NonNeg = Field(0.25, description="m between the chair's right side and the corridor's right wall")
    corridor: PosFloat = Field(3.0, description="m; a passage across a leg narrower than this is a corridor")
    lead: PosFloat = Field(1.0, description="m after a leg's start where its lane begins, and before its end where "
                                            "it ends")
    yield_time: NonNeg = Field(10.0, description="s the chair keeps to its lane, slowly, while what the map does not "
                                                 "hold intrudes its zone, before it avoids it (0: never yields)")
    yield_speed: NonNeg = Field(0.05, description="m/s, most forward speed while it yields")
    give_way: bool = Field(True, description="move to the corridor's other side when what the map does not hold is "
                                             "ahead in the chair's lane (at most once per yield_time)")
    pursuit: NonNeg = Field(0.0, description="m; > 0: steer for the lane's point this far ahead of the chair (pure "
                                             "pursuit of the lane's line); 0: for the lane's end")
    wait_gap: NonNeg = Field(0.0, description="m; > 0: instead of yielding or giving way, the chair draws in until its "
                                              "right side is this far from the wall and waits there, standing, while "
                                              "something the map does not hold is in the way (needs pursuit; 0: off)")
    draw_in: PosFloat = Field(0.5, description="m ahead of the chair of the wait line's point it steers for, drawing in")
    wait_reach: PosFloat = Field(1.5, description="m; a fresh reading the map does not explain nearer than this keeps "
                                                  "the chair waiting")
    wait_clear: NonNeg = Field(1.0, description="s without anything in the way after which the chair comes out again")
    wait_filter: bool | None = Field(None, description="with wait_gap: in its lane the filter is updated only with "
                                                        "the readings the known map explains (a person's echo left "
                                                        "out). Unset: on for every localizer but the paper's particle "
                                                        "filter (docs/people.md, the eleventh round)")


class AgentSettings(Strict):
    """The ``[agent]`` table. ``kind`` chooses the agent (docs/agents.md); ``params`` are its own
    parameters, validated by it. The other fields are the paper agent's and the control period,
    which every agent runs at."""
    kind: str = Field("paper", min_length=1, description="the agent: a registered name ('paper', the default; "
                      "see `wcnav agents`) or 'package.module:factory'")
    params: dict[str, Any] = Field(default_factory=dict, description="the agent's own parameters, validated by it")
    process: Literal["auto", "in", "own"] = Field(
        "auto", description="where the agent runs: 'own' a process of its own (a crash or a hang is its verdict), "
                            "'in' wcnav's process, 'auto' its own for every agent that is not shipped")
    step_timeout: PosFloat = Field(30.0, description="s an agent in its own process may take for one step, its "
                                                     "reset() or its import and factory (then stop = agent_timeout)")
    control_period: PosFloat = Field(0.1, description="s, T (the paper uses 1 s)")
    rules: str = Field("default", description="fuzzy rule base: 'default' (shipped) or a TOML path")
    localization: Localization = Field(default_factory=Localization)
    dvz: DVZ = Field(default_factory=DVZ)
    safety: Safety = Field(default_factory=Safety, description="collision monitor (an addition to the paper)")
    doors: Doors = Field(default_factory=Doors, description="passing known doors (an addition to the paper)")
    lane: Lane = Field(default_factory=Lane, description="keeping to the right of a corridor (an addition to the paper)")
    route: bool = Field(False, description="plan a route on the known map at reset and follow it as waypoints "
                                           "(wcnav.agent.route; an addition to the paper)")
    route_clearance: NonNeg = Field(0.15, description="m the route keeps beyond the chair's half-width, at least")
    route_wide_clearance: NonNeg = Field(
        0.35, description="m beyond the half-width the route keeps if it can (passages the DVZ's zone fits through)")
    replan: bool = Field(True, description="with route (and the monitor): re-plan around remembered echoes that "
                                           "block the way ahead (an addition to the paper)")
    replan_when_blocked: bool = Field(True, description="re-plan also as soon as the way ahead would touch a "
                                                        "remembered echo (off: only when stuck)")
    replan_unseen: bool = Field(False, description="a stuck chair re-plans on the known map also while it "
                                                   "remembers no echo (false: the stuck re-plan needs one)")
    replan_horizon: PosFloat = Field(3.0, description="m of the way ahead checked against the remembered echoes")
    replan_period: PosFloat = Field(5.0, description="s between two re-plans at least")
    replan_progress: PosFloat = Field(0.3, description="m; a chair that moved less in twice replan_period is "
                                                      "stuck and re-plans")
    replan_memory: NonNeg = Field(0.0, description="s the re-planner remembers (map frame) where it saw what the "
                                                    "map does not know, unless a reading sees through it "
                                                    "(wcnav.agent.sightings; e.g. 60); 0: the monitor's memory only")
    replan_reach: PosFloat = Field(2.0, description="m; the re-planner remembers the echoes nearer than this")
    replan_cell: PosFloat = Field(0.1, description="m; the re-planner's memory keeps one point per cell of this size")
    waypoint_radius: PosFloat = Field(0.5, description="m; a waypoint counts as passed this close")
    stop_radius: PosFloat = Field(0.1, description="m, the agent stops when it believes it is this close")
    use_estimate: bool = Field(True, description="feed the filter's estimate (not raw odometry) to the controllers")


