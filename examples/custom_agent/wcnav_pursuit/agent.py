"""Pure pursuit of the target on wheel odometry: a minimal agent of the wcnav agent protocol.

The pose is dead-reckoned from the encoder ticks (midpoint integration of the differential drive,
Njah & Jallouli 2014, eq. 3). Each control period the chair follows the circular arc through the
target tangent to its heading (pure pursuit with the target as the goal point): curvature
κ = 2 y / d², y the target's lateral offset in the chair frame, d its distance. A target behind
the chair (x < 0 in the chair frame) is first turned towards in place. No obstacle avoidance.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

import wcnav
from wcnav.agent.registry import validate_params

PURSUE, TURN, STOPPED = "pursue", "turn", "stopped"


class Params(BaseModel):
    """``[agent.params]`` of the pursuit agent."""
    model_config = ConfigDict(extra="forbid")
    speed: float = Field(0.4, gt=0, description="m/s, cruising speed")
    turn_rate: float = Field(0.8, gt=0, description="rad/s, turning in place towards a target behind")


class Pursuit:
    """``reset()``, ``agent(timestep) -> [left, right]`` wheel speeds (rad/s), ``telemetry()``."""

    def __init__(self, spec: wcnav.AgentSpec, params: Params):
        self.spec, self.p = spec, params
        chair = spec.chair
        self.r, self.track, self.limit = chair.wheel_radius, chair.track, chair.max_wheel_speed
        self.m_per_tick = 2 * math.pi * chair.wheel_radius / spec.encoder_ticks_per_rev
        self.goal = np.array([spec.target.x, spec.target.y])
        self.reset()

    def reset(self) -> None:
        s = self.spec.start
        self.pose = np.array([s.x, s.y, s.theta], float)
        self.ticks = None
        self.mode = PURSUE

    def _dead_reckon(self, ticks: np.ndarray) -> None:
        if self.ticks is not None:
            d_left, d_right = (ticks - self.ticks) * self.m_per_tick
            ds, dth = (d_left + d_right) / 2, (d_right - d_left) / self.track
            x, y, th = self.pose
            mid = th + dth / 2
            self.pose = np.array([x + ds * math.cos(mid), y + ds * math.sin(mid), th + dth])
        self.ticks = ticks

    def __call__(self, timestep) -> np.ndarray:
        self._dead_reckon(np.asarray(timestep.observation["encoders"], float))
        x, y, th = self.pose
        dx, dy = self.goal - (x, y)
        d = math.hypot(dx, dy)
        if d < self.spec.agent.stop_radius:
            self.mode = STOPPED
            return np.zeros(2)
        ahead = math.cos(th) * dx + math.sin(th) * dy              # the target in the chair frame
        side = -math.sin(th) * dx + math.cos(th) * dy
        if ahead < 0:
            self.mode = TURN
            v, w = 0.0, math.copysign(self.p.turn_rate, side)
        else:
            self.mode = PURSUE
            v = self.p.speed
            w = v * 2 * side / d ** 2                              # pure pursuit: ω = v κ
        wheels = np.array([v - w * self.track / 2, v + w * self.track / 2]) / self.r
        return np.clip(wheels, -self.limit, self.limit)

    def telemetry(self) -> wcnav.Telemetry:
        return wcnav.Telemetry(estimate=self.pose.copy(), odometry=self.pose.copy(), mode=self.mode,
                               arrived=self.mode == STOPPED)


def make_agent(spec: wcnav.AgentSpec, seed: int) -> Pursuit:
    """The factory wcnav calls (``[project.entry-points."wcnav.agents"] pursuit``). The agent
    draws no random numbers, so ``seed`` is unused."""
    return Pursuit(spec, validate_params(Params, spec))
