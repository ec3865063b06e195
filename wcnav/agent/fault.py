"""What a misbehaving agent did, and the checks of its output at the boundary (docs/agents.md,
"What wcnav checks").

Every control step the agent's action and telemetry are checked before anything downstream reads
them: the action must be two finite numbers (its shape (2,) after ``np.asarray``); an action
beyond ``± chair.max_wheel_speed`` is clipped to it (the world would clip it too) and counted.
Telemetry fields must have the types and shapes of :class:`~wcnav.Telemetry` and finite values,
and a field the first telemetry gave must be given at every step (the log's schema is decided by
the first). A violation is an :class:`AgentFault`: the episode ends with ``stop = "agent_error"``
and a failed verdict naming the field, the step and the value. A stack run in its own process
that dies gives ``agent_crashed``, one that does not answer ``agent_timeout``
(:mod:`wcnav.execution.isolation`).
"""
from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from wcnav.agent.protocol import Telemetry

AGENT_ERROR, AGENT_CRASHED, AGENT_TIMEOUT = "agent_error", "agent_crashed", "agent_timeout"
STOPS = (AGENT_ERROR, AGENT_CRASHED, AGENT_TIMEOUT)


class AgentFault(Exception):
    """The agent misbehaved: ``stop`` (one of :data:`STOPS`), the ``field`` it got wrong (e.g.
    ``action``, ``telemetry.estimate``, ``__call__``), the control ``step`` (0-based; None before
    the first) and the offending ``value`` (a short text)."""

    def __init__(self, stop: str, field: str, value: str, step: int | None = None, detail: str = ""):
        self.stop, self.field, self.value, self.step, self.detail = stop, field, value, step, detail
        super().__init__(self.message)

    @property
    def message(self) -> str:
        where = "before the first step" if self.step is None else f"at step {self.step}"
        return f"{self.field} {where}: {self.value}" + (f" ({self.detail})" if self.detail else "")

    def at(self, step: int) -> AgentFault:
        """This fault, placed at ``step`` if it has no step yet."""
        if self.step is None:
            self.step = step
        return self

    def failure(self) -> dict[str, Any]:
        """The fault as an entry of a result's ``failures``."""
        return {"criterion": self.stop, "value": self.message, "bound": None, "field": self.field,
                "step": self.step}


