"""TUM trajectory files (Sturm et al., "A Benchmark for the Evaluation of RGB-D SLAM Systems",
IROS 2012): one pose a line, ``t x y z qx qy qz qw``, space-separated.

From a run log, one file per track: ``truth.tum`` (the world's ground truth), ``odometry.tum``
(the agent's dead reckoning), ``estimate.tum`` (the agent's estimate), each with one line per
control step at the step's simulation time (a track the agent does not give is not written).
Planar poses: z = 0 and the unit quaternion of the
yaw, (0, 0, sin(theta/2), cos(theta/2)). Every number is written at full precision (Python's
shortest round-trip repr), so a tool reading the file sees exactly wcnav's float64 values.
"""
from __future__ import annotations

import math
from pathlib import Path

from wcnav import logs as L
from wcnav.config import ConfigError

TOPICS = [L.AGENT_STATE, L.GROUND_TRUTH, L.OBSERVATION]
FILES = {"truth": "truth.tum", "odom": "odometry.tum", "estimate": "estimate.tum"}


def line(t: float, pose) -> str:
    x, y, th = (float(v) for v in pose)
    return " ".join(repr(v) for v in (float(t), x, y, 0.0, 0.0, 0.0, math.sin(th / 2), math.cos(th / 2)))


def write_track(path: Path, t, poses) -> None:
    path.write_text("# t x y z qx qy qz qw\n" + "".join(line(ti, p) + "\n" for ti, p in zip(t, poses)))


def write(log, out: Path) -> list[Path]:
    """Write the tracks of ``log`` (a :class:`wcnav.logs.reader.RunLog`) under ``out``: the
    steps where the pose is known (an agent that gives no odometry or estimate gets no file)."""
    tr = log.trace()
    if not tr.t:
        raise ConfigError(f"{log.path}: no control steps in the log: nothing to export")
    files = []
    for key, name in FILES.items():
        rows = [(t, p) for t, p in zip(tr.t, getattr(tr, key)) if all(math.isfinite(v) for v in p)]
        if rows:
            write_track(out / name, *zip(*rows))
            files.append(out / name)
    return files
