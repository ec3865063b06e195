"""Agents for the protocol tests, named in scenarios as ``agent_fixtures:NAME`` (tests/ is on
sys.path under pytest)."""
from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from wcnav.agent.registry import validate_params


class Blind:
    """Gives no telemetry at all: drives forward at a constant wheel speed."""

    def __init__(self, spec, speed: float = 0.3):
        self.w = speed * spec.chair.max_wheel_speed

    def reset(self):
        pass

    def __call__(self, timestep):
        return np.array([self.w, self.w])


def blind(spec, seed):
    return Blind(spec)


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed: float = Field(0.3, gt=0, le=1, description="fraction of the wheels' limit")


def with_params(spec, seed):
    """Blind, with its speed from ``[agent.params]`` (validated)."""
    return Blind(spec, validate_params(Params, spec).speed)
