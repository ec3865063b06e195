"""The paper's own simulator as a ``dm_env.Environment`` — the reference world.

The true chair moves by the discrete unicycle of eq. (3) with its *true* wheel radii and track
(``chair.errors`` scales them against the nominal values the agent believes), integrated in
``kinematic_substep`` steps inside each control period. Sonar readings are the nearest echo of
each sensor's cone against the whole map (known and unknown obstacles) plus Gaussian noise.

========  ===========================================  ============================
 obs key   content                                       spec
========  ===========================================  ============================
encoders  cumulative ticks of [left, right] wheels       int64 (2,)
ranges    one reading per sonar, m (max range: no echo)  float64 (S,) in [0, max]
range_age s since each reading was taken (0: this step)   float64 (S,) >= 0
time      simulated time, s                              float64 ()
========  ===========================================  ============================

Sonar (``[sensors] model``, :mod:`wcnav.world.sensors`): ``ideal`` by default here — every
sensor reads its cone at every observation, ages 0; ``ultrasonic`` — each sensor fires on its
schedule, at the substep of its firing time, with the model's echo rules and errors.

Action: ``[left, right]`` drive-wheel angular speeds, rad/s, in +-``chair.max_wheel_speed``.
The episode ends (:mod:`wcnav.world.ending`) at a collision (``[episode] end_on_collision``; if
off, the chair drives on through the obstacle: this world has no contact forces), when the chair
has stood still for ``[episode] settle_time`` after moving (``"settled"``), or at the time limit;
the rollout also ends it when the agent declares arrival. Entering the target's disk ends
nothing: the reward is 1.0 on each step that ends inside it. Ground truth is read through
:meth:`ground_truth`, never in the observation.
"""
from __future__ import annotations

import collections
import math

import dm_env
import numba
import numpy as np
from dm_env import specs

from wcnav import geometry
from wcnav.config import Scenario
from wcnav.engines import sonar_model
from wcnav.stops import WorldStop
from wcnav.world import ending, people, sensors
from wcnav.world.truth import GroundTruth

CLEARANCE, MIN_CLEARANCE, CONTACT, COLLISIONS, MAX_SLIP = range(5)     # the truth array


@numba.njit(cache=True)
def _integrate(pose, omega, radius, track, dt, slips, footprint, rect_polys, circles, truth, path, stop_at_contact):
    """Eq. (3) with true radii and track over one control period, one substep per row of
    ``slips`` (relative ground-speed errors of each wheel); after each substep the footprint
    clearance, and (``stop_at_contact``) the chair stops at the first contact. Updates ``pose``
    and ``truth`` in place, writes the pose after substep k into ``path[k]`` (the sonar's firing
    poses) and returns the number of substeps done."""
    x, y, th = pose[0], pose[1], pose[2]
    w_l, w_r = omega[0], omega[1]
    max_slip = 0.0
    n_done = 0
    for k in range(slips.shape[0]):
        n_done += 1
        s_l, s_r = slips[k, 0], slips[k, 1]
        v_l, v_r = w_l * radius[0] * (1.0 + s_l), w_r * radius[1] * (1.0 + s_r)   # ground speeds
        v = 0.5 * (v_l + v_r)
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * (v_r - v_l) / track
        path[k, 0], path[k, 1], path[k, 2] = x, y, th
        if w_l != 0.0 or w_r != 0.0:
            max_slip = max(max_slip, abs(s_l) if w_l != 0.0 else 0.0, abs(s_r) if w_r != 0.0 else 0.0)
        clearance = geometry.clearance_at(footprint, x, y, th, rect_polys, circles)
        truth[CLEARANCE] = clearance
        truth[MIN_CLEARANCE] = min(truth[MIN_CLEARANCE], clearance)
        contact = clearance <= 0.0
        if contact and truth[CONTACT] == 0.0:
            truth[COLLISIONS] += 1.0
        truth[CONTACT] = 1.0 if contact else 0.0
        if contact and stop_at_contact:
            break
    pose[0], pose[1], pose[2] = x, y, th
    truth[MAX_SLIP] = max_slip
    return n_done


def start_pose(scenario: Scenario, world: geometry.Map, draw) -> np.ndarray:
    """The true start: the believed start perturbed by ``initial_pose_std`` (redrawn if it overlaps)."""
    s, std = scenario.start, np.asarray(scenario.chair.errors.initial_pose_std)
    fp = geometry.footprint_polygon(scenario.chair.footprint)
    base = np.array([s.x, s.y, s.theta])
    for _ in range(100):
        pose = base + draw(3) * std
        if world.clearance(fp, pose) > 0.0:
            return pose
    return base


def observation_spec(scenario: Scenario) -> collections.OrderedDict:
    n = len(scenario.sensors.layout)
    return collections.OrderedDict(
        encoders=specs.Array((2,), np.int64, name="encoders"),
        ranges=specs.BoundedArray((n,), np.float64, 0.0, scenario.sensors.max_range, name="ranges"),
        range_age=specs.BoundedArray((n,), np.float64, 0.0, np.inf, name="range_age"),
        time=specs.Array((), np.float64, name="time"),
    )


