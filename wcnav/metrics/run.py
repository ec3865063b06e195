"""Metrics of one run and its pass/fail verdict (``result.json``, a contract: docs/results.md).

The episode ends where the chair stopped (:mod:`wcnav.execution.rollout`), so the last step is
the resting place: ``final_distance_m`` is the true distance to the target there,
``reached_target`` that distance within the tolerance, ``est_final_error_m`` the agent's error
about where it stopped; ``time_to_target_s`` is the first entry into the tolerance disk,
``time_to_stop_s`` the end.

collision = a rising edge of chair-obstacle contact; clearance = distance from the footprint to
the nearest obstacle; RMSE = root mean square position error over the run (absolute trajectory
error); wheel slip = |rim speed - contact-point ground speed| / max(|rim speed|, eps), the max
over each control step; ``max_wheel_slip`` is dominated by nearly stopped wheels (a pivot), so
``p95_wheel_slip`` (95th percentile over the steps) is reported beside it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wcnav import config
from wcnav.agent.protocol import AVOID, GOAL
from wcnav.metrics import consistency, navigation, people
from wcnav.metrics import localization as trajectory  # evo's errors (this module has a localization())

SWITCH_MODES = [GOAL, AVOID]       # a mode switch: between these two (the paper's hysteresis)


ZONE_EVERY, ZONE_MAX = 10, 400        # a zone drawn every 10th step of avoidance, at most 400


@dataclass
class Trace:
    """Per control step, from the ground truth and the agent's :class:`~wcnav.Telemetry`: time,
    true pose, odometry and estimate (NaN where the agent gives none), mode ("" if none), the
    true speed, yaw rate, clearance and wheel slip, the commanded wheel speeds [left, right]
    (rad/s) and the estimate's covariance (NaN where not given): what docs/metrics.md needs."""
    t: list = field(default_factory=list)
    truth: list = field(default_factory=list)
    odom: list = field(default_factory=list)
    estimate: list = field(default_factory=list)
    cov: list = field(default_factory=list)        # estimate_cov (NaN where the agent gives none)
    mode: list = field(default_factory=list)
    ranges: list = field(default_factory=list)
    speed: list = field(default_factory=list)
    omega: list = field(default_factory=list)
    clearance: list = field(default_factory=list)
    slip: list = field(default_factory=list)
    safety: list = field(default_factory=list)     # the collision monitor's scale (NaN: the agent has none)
    action: list = field(default_factory=list)
    loads: list = field(default_factory=list)      # caster, anti-tip and lesser-side load shares (NaN: none)
    arrived: list = field(default_factory=list)    # the agent's declaration of arrival (False: not given)
    zones: list = field(default_factory=list)      # (t, true pose, zone polygon in the chair frame)
    people: list = field(default_factory=list)     # per step (x, y, vx, vy) of each person (none: no people)
    given: set = field(default_factory=set)        # telemetry fields given at some step

    def add(self, t, gt, tel, ranges, action=None):
        """One step: ``gt`` a GroundTruth, ``tel`` the agent's Telemetry after it acted, ``action``
        the command it returned."""
        self.t.append(float(t))
        self.truth.append((gt.x, gt.y, gt.theta))
        self.odom.append(_NAN3 if tel.odometry is None else tuple(tel.odometry))
        self.estimate.append(_NAN3 if tel.estimate is None else tuple(tel.estimate))
        self.cov.append(_NAN33 if tel.estimate_cov is None else np.asarray(tel.estimate_cov, float))
        self.mode.append(tel.mode or "")
        self.ranges.append(tuple(np.asarray(ranges, float).tolist()))       # Python floats, as float() gives
        self.speed.append(gt.v)
        self.omega.append(gt.omega)
        self.clearance.append(gt.clearance)
        self.slip.append(gt.max_wheel_slip)
        self.safety.append(tel.scalars.get("safety_scale", math.nan))
        self.action.append((math.nan, math.nan) if action is None else tuple(np.asarray(action, float).tolist()))
        loads = (gt.caster_load, gt.anti_tip_load, gt.side_load)
        self.loads.append(_NAN3 if loads == (None, None, None) else
                          tuple(math.nan if v is None else float(v) for v in loads))
        self.arrived.append(bool(tel.arrived))
        self.given |= tel.given()
        if gt.people:
            self.people.append(gt.people)
        if (tel.mode == AVOID and tel.zone is not None and len(self.zones) < ZONE_MAX
                and len(self.t) % ZONE_EVERY == 0):
            self.zones.append((self.t[-1], self.truth[-1], np.asarray(tel.zone, float)))

    def arrays(self):
        return {k: np.asarray(v) for k, v in self.__dict__.items() if k not in ("zones", "given")}


