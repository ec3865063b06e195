"""wcnav — physics-based validation of electric-wheelchair navigation (Njah & Jallouli 2014).

Three layers, data flowing one way: ``wcnav.world`` (what is), ``wcnav.agent`` (what the chair
believes), ``wcnav.evaluation`` and ``wcnav.logs`` (what we learn). Any navigation stack that
follows the agent protocol (:class:`Telemetry`, :class:`AgentSpec`; docs/agents.md) can be run,
logged, judged and replayed.
"""
from __future__ import annotations

import ctypes.util
import os
from typing import Any

__version__ = "0.1.0"


def _headless_gl():
    """Pick an offscreen OpenGL for MuJoCo before dm_control is imported (no display here)."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
            if ctypes.util.find_library(lib):
                os.environ["MUJOCO_GL"] = backend
                break


_headless_gl()

from wcnav.agent.protocol import AgentSpec, Localizer, LocalizerTelemetry, Telemetry  # noqa: E402
from wcnav.engines import ENGINES  # noqa: E402

__all__ = ["AgentSpec", "Localizer", "LocalizerTelemetry", "Telemetry", "ENGINES", "load", "make_agent", "run",
           "__version__"]


def load(scenario, engine: str = "physics", seed: int = 0, overrides: dict[str, Any] | None = None):
    """A ``dm_env.Environment`` for ``scenario`` (a shipped name, a path or a Scenario)."""
    from wcnav.config import ConfigError, load_scenario
    sc = load_scenario(scenario, overrides, seed=seed)
    if engine not in ENGINES:
        raise ConfigError(f"engine: expected one of {', '.join(ENGINES)} (got {engine!r})")
    if engine == "kinematic":
        from wcnav.world.kinematic import KinematicWorld
        return KinematicWorld(sc, seed=seed)
    from wcnav.world.physics import load as load_physics
    return load_physics(sc, seed=seed)


def make_agent(scenario, seed: int = 0, overrides: dict[str, Any] | None = None, engine: str | None = None):
    """The scenario's agent (``[agent] kind``, default the paper's navigator) as a dm_control-style
    policy ``agent(timestep) -> action``, built from the scenario's :class:`AgentSpec` (for the
    world ``engine`` it will run in: its sonar model, as ``wcnav run`` builds it)."""
    from wcnav.agent import registry
    from wcnav.config import load_scenario
    return registry.build(AgentSpec.from_scenario(load_scenario(scenario, overrides, seed=seed), engine), seed)


def run(scenario, seed: int = 0, engine: str = "physics", out=None,
        overrides: dict[str, Any] | None = None, **options) -> dict:
    """Run one episode closed loop and return the ``result.json`` object (docs/results.md)."""
    from wcnav.execution.runner import run_episode
    return run_episode(scenario, seed=seed, engine=engine, out=out, overrides=overrides, **options).to_json()