def short(value: object, limit: int = 80) -> str:
    """``repr`` of a value, cut to ``limit`` characters."""
    try:
        text = repr(value)
    except Exception as e:  # noqa: BLE001 - the agent's object may not even print
        text = f"<{type(value).__name__}: repr raised {type(e).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def check_action(action: object, limit: float | None, step: int) -> tuple[np.ndarray, bool]:
    """``action`` as a float (2,) array within ``± limit``, and whether it was clipped;
    :class:`AgentFault` if it is not two finite numbers."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise AgentFault(AGENT_ERROR, "action", f"{short(action)} is not two numbers", step) from None
    if a.shape != (2,):
        raise AgentFault(AGENT_ERROR, "action", f"{short(action)} has shape {a.shape}, expected (2,) "
                         "[left, right] wheel speeds", step)
    if not (math.isfinite(a[0]) and math.isfinite(a[1])):
        raise AgentFault(AGENT_ERROR, "action", f"{short(action)} is not finite", step)
    if limit is not None and (abs(a[0]) > limit or abs(a[1]) > limit):
        return np.clip(a, -limit, limit), True
    return a, False


# field -> the shape it must have ("N" matches any length, the same N within one telemetry)
SHAPES: dict[str, tuple[Any, ...]] = {"estimate": (3,), "estimate_cov": (3, 3), "odometry": (3,),
                                      "particles": ("N", 3), "weights": ("N",), "zone": (None, 2)}


# the fields that, once given, must be given at every step (the tracks the metrics are made of)
TRACKS = frozenset({"estimate", "estimate_cov", "odometry"})


@numba.njit(cache=True)
def _finite(a) -> bool:
    """``np.isfinite(a).all()`` in one compiled pass (stops at the first NaN or inf)."""
    for v in a.flat:
        if not math.isfinite(v):
            return False
    return True


COMPILED_FINITE = True      # the usual case's finiteness by _finite (False: numpy's sum, the reference)
_NATIVE_FLOATS = (np.dtype(np.float64), np.dtype(np.float32))     # the dtypes _finite takes


def _array(name: str, value: object, shape: tuple, step: int, n: dict) -> None:
    if type(value) is np.ndarray and value.dtype.kind == "f" and value.ndim == len(shape):   # the usual case
        ok = True
        for got, want in zip(value.shape, shape):
            ok = ok and (n.setdefault("N", got) == got if want == "N" else want is None or got == want)
        # a NaN or inf makes the sum non-finite (then the exact check below decides)
        if ok and (_finite(value) if COMPILED_FINITE and value.dtype in _NATIVE_FLOATS
                   else math.isfinite(value.sum())):
            return
    field = f"telemetry.{name}"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise AgentFault(AGENT_ERROR, field, f"{short(value)} is not an array of shape {_shape_text(shape)}", step)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise AgentFault(AGENT_ERROR, field, f"{short(value)} is not an array of numbers", step) from None
    ok = a.ndim == len(shape)
    for got, want in zip(a.shape, shape):
        if want == "N":
            ok = ok and n.setdefault("N", got) == got
        elif want is not None:
            ok = ok and got == want
    if not ok:
        raise AgentFault(AGENT_ERROR, field, f"shape {a.shape}, expected {_shape_text(shape)}"
                         + (f" with N = {n['N']}" if "N" in shape and "N" in n else ""), step)
    if not np.isfinite(a).all():
        raise AgentFault(AGENT_ERROR, field, f"{short(value)} is not finite", step)


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join("M" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


@numba.njit(cache=True)
def _all_finite(estimate, cov, odometry, particles, weights, zone) -> bool:
    """:func:`_finite` of the six arrays of the shipped agents' telemetry in one compiled call."""
    return (_finite(estimate) and _finite(cov) and _finite(odometry) and _finite(particles) and _finite(weights)
            and _finite(zone))


# The usual telemetry (every array field given in float64; or no particles and weights; or no zone)
# checked at once (issue 27, round 12: ~16 -> ~4 us a step): its shapes and types in a few comparisons,
# its finiteness in one compiled call, its scalars by one sum. Anything else, and any telemetry that
# fails, goes through the field-by-field checks below, which decide (False: those checks alone, the
# reference; tests/test_fault_fast.py).
FAST_TELEMETRY = True
_F64 = np.dtype(np.float64)
_SHAPE3, _SHAPE33 = (3,), (3, 3)
# the stand-ins of absent particles, weights and zone: nothing to check
_NO_PARTICLES, _NO_WEIGHTS, _NO_ZONE = np.empty((0, 3)), np.empty(0), np.empty((0, 2))


def _usual(tel: Telemetry) -> bool:
    """Whether ``tel`` passes every check of :func:`check_telemetry`, decided from its usual form
    only: True means it passes; False means "not decided here" (the full checks then decide). It
    needs no ``first``: the usual form gives every field of TRACKS, so no earlier step's can be missing."""
    est, cov, odo, par, wts, zone = tel.estimate, tel.estimate_cov, tel.odometry, tel.particles, tel.weights, tel.zone
    if par is None and wts is None:              # a localizer without particles (a Kalman filter)
        par, wts = _NO_PARTICLES, _NO_WEIGHTS
    if zone is None:                             # no zone (the first step, or no DVZ)
        zone = _NO_ZONE
    nd = np.ndarray
    if not (type(est) is nd and type(cov) is nd and type(odo) is nd and type(par) is nd and type(wts) is nd
            and type(zone) is nd):
        return False
    f = _F64
    if not (est.dtype == f and cov.dtype == f and odo.dtype == f and par.dtype == f and wts.dtype == f
            and zone.dtype == f):
        return False
    ps, zs = par.shape, zone.shape
    if not (est.shape == _SHAPE3 and cov.shape == _SHAPE33 and odo.shape == _SHAPE3 and len(ps) == 2 and ps[1] == 3
            and wts.shape == ps[:1] and len(zs) == 2 and zs[1] == 2):
        return False
    mode, arrived, events, scalars = tel.mode, tel.arrived, tel.events, tel.scalars
    if not ((mode is None or type(mode) is str) and (arrived is None or type(arrived) is bool)
            and type(events) is tuple and type(scalars) is dict):
        return False
    for e in events:
        if type(e) is not str:
            return False
    for k, v in scalars.items():
        if type(k) is not str or type(v) is not float:
            return False
    # a NaN or inf makes the sum non-finite, and so may an overflow of finite ones (then the full checks decide)
    if not math.isfinite(sum(scalars.values())):
        return False
    return _all_finite(est, cov, odo, par, wts, zone)


