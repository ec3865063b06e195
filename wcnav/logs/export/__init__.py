"""``wcnav export LOG --format FORMAT --out DIR``: a run log for other tools.

Formats: ``ros2`` (:mod:`wcnav.logs.export.ros2`: a rosbag2 folder, MCAP storage, ROS 2 message
types, for ``ros2 bag``, RViz, Foxglove and the ROS tools; docs/ros2.md) and ``tum`` (trajectory
files for evo; being added in its own module).
"""
from __future__ import annotations

from pathlib import Path

from wcnav.config import ConfigError

FORMATS = ("tum", "ros2")


def export(log_path, fmt: str, out):
    """Write the log in ``fmt`` under ``out``; return (files written, the log)."""
    from wcnav.logs import reader
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt}: expected one of {', '.join(FORMATS)}")
    if fmt != "ros2":
        raise ConfigError(f"--format {fmt}: not available in this version of wcnav")
    from wcnav.logs.export import ros2
    log = reader.read(log_path, topics=ros2.TOPICS)
    log.run                                     # ConfigError if not a wcnav run log
    return ros2.write(log, Path(out)), log


def main(args) -> int:
    files, log = export(args.log, args.format, args.out)
    note = "" if log.complete else f" (incomplete log: {log.problem}; the recovered prefix)"
    print(f"wrote {', '.join(str(f) for f in files)}{note}")
    return 0