_NAN3 = (math.nan, math.nan, math.nan)
_NAN33 = np.full((3, 3), math.nan)

# metric -> the telemetry field it needs (absent -> the metric is listed as unavailable)
NEEDS = {"est_rmse_m": "estimate", "est_final_error_m": "estimate", "odom_rmse_m": "odometry",
         "odom_final_error_m": "odometry", "mode_switches": "mode", "false_arrival": "arrived",
         "est_anees": "estimate_cov", "est_nees_in_95_frac": "estimate_cov", "est_consistency": "estimate_cov",
         **{k: "odometry" for k in trajectory.names("odom", origin=True)},
         **{k: "estimate" for k in trajectory.names("est")}}


def position_error(a, b) -> np.ndarray:
    """Planar distance between two pose tracks (N, 3)."""
    a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
    return np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1])


def localization(est, odom, truth) -> dict:
    """Estimate and odometry position error against the truth: RMSE over the run and at the end
    (``est_*``, ``odom_*``). A track that is NaN (not given by the agent) gives no metric."""
    out = {}
    for name, track in (("odom", odom), ("est", est)):
        e = position_error(track, truth)
        if len(e) and not np.isnan(e).all():
            out[f"{name}_rmse_m"] = float(np.sqrt(np.mean(e ** 2)))
            out[f"{name}_final_error_m"] = float(e[-1])
    return out


def safety(scale: np.ndarray) -> dict:
    """Interventions of an agent's collision monitor (``scalars["safety_scale"]``, wcnav.agent.safety):
    control steps whose command it changed, and those in which it stopped the chair or turned it on
    the spot. Absent for agents without one."""
    scale = np.asarray(scale, float)
    if not len(scale) or np.isnan(scale).all():
        return {}
    return {"safety_interventions": int(np.sum(scale < 1.0)), "safety_stops": int(np.sum(scale == 0.0))}


def tip_over(loads: np.ndarray) -> dict:
    """The tip-over margin on terrain (physics world; docs/metrics.md): the share of the chair's weight
    on the casters (0: the front lifts, tipping back), the fraction of control steps with the anti-tip
    wheels on the ground, and the less loaded side's share of the wheel loads (0.5: even; 0: that side
    lifts, tipping sideways). Loads are sampled at the end of each control step; the shares are the
    1st percentile over the steps (one step's contact-force transient is left out). Absent on a flat
    floor and in the kinematic world."""
    loads = np.asarray(loads, float).reshape(-1, 3)
    ok = np.isfinite(loads).all(axis=1)
    if not ok.any():
        return {}
    caster, anti_tip, side = loads[ok].T
    return {"tip_caster_load_p1": float(np.percentile(caster, 1)), "anti_tip_time_frac": float(np.mean(anti_tip > 0.0)),
            "tip_side_load_p1": float(np.percentile(side, 1))}


def false_arrival(arrived: np.ndarray, dist: np.ndarray, tolerance: float) -> int:
    """1 if the agent declared arrival (its first ``telemetry.arrived``) while the chair's reference
    point was farther than ``tolerance`` from the target, else 0: the agent believed it had
    arrived and had not."""
    idx = np.flatnonzero(np.asarray(arrived, bool))
    return int(len(idx) > 0 and float(dist[idx[0]]) > tolerance)


