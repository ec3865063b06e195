"""A user's agent module, type-checked against wcnav's contracts by tests/test_typing.py: ``good``
conforms; ``bad`` returns an agent whose action is a list and reads a field AgentSpec lacks."""
import numpy as np
from numpy.typing import NDArray

import wcnav
from wcnav.agent.protocol import Agent


class Good:
    def reset(self) -> None: ...

    def __call__(self, timestep: object) -> NDArray[np.float64]:
        return np.zeros(2)

    def telemetry(self) -> wcnav.Telemetry:
        return wcnav.Telemetry(estimate=np.zeros(3), mode="goal")


class Bad:
    def reset(self) -> None: ...

    def __call__(self, timestep: object) -> list[float]:
        return [0.0, 0.0]


def good(spec: wcnav.AgentSpec, seed: int) -> Agent:
    return Good()


def bad(spec: wcnav.AgentSpec, seed: int) -> Agent:
    print(spec.chair.track + spec.target.x, spec.telemetry)
    return Bad()
