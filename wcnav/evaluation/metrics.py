"""Metrics of one run and its pass/fail verdict (DESIGN section 5, result.json: a contract).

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


@dataclass
class Trace:
    """Per control step: time, true pose, odometry pose, filter estimate, mode, intrusion."""
    t: list = field(default_factory=list)
    truth: list = field(default_factory=list)
    odom: list = field(default_factory=list)
    estimate: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    intrusion: list = field(default_factory=list)
    ranges: list = field(default_factory=list)
    speed: list = field(default_factory=list)
    slip: list = field(default_factory=list)
    zones: list = field(default_factory=list)      # (t, pose, Zone) at a few instants

    def add(self, t, gt, agent, ranges):
        self.t.append(float(t))
        self.truth.append((gt["x"], gt["y"], gt["theta"]))
        self.odom.append(tuple(agent.odometry_pose))
        self.estimate.append(tuple(agent.estimate))
        self.mode.append(agent.mode)
        self.intrusion.append(agent.intrusion)
        self.ranges.append(tuple(float(r) for r in ranges))
        self.speed.append(gt["v"])
        self.slip.append(gt["max_wheel_slip"])

    def arrays(self):
        return {k: np.asarray(v) for k, v in self.__dict__.items() if k != "zones"}


def position_error(a, b) -> np.ndarray:
    """Planar distance between two pose tracks (N, 3)."""
    a, b = np.asarray(a, float).reshape(-1, 3), np.asarray(b, float).reshape(-1, 3)
    return np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1])


def localization(est, odom, truth) -> dict:
    """Filter and odometry position error against the truth: RMSE over the run and at the end."""
    e_pf, e_od = position_error(est, truth), position_error(odom, truth)
    if not len(e_pf):
        return {}
    return {"odom_rmse_m": float(np.sqrt(np.mean(e_od ** 2))), "odom_final_error_m": float(e_od[-1]),
            "pf_rmse_m": float(np.sqrt(np.mean(e_pf ** 2))), "pf_final_error_m": float(e_pf[-1])}


def compute(trace: Trace, scenario, gt_final: dict, wall_time: float) -> dict:
    a = trace.arrays()
    truth, odom, est, t = a["truth"], a["odom"], a["estimate"], a["t"]
    target = np.array([scenario.target.x, scenario.target.y])
    dist = np.hypot(truth[:, 0] - target[0], truth[:, 1] - target[1])
    reached_idx = np.flatnonzero(dist <= scenario.target.tolerance)
    steps = np.hypot(np.diff(truth[:, 0]), np.diff(truth[:, 1]))
    dt = np.diff(t)
    accel = np.abs(np.diff(a["speed"])) / np.where(dt > 0, dt, np.inf) if len(dt) else np.zeros(1)
    modes = a["mode"]
    switches = int(np.sum((modes[1:] != modes[:-1]) & np.isin(modes[1:], ["goal", "avoid"])
                          & np.isin(modes[:-1], ["goal", "avoid"]))) if len(modes) > 1 else 0
    sim_time = float(t[-1]) if len(t) else 0.0
    return {
        "reached_target": bool(dist[-1] <= scenario.target.tolerance),
        "final_distance_m": float(dist[-1]),
        "time_to_target_s": float(t[reached_idx[0]]) if len(reached_idx) else None,
        "collisions": int(gt_final["collisions"]),
        "min_clearance_m": float(gt_final["min_clearance"]),
        "path_length_m": float(steps.sum()),
        **localization(est, odom, truth),
        "mode_switches": switches,
        "max_wheel_slip": float(np.max(a["slip"])) if len(a["slip"]) else 0.0,
        "p95_wheel_slip": float(np.percentile(a["slip"], 95)) if len(a["slip"]) else 0.0,
        "max_accel_mps2": float(np.max(accel)) if len(accel) else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time),
        "real_time_factor": float(sim_time / wall_time) if wall_time > 0 else math.inf,
    }


def verdict(metrics: dict, criteria) -> list[dict]:
    """The failed criteria, each with its value and bound (empty: passed)."""
    fails = []

    def fail(name, value, bound):
        fails.append({"criterion": name, "value": value, "bound": bound})

    c = criteria
    if c.reach_target and not metrics["reached_target"]:
        fail("reach_target", metrics["final_distance_m"], "final_distance_m <= target.tolerance")
    if c.max_collisions is not None and metrics["collisions"] > c.max_collisions:
        fail("max_collisions", metrics["collisions"], c.max_collisions)
    if c.min_clearance is not None and metrics["min_clearance_m"] < c.min_clearance:
        fail("min_clearance", metrics["min_clearance_m"], c.min_clearance)
    if c.max_pf_final_error is not None and metrics["pf_final_error_m"] > c.max_pf_final_error:
        fail("max_pf_final_error", metrics["pf_final_error_m"], c.max_pf_final_error)
    if c.max_pf_rmse is not None and metrics["pf_rmse_m"] > c.max_pf_rmse:
        fail("max_pf_rmse", metrics["pf_rmse_m"], c.max_pf_rmse)
    if c.max_time_to_target is not None and (metrics["time_to_target_s"] is None
                                             or metrics["time_to_target_s"] > c.max_time_to_target):
        fail("max_time_to_target", metrics["time_to_target_s"], c.max_time_to_target)
    if c.pf_beats_odometry and not metrics["pf_rmse_m"] < metrics["odom_rmse_m"]:
        fail("pf_beats_odometry", metrics["pf_rmse_m"], metrics["odom_rmse_m"])
    return fails
