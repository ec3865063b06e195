"""Protobuf wire format, written by hand for the Foxglove messages of a run log: varints,
doubles, length-delimited fields, and fixed-size records of poses and points that a numpy
structured array fills in one go. Decoding with the official Foxglove classes gives the same
messages (tests/test_logs.py checks it)."""
from __future__ import annotations

import math
import struct

import numpy as np

# Only what the Foxglove messages below need: varints, doubles, length-delimited fields.
_F64 = struct.Struct("<Bd")


_SMALL = [bytes([i]) for i in range(128)]


def varint(n: int) -> bytes:
    if n < 128:
        return _SMALL[n]
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def ld(field: int, payload: bytes) -> bytes:
    """A length-delimited field (sub-message, string, packed array)."""
    return varint(field << 3 | 2) + varint(len(payload)) + payload


def f64(field: int, value: float) -> bytes:
    return _F64.pack(field << 3 | 1, value)


def uint(field: int, value: int) -> bytes:
    return varint(field << 3) + varint(value)


def string(field: int, s: str) -> bytes:
    return ld(field, s.encode())


def timestamp(field: int, t_ns: int) -> bytes:
    """google.protobuf.Timestamp (seconds 1, nanos 2); zero fields are omitted, as protobuf does."""
    sec, nanos = divmod(int(t_ns), 1_000_000_000)
    return ld(field, (uint(1, sec) if sec else b"") + (uint(2, nanos) if nanos else b""))


def vec3(field: int, x: float, y: float, z: float = 0.0) -> bytes:
    return ld(field, f64(1, x) + f64(2, y) + f64(3, z))


def yaw_quat(field: int, yaw: float) -> bytes:
    """foxglove.Quaternion of a rotation about z (x = y = 0)."""
    return ld(field, f64(3, math.sin(0.5 * yaw)) + f64(4, math.cos(0.5 * yaw)))


def pose(field: int, x: float, y: float, z: float, yaw: float) -> bytes:
    return ld(field, vec3(1, x, y, z) + yaw_quat(2, yaw))


def color(field: int, r: float, g: float, b: float, a: float) -> bytes:
    return ld(field, f64(1, r) + f64(2, g) + f64(3, b) + f64(4, a))


# foxglove.Pose as a fixed 42-byte record: position {x, y} and orientation {z, w}, as field 3
# (``poses``) of foxglove.PosesInFrame. z and the quaternion's x, y are 0 and omitted.
POSE_REC = np.dtype([("k", "u1"), ("n", "u1"), ("kp", "u1"), ("np", "u1"), ("kx", "u1"), ("x", "<f8"),
                      ("ky", "u1"), ("y", "<f8"), ("ko", "u1"), ("no", "u1"), ("kz", "u1"), ("qz", "<f8"),
                      ("kw", "u1"), ("qw", "<f8")])
# foxglove.Point3 {x, y} as field 5 (``points``) of foxglove.LinePrimitive: 20 bytes
POINT_REC = np.dtype([("k", "u1"), ("n", "u1"), ("kx", "u1"), ("x", "<f8"), ("ky", "u1"), ("y", "<f8")])


def pose_records(n: int) -> np.ndarray:
    a = np.zeros(n, POSE_REC)
    a["k"], a["n"] = 3 << 3 | 2, 40
    a["kp"], a["np"], a["kx"], a["ky"] = 1 << 3 | 2, 18, 1 << 3 | 1, 2 << 3 | 1
    a["ko"], a["no"], a["kz"], a["kw"] = 2 << 3 | 2, 18, 3 << 3 | 1, 4 << 3 | 1
    return a


def point_records(n: int) -> np.ndarray:
    a = np.zeros(n, POINT_REC)
    a["k"], a["n"], a["kx"], a["ky"] = 5 << 3 | 2, 18, 1 << 3 | 1, 2 << 3 | 1
    return a


def line(kind: int, points: np.ndarray, rec: np.ndarray, color: bytes, thickness: float, z: float) -> bytes:
    """foxglove.LinePrimitive (type 1, pose 2, thickness 3 in m, points 5, color 6) as field 11 of an entity."""
    rec["x"], rec["y"] = points[:, 0], points[:, 1]
    body = (uint(1, kind) if kind else b"") + pose(2, 0.0, 0.0, z, 0.0) + f64(3, thickness) \
        + rec.tobytes() + color
    return ld(11, body)
