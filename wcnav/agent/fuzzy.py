"""Zero-order Takagi-Sugeno go-to-goal controller (paper sec. 2, eqs. 1-2).

Inputs d = |target - position| and phi = wrap(atan2(Y_T - Y, X_T - X) - theta); outputs the wheel
rim speeds (V_L, V_R) as rule singletons, defuzzified by the activation-weighted average. The rule
base is data (``wcnav/data/fuzzy_rules.toml`` by default); evaluation is vectorized over inputs.
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from wcnav import paths
from wcnav.agent.kinematics import wrap_one


def membership(x: np.ndarray, shape: str, pts) -> np.ndarray:
    """Triangle [a, b, c] or trapezoid [a, b, c, d] membership; infinite points make shoulders."""
    x = np.asarray(x, dtype=float)
    if shape == "triangle":
        a, b, c = pts
        pts4 = (a, b, b, c)
    elif shape == "trapezoid":
        pts4 = tuple(pts)
    else:
        raise ValueError(f"unknown membership shape {shape!r}")
    a, b, c, d = pts4
    with np.errstate(invalid="ignore", divide="ignore"):
        rise = np.ones_like(x) if math.isinf(a) else np.clip((x - a) / (b - a), 0.0, 1.0)
        fall = np.ones_like(x) if math.isinf(d) else np.clip((d - x) / (d - c), 0.0, 1.0)
    rise = np.where(x >= b, 1.0, rise)
    fall = np.where(x <= c, 1.0, fall)
    return np.minimum(rise, fall)


def _mu(x: float, shape: str, pts) -> float:
    """Scalar twin of :func:`membership`."""
    a, b, c, d = (pts[0], pts[1], pts[1], pts[2]) if shape == "triangle" else pts
    if x < b:
        return 1.0 if math.isinf(a) else (max(0.0, (x - a) / (b - a)) if b > a else 0.0)
    if x > c:
        return 1.0 if math.isinf(d) else (max(0.0, (d - x) / (d - c)) if d > c else 0.0)
    return 1.0


def _points4(shape: str, pts) -> tuple[float, float, float, float]:
    """A term's four corners (a triangle [a, b, c] is the trapezoid [a, b, b, c])."""
    a, b, c, d = (pts[0], pts[1], pts[1], pts[2]) if shape == "triangle" else pts
    return float(a), float(b), float(c), float(d)


@numba.njit(cache=True)
def _mu4(x, a, b, c, d):
    """:func:`_mu` of the corners (a, b, c, d), compiled: the same arithmetic and tests."""
    if x < b:
        if math.isinf(a):
            return 1.0
        if not b > a:
            return 0.0
        v = (x - a) / (b - a)
        return v if v > 0.0 else 0.0          # max(0.0, v): the first of equals, 0.0 for NaN
    if x > c:
        if math.isinf(d):
            return 1.0
        if not d > c:
            return 0.0
        v = (d - x) / (d - c)
        return v if v > 0.0 else 0.0
    return 1.0


@numba.njit(cache=True)
def _infer_one(d, phi, d_pts, phi_pts, rule_d, rule_phi, out):
    """:meth:`FuzzyController.infer_one`'s sums, compiled, in its order (the same values)."""
    mu_d = np.empty(d_pts.shape[0])
    for i in range(d_pts.shape[0]):
        mu_d[i] = _mu4(d, d_pts[i, 0], d_pts[i, 1], d_pts[i, 2], d_pts[i, 3])
    mu_p = np.empty(phi_pts.shape[0])
    for j in range(phi_pts.shape[0]):
        mu_p[j] = _mu4(phi, phi_pts[j, 0], phi_pts[j, 1], phi_pts[j, 2], phi_pts[j, 3])
    total = vl = vr = 0.0
    for k in range(rule_d.shape[0]):
        w = mu_d[rule_d[k]] * mu_p[rule_phi[k]]
        total += w
        vl += w * out[k, 0]
        vr += w * out[k, 1]
    return (vl / total, vr / total) if total > 0 else (0.0, 0.0)


# the compiled inference of one (d, phi); False: its Python reference (tests/test_fuzzy.py)
COMPILED = True