def check_telemetry(tel: object, step: int, first: set[str] | None) -> Telemetry:
    """``tel`` if it is a well-formed :class:`~wcnav.Telemetry` giving every field of ``first``
    (the fields of the first step's telemetry; None on the first step); :class:`AgentFault` else."""
    if FAST_TELEMETRY and type(tel) is Telemetry and _usual(tel):
        return tel
    if not isinstance(tel, Telemetry):
        raise AgentFault(AGENT_ERROR, "telemetry()", f"returned {short(tel)}, not a wcnav.Telemetry", step)
    n: dict[str, int] = {}
    for name, shape in SHAPES.items():
        value = getattr(tel, name)
        if value is not None:
            _array(name, value, shape, step, n)
    if tel.mode is not None and not isinstance(tel.mode, str):
        raise AgentFault(AGENT_ERROR, "telemetry.mode", f"{short(tel.mode)} is not a str", step)
    if tel.arrived is not None and not isinstance(tel.arrived, (bool, np.bool_)):
        raise AgentFault(AGENT_ERROR, "telemetry.arrived", f"{short(tel.arrived)} is not a bool", step)
    if not isinstance(tel.events, (tuple, list)) or not all(isinstance(e, str) for e in tel.events):
        raise AgentFault(AGENT_ERROR, "telemetry.events", f"{short(tel.events)} is not a tuple of str", step)
    if not isinstance(tel.scalars, dict):
        raise AgentFault(AGENT_ERROR, "telemetry.scalars", f"{short(tel.scalars)} is not a dict", step)
    for k, v in tel.scalars.items():
        if type(k) is str and type(v) is float and math.isfinite(v):    # the usual case, at once
            continue
        if not isinstance(k, str) or isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise AgentFault(AGENT_ERROR, "telemetry.scalars", f"{short(k)}: {short(v)} is not name -> number", step)
        if not math.isfinite(v):
            raise AgentFault(AGENT_ERROR, f"telemetry.scalars[{k!r}]", f"{short(v)} is not finite", step)
    if first is not None:
        missing = (first & TRACKS) - tel.given()
        if missing:
            name = sorted(missing)[0]
            raise AgentFault(AGENT_ERROR, f"telemetry.{name}", "None, but the first step's telemetry gave it "
                             "(a field is given at every step or never)", step)
    return tel


def check_attachments(files: object) -> dict[str, str]:
    """``files`` if it is a dict of plain file names (no folder, not hidden) -> str."""
    if not isinstance(files, dict):
        raise AgentFault(AGENT_ERROR, "attachments()", f"returned {short(files)}, not a dict of name -> text")
    for name, text in files.items():
        if (not isinstance(name, str) or not name or "/" in name or "\\" in name or name.startswith(".")
                or "\0" in name):
            raise AgentFault(AGENT_ERROR, "attachments()", f"name {short(name)} is not a plain file name")
        if not isinstance(text, str):
            raise AgentFault(AGENT_ERROR, f"attachments()[{name!r}]", f"{short(text)} is not a str")
    return dict(files)
