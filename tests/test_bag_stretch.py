"""A ROS 2 bag's stamps may jump (a clock reset, one message stamped a day or 2e9 s later): the
replay's ticks span the longest stretch of encoder stamps without a jump, the jump is reported,
and the work is bounded by the number of readings whatever the stamps (issue 33, 28 item 4).

Written first and seen to fail: before, a /ticks message stamped a day later made ``wcnav
replay BAG`` walk 864 000 ticks through the particle filter (no end in minutes), and one stamped
2e9 s allocated the ticks array of 149 GiB (MemoryError, exit 3)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import tomli_w
from hypothesis import example, given, settings
from hypothesis import strategies as hs
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from wcnav import cli
from wcnav.logs.resample import stretch

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
NS = 1_000_000_000
DT = NS // 10
DAY = 86_400 * NS


@given(hs.lists(hs.integers(-2**62, 2**62), min_size=1, max_size=60), hs.integers(1, 10**12))
@settings(max_examples=300, deadline=None)
@example(stamps=[2**62, -2**62], gap=1)
def test_the_stretch_is_the_longest_run_without_a_gap_over_the_bound(stamps, gap):
    """Against a plain walk over the sorted distinct stamps. The example is what hypothesis found
    once (23 Dec 2026): the gaps taken as an int64 difference, which wraps for stamps 2**63 apart
    and read as no jump."""
    st = stretch(stamps, gap)
    s = sorted(set(stamps))
    runs, cur = [], [s[0]]
    for a, b in zip(s, s[1:]):
        if b - a > gap:
            runs.append(cur)
            cur = []
        cur.append(b)
    runs.append(cur)
    best = max(runs, key=len)                    # the first of the longest
    assert (st.first, st.last) == (best[0], best[-1])
    assert len(st.jumps) == len(runs) - 1 and st.left_out == len(s) - len(best)
    assert all(b - a > gap for a, b in st.jumps)


def _bag(path, jump_ns: int):
    """31 encoder and sonar readings at 10 Hz from 5 s (receive stamps), and one more encoder
    reading ``jump_ns`` after the last."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_enc = w.add_connection("/ticks", "std_msgs/msg/Int64MultiArray", typestore=TS)
        c_s = w.add_connection("/us", "sensor_msgs/msg/Range", typestore=TS)
        layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)

        def enc(t, n):
            w.write(c_enc, t, TS.serialize_cdr(T["std_msgs/msg/Int64MultiArray"](
                layout=layout, data=np.array([n, n], np.int64)), c_enc.msgtype))
        for k in range(31):
            t = 5 * NS + k * DT
            enc(t, 10 * k)
            stamp = T["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
            rng = T["sensor_msgs/msg/Range"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="us"),
                radiation_type=0, field_of_view=0.5, min_range=0.1, max_range=4.0, range=3.0, variance=0.0)
            w.write(c_s, t, TS.serialize_cdr(rng, c_s.msgtype))
        enc(5 * NS + 30 * DT + jump_ns, 400)
    m = path.parent / "map.toml"
    m.write_text(tomli_w.dumps({
        "stamps": "receive", "encoders": {"topic": "/ticks", "kind": "ticks", "left": 0, "right": 1},
        "sonar": [{"name": "front", "topic": "/us", "x": 0.7, "y": 0.0, "bearing": 0.0}]}))
    return m


@pytest.mark.parametrize("jump_ns", [DAY, 2_000_000_000 * NS])
def test_a_jump_of_the_stamps_is_reported_not_walked(tmp_path, capsys, jump_ns):
    m = _bag(tmp_path / "rec", jump_ns)
    out = tmp_path / "replay"
    assert cli.main(["replay", str(tmp_path / "rec"), "--topics", str(m), "--scenario", "paper-fig3",
                     "--set", "agent.localization.particles=50", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "31 ticks" in printed and "jump 1 time(s)" in printed and "1 reading(s) left out" in printed, printed
    res = json.loads((out / "result.json").read_text())
    assert res["steps"] == 31 and res["span_ns"] == [5 * NS, 5 * NS + 30 * DT]
    st = res["encoder_stamps"]
    assert st["jumps"] == 1 and st["left_out"] == 1
    assert st["jumps_s"][0][1] - st["jumps_s"][0][0] == pytest.approx(jump_ns / NS, rel=1e-9)
    assert math.isclose(st["jumps_s"][0][0], 8.0)
