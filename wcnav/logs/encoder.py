"""A control step's log messages from its record, wherever the writer runs.

:class:`~wcnav.logs.writer.RunLogWriter` takes in the run's process only a *record* of each step
(:meth:`~wcnav.logs.writer.RunLogWriter.step`: the values, copied where the agent or the world may
change them later: small arrays as lists, the particle cloud (float32) and the zone as bytes) and
hands it to the writer; :meth:`StepEncoder.encode` turns it into the step's messages — the Foxglove
ones in protobuf wire format (:mod:`wcnav.logs.wire`), the JSON topics by
:func:`wcnav.logs.sink.dumps` — in the child process of :mod:`wcnav.logs.sink` (the default) or
in-process (``background=False``): the same bytes, in the same order, either way. The encoder holds
only what is fixed for the run (channel ids, the wire-format prefixes): it is pickled once into the
child, which imports no more than this module.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from wcnav.logs.sink import dumps
from wcnav.logs.wire import ld, line, point_records, pose, pose_records, timestamp, vec3, yaw_quat


@dataclass
class StepEncoder:
    """The fixed parts of the per-step messages (channel ids: None where the run has no such topic)."""

    ch_obs: int
    ch_agent: int
    ch_gt: int
    ch_truth: int
    ch_tf: int
    ch_sonar: list[int]
    ch_log: int
    ch_odom: int | None = None
    ch_est: int | None = None
    ch_particles: int | None = None
    ch_zone: int | None = None
    ch_people: int | None = None
    ch_phys: int | None = None
    world: bytes = b""                              # frame_id of Pose(s)InFrame
    tf_heads: list[bytes] = field(default_factory=list)   # world -> chair, odom, estimate
    tf_static: list[bytes] = field(default_factory=list)  # chair -> sonar/<name>
    scan_static: list[bytes] = field(default_factory=list)
    scan_len: bytes = b""
    int_len: bytes = b""
    rays: int = 1
    max_range: float = 0.0
    ones: bytes = b""                               # the intensities of a scan with an echo, and without
    zeros: bytes = b""
    zone_head: bytes = b""
    zone_color: bytes = b""
    _precs: np.ndarray | None = None
    _zone_recs: np.ndarray | None = None

    def encode(self, w, rec: tuple) -> None:
        """Add the messages of one step's record (:meth:`RunLogWriter.step`'s tuple) to ``w``
        (anything with mcap's ``add_message``), in the log's order."""
        (t_ns, seq, obs, state, truth, est, odo, p32, ranges, zone, people, logs, phys) = rec
        add = w.add_message
        add(self.ch_obs, t_ns, dumps(obs), t_ns, seq)
        add(self.ch_agent, t_ns, dumps(state), t_ns, seq)
        add(self.ch_gt, t_ns, dumps(truth), t_ns, seq)

        # poses and transforms
        stamp = timestamp(1, t_ns)
        x, y, th = float(truth["x"]), float(truth["y"]), float(truth["theta"])
        add(self.ch_truth, t_ns, stamp + self.world + pose(3, x, y, 0.0, th), t_ns, seq)
        tf = [ld(1, stamp + self.tf_heads[0] + vec3(4, x, y) + yaw_quat(5, th))]
        if odo is not None and self.ch_odom is not None:
            add(self.ch_odom, t_ns, stamp + self.world + pose(3, odo[0], odo[1], 0.0, odo[2]), t_ns, seq)
            tf.append(ld(1, stamp + self.tf_heads[1] + vec3(4, odo[0], odo[1]) + yaw_quat(5, odo[2])))
        if est is not None and self.ch_est is not None:
            add(self.ch_est, t_ns, stamp + self.world + pose(3, est[0], est[1], 0.0, est[2]), t_ns, seq)
            tf.append(ld(1, stamp + self.tf_heads[2] + vec3(4, est[0], est[1]) + yaw_quat(5, est[2])))
        tf += [ld(1, stamp + s) for s in self.tf_static]
        add(self.ch_tf, t_ns, b"".join(tf), t_ns, seq)

        # particles, one structured array (float32: ~1 um at 10 m, half the bytes after compression)
        if self.ch_particles is not None and p32 is not None:
            p32 = np.frombuffer(p32, np.float32).reshape(-1, 3)        # (x, y, theta) rows
            recs = self._precs
            if recs is None or len(recs) != len(p32):
                recs = self._precs = pose_records(len(p32))
            half = np.float32(0.5) * p32[:, 2]
            recs["x"], recs["y"], recs["qz"], recs["qw"] = p32[:, 0], p32[:, 1], np.sin(half), np.cos(half)
            add(self.ch_particles, t_ns, stamp + self.world + recs.tobytes(), t_ns, seq)

        # sonar: the reading across the cone
        for ch, static, r in zip(self.ch_sonar, self.scan_static, ranges):
            body = stamp + static + self.scan_len + struct.pack(f"<{self.rays}d", *([r] * self.rays)) \
                + self.int_len + (self.ones if r < self.max_range else self.zeros)
            add(ch, t_ns, body, t_ns, seq)

        # the zone: the agent's polygon in the chair frame (the paper's: d = min(rho, d_h), eq. 9)
        if self.ch_zone is not None and zone is not None:
            zone = np.frombuffer(zone).reshape(-1, 2)                    # float64 (x, y) rows
            if self._zone_recs is None or len(self._zone_recs) != len(zone):
                self._zone_recs = point_records(len(zone))
            ent = stamp + self.zone_head + line(0, zone, self._zone_recs, self.zone_color, 0.03, 0.04)
            add(self.ch_zone, t_ns, ld(2, ent), t_ns, seq)

        if self.ch_people is not None and people is not None:     # encoded by the run's process
            add(self.ch_people, t_ns, people, t_ns, seq)
        for msg in logs:                                          # foxglove.Log, encoded likewise
            add(self.ch_log, t_ns, msg, t_ns)
        if self.ch_phys is not None and phys is not None:
            add(self.ch_phys, t_ns, dumps(phys), t_ns, seq)
