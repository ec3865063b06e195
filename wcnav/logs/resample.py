"""Readings of a sensor at its own rate, resampled onto the control ticks (docs/ros2.md).

The rule, per sensor stream and control tick ``t``: the reading used is the latest one stamped at
or before ``t``, if it is not older than ``max_age`` (``t - stamp <= max_age``); otherwise the tick
has no reading — *late* if the stream had a reading before, *missing* if it had none yet. Before
that, a stream is cleaned: a reading whose stamp equals an earlier one's is a *duplicate* and
dropped (the first kept); a reading recorded after one with a later stamp is *out of order* and
kept, put in its place by stamp (the whole recording is known, so nothing is lost to ordering).

The counts of a stream (:class:`Counts`) say what happened to its readings and ticks: ``used``
readings were the latest at some tick; ``unused`` ones never were (superseded by a newer one
before the next tick — a sensor faster than the control rate — or outside the replayed span);
``fresh`` ticks had a reading, ``reused`` of them the same one as the tick before (a sensor slower
than the control rate), ``late`` and ``missing`` ticks had none.

The control ticks span one *stretch* of the encoder stamps (:func:`stretch`): a gap between
successive readings longer than ``max_gap`` is a jump of the clock (a stamp of a day later, of
2e9 s), not a recording to walk tick by tick — the longest stretch without one is replayed and
each jump is reported, so the work is bounded by the number of readings whatever the stamps.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Counts:
    messages: int = 0        # readings in the recording
    invalid: int = 0         # not usable (non-finite, a wheel missing from the message): dropped
    duplicated: int = 0      # same stamp as an earlier reading: dropped
    out_of_order: int = 0    # recorded after a later-stamped reading: kept, reordered
    used: int = 0            # the latest reading at one or more ticks
    unused: int = 0          # never the latest reading at a tick
    fresh: int = 0           # ticks with a reading
    reused: int = 0          # fresh ticks whose reading was also the previous tick's
    late: int = 0            # ticks whose latest reading was older than max_age
    missing: int = 0         # ticks before the stream's first reading

    def as_dict(self) -> dict:
        return asdict(self)


def _after(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """b - a (ns) for int64 stamps b >= a, as uint64: exact for any two int64 stamps, where an
    int64 difference wraps (2**62 - (-2**62) reads negative). The sign bit flipped keeps the order."""
    flip = np.uint64(1 << 63)
    return (np.asarray(b, np.int64).view(np.uint64) ^ flip) - (np.asarray(a, np.int64).view(np.uint64) ^ flip)


def clean(stamps) -> tuple[np.ndarray, Counts]:
    """The indexes of the readings kept, in stamp order, and the duplicate / out-of-order counts."""
    stamps = np.asarray(stamps, np.int64)
    c = Counts(messages=len(stamps))
    seen: set[int] = set()
    keep = []
    latest = None
    for i, s in enumerate(stamps.tolist()):
        if s in seen:
            c.duplicated += 1
            continue
        seen.add(s)
        if latest is not None and s < latest:
            c.out_of_order += 1
        latest = s if latest is None else max(latest, s)
        keep.append(i)
    keep = np.asarray(keep, np.int64)
    return keep[np.argsort(stamps[keep], kind="stable")], c


def resample(stamps, ticks, max_age_ns: int, counts: Counts | None = None) -> tuple[np.ndarray, Counts]:
    """For each tick (int ns), the index into ``stamps`` (int ns, recording order) of the reading
    used, or -1 for none; and the stream's :class:`Counts` (``counts`` carries those found
    before, e.g. ``invalid``)."""
    stamps = np.asarray(stamps, np.int64)
    ticks = np.asarray(ticks, np.int64)
    order, c = clean(stamps)
    if counts is not None:
        c.messages, c.invalid = counts.messages, counts.invalid
    s = stamps[order]
    if not len(s):                                            # a topic with no usable reading
        c.missing = len(ticks)
        return np.full(len(ticks), -1, np.int64), c
    j = np.searchsorted(s, ticks, side="right") - 1           # latest at or before each tick
    have = j >= 0
    age = np.where(have, _after(s[np.maximum(j, 0)], ticks), np.uint64(0))
    fresh = have & (age <= np.uint64(max_age_ns))
    c.missing = int((~have).sum())
    c.late = int((have & ~fresh).sum())
    c.fresh = int(fresh.sum())
    jf = np.where(fresh, j, -1)
    c.reused = int(np.sum(fresh[1:] & (jf[1:] == jf[:-1])))
    c.used = int(len(np.unique(jf[fresh])))
    c.unused = len(order) - c.used
    return np.where(fresh, order[np.maximum(j, 0)], -1), c


@dataclass
class Stretch:
    """The replayed span of a stream's stamps (ns) and the jumps left out."""
    first: int
    last: int
    jumps: list[tuple[int, int]]     # (stamp before, stamp after) of every gap longer than max_gap
    left_out: int                    # readings outside the stretch

    def as_dict(self) -> dict:
        return {"first_ns": self.first, "last_ns": self.last, "left_out": self.left_out,
                "jumps_s": [[a / 1e9, b / 1e9] for a, b in self.jumps[:JUMPS_LISTED]],
                "jumps": len(self.jumps)}


JUMPS_LISTED = 10


def stretch(stamps, max_gap_ns: int) -> Stretch:
    """The longest run (most readings) of the sorted distinct ``stamps`` with no gap longer than
    ``max_gap_ns`` between successive ones; the earliest such run on a tie."""
    s = np.unique(np.asarray(stamps, np.int64))
    if not len(s):
        raise ValueError("no stamps")
    gaps = np.flatnonzero(_after(s[:-1], s[1:]) > np.uint64(max_gap_ns))
    starts = np.concatenate([[0], gaps + 1])
    ends = np.concatenate([gaps, [len(s) - 1]])
    k = int(np.argmax(ends - starts))
    inside = int(ends[k] - starts[k] + 1)
    return Stretch(int(s[starts[k]]), int(s[ends[k]]), [(int(s[g]), int(s[g + 1])) for g in gaps],
                   len(s) - inside)