def unavailable(trace: Trace) -> list[str]:
    """The metrics this run cannot have: those built on telemetry the agent did not give."""
    return sorted(m for m, need in NEEDS.items() if need not in trace.given)


PER_STEP_ENOUGH = 0.9     # steps inside the 95 % NEES interval for "consistent per step"


def estimate_consistency(est, cov, truth) -> dict:
    """``est_anees``, ``est_nees_in_95_frac`` (:mod:`wcnav.metrics.consistency`) and
    ``est_consistency``: "consistent" (ANEES within its 95 % bounds and at least 90 % of the steps
    inside the 95 % interval), "consistent on average, not per step", "optimistic" (ANEES above
    the bounds) or "pessimistic" (below). The bounds treat the steps as independent, which
    successive errors are not: a guide (docs/estimators.md)."""
    m = consistency.metrics("est", est, cov, truth)
    if not m:
        return {}
    n = int(np.sum(np.isfinite(consistency.nees(est, cov, truth))))
    lo, hi = consistency.anees_bounds(n)
    if m["est_anees"] > hi:
        m["est_consistency"] = "optimistic"
    elif m["est_anees"] < lo:
        m["est_consistency"] = "pessimistic"
    else:
        m["est_consistency"] = ("consistent" if m["est_nees_in_95_frac"] >= PER_STEP_ENOUGH
                                else "consistent on average, not per step")
    return m


def compute(trace: Trace, scenario, gt_final, wall_time: float, people_alone: np.ndarray | None = None) -> dict:
    """The metrics of a run (those in :func:`unavailable` left out); ``people_alone``: the people's
    positions at the trace's steps without the chair (:func:`wcnav.metrics.people.extra_path`)."""
    a = trace.arrays()
    truth, odom, est, t = a["truth"], a["odom"], a["estimate"], a["t"]
    target = np.array([scenario.target.x, scenario.target.y])
    dist = np.hypot(truth[:, 0] - target[0], truth[:, 1] - target[1])
    reached_idx = np.flatnonzero(dist <= scenario.target.tolerance)
    steps = np.hypot(np.diff(truth[:, 0]), np.diff(truth[:, 1]))
    dt = np.diff(t)
    accel = np.abs(np.diff(a["speed"])) / np.where(dt > 0, dt, np.inf) if len(dt) else np.zeros(1)
    modes = a["mode"]
    switches = int(np.sum((modes[1:] != modes[:-1]) & np.isin(modes[1:], SWITCH_MODES)
                          & np.isin(modes[:-1], SWITCH_MODES))) if len(modes) > 1 else 0
    sim_time = float(t[-1]) if len(t) else 0.0
    m = {
        "reached_target": bool(dist[-1] <= scenario.target.tolerance),
        "final_distance_m": float(dist[-1]),
        "time_to_target_s": float(t[reached_idx[0]]) if len(reached_idx) else None,
        "time_to_stop_s": sim_time,
        "collisions": int(gt_final.collisions),
        "collisions_people": int(gt_final.collisions_people),
        "min_clearance_m": float(gt_final.min_clearance),
        "path_length_m": float(steps.sum()),
        **localization(est, odom, truth),
        **(estimate_consistency(est, a["cov"], truth) if "estimate_cov" in trace.given else {}),
        "mode_switches": switches,
        "false_arrival": false_arrival(a["arrived"], dist, scenario.target.tolerance),
        "max_wheel_slip": float(np.max(a["slip"])) if len(a["slip"]) else 0.0,
        "p95_wheel_slip": float(np.percentile(a["slip"], 95)) if len(a["slip"]) else 0.0,
        "max_accel_mps2": float(np.max(accel)) if len(accel) else 0.0,
        **safety(a["safety"]),
        **tip_over(a["loads"]),
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time),
        "real_time_factor": float(sim_time / wall_time) if wall_time > 0 else math.inf,
    }
    m.update(field_metrics(a, scenario, m["reached_target"]))
    if scenario.people:
        m.update(people.metrics(a, scenario, people_alone))
    for k in unavailable(trace):
        m.pop(k, None)
    return m