def action_spec(scenario: Scenario) -> specs.BoundedArray:
    w = scenario.chair.max_wheel_speed
    return specs.BoundedArray((2,), np.float64, -w, w, name="wheel_speeds")


class KinematicWorld(dm_env.Environment):
    """Equation (3) with true parameters; see the module docstring for the specs."""

    def __init__(self, scenario: Scenario, seed: int = 0):
        self.scenario = scenario
        self.map = geometry.Map.from_obstacles(scenario.obstacles)
        self.sonar = geometry.Sonar.from_config(scenario.sensors)
        self.footprint = geometry.footprint_polygon(scenario.chair.footprint)
        c, e = scenario.chair, scenario.chair.errors
        self.true_radius = np.array([c.wheel_radius * e.left_radius_scale,
                                     c.wheel_radius * e.right_radius_scale])
        self._true_radius = tuple(self.true_radius.tolist())
        self.true_track = c.track * e.track_scale
        self.period = scenario.agent.control_period
        self.n_sub = max(1, int(round(self.period / scenario.kinematic_substep)))
        self.dt = self.period / self.n_sub
        self._rng = np.random.default_rng(seed)
        self._no_slip = np.zeros((self.n_sub, 2))
        self._settling = ending.Settling(scenario.episode)
        self._path = np.zeros((self.n_sub, 3))
        self.sonar_model = sonar_model(scenario.sensors, "kinematic")
        self._ultrasonic = None
        crit = scenario.sensors.ultrasonic.critical_angle
        if self.sonar_model == "ultrasonic":
            self._ultrasonic = sensors.UltrasonicSonar(
                scenario.sensors, [crit[ob.surface] for ob in geometry.shape_obstacles(scenario.obstacles)]
                + [crit[p.surface] for p in scenario.people], scenario.sensors.cone_half_angle)
        # pedestrians (wcnav.world.people): moved every crowd step, seen by the sonar as the map's
        # circles after the obstacles' (the ultrasonic critical angles above follow that order)
        self.crowd = (people.Crowd(scenario.people, self.map, scenario.chair.footprint, seed)
                      if scenario.people else None)
        self._reset_next = True

    # -- dm_env API
    def reset(self) -> dm_env.TimeStep:
        self._pose = start_pose(self.scenario, self.map, self._rng.standard_normal)
        self._wheel_angle = np.zeros(2)
        self._wheel_speed = np.zeros(2)
        self._t = 0.0
        self._steps = 0
        self._truth = np.zeros(5)
        self._truth[[CLEARANCE, MIN_CLEARANCE]] = self.map.clearance(self.footprint, self._pose)
        self._reason: WorldStop | None = None
        self._settling.reset()
        self._reset_next = False
        self._people_contact, self._collisions_people = False, 0
        if self.crowd is not None:
            self.crowd.reset()
        if self._ultrasonic is not None:            # every sensor has a first reading at the start, one by one
            self._ultrasonic.reset()
            self._ultrasonic.fire_each(self.sonar.view(self.seen(), self._pose), 0.0, self._rng)
        return dm_env.restart(self._observe())

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        w = self.scenario.chair.max_wheel_speed
        omega = np.array(action, dtype=float).reshape(2)
        if not (-w <= omega[0] <= w and -w <= omega[1] <= w):      # (np.clip of values within: the same)
            omega = np.clip(omega, -w, w)
        slip_std = self.scenario.chair.errors.wheel_slip_std
        slips = self._rng.standard_normal((self.n_sub, 2)) * slip_std if slip_std > 0 else self._no_slip
        pose = np.array(self._pose, dtype=float)
        track = self.true_track
        gain = self.scenario.chair.errors.track_rate_gain
        if gain > 0.0:        # a synthetic scrub: the effective track grows with the yaw rate
            track = track * (1.0 + gain * abs(omega[1] * self.true_radius[1] - omega[0] * self.true_radius[0]) / track)
        if self.crowd is None:
            n_done = _integrate(pose, omega, self.true_radius, track, self.dt, slips, self.footprint,
                                self.map.rect_polygons, self.map.circles, self._truth, self._path,
                                self.scenario.episode.end_on_collision)
            if self._ultrasonic is not None:
                self._fire(n_done)
        else:
            n_done = self._step_with_people(pose, omega, track, slips)
        self._wheel_angle = self._wheel_angle + omega * (self.dt * n_done)
        pose[2] = math.remainder(pose[2], 2 * math.pi)
        self._pose = pose
        self._wheel_speed = omega
        self._steps += 1
        self._t = self._steps * self.period
        obs = self._observe()
        reward = 1.0 if ending.inside_target(pose[0], pose[1], self.scenario.target) else 0.0
        v0, v1 = self._rim_speeds(omega)
        settled = self._settling.update(self._t, (v0 + v1) / 2, (v1 - v0) / self.true_track,
                                        people.waiting_clearance(self.crowd, self.footprint, pose,
                                                                  self.scenario.episode.wait_near))
        if (self._truth[CONTACT] or self._people_contact) and self.scenario.episode.end_on_collision:
            self._reason, self._reset_next = "collision", True
            return dm_env.termination(reward, obs)
        if settled:
            self._reason, self._reset_next = "settled", True
            return dm_env.termination(reward, obs)
        if self._t >= self.scenario.time_limit - 1e-9:
            self._reason, self._reset_next = "time_limit", True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self):
        return observation_spec(self.scenario)

    def action_spec(self):
        return action_spec(self.scenario)

    def reward_spec(self):
        return specs.Array((), np.float64, name="reward")

    def seen(self) -> geometry.Map:
        """What the sonar sees now: the map with every person as a circle after its own."""
        if self.crowd is None:
            return self.map
        return people.with_discs(self.map, self.crowd.discs())

    def _step_with_people(self, pose, omega, track, slips) -> int:
        """One control period substep by substep: the crowd moves to each substep's start (with
        the chair where it is), the chair integrates eq. (3) over it, then the footprint against
        the people (a rising edge of contact counts in ``collisions_people``) and the sonars that
        fire in it. Returns the substeps done (the chair stops at a contact if the episode ends on it)."""
        stop = self.scenario.episode.end_on_collision
        t0 = self._steps * self.period
        n_done = 0
        for k in range(self.n_sub):
            self.crowd.advance_to(t0 + k * self.dt, pose)
            n_done += _integrate(pose, omega, self.true_radius, track, self.dt, slips[k:k + 1], self.footprint,
                                 self.map.rect_polygons, self.map.circles, self._truth, self._path[k:k + 1], stop)
            self.crowd.advance_to(t0 + (k + 1) * self.dt, pose)
            c = geometry.clearance_at(self.footprint, pose[0], pose[1], pose[2], people.NO_RECTS,
                                      self.crowd.discs())
            contact = c <= 0.0
            if contact and not self._people_contact:
                self._collisions_people += 1
            self._people_contact = contact
            if self._ultrasonic is not None:
                t1 = t0 + (k + 1) * self.dt
                fired = self._ultrasonic.schedule.fired(t0 + k * self.dt, t1)
                if fired.any():
                    self._ultrasonic.fire(self.sonar.view(self.seen(), self._path[k]), fired, t1, self._rng)
            if stop and (self._truth[CONTACT] or contact):
                break
        return n_done

    def _fire(self, n_done: int) -> None:
        """Ultrasonic sonar: the sensors whose firing time falls in a substep read at its pose."""
        t0 = self._steps * self.period
        assert self._ultrasonic is not None       # (called only with the ultrasonic model)
        schedule = self._ultrasonic.schedule
        next_fire = schedule.next_after(t0)
        for k in range(n_done):
            t1 = t0 + (k + 1) * self.dt
            if t1 < next_fire - 1e-6:
                continue
            fired = schedule.fired(t0 + k * self.dt, t1)
            if fired.any():
                self._ultrasonic.fire(self.sonar.view(self.map, self._path[k]), fired, t1, self._rng)
            next_fire = schedule.next_after(t1)

    # -- what the agent sees
    def _observe(self) -> collections.OrderedDict:
        s = self.scenario.sensors
        if self._ultrasonic is not None:
            ranges, age = self._ultrasonic.observe(self._t)
        else:
            true = self.sonar.read(self.seen(), self._pose)[0]
            ranges, age = sensors.noisy_ranges(true, self._rng, s.range_noise_std, s.max_range), np.zeros(self.sonar.n)
        return collections.OrderedDict(
            encoders=sensors.encoder_ticks(self._wheel_angle, self.scenario.chair.errors.encoder_ticks_per_rev),
            ranges=ranges,
            range_age=age,
            time=np.float64(self._t),
        )

    def _rim_speeds(self, omega: np.ndarray) -> tuple[float, float]:
        """[left, right] true rim speeds (m/s) of the wheel speeds ``omega``: ``omega * true_radius``
        as Python floats (the same products)."""
        (o0, o1), (r0, r1) = omega.tolist(), self._true_radius
        return o0 * r0, o1 * r1

    # -- what only the evaluator sees
    def ground_truth(self) -> GroundTruth:
        """True pose and velocities, contacts and clearance (never shown to the agent)."""
        x, y, th = self._pose
        t = self._truth
        v0, v1 = self._rim_speeds(self._wheel_speed)
        return GroundTruth(x=float(x), y=float(y), theta=float(th), v=(v0 + v1) / 2,
                           omega=(v1 - v0) / self.true_track, in_contact=bool(t[CONTACT]),
                           collisions=int(t[COLLISIONS]), clearance=float(t[CLEARANCE]),
                           min_clearance=float(t[MIN_CLEARANCE]), max_wheel_slip=float(t[MAX_SLIP]),
                           termination=self._reason, time=float(self._t),
                           wheel_angles=(float(self._wheel_angle[0]), float(self._wheel_angle[1])),
                           **({} if self.crowd is None else
                              {"collisions_people": self._collisions_people, "people": self.crowd.state()}))
