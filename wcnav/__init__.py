"""wcnav — physics-based validation of electric-wheelchair navigation (Njah & Jallouli 2014).

Three layers, data flowing one way: ``wcnav.world`` (what is), ``wcnav.agent`` (what the chair
believes), ``wcnav.evaluation`` and ``wcnav.logs`` (what we learn).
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

ENGINES = ("physics", "kinematic")


def load(scenario, engine: str = "physics", seed: int = 0, overrides: dict[str, Any] | None = None):
    """A ``dm_env.Environment`` for ``scenario`` (a shipped name, a path or a Scenario)."""
    from wcnav.config import ConfigError, load_scenario
    sc = load_scenario(scenario, overrides, seed=seed)
    if engine == "kinematic":
        from wcnav.world.kinematic import KinematicWorld
        return KinematicWorld(sc, seed=seed)
    if engine == "physics":
        from wcnav.world.physics import load as load_physics
        return load_physics(sc, seed=seed)
    raise ConfigError(f"engine: expected one of {', '.join(ENGINES)} (got {engine!r})")


def make_agent(scenario, seed: int = 0, overrides: dict[str, Any] | None = None):
    """The paper's navigator as a dm_control-style policy: ``agent(timestep) -> action``."""
    from wcnav.agent.navigator import Navigator
    from wcnav.config import load_scenario
    return Navigator(load_scenario(scenario, overrides, seed=seed), seed=seed)


def run(scenario, seed: int = 0, engine: str = "physics", out=None,
        overrides: dict[str, Any] | None = None, **options) -> dict:
    """Run one episode closed loop and return the ``result.json`` object (DESIGN section 5)."""
    from wcnav.evaluation.runner import run_episode
    return run_episode(scenario, seed=seed, engine=engine, out=out, overrides=overrides, **options)
