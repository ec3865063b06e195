"""``log_particles``: how many of the agent's particles a run log keeps (one definition)."""
from __future__ import annotations

import numpy as np

from wcnav.config import ConfigError


def check_log_particles(spec, name: str = "log_particles") -> str:
    """``every`` (also ``all``), ``none`` or a positive count, normalized; ConfigError (naming the
    option ``name``) otherwise."""
    s = str(spec).strip().lower()
    if s == "all":
        return "every"
    if s in ("every", "none") or (s.isdigit() and int(s) >= 1):
        return s
    raise ConfigError(f"{name}: expected every, none or a positive count (got {spec!r})")


def subsample(spec: str, n: int):
    """(indices to log or None for nothing, a description). Indices evenly spaced by index."""
    spec = check_log_particles(spec)
    if spec == "none" or n == 0:
        return None, "none"
    if spec == "every" or int(spec) >= n:
        return slice(None), f"all {n}"
    k = int(spec)
    return np.unique(np.linspace(0, n - 1, k).round().astype(np.int64)), f"{k} of {n}, evenly spaced by index"