def field_metrics(a: dict, scenario, reached: bool) -> dict:
    """evo's trajectory errors of the odometry and the estimate, and the navigation metrics, from
    the trace's arrays ``a`` (docs/metrics.md). A track the agent did not give at every step
    gives none of its metrics."""
    truth = a["truth"]
    m = trajectory_errors(a["estimate"], a["odom"], truth)
    if len(truth):
        m.update(navigation.metrics(scenario, a["t"], truth, a["speed"], a["omega"], a["clearance"],
                                    a["action"], reached))
    return m


def trajectory_errors(est, odom, truth) -> dict:
    """evo's APE/RPE/drift (``odom_*``, ``est_*``) of each track given at every step."""
    truth = np.asarray(truth, float).reshape(-1, 3)
    m: dict[str, float | None] = {}
    if not len(truth) or not np.isfinite(truth).all():
        return m
    for name, track in (("odom", odom), ("est", est)):
        track = np.asarray(track, float).reshape(-1, 3)
        if len(track) == len(truth) and np.isfinite(track).all():
            m.update(trajectory.metrics(name, track, truth, origin=(name == "odom")))
    return m


def _number(metrics: dict, name: str) -> tuple[float | None, str | None]:
    """A judged metric's value, or None and why it cannot be judged."""
    v = metrics.get(name)
    if v is None:
        return None, f"{name} not available"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None, f"{name} is not a number ({v!r})"
    if not math.isfinite(v):
        return None, f"{name} not finite ({v})"
    return float(v) if isinstance(v, (float, np.floating)) else int(v), None


def verdict(metrics: dict, criteria) -> list[dict]:
    """The failed criteria (empty: passed), each ``{criterion, value, bound, reason}``: every
    criterion set in ``criteria`` judges its metric by its row of ``config.CRITERIA``; a metric
    that is missing, null or not finite fails ("not available" / "not finite", value null)."""
    fails: list[dict] = []
    for name, row in config.CRITERIA.items():
        bound = getattr(criteria, name)
        if name == "max_collisions_people" and bound is None and "collisions_people" in metrics:
            bound = criteria.max_collisions        # unset: collisions with people are held to max_collisions
        if bound is None or bound is False:
            continue
        metric, compare = row["metric"], row["compare"]
        why: str | None
        if compare == "true":
            v = metrics.get(metric)
            if v is True:
                continue
            why = (f"{metric} not available" if v is None else f"{metric} is false" if v is False
                   else f"{metric} not finite ({v})" if isinstance(v, float) and not math.isfinite(v)
                   else f"{metric} is not true or false ({v!r})")
            fails.append({"criterion": name, "value": v if v is False else None, "bound": True, "reason": why})
            continue
        value, why = _number(metrics, metric)
        if compare == "below":
            bound, why_than = _number(metrics, row["than"])
            why = why or why_than
        if why is not None:                        # not judged: value null (a failure of its own)
            fails.append({"criterion": name, "value": None, "bound": bound, "reason": why})
            continue
        assert value is not None and bound is not None
        if compare == "below" and not value < bound:
            why = f"{metric} {value:.6g} is not below {row['than']} {bound:.6g}"
        elif compare == "max" and value > bound:
            why = f"{metric} {value:.6g} > {bound:g}"
        elif compare == "min" and value < bound:
            why = f"{metric} {value:.6g} < {bound:g}"
        if why is not None:
            fails.append({"criterion": name, "value": value, "bound": bound, "reason": why})
    return fails