@dataclass(frozen=True)
class RuleBase:
    d_terms: dict            # name -> (shape, points)
    phi_terms: dict
    rules: list              # (d_term, phi_term, V_L, V_R)
    source: str
    text: str

    @classmethod
    def load(cls, name_or_path: str = "default") -> RuleBase:
        """The rule base of a TOML file (``"default"``: the shipped one), parsed once per process
        for each version of the file (its path, size and modification time)."""
        path = paths.data_dir() / "fuzzy_rules.toml" if name_or_path == "default" else Path(name_or_path)
        st = path.stat()
        return cls._parse(str(path), st.st_size, st.st_mtime_ns)

    @classmethod
    @functools.lru_cache(maxsize=32)
    def _parse(cls, name: str, size: int, mtime_ns: int) -> RuleBase:
        path = Path(name)
        text = path.read_text()
        raw = tomllib.loads(text)
        def term(t: dict) -> tuple[str, tuple[float, ...]]:
            return t["shape"], tuple(float(p) for p in t["points"])
        d_terms = {k: term(v) for k, v in raw["inputs"]["d"]["terms"].items()}
        phi_terms = {k: term(v) for k, v in raw["inputs"]["phi"]["terms"].items()}
        rules = []
        for dn, row in raw["rules"].items():
            for pn, (vl, vr) in row.items():
                if dn not in d_terms or pn not in phi_terms:
                    raise ValueError(f"{path}: rules.{dn}.{pn}: unknown term")
                rules.append((dn, pn, float(vl), float(vr)))
        return cls(d_terms, phi_terms, rules, str(path), text)


class FuzzyController:
    """Vectorized Sugeno inference over the rule base."""

    def __init__(self, rules: RuleBase):
        self.rules = rules
        self._d_names = list(rules.d_terms)
        self._phi_names = list(rules.phi_terms)
        self._rd = np.array([self._d_names.index(r[0]) for r in rules.rules])
        self._rp = np.array([self._phi_names.index(r[1]) for r in rules.rules])
        self._out = np.array([[r[2], r[3]] for r in rules.rules])
        # the rules as plain tuples for infer_one (indexing numpy arrays one value at a time is slow)
        self._rules_one = tuple((int(i), int(j), float(vl), float(vr))
                                for i, j, (vl, vr) in zip(self._rd, self._rp, self._out))
        self._d_one = tuple(rules.d_terms[n] for n in self._d_names)
        self._phi_one = tuple(rules.phi_terms[n] for n in self._phi_names)
        self._d_pts = np.array([_points4(*t) for t in self._d_one], float).reshape(-1, 4)   # _infer_one's
        self._phi_pts = np.array([_points4(*t) for t in self._phi_one], float).reshape(-1, 4)
        self._rd_one, self._rp_one = self._rd.astype(np.int64), self._rp.astype(np.int64)
        self._out_one = np.ascontiguousarray(self._out, dtype=float).reshape(-1, 2)

    def infer(self, d, phi) -> np.ndarray:
        """(V_L, V_R) in m/s for arrays of d (m) and phi (rad); shape (..., 2)."""
        d, phi = np.broadcast_arrays(np.asarray(d, dtype=float), np.asarray(phi, dtype=float))
        mu_d = np.stack([membership(d, *self.rules.d_terms[n]) for n in self._d_names])
        mu_p = np.stack([membership(phi, *self.rules.phi_terms[n]) for n in self._phi_names])
        w = mu_d[self._rd] * mu_p[self._rp]                        # (rules, ...)
        total = w.sum(axis=0)
        num = np.tensordot(self._out.T, w, axes=(1, 0))            # (2, ...)
        out = np.where(total > 0, num / np.where(total > 0, total, 1.0), 0.0)
        return np.moveaxis(out, 0, -1)

    def infer_one(self, d: float, phi: float) -> tuple[float, float]:
        """The same inference for one (d, phi), in plain floats (the control loop's path); compiled
        unless ``COMPILED`` is off."""
        if COMPILED:
            vl, vr = _infer_one(float(d), float(phi), self._d_pts, self._phi_pts, self._rd_one, self._rp_one,
                                self._out_one)
            return vl, vr
        mu_d = [_mu(d, shape, pts) for shape, pts in self._d_one]
        mu_p = [_mu(phi, shape, pts) for shape, pts in self._phi_one]
        total = vl = vr = 0.0
        for i, j, out_l, out_r in self._rules_one:
            w = mu_d[i] * mu_p[j]
            total += w
            vl += w * out_l
            vr += w * out_r
        return (vl / total, vr / total) if total > 0 else (0.0, 0.0)

    def __call__(self, pose, target) -> tuple[float, float, float, float]:
        """Eqs. (1)-(2): (V_L, V_R, d, phi) from a pose (x, y, theta) and target (X_T, Y_T)."""
        dx, dy = target[0] - pose[0], target[1] - pose[1]
        d = math.hypot(dx, dy)
        phi = wrap_one(math.atan2(dy, dx) - pose[2])          # kinematics.wrap, compiled: the same value
        vl, vr = self.infer_one(d, phi)
        return vl, vr, d, phi
