"""The navigator: the paper's whole system as a dm_control-style policy (sec. 6, Fig. 6).

Each control period: encoder ticks -> odometry (nominal radius and track) -> particle filter
(prediction, sonar update, resampling) -> pose estimate -> hysteresis switch between the fuzzy
go-to-goal controller and DVZ avoidance -> wheel angular speeds. The agent sees the observation
only (``encoders``, ``ranges``, ``time``); it is built from an :class:`~wcnav.agent.protocol.AgentSpec`
(the nominal chair, its sonar layout, the known part of the map and the target), never the world's
truth. The localizer is pluggable (:class:`~wcnav.agent.protocol.Localizer`): the paper's particle
filter by default.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from wcnav import config, geometry
from wcnav.agent import doors, dvz, echoes, lane, perception, route
from wcnav.agent.arbiter import TurnArbiter
from wcnav.agent.arrival import ArrivalCheck, MapAgreement
from wcnav.agent.fuzzy import FuzzyController, RuleBase
from wcnav.agent.kinematics import forward, inverse
from wcnav.agent.localizers.particle import ParticleLocalizer, expected_sonar
from wcnav.agent.odometry import Odometry, scales
from wcnav.agent.particle_filter import ParticleFilter
from wcnav.agent.perception import RangePerception, recent_echoes
from wcnav.agent.protocol import AVOID, GOAL, LOCALIZE, STOPPED, AgentSpec, Array, Localizer, Mode, Telemetry
from wcnav.agent.safety import CollisionMonitor, SafetyAction, uncertainty
from wcnav.agent.sightings import Sightings

if TYPE_CHECKING:
    import dm_env

Point = tuple[float, float]


# the compiled blocked test; False: its numpy reference (tests/test_agent_kernels.py)
COMPILED_BLOCKED = True
# the step from the readings to the deformed zone in one compiled call (dvz.perceive_zone) where it
# applies (the monitor on, arc echoes, a DVZ memory, at most 128 sectors, no door); False: the
# Python steps one after the other (_zone_points, the reference; tests/test_navigator_step.py)
FUSED_STEP = True
WAIT_LINE = 0.03           # m from its wait line (lane.wait_gap) where a waiting chair stands ...
WAIT_HEADING = 0.1         # rad ... lined up with the leg within this


class Navigator:
    """``agent(timestep) -> action``: [left, right] wheel speeds in rad/s.

    ``spec`` is an AgentSpec; ``localizer`` a factory ``localizer(spec) -> Localizer`` (default:
    the paper's particle filter)."""

    def __init__(self, spec: AgentSpec, seed: int = 0,
                 localizer: Callable[[AgentSpec], Localizer] = ParticleLocalizer) -> None:
        self.spec = spec
        self.cfg = spec.agent
        chair = spec.chair
        self.radius, self.track = chair.wheel_radius, chair.track
        self.max_wheel = chair.max_wheel_speed
        self.front = chair.footprint[1]
        self.half_width = max(-chair.footprint[2], chair.footprint[3])
        self.sonar = geometry.Sonar.from_config(spec.sensors)
        self._ray_cos, self._ray_sin = np.cos(self.sonar.ray_angle), np.sin(self.sonar.ray_angle)   # _blocked's
        self.known_map = geometry.Map.from_obstacles(spec.known_map)
        self.start = np.array([spec.start.x, spec.start.y, spec.start.theta])
        goals: list[Point] = [(w[0], w[1]) for w in spec.waypoints] + [(spec.target.x, spec.target.y)]
        if self.cfg.route:
            goals = self._route(goals)
        self._lanes0: dict[Point, tuple[lane.Leg, float]] = {}   # the goals that end a lane (wcnav.agent.lane)
        if self.cfg.lane.enabled:
            ln = self.cfg.lane
            goals, self._lanes0 = lane.lanes(self.known_map, (spec.start.x, spec.start.y), goals,
                                             self.half_width, ln.wall_gap, ln.corridor, ln.lead)
        # the goals that end a stretch of a corridor leg: its lead in, its lane, its lead out (dvz.pivot_limit)
        self._corridor = {g for q, (leg, d) in self._lanes0.items() for g in (leg.point(leg.lead, d), q, leg.b)}
        self._wall_safety = self.cfg.safety.model_copy(update={"margin": self.cfg.doors.margin,
                                                               "max_inflation": self.cfg.doors.margin})
        self.doors: list[doors.Door] = []
        if self.cfg.safety.enabled and self.cfg.doors.enabled:
            goals = self._door_goals(goals)
        self.goals = [np.array(w, dtype=float) for w in goals]
        self._goals0 = list(self.goals)
        self.rules = RuleBase.load(self.cfg.rules)
        self.fuzzy = FuzzyController(self.rules)
        self.seed = seed
        self.monitor = (CollisionMonitor(chair.footprint, self.known_map, self.cfg.safety)
                        if self.cfg.safety.enabled else None)
        self.arbiter = (TurnArbiter(self.cfg.safety.turn_hold, self.cfg.safety.side_recheck,
                                    self.cfg.safety.side_recheck_once)
                        if self.monitor is not None and self.cfg.safety.arbiter else None)
        self.arrival = (ArrivalCheck(spec.target.tolerance, self.cfg.safety.lost_time)
                        if self.cfg.safety.enabled and self.cfg.safety.arrival_check else None)
        sc = self.cfg.safety
        self.agreement = (MapAgreement(expected_sonar(spec), self.known_map,
                                       round(sc.agreement_window / self.cfg.control_period), sc.agreement_tolerance,
                                       sc.agreement_echoes)
                          if self.arrival is not None and sc.agreement > 0.0 else None)
        self.sightings = (Sightings(self.cfg.replan_memory, self.cfg.replan_cell, self.cfg.replan_reach)
                          if self.cfg.route and self.monitor is not None and self.cfg.replan
                          and self.cfg.replan_memory > 0 else None)
        self.odometry = Odometry(self.start, self.radius, self.track, spec.encoder_ticks_per_rev,
                                 scales(self.cfg.localization.motion_model))   # UMBmark corrections
        self.localizer: Localizer = localizer(spec)
        # lane.wait_filter unset: on for every localizer but the paper's particle filter (_map_explains)
        wf = self.cfg.lane.wait_filter
        self._wait_filter = wf if wf is not None else not isinstance(self.localizer, ParticleLocalizer)
        self.perception = RangePerception(self.sonar.n, self.cfg.dvz.perception, self.cfg.dvz.perception_window)
        self._fusable = (self.monitor is not None and self.cfg.dvz.memory_time > 0
                         and self.cfg.safety.echoes == "arc" and self.cfg.dvz.sectors <= 128)
        self.reset()

    def reset(self) -> None:
        """A new episode: every part at the start. Once before the first step however often it is
        asked (the constructor, the rollout and the first timestep each ask): a reset with no step
        since the last one, for the same seed, would rebuild the same state."""
        if getattr(self, "_fresh_seed", None) == self.seed:
            return
        # the agent's own stream, independent of the world's (same seed, different key)
        self.rng = np.random.default_rng([self.seed, 0x5EED])
        self.odometry.reset(self.start)
        self.localizer.reset(self.start, self.rng)
        self.perception.reset()
        self.mode: Mode = GOAL
        self.goal_index = 0
        self.done = False
        self._below_since: float | None = None
        self._turn = 0.0
        self._memory = np.zeros((0, 4))           # x, y (odometry frame), time, explained by the map
        self.door: doors.Door | None = None
        self._realign = False
        self._align = False
        self._leaving: doors.Door | None = None
        self._replanned_at = -math.inf
        self._kept_at = -math.inf                 # when the route was last blocked with no other way (kept)
        self._straightened = False                # this step the arbiter changed the controller's command
        self._anchor: tuple[float, np.ndarray] | None = None
        self._updated_at: Array | None = None     # odometry pose of the last sonar update (update_min)
        self._yield_since: float | None = None    # the chair stands in its lane since (lane.yield_time)
        self._lanes = dict(self._lanes0)          # giving way adds lanes' ends
        self._waits: dict[tuple[lane.Leg, float], float] = {}   # each lane's wait line (lane.wait_gap)
        self._gave_way_at = -math.inf
        self._wait_until: float | None = None     # lane.wait_gap: the chair waits until (None: not waiting)
        self.goals = list(self._goals0)           # a re-plan changed them
        self.u = 0.0
        self.r = 0.0
        self.wheels: Array = np.zeros(2)          # V_L, V_R commanded, m/s
        self.deformation: dvz.Deformation | None = None
        self.intrusion = 0.0
        self.estimate: Array = self.start.copy()
        self.events: list[str] = []
        self.safety_action: SafetyAction = "pass"
        self.safety_scale = 1.0
        if self.monitor is not None:
            self.monitor.reset()
        if self.arbiter is not None:
            self.arbiter.reset()
        if self.arrival is not None:
            self.arrival.reset()
        if self.agreement is not None:
            self.agreement.reset()
        if self.sightings is not None:
            self.sightings.reset()
        self._t = 0.0
        self._uncertainty_of: object = None
        self._uncertainty_std = (0.0, 0.0)
        self._fresh_seed: int | None = self.seed     # no step since this reset

    @property
    def target(self) -> np.ndarray:
        """The current goal: the next waypoint, or the target."""
        return self.goals[self.goal_index]

    @property
    def _in_lane(self) -> bool:
        """Is the chair driving a lane (its goal ends one; wcnav.agent.lane)?"""
        return bool(self._lanes) and (float(self.target[0]), float(self.target[1])) in self._lanes

    @property
    def _in_corridor(self) -> bool:
        """Is the chair on a leg along a corridor (wcnav.agent.lane.lanes: its lane, or the lead into
        or out of it)? Only there does ``dvz.pivot_limit`` act."""
        key = (float(self.target[0]), float(self.target[1]))
        return key in self._corridor or key in self._lanes

    @property
    def final_goal(self) -> bool:
        return self.goal_index == len(self.goals) - 1

    @property
    def pf(self) -> ParticleFilter | None:
        """The particle filter (with the default localizer)."""
        return self.localizer.pf if isinstance(self.localizer, ParticleLocalizer) else None

    @property
    def particles(self) -> np.ndarray | None:
        return self.telemetry().particles

    @property
    def odometry_pose(self) -> Array:
        pose: Array = self.odometry.pose.copy()
        return pose

    def telemetry(self) -> Telemetry:
        """The protocol's telemetry: estimate, odometry, the localizer's pieces, mode, events, the
        deformed zone boundary d(beta) (eq. 9) as a polygon, and the controller's scalars."""
        loc = self.localizer.telemetry()
        df = self.deformation
        zone = None
        scalars = {"intrusion": float(self.intrusion), "u": float(self.u), "r": float(self.r),
                   "V_L": float(self.wheels[0]), "V_R": float(self.wheels[1])}
        if df is not None:
            beta, d = np.asarray(df.beta, float), np.asarray(df.d, float)
            zone = np.empty((len(d), 2))
            np.multiply(d, np.cos(beta), out=zone[:, 0])
            np.multiply(d, np.sin(beta), out=zone[:, 1])
            scalars.update(c_x=float(df.zone.cx), c_y=float(df.zone.cy), a_x=float(df.zone.ax))
        if self.monitor is not None:
            scalars["safety_scale"] = float(self.safety_scale)
        if self.arrival is not None:
            scalars["lost"] = float(self.arrival.since is not None)
        scalars.update(loc.scalars)
        return Telemetry(estimate=np.array(self.estimate, float), estimate_cov=loc.estimate_cov,
                         odometry=self.odometry_pose, particles=loc.particles, weights=loc.weights,
                         mode=self.mode, events=tuple(self.events) + loc.events, zone=zone, scalars=scalars, arrived=self.done)

    def attachments(self) -> dict[str, str]:
        """The rule base, recorded with the run so that a replay uses the same one."""
        return {"fuzzy_rules.toml": self.rules.text}

    def __call__(self, timestep: dm_env.TimeStep) -> Array:
        obs = timestep.observation
        t = float(obs["time"])
        if timestep.first() or not self.odometry.started:
            self.reset()
        self._fresh_seed = None
        self.events = []
        self._t = t
        self._uncertainty_of = None               # asked anew after this step's predict and update
        if self.arbiter is not None:
            self.arbiter.release_if_over(t)

        # localization
        dl, dr, dt = self.odometry.observe(timestep, self.start)
        if not timestep.first():
            self.localizer.predict(dl, dr)
        age = obs.get("range_age")                # readings taken since the last step (sonar schedule)
        fresh = np.ones(self.sonar.n, bool) if age is None else np.asarray(age) < self.cfg.control_period - 1e-9
        use = fresh
        if self._wait_filter and self.cfg.lane.wait_gap > 0.0 and self.cfg.safety.enabled and self._in_lane:
            use = fresh & self._map_explains(obs["ranges"])
        if not self._moved_enough():
            pass                                  # no new place since the last update: no new evidence
        elif all(use.tolist()):                   # ndarray.all's value, without its Python wrapper
            self.localizer.update(obs["ranges"])
        else:                                     # some sensors did not fire: their readings are old
            self.localizer.update(obs["ranges"], fresh=use)
        self._fresh = fresh
        self.estimate = self.localizer.estimate() if self.cfg.use_estimate else self.odometry_pose
        u_meas = 0.5 * (dl + dr) / dt if not timestep.first() else 0.0

        # a known door on the way? (wcnav.agent.doors)
        door = next((d for d in self.doors if self._in_door(d)), None) if self.doors else None
        if door is not self.door:
            self.events.append(f"door at ({door.centre[0]:.2f}, {door.centre[1]:.2f}), {door.width:.2f} m"
                               if door is not None else "door passed")
            self._leaving = self.door if door is None else None
            self.door = door
            self._realign = self._align = False
        if self.monitor is not None:
            self.monitor.cfg = self._door_safety if door is not None or self._still_leaving() else self.cfg.safety
        p = self.cfg.dvz
        fused = (FUSED_STEP and self._fusable and door is None and dvz.FUSED and perception.FUSED
                 and perception.COMPILED and echoes.COMPILED)
        if fused:                                 # the steps below to the deformed zone in one compiled call
            sc = self.cfg.safety
            self._ranges, self._explained, self._memory, rho, beta, df = dvz.perceive_zone(
                obs["ranges"], fresh, self.perception, self.sonar.read(self.known_map, self.estimate)[0],
                sc.explained, self._memory, self.sonar, self.odometry.pose, t, u_meas, p, sc.carve_margin,
                sc.carve_edge_range, self._in_lane)
        else:
            px, py = self._zone_points(obs["ranges"], fresh, t, door)
        if self.monitor is not None:
            self._remember(obs["ranges"], fresh, t)
        if self.sightings is not None:            # the re-planner's own, longer memory
            sc = self.cfg.safety
            self.sightings.update(self.sonar, self.estimate, self._ranges, ~self._explained & fresh, fresh, t,
                                  sc.carve_margin, sc.carve_edge_range)
        if not fused:
            rho, beta, df = dvz.bins_and_deformation(px, py, u_meas, p)
        self.deformation, self.intrusion = df, df.I

        if self.cfg.route and self.monitor is not None and self.cfg.replan:
            self._replan_if_blocked(t)

        # waypoint passed? target reached?
        est = self.estimate                       # np.hypot of the scalar differences: the same values
        while (self.goal_index < len(self.goals) - 1 and
               np.hypot(self.goals[self.goal_index][0] - est[0], self.goals[self.goal_index][1] - est[1])
               <= self.cfg.waypoint_radius):
            self.events.append(f"waypoint {self.goal_index} passed")
            self.goal_index += 1
        goal_xy = self.goals[self.goal_index]
        if self.monitor is not None:
            self.monitor.pinch_active = self.final_goal   # safety.pinch acts on the way to the final goal
        d_goal = float(np.hypot(goal_xy[0] - est[0], goal_xy[1] - est[1])) if self.final_goal else np.inf
        at_target = d_goal <= self.cfg.stop_radius
        if self.agreement is not None:
            self.agreement.add(obs["ranges"], fresh, self.estimate)
        if self.arrival is not None and not self.done:
            if at_target:
                pos_std = self._uncertainty()[0]
                certain = self.arrival.certain(pos_std)
                reason = self._disagreement() if certain else None    # the spread first: no cast when unsure
                if not certain or reason is not None:                 # at the target only if it knows it
                    r, events = self.arrival.withhold(t, pos_std, self.sonar, self.known_map, self.estimate,
                                                      reason)
                    self.events += events
                    self._set_mode(LOCALIZE)
                    if timestep.last():
                        return self._command(0.0, 0.0)
                    return self._command(*inverse(0.0, r, self.track), prefer_turn=r)
            self.arrival.clear()
            if self.mode == LOCALIZE and d_goal > self.cfg.stop_radius:   # certain again, or no longer here
                self._set_mode(GOAL)                           # the corrected estimate: drive on
        if self.done or timestep.last() or d_goal <= self.cfg.stop_radius:
            if not self.done and d_goal <= self.cfg.stop_radius:
                self.events.append("target reached (believed)")
            self.done = self.done or d_goal <= self.cfg.stop_radius
            self._set_mode(STOPPED if self.done else self.mode)
            return self._command(0.0, 0.0)

        # hysteresis switch (sec. 3.4, 6); in a door the zone is cut to the opening, and the door
        # behaviour takes over as soon as nothing intrudes it
        if door is not None and self.mode == AVOID and df.I <= p.enter:
            self._set_mode(GOAL)
        if self.mode == GOAL and df.I > p.enter:
            self._set_mode(AVOID)
            self._below_since = None
        elif self.mode == AVOID:
            if df.I < p.leave:
                self._below_since = t if self._below_since is None else self._below_since
                if t - self._below_since >= p.leave_hold:
                    self._set_mode(GOAL)
            else:
                self._below_since = None

        ln = self.cfg.lane
        waits = ln.wait_gap > 0.0 and self.monitor is not None    # waiting at the wall replaces yielding
        if waits and self._in_lane:
            return self._lane_wait(t)
        if not waits and self._in_lane and ln.give_way and t - self._gave_way_at >= ln.yield_time:
            self._give_way(t)
        if not waits and self._in_lane and self.mode == AVOID and ln.yield_time > 0.0:
            if self._yield_since is None:
                self._yield_since = t
                self.events.append("lane: yielding")
        else:
            self._yield_since = None
        yielding = self._yield_since is not None and t - self._yield_since < ln.yield_time

        goal = self.target
        if self._in_lane and ln.pursuit > 0.0:
            goal = self._lane_point(ln.pursuit)
        if door is not None:                      # pure pursuit of the door's centre line
            s_here = door.frame(self.estimate[0], self.estimate[1])[0]
            goal = np.array(door.point(min(s_here + self.cfg.doors.lookahead, self.cfg.doors.exit + 0.5)))
        vl, vr, _, phi = self.fuzzy(self.estimate, goal)
        if door is not None:
            vl, vr = self._through(door, goal)
        if yielding:                              # keep to the lane, slowly, until it has gone by
            k = min(1.0, ln.yield_speed / max(abs(0.5 * (vl + vr)), 1e-9))
            return self._command(k * vl, k * vr, prefer_turn=phi)
        if self.mode == GOAL:
            return self._command(vl, vr, prefer_turn=phi)
        u, r = self._avoid(df, u_meas, dt, phi, (vr - vl) / self.track, rho, beta)
        return self._command(*inverse(u, r, self.track), limit=p.max_wheel_speed, prefer_turn=phi)

    def _zone_points(self, raw: Array, fresh: NDArray[np.bool_], t: float,
                     door: doors.Door | None) -> tuple[Array, Array]:
        """The reference of ``dvz.perceive_zone`` (``FUSED_STEP`` off, or where it does not apply): the
        perceived readings (``self._ranges``), which of them the map explains (``self._explained``),
        and the zone's points in the chair frame (the current and remembered echoes, cut to a
        door's opening)."""
        self._ranges = self.perception(raw, fresh)      # what the DVZ and the blocked test act on
        if self.monitor is not None:
            expected = self.sonar.read(self.known_map, self.estimate)[0]
            # the map explains a reading if it explains the perceived one or the fresh raw one (the
            # median lags a reading's jump when the chair comes level with an opening)
            self._explained = ((self._ranges >= expected - self.cfg.safety.explained)
                               | (fresh & (np.asarray(raw, float) >= expected - self.cfg.safety.explained)))
        else:
            self._explained = np.zeros(self.sonar.n, bool)
        px, py = self._obstacle_points(self._ranges, t, fresh)
        if door is not None:
            px, py = self._in_opening(door, px, py)
        return px, py

    def _lane_point(self, lookahead: float, wait: bool = False) -> np.ndarray:
        """``lane.pursuit``: the point of the chair's lane (with ``wait``, of its wait line)
        ``lookahead`` ahead of the estimate's foot on it, at most the lane's end — pure pursuit of
        the line, as of a door's centre line, so that the chair is *on* it (steering for the lane's
        far end, entered within ``waypoint_radius`` of its start, it closes a lateral error e over
        a leg of length L at the angle e/L only)."""
        leg, shift = self._lanes[(float(self.target[0]), float(self.target[1]))]
        if wait:
            shift = self._wait_shift(leg, shift)
        s = leg.frame(np.array([self.estimate[:2], self.target], float))[0]
        return np.array(leg.point(min(float(s[0]) + lookahead, float(s[1])), shift))

    def _wait_shift(self, leg: lane.Leg, shift: float) -> float:
        """The wait line of the lane ``shift`` (wcnav.agent.lane.wait_shift), once per lane."""
        key = (leg, shift)
        if key not in self._waits:
            ln = self.cfg.lane
            self._waits[key] = lane.wait_shift(self.known_map, leg, shift, self.half_width, ln.wait_gap, ln.corridor)
        return self._waits[key]

    def _lane_wait(self, t: float) -> Array:
        """``lane.wait_gap`` (wcnav.agent.lane): in its lane the chair waits from the step something
        the map does not hold intrudes its zone (mode AVOID) until ``wait_clear`` after the last step
        with that or a fresh unexplained reading nearer than ``wait_reach``. Waiting, it steers for
        its wait line ``draw_in`` ahead at most at ``yield_speed``, and stands — still, no escape —
        once on it (within ``WAIT_LINE``) and lined up with the leg (``WAIT_HEADING``); when the
        collision monitor would not pass that creep untouched it lines up on the spot (at
        ``dvz.min_turn_rate``, if the monitor's pivot is free) and stands (a chair standing askew
        puts a rear corner into the passage); else it pursues its lane. While it
        waits or is nearer the wall than its lane the monitor keeps a door's margin
        (``doors.margin``) and inflation."""
        ln = self.cfg.lane
        mon = self.monitor
        assert mon is not None
        leg, shift = self._lanes[(float(self.target[0]), float(self.target[1]))]
        wait = self._wait_shift(leg, shift)
        near = bool((~self._explained & self._fresh & (self._ranges < ln.wait_reach)).any())
        if self.mode == AVOID or (self._wait_until is not None and near):
            if self._wait_until is None:
                self.events.append("lane: drawing in to wait")
            self._wait_until = t + ln.wait_clear
        elif self._wait_until is not None and t >= self._wait_until:
            self._wait_until = None
            self.events.append("lane: coming out")
        _, lat = leg.frame(np.asarray(self.estimate[None, :2], float))
        side = 1.0 if wait > shift else -1.0
        if self._wait_until is not None or (float(lat[0]) - shift) * side > 0.5 * abs(wait - shift):
            mon.cfg = self._wall_safety if self.door is None else mon.cfg
        if self._wait_until is None:
            vl, vr, _, phi = self.fuzzy(self.estimate, self._lane_point(ln.pursuit))
            return self._command(vl, vr, prefer_turn=phi)
        vl, vr, _, phi = self.fuzzy(self.estimate, self._lane_point(ln.draw_in, wait=True))
        heading = math.remainder(float(self.estimate[2]) - math.atan2(leg.b[1] - leg.a[1], leg.b[0] - leg.a[0]),
                                 2.0 * math.pi)
        lined = abs(heading) <= WAIT_HEADING
        if abs(float(lat[0]) - wait) <= WAIT_LINE and lined:
            return self._stand()
        k = min(1.0, ln.yield_speed / max(abs(0.5 * (vl + vr)), 1e-9))
        u, r = forward(k * vl, k * vr, self.track)
        sc = mon.cfg
        if mon.time_to_collision(u, r, sc.horizon, self.estimate, self.odometry.pose,
                                 mon.inflation(*self._uncertainty())) >= sc.time_before_collision:
            return self._command(k * vl, k * vr, prefer_turn=phi)
        side = -math.copysign(1.0, heading)
        if not lined and self._pivot_free(side):  # the creep is not free: line up on the spot, then stand
            return self._command(*inverse(0.0, side * self.cfg.dvz.min_turn_rate, self.track))
        return self._stand()

    def _map_explains(self, ranges: Array) -> NDArray[np.bool_]:
        """``lane.wait_filter``: which readings the known map explains, cast from the predicted
        estimate (within ``safety.explained`` of the map's range, or longer). In a lane with the
        wait the filter is then updated with those only: a person passing a chair drawn in to the
        wall was the one echo on its free side, and the cloud turned to put the wall there
        (MuJoCo's scripted hallway, docs/people.md: 0.17 rad in 0.2 s, then into the wall). Unset,
        it is on for the other localizers: a person walking beside the wall passes the Kalman
        filters' own chi-square gate, and the EKF's heading went 0.1 rad off while it reported a
        0.018 rad std, which put the chair's front corner into the wall drawing in
        (docs/people.md, the eleventh round)."""
        expected = self.sonar.read(self.known_map, self.localizer.estimate())[0]
        ok: NDArray[np.bool_] = np.asarray(ranges, float) >= expected - self.cfg.safety.explained
        return ok

    def _stand(self) -> Array:
        """Stand still (the monitor is not asked: standing sweeps nothing)."""
        self.wheels = np.zeros(2)
        self.u = self.r = 0.0
        return np.zeros(2)

    def _give_way(self, t: float) -> None:
        """``lane.give_way`` (wcnav.agent.lane.give_way): the fresh echoes the map does not explain,
        placed with the estimate (those within ``safety.explained`` of the known map left out: a
        wall), nearer sideways to the chair's lane than to the other side's: the way goes on along
        the other side's lane, re-entered ``lead`` ahead of the chair."""
        leg, shift = self._lanes[(float(self.target[0]), float(self.target[1]))]
        keep = ~self._explained & self._fresh & (self._ranges < self.sonar.max_range)
        if not keep.any():
            return
        world = self._at_estimate(echoes.axis_points(self.sonar, self._ranges, keep))
        world = world[self.known_map.points_distance(world) > self.cfg.safety.explained]
        s_here = float(leg.frame(np.asarray(self.estimate[None, :2], float))[0][0])
        other = lane.give_way(leg, shift, s_here, world)
        if other is None:
            return
        end = leg.length - leg.lead
        p, q = leg.point(min(s_here + leg.lead, end), other), leg.point(end, other)
        self._lanes[p] = self._lanes[q] = (leg, other)
        self.goals[self.goal_index:self.goal_index + 1] = [np.array(p), np.array(q)]
        self._gave_way_at = t
        self.events.append(f"lane: giving way on the {'left' if other > 0.0 else 'right'}")

    def _seen(self) -> np.ndarray:
        """The collision monitor's remembered echoes (what the map does not know) in the world
        frame, placed with the estimate (the memory is kept in the odometry frame)."""
        if echoes.FUSED:                          # both frames in one compiled pass, the same arithmetic
            return echoes.odometry_to_world(self.monitor.memory, self.odometry.pose,   # type: ignore[union-attr]
                                            self.estimate)
        return self._at_estimate(self.monitor._chair_points(self.odometry.pose))   # type: ignore[union-attr]

    def _at_estimate(self, p: np.ndarray) -> np.ndarray:
        """Chair-frame points (M, 2) in the world frame, the chair at the estimate:
        p_world = estimate_xy + R(estimate_theta) p."""
        x, y, th = self.estimate
        c, s = math.cos(th), math.sin(th)
        return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])

    def _replan_if_blocked(self, t: float) -> None:
        """Re-plan the route around what the chair has seen (an addition to the paper): when the
        chair has not moved ``replan_progress`` metres in twice ``replan_period`` seconds (it is
        stuck), or — with ``replan_when_blocked`` — when the way ahead (the remaining goals'
        polyline, over ``replan_horizon`` metres) passes within the chair's half-width plus the
        monitor's margin of a remembered echo; the first condition, in full: it has not
        moved ``replan_progress`` metres in twice ``replan_period`` seconds (it is stuck), at most every
        ``replan_period`` seconds, the route from the estimate to the target is planned again on the
        known map with each remembered echo a 5 cm obstacle (wcnav.agent.route); if there is none,
        the route is kept."""
        if t - self._replanned_at < self.cfg.replan_period or self.mode == LOCALIZE:
            return
        recent = self._seen()
        seen = recent if self.sightings is None else np.concatenate([recent, self.sightings.xy])
        if not len(seen) and not self.cfg.replan_unseen:
            return
        ahead = [self.estimate[:2]] + [g for g in self.goals[self.goal_index:]]
        pts, left = [], self.cfg.replan_horizon
        for a, b in zip(ahead, ahead[1:]):
            n = max(2, int(math.ceil(min(float(np.hypot(*(b - a))), left) / 0.05)) + 1)
            f = np.linspace(0.0, min(1.0, left / max(float(np.hypot(*(b - a))), 1e-9)), n)
            pts.append(a + f[:, None] * (b - a))
            left -= float(np.hypot(*(b - a)))
            if left <= 0:
                break
        way = np.concatenate(pts)
        near = self.half_width + self.cfg.safety.margin          # the way ahead would touch it
        d = (np.min(np.hypot(way[:, None, 0] - seen[None, :, 0], way[:, None, 1] - seen[None, :, 1]), axis=0)
             if len(seen) else np.zeros(0))
        here = self.odometry.pose[:2]
        if self._anchor is None or float(np.hypot(*(here - self._anchor[1]))) > self.cfg.replan_progress:
            self._anchor = (t, here.copy())
        stuck = t - self._anchor[0] >= 2.0 * self.cfg.replan_period
        blocked = self.cfg.replan_when_blocked and bool((d < near).any())
        if not (blocked or stuck):
            return
        self._replanned_at = t
        self._anchor = None
        final = tuple(self.goals[-1])
        leg = None
        for around in ([seen, recent] if len(recent) < len(seen) else [seen]):   # all it saw, else the recent
            blocks = [config.Cylinder(center=(float(px), float(py)), radius=0.05) for px, py in around]
            world = geometry.Map.from_obstacles(list(self.spec.known_map) + blocks)
            for margin in sorted({self.cfg.route_wide_clearance, self.cfg.route_clearance}, reverse=True):
                leg = route.plan(world, tuple(self.estimate[:2]), final, self.half_width + margin)
                if leg:
                    break
            if leg:
                seen = around
                break
        if not leg:
            self.events.append("route: blocked by what the map does not know, no other way; kept")
            self._kept_at = t
            return
        goals = self._door_goals(leg) if self.doors or (self.cfg.safety.enabled and self.cfg.doors.enabled) else leg
        self.goals, self.goal_index = [np.array(w, dtype=float) for w in goals], 0
        self.events.append(f"route: re-planned around {len(seen)} remembered echoes{' (stuck)' if stuck else ''} "
                           f"({len(self.goals)} waypoints)")

    def _route(self, goals: list[Point]) -> list[Point]:
        """The goals joined by routes on the known map (wcnav.agent.route): through passages wide
        enough for the DVZ's zone if there is such a route (``route_wide_clearance``), else through
        any the chair fits (``route_clearance``); a leg with no route is kept straight (the
        reactive layers then do what they can)."""
        out: list[Point] = []
        here: Point = (self.start[0], self.start[1])
        for g in goals:
            leg: list[Point] | None = None
            for margin in sorted({self.cfg.route_wide_clearance, self.cfg.route_clearance}, reverse=True):
                leg = route.plan(self.known_map, here, g, self.half_width + margin)
                if leg:
                    break
            out += leg if leg else [g]
            here = g
        return out

    def _door_goals(self, goals: list[Point]) -> list[Point]:
        """The goals with the known doors on their way (wcnav.agent.doors): inside a door's region
        the goals are replaced by the start of its approach and the end of its exit."""
        dc = self.cfg.doors
        found = doors.find_doors(self.known_map, [tuple(self.start[:2])] + list(goals), dc.max_width,
                                 min_width=2.0 * self.half_width)
        self.doors = [d for _, d in found]
        self._door_safety = self.cfg.safety.model_copy(update={"margin": dc.margin, "max_inflation": dc.margin})
        if not found:
            return goals
        path = [tuple(self.start[:2])] + [tuple(g) for g in goals]
        out: list[Point] = []
        for k, g in enumerate(goals):
            here = [(math.dist(path[k], d.centre), d) for seg, d in found if seg == k]
            for _, d in sorted(here, key=lambda e: e[0]):
                out += [d.point(-dc.approach), d.point(dc.exit)]
            out.append((float(g[0]), float(g[1])))
        ends = [d.point(-dc.approach) for d in self.doors] + [d.point(dc.exit) for d in self.doors]
        keep = [w for w in out[:-1] if w in ends
                or not (any(self._in_region(d, *w) for d in self.doors)
                        or any(math.dist(w, e) < dc.approach for e in ends))]
        return keep + [out[-1]]

    def _through(self, d: doors.Door, goal: Point | Array) -> tuple[float, float]:
        """Rim speeds in a door: pursue its centre line; at the gate (the front ``gate`` before the
        plane) not lined up within the opening's slack (wcnav.agent.doors.lined_up): if the
        lateral offset alone fits in ``aligned`` of it (only the heading is off), turn on the spot
        to the door's direction until lined up (``align``); else back up straight along the door's direction to
        ``approach`` - 0.05 m before the plane and try again."""
        dc = self.cfg.doors
        s_here, lat = d.frame(float(self.estimate[0]), float(self.estimate[1]))
        head = math.remainder(float(self.estimate[2]) - d.direction, 2.0 * math.pi)
        gate = -(self.front + dc.gate)
        chair = 2.0 * self.half_width
        at_gate = gate <= s_here < -self.front
        if self._align:
            if not at_gate or doors.lined_up(d.width, chair, dc.margin, lat, head, self.front):
                self._align = False
            else:
                return doors.turn_to(head, dc.turn_gain, dc.align_rate, dc.max_turn_rate, self.track)
        if (not self._realign and at_gate
                and not doors.lined_up(d.width, chair, dc.margin, lat, head, self.front)):
            if dc.align and doors.lined_up(d.width, chair, dc.margin, lat, 0.0, self.front, dc.aligned):
                self._align = True
                self.events.append(f"door: not lined up (lateral {lat:+.3f} m, heading {head:+.3f} rad), "
                                   "turning to the door")
                return doors.turn_to(head, dc.turn_gain, dc.align_rate, dc.max_turn_rate, self.track)
            self._realign = True
            self.events.append(f"door: not lined up (lateral {lat:+.3f} m, heading {head:+.3f} rad), backing up")
        if self._realign:
            if s_here <= -dc.approach + 0.05 or s_here >= -self.front:
                self._realign = False
            else:
                u, r = -dc.reverse_speed, max(-dc.max_turn_rate, min(dc.max_turn_rate, -dc.turn_gain * head))
                return u - r * self.track / 2.0, u + r * self.track / 2.0
        return doors.pursue(self.estimate, goal, dc.speed, dc.turn_gain, dc.max_turn_rate, self.track)

    def _still_leaving(self) -> bool:
        """Does the monitor keep the door's margins after the door (``doors.leave``)? Until a turn
        on the spot either way is free by the monitor's own margins, or the chair is ``approach``
        beyond the door's exit: a door beside a wall leaves the chair nearer to it than the
        monitor's margin and inflation allow every escape, and it would stop for good."""
        d = self._leaving
        if d is None or not self.cfg.doors.leave:
            return False
        s_here = d.frame(float(self.estimate[0]), float(self.estimate[1]))[0]
        self.monitor.cfg = self.cfg.safety                       # type: ignore[union-attr]
        if s_here > self.cfg.doors.exit + self.cfg.doors.approach or (self._pivot_free(1.0) and self._pivot_free(-1.0)):
            self._leaving = None
            self.events.append("door left: the monitor's own margins")
            return False
        return True

    def _in_region(self, d: doors.Door, x: float, y: float) -> bool:
        s, lat = d.frame(x, y)
        dc = self.cfg.doors
        return -dc.approach - 1e-6 <= s <= dc.exit + 1e-6 and abs(lat) <= dc.approach

    def _in_door(self, d: doors.Door) -> bool:
        return self._in_region(d, float(self.estimate[0]), float(self.estimate[1]))

    def _in_opening(self, d: doors.Door, px: Array, py: Array) -> tuple[Array, Array]:
        """The DVZ's zone cut to the opening: the points (chair frame) off the map (``_explained``
        dropped in _obstacle_points) and within the opening's strip."""
        x, y, th = self.estimate
        c, s = math.cos(th), math.sin(th)
        px, py = np.asarray(px, float), np.asarray(py, float)
        lat = np.array([d.frame(x + c * a - s * b, y + s * a + c * b)[1] for a, b in zip(px, py)])
        keep = np.abs(lat) < 0.5 * d.width - self.cfg.doors.margin if len(lat) else np.zeros(0, bool)
        return px[keep], py[keep]

    def _moved_enough(self) -> bool:
        """``agent.localization.update_min`` (d, a): has the odometry moved d or turned a since the
        localizer's last sonar update (ROS AMCL's update_min_d / update_min_a)? Then this step's
        update is due, and its pose is the new reference. Always, when unset (the paper)."""
        gate = self.cfg.localization.update_min
        if gate is None:
            return True
        pose = self.odometry.pose
        ref = self._updated_at
        if (ref is not None and math.hypot(pose[0] - ref[0], pose[1] - ref[1]) < gate[0]
                and abs(math.remainder(pose[2] - ref[2], 2.0 * math.pi)) < gate[1]):
            return False
        self._updated_at = np.array(pose, float)
        return True

    def _echo_points(self, ranges: Array) -> Array:
        """The current echoes on their cones' axes, in the chair frame (N, 2)."""
        ranges = np.asarray(ranges, float)
        return echoes.axis_points(self.sonar, ranges, ranges < self.sonar.max_range)

    def _unexplained_echoes(self, ranges: Array, fresh: NDArray[np.bool_] | None = None) -> Array:
        """The echoes that the known map, seen from the estimate, does not explain — nearer than
        the map's range by more than ``safety.explained`` — in the chair frame: what the
        collision monitor must remember (the map stands for the rest)."""
        ranges = np.asarray(ranges, float)
        expected = self.sonar.read(self.known_map, self.estimate)[0]
        keep = ranges < expected - self.cfg.safety.explained
        if fresh is not None:
            keep &= fresh                       # a reading a sensor did not take this period is old news
        return self._echo_points(np.where(keep, ranges, self.sonar.max_range))

    def _remember(self, raw: Array, fresh: NDArray[np.bool_], t: float) -> None:
        """The collision monitor's memory: what the fresh perceived readings see through is erased
        (wcnav.agent.echoes.seen_through, the one rule), then the unexplained echoes are added — as
        the readings' axis points (``safety.echoes = "axis"``) or their arcs (``"arc"``), with the
        layers behind them to ``safety.echo_depth``; with ``safety.tracks.enabled`` the same
        readings' axis points feed the monitor's tracks."""
        sc = self.cfg.safety
        mon = self.monitor
        assert mon is not None
        fresh = np.asarray(fresh, bool)
        if mon.free is not None:                    # where the readings have looked (wcnav.agent.free_space)
            mon.free.mark(self.sonar, self.odometry.pose, self._ranges, fresh, sc.carve_margin, sc.carve_edge_range, t)
        if sc.side_memory and len(mon.memory):      # out of every cone an echo does not age (echoes.hold_unseen)
            mon.memory = echoes.hold_unseen(mon.memory, self.sonar, self.odometry.pose, sc.carve_edge_range, t)
        keep = ~self._explained & fresh             # the fresh readings the map does not explain
        if mon.tracker is not None:                 # the moving echoes' tracks (wcnav.agent.tracks)
            mon.track(echoes.axis_points(self.sonar, self._ranges, keep & (self._ranges < self.sonar.max_range)),
                      self.odometry.pose, t)
        if sc.echoes == "arc" and echoes.FUSED and echoes.COMPILED:   # the steps below in one compiled pass
            mon.memory = echoes.remember_arcs(mon.memory, self.sonar, self.odometry.pose, self._ranges, fresh,
                                              keep, echoes.depths(sc.echo_depth, sc.echo_layer),
                                              t, sc.memory_cell, sc.carve_margin, sc.carve_edge_range,
                                              mon.cfg.memory_time, mon.cfg.memory_radius, mon.cfg.memory_points)
            return
        if len(mon.memory):
            seen = echoes.seen_through(self.sonar, mon._chair_points(self.odometry.pose), self._ranges, fresh,
                                       sc.carve_margin, sc.carve_edge_range)
            if seen.any():
                mon.memory = mon.memory[~seen]
        if sc.echoes == "axis":
            mon.remember(self._unexplained_echoes(raw, fresh), self.odometry.pose, t)
            return
        mon.remember(echoes.arc_points(self.sonar, self._ranges, keep, echoes.depths(sc.echo_depth, sc.echo_layer)),
                     self.odometry.pose, t, cell=sc.memory_cell)

    def _obstacle_points(self, ranges: Array, t: float,
                         fresh: NDArray[np.bool_] | None = None) -> tuple[Array, Array]:
        """Current echoes plus remembered ones, in the chair frame (odometry keeps the memory); only
        readings taken since the last step enter the memory."""
        p = self.cfg.dvz
        ranges = np.asarray(ranges, float)
        echo = ranges < self.sonar.max_range
        if fresh is not None and p.memory_time > 0:
            echo &= fresh
        if (p.memory_time > 0 and perception.FUSED and perception.COMPILED and echoes.COMPILED
                and self.monitor is not None and self.cfg.safety.echoes == "arc"):
            self._memory, lx, ly = perception.recent_unseen_echoes(   # what a reading sees through dropped
                self._memory, self.sonar, ranges, echo, self._explained, self.odometry.pose, t, p.memory_time,
                p.memory_radius, fresh if fresh is not None else np.ones(self.sonar.n, bool),
                self.cfg.safety.carve_margin, self.cfg.safety.carve_edge_range)
        elif p.memory_time > 0:
            self._memory, lx, ly = recent_echoes(self._memory, self.sonar, ranges, echo, self._explained,
                                                 self.odometry.pose, t, p.memory_time, p.memory_radius)
            if self.monitor is not None and self.cfg.safety.echoes == "arc" and len(self._memory):
                seen = echoes.seen_through(self.sonar, np.column_stack([lx, ly]),   # what a reading sees through
                                           ranges, fresh if fresh is not None else np.ones(self.sonar.n, bool),
                                           self.cfg.safety.carve_margin, self.cfg.safety.carve_edge_range)
                if seen.any():
                    self._memory, lx, ly = self._memory[~seen], lx[~seen], ly[~seen]
        if p.memory_time > 0:
            if self.door is not None or self._in_lane:     # the zone ignores the map (the monitor guards it)
                off_map = self._memory[:, 3] == 0.0
                return lx[off_map], ly[off_map]
            return lx, ly
        cx, cy = echoes.axis_points(self.sonar, ranges, echo).T
        known = self._explained[echo]
        if self.door is not None or self._in_lane:
            return cx[~known], cy[~known]
        return cx, cy

    def _avoid(self, df: dvz.Deformation, u_meas: float, dt: float, phi: float, r_goal: float,
               rho: Array, beta: Array) -> tuple[float, float]:
        """Eq. (14) integrated over the period, with the chair's limits (docs/paper-notes.md)."""
        p = self.cfg.dvz
        u_dot, r_dvz = dvz.control_law(df, u_meas, p)
        u = min(max(u_meas + dt * u_dot, 0.0), p.max_speed)
        r = r_dvz + max(0.0, 1.0 - df.I / p.goal_fade) * r_goal   # the target still pulls, fading with I
        ahead = (self._ranges if self.door is None and not self._in_lane
                 else np.where(self._explained, self.sonar.max_range, self._ranges))
        if self._blocked(ahead):
            # blocked: stop and turn on the spot. The direction is chosen once — away from the
            # obstacle (the sign of the DVZ yaw rate), else towards the target — and kept until
            # the way is clear, so that a symmetric scan cannot make the chair dither; with the
            # arbiter (wcnav.agent.arbiter) it is the arbiter's held side, shared with the monitor.
            u = 0.0
            wanted = r_dvz if abs(r_dvz) > 1e-3 else (phi if phi != 0.0 else 1.0)
            if self.arbiter is not None:
                self._turn = self.arbiter.side("blocked", self._t, wanted, self._pivot_free)
            elif self._turn == 0.0:
                self._turn = math.copysign(1.0, wanted)
            r = self._turn * max(abs(r_dvz), p.min_turn_rate)
            if p.pivot_limit > 0.0 and abs(phi) >= p.pivot_limit and r * phi < 0.0 and self._in_corridor:
                r = 0.0                           # no further from the goal: stand until the way is clear
        elif p.goal_behind and abs(phi) > 0.5 * math.pi:
            # the goal behind (|phi| > 90 deg): eq. (14)'s speed without the creep floor, and the
            # target's full pull (people walking on ahead would lead the chair off at creep speed,
            # its back - where it has no sensor - towards the people it fled; docs/people.md)
            self._turn = 0.0
            r = r_dvz + r_goal
        else:
            self._turn = 0.0
            u = max(u, p.creep_speed)
        r = min(max(r, -p.max_yaw_rate), p.max_yaw_rate)
        return u, r

    def _blocked(self, ranges: Array) -> bool:
        """Is the way ahead closed? An echo only locates an obstacle somewhere on its cone's arc, so
        the chair counts as blocked when, for some sensor, the whole arc lies in the swept corridor
        (|y| < half-width + path_margin) and comes within stop_clearance of its front. A wide beam that
        grazes a door jamb therefore does not close the door."""
        p = self.cfg.dvz
        if COMPILED_BLOCKED:
            return bool(dvz.blocked(np.asarray(ranges, float), self.sonar.ray_x, self.sonar.ray_y, self._ray_cos,
                                 self._ray_sin, self.sonar.group, self.sonar.n, self.half_width + p.path_margin,
                                 self.front, p.stop_clearance, self.sonar.max_range))
        r = np.repeat(np.asarray(ranges, float), len(self.sonar.ray_x) // self.sonar.n)
        x = self.sonar.ray_x + r * self._ray_cos
        y = self.sonar.ray_y + r * self._ray_sin
        lateral = np.abs(y) < self.half_width + p.path_margin
        near = (x - self.front < p.stop_clearance) & (r < self.sonar.max_range)
        whole_arc_in_path = np.ones(self.sonar.n, bool)
        np.logical_and.at(whole_arc_in_path, self.sonar.group, lateral)
        some_ray_near = np.zeros(self.sonar.n, bool)
        np.logical_or.at(some_ray_near, self.sonar.group, near)
        per_sensor = whole_arc_in_path & some_ray_near
        return bool(per_sensor.any())

    def _pivot_free(self, side: float) -> bool:
        """Is a turn on the spot towards ``side`` free, by the collision monitor?"""
        pos_std, heading_std = self._uncertainty()
        return self.monitor.pivot_free(side, self.estimate, self.odometry.pose,  # type: ignore[union-attr]
                                       pos_std, heading_std)

    def _disagreement(self) -> str | None:
        """Why the readings do not agree with the map at the estimate (:class:`MapAgreement`), or None."""
        if self.agreement is None:
            return None
        share, n = self.agreement.share()
        if share >= self.cfg.safety.agreement:
            return None
        return f"{share:.0%} of {n} echoes agree with the map at the estimate < {self.cfg.safety.agreement:.0%}"

    def _uncertainty(self) -> tuple[float, float]:
        """:func:`wcnav.agent.safety.uncertainty` of the localizer's telemetry, once per step and
        telemetry (the monitor, its pivot test and the arrival check ask within one step)."""
        tel = self.localizer.telemetry()
        if tel is not self._uncertainty_of:
            self._uncertainty_of, self._uncertainty_std = tel, uncertainty(tel)
        return self._uncertainty_std

    def _set_mode(self, mode: Mode) -> None:
        if mode != self.mode:
            self.events.append(f"mode {self.mode} -> {mode}")
            self.mode = mode

    def _command(self, v_left: float, v_right: float, limit: float | None = None,
                 prefer_turn: float | None = None) -> Array:
        """Rim speeds (m/s) -> wheel angular speeds (rad/s), scaled to respect the limit, then
        through the collision monitor (when on, and the chair is not stopping)."""
        # in plain floats: numpy's elementwise arithmetic on the pair, the same values (a NaN
        # propagates to the peak as np.max's does)
        rad = self.radius
        wl, wr = v_left / rad, v_right / rad
        lim = min(self.max_wheel, limit or self.max_wheel)
        al, ar = abs(wl), abs(wr)
        peak = al if al >= ar or al != al else ar
        if peak > lim:
            k = lim / peak
            wl, wr = wl * k, wr * k
        vl, vr = wl * rad, wr * rad
        self.u, self.r = forward(vl, vr, self.track)
        slow = self.cfg.safety.blocked_speed      # the route is blocked, no other way: the fastest footprint
        if slow > 0.0 and self.monitor is not None and self._t - self._kept_at < self.cfg.replan_period:
            reach = abs(self.u) + abs(self.r) * self.monitor.corner_radius     # point (a corner) at most this
            if reach > slow:
                k = slow / reach
                wl, wr = wl * k, wr * k
                vl, vr = wl * rad, wr * rad
                self.u, self.r = forward(vl, vr, self.track)
        self.wheels = np.array([vl, vr])
        w = np.array([wl, wr])
        self._straightened = False                # the arbiter changed the controller's command (own_reason)
        if self.arbiter is not None and prefer_turn is not None:
            u, r = self.arbiter.command(self.u, self.r, self._t, self._pivot_free)   # a turn against the held side
            if (u, r) == (self.u, 0.0) and self.r != 0.0 and self._free_way():
                self.arbiter.release("straight is not free, the controller's way is")
            elif (u, r) != (self.u, self.r):
                self._straightened = True
                self.u, self.r = u, r
                self.wheels = np.array(inverse(u, r, self.track))
                w = self.wheels / self.radius
        if self.monitor is not None and prefer_turn is not None:
            w = self._monitored(prefer_turn)
        if self.arbiter is not None and self.arbiter.events:
            self.events += self.arbiter.take_events()
        return w

    def _free_way(self) -> bool:
        """``safety.free_way``: would the monitor pass the controller's command (u, r) untouched but
        not the arbiter's straightening of it, (u, 0)? (The sweep's first hit at least
        ``time_before_collision`` away, wcnav.agent.safety.) The straightened command would drive
        the chair into what the controller turns away from, and the monitor back it up, again."""
        if self.monitor is None or not self.cfg.safety.free_way:
            return False
        mon, sc = self.monitor, self.monitor.cfg
        infl = mon.inflation(*self._uncertainty())

        def passes(u: float, r: float) -> bool:
            return bool(mon.time_to_collision(u, r, sc.horizon, self.estimate, self.odometry.pose,
                                              infl) >= sc.time_before_collision)

        return not passes(self.u, 0.0) and passes(self.u, self.r)

    def _monitored(self, prefer_turn: float) -> Array:
        """The command through the collision monitor (wcnav.agent.safety); a change of what it
        does is an event, its scale a telemetry scalar (counted in result.json). Its not passing the
        command renews the arbiter's held side ("escape"); with ``safety.own_reason`` only when the
        command is the controller's own: the monitor's refusal of the arbiter's straightening says
        that the held side no longer helps, not that its reason persists (docs/paper-notes.md)."""
        pos_std, heading_std = self._uncertainty()
        held = self.arbiter.held if self.arbiter is not None else 0.0
        if self.arbiter is not None and not held:
            prefer_turn = self.r if abs(self.r) > 1e-3 else prefer_turn   # the command's own turn first
        d = self.monitor.check(self.u, self.r, self.estimate, self.odometry.pose,  # type: ignore[union-attr]
                               pos_std, heading_std, held or prefer_turn, hold_side=bool(held))
        if self.arbiter is not None and d.action != "pass":
            if not (self._straightened and self.cfg.safety.own_reason):
                self.arbiter.persist("escape", self._t)
            if d.action.startswith("turn"):
                side = 1.0 if d.action == "turn left" else -1.0
                if self.arbiter.held:
                    self.arbiter.force(side, "escape", self._t)
                else:
                    self.arbiter.side("escape", self._t, side)
        if d.action != self.safety_action:
            self.events.append(f"safety: {d.action}" + (f" (time to collision {d.time_to_collision:.2f} s)"
                                                        if d.action != "pass" else ""))
        self.safety_action, self.safety_scale = d.action, d.scale
        if d.action != "pass":
            self.u, self.r = d.u, d.r
            self.wheels = np.array(inverse(d.u, d.r, self.track))
        return self.wheels / self.radius
