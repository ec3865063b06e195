"""Imported by the suite's forkserver before it forks workers: the world, the agent, dm_control
and MuJoCo are imported and the serial compiled kernels loaded once, so workers start warm."""
import numpy as np

from wcnav import geometry
from wcnav.evaluation import runner  # noqa: F401  (world, agent, logs)
from wcnav.world import physics  # noqa: F401  (dm_control, mujoco)

_world = geometry.Map.from_obstacles([])
_world.cast(np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.zeros(1), 1.0)
_world.clearance(geometry.footprint_polygon((0.0, 1.0, -0.5, 0.5)), (0.0, 0.0, 0.0))
