"""``wcnav odometry`` on terrain (``[terrain] classes``; docs/odometry.md, "Per terrain"): per
terrain class, UMBmark's corrections there, the drift of the flat floor's corrected odometry on the
standard manoeuvres (heading drift per metre and distance error on the straight line, heading
error per full turn) and whether the motion model fitted on the flat floor is still consistent
(NEES, :mod:`wcnav.calibration.error_model`).

Each class lays a region under the manoeuvres' open floor (start at the origin heading +x; the
squares reach +-side in y): ``cross_slope`` falls to the right of +x by ``cross_slope_grade``,
``ramp`` rises along +x at ``ramp_grade`` from x = 0.5 m to a landing 1 m long and comes down again
(the squares drive up it, across its landing and down), the surface classes cover the floor.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from wcnav.agent import odometry as odo
from wcnav.calibration import error_model, umbmark
from wcnav.calibration.odometry import analysis, experiments, report
from wcnav.calibration.odometry.config import OdometryConfig
from wcnav.config import load_scenario

SURFACE_CLASSES = ("vinyl", "tile", "low_pile", "high_pile", "wet_tile")
CLASSES = ("flat", "cross_slope", "ramp", *SURFACE_CLASSES)


def regions(name: str, cfg: OdometryConfig) -> list[dict]:
    """The ``floor.regions`` of a terrain class under the manoeuvres (module docstring)."""
    t, mc = cfg.terrain, cfg.montecarlo
    side = max(cfg.umbmark.side, mc.square_side) + 1.5            # half width: the squares and the chair
    x0, x1 = -2.0, max(cfg.umbmark.side, mc.square_side, mc.straight_length) + 1.5
    if name == "flat":
        return []
    if name == "cross_slope":
        return [{"kind": "cross_slope", "center": [(x0 + x1) / 2, 0.0], "length": x1 - x0, "width": 2 * side,
                 "grade": t.cross_slope_grade, "transition": 0.5}]
    if name == "ramp":
        run = t.ramp_rise / t.ramp_grade
        return [{"kind": "ramp", "start": [0.5, 0.0], "length": run, "rise": t.ramp_rise, "landing": t.ramp_landing,
                 "width": 2 * side}]
    return [{"kind": "surface", "center": [(x0 + x1) / 2, 0.0], "size": [x1 - x0, 2 * side], "surface": name}]


def on_terrain(cfg: OdometryConfig, name: str) -> OdometryConfig:
    return cfg.model_copy(update={"set": {**cfg.set, "floor.regions": regions(name, cfg)}})


def drift(runs, model: odo.Systematic) -> dict:
    """From the straight runs: heading drift (true - odometry, rad per metre driven, negative = the
    chair turned right of what its odometry says), lateral drift (m/m, in the start frame) and
    distance error ((odometry - true horizontal path) / true); from the spins: heading error per
    full turn (rad)."""
    out: dict = {}
    straight = [r for r in runs if r.name == "straight"]
    if straight:
        head, lat, dist = [], [], []
        for r in straight:
            inc, odom, truth, _ = experiments.odometry_of(r, model)
            true_len = float(np.hypot(*np.diff(truth[:, :2], axis=0).T).sum())
            odo_len = float(0.5 * inc.sum())
            dth = math.remainder(truth[-1, 2] - odom[-1, 2], 2 * math.pi)
            head.append(dth / true_len)
            lat.append((truth[-1, 1] - odom[-1, 1]) / true_len)
            dist.append((odo_len - true_len) / true_len)
        out.update(heading_per_m=_ms(head), lateral_per_m=_ms(lat), distance=_ms(dist))
    spins = [r for r in runs if r.name == "spin"]
    if spins:
        errs = []
        for r in spins:
            _, odom, truth, _ = experiments.odometry_of(r, model)
            turned = abs(float(np.unwrap(truth[:, 2])[-1] - truth[0, 2]))
            errs.append(math.remainder(truth[-1, 2] - odom[-1, 2], 2 * math.pi) / (turned / (2 * math.pi)))
        out["heading_per_turn"] = _ms(errs)
    return out


def _ms(v) -> list[float]:
    v = np.asarray(v, float)
    return [float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0]


def run_terrain(cfg: OdometryConfig, out: Path, progress=print) -> dict:
    """Every class of ``cfg.terrain.classes`` (the flat floor first: the reference). Writes
    ``terrain.md`` and ``terrain.json`` under ``out`` and returns the json's dict."""
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    names = ["flat", *[c for c in cfg.terrain.classes if c != "flat"]]
    executor = experiments.pool(cfg.workers)
    u = cfg.umbmark
    drive = {"speed": u.speed, "yaw_rate": u.yaw_rate}
    per: dict = {}
    try:
        for name in names:
            c = on_terrain(cfg, name)
            progress(f"{name}: UMBmark ...")
            sc = experiments.open_floor(c, disturbed=u.disturbances)
            um = umbmark.calibrate(sc, u.side, u.runs, list(range(u.runs)), engine=c.engine, iterations=u.iterations,
                                   drive=drive, pool=executor)
            per[name] = {"umbmark": um, "regions": regions(name, cfg)}
        scales = per["flat"]["umbmark"][-1].scales            # the flat floor's corrections drive everywhere
        for name in names:
            progress(f"{name}: Monte Carlo ...")
            per[name]["runs"] = experiments.monte_carlo(on_terrain(cfg, name), scales, cfg.engine, executor)
    finally:
        if executor is not None:
            executor.shutdown()
    model = odo.Systematic(*scales)
    cand = analysis.Candidate("constant", model, "wheel")
    raw = analysis.Candidate("constant", odo.Systematic(1.0, 1.0, 1.0), "wheel")   # no corrections: the default agent
    naive = np.array([*_naive(cfg)])
    flat = per["flat"]["runs"]
    ev_flat = analysis.evaluate(flat, cand)
    fit_idx, test_idx = analysis.split(flat)
    _, free, x0 = analysis.NOISE["wheel"]
    params = error_model.fit(ev_flat.errors[fit_idx], ev_flat.B[fit_idx], x0, free=free)
    conf = cfg.montecarlo.confidence
    rows = {}
    for name in names:
        runs = per[name]["runs"]
        ev = ev_flat if name == "flat" else analysis.evaluate(runs, cand)
        idx = test_idx if name == "flat" else np.arange(len(runs))
        P = error_model.covariances(params, ev.B)
        Pn = error_model.covariances(naive, ev.B)
        by_class = {}
        for k in analysis.classes(runs):
            ki = [i for i in idx if runs[i].name == k]
            by_class[k] = error_model.consistency(ev.errors[ki], P[ki], conf)
        own_fit, own_test = analysis.split(runs)
        own = error_model.fit(ev.errors[own_fit], ev.B[own_fit], x0, free=free)
        ev_raw = analysis.evaluate(runs, raw)
        own_raw = error_model.fit(ev_raw.errors[own_fit], ev_raw.B[own_fit], x0, free=free)
        um = per[name]["umbmark"]
        E_d, E_b = umbmark.compose(um)
        rows[name] = {"regions": per[name]["regions"], "E_d": E_d, "E_b": E_b,
                      "umbmark_scales": list(um[-1].scales), "e_max_before": um[0].e_max, "e_max_after": um[-1].e_max,
                      "drift": drift(runs, model),
                      "fitted": error_model.consistency(ev.errors[idx], P[idx], conf),
                      "own_noise": [float(v) for v in own[:3]],
                      "own_noise_uncorrected": [float(v) for v in own_raw[:3]],
                      "own_uncorrected": error_model.consistency(
                          ev_raw.errors[own_test], error_model.covariances(own_raw, ev_raw.B)[own_test], conf),
                      "own": error_model.consistency(ev.errors[own_test], error_model.covariances(own, ev.B)[own_test],
                                                     conf),
                      "naive": error_model.consistency(ev.errors[idx], Pn[idx], conf),
                      "per_class": by_class,
                      "terminations": sorted({str(r.termination) for r in runs})}
    res = {"config": cfg.name, "scenario": cfg.scenario, "engine": cfg.engine, "flat_scales": list(scales),
           "motion_noise_fitted_on_flat": [float(v) for v in params[:3]], "naive_params": [float(v) for v in naive[:3]],
           "wall_time_s": time.perf_counter() - t0,
           "terrain": {k: _jsonable(v) for k, v in rows.items()}}
    (out / "terrain.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / "terrain.md").write_text("\n".join(markdown(cfg, res)) + "\n")
    return res


def _naive(cfg: OdometryConfig):
    loc = load_scenario(cfg.scenario, cfg.set).agent.localization
    return [loc.motion_noise[0], loc.motion_noise[1], loc.motion_floor_std ** 2, 0.0, 0.0, 0.0]


def _jsonable(row: dict) -> dict:
    def cons(c: error_model.Consistency) -> dict:
        return {"anees": float(c.anees), "lo": float(c.lo), "hi": float(c.hi), "n": int(c.n), "verdict": c.verdict}
    out = dict(row)
    out["fitted"], out["naive"], out["own"] = cons(row["fitted"]), cons(row["naive"]), cons(row["own"])
    out["own_uncorrected"] = cons(row["own_uncorrected"])
    out["per_class"] = {k: cons(v) for k, v in row["per_class"].items()}
    out["E_d"], out["E_b"] = float(row["E_d"]), float(row["E_b"])
    out["e_max_before"], out["e_max_after"] = float(row["e_max_before"]), float(row["e_max_after"])
    out["umbmark_scales"] = [float(v) for v in row["umbmark_scales"]]
    return out


def markdown(cfg: OdometryConfig, res: dict) -> list[str]:
    """``terrain.md``: the per-terrain table and the manoeuvre classes' NEES."""
    rows, cls_rows, own_rows = [], [], []
    for name, r in res["terrain"].items():
        d = r["drift"]
        f = r["fitted"]
        pm = lambda v, s=1.0, unit="": f"{v[0] * s:+.3g} ± {v[1] * s:.2g}{unit}"  # noqa: E731
        rows.append([name, f"{r['E_d']:.5f}", f"{r['E_b']:.4f}",
                     pm(d["heading_per_m"], 1e3) if "heading_per_m" in d else "–",
                     pm(d["lateral_per_m"], 1e2, " %") if "lateral_per_m" in d else "–",
                     pm(d["distance"], 1e2, " %") if "distance" in d else "–",
                     pm(d["heading_per_turn"], 1e3) if "heading_per_turn" in d else "–",
                     f"{f['anees']:.2f} [{f['lo']:.2f}, {f['hi']:.2f}] {f['verdict']}",
                     f"{f['anees'] / f['hi']:.1f}", r["naive"]["verdict"]])
        cls_rows.append([name] + [f"{c['anees']:.2f} {c['verdict']}" for c in r["per_class"].values()])
        for key, odometry in (("own", "after the flat UMBmark"), ("own_uncorrected", "uncorrected")):
            o, p = r[key], r[key.replace("own", "own_noise")]
            own_rows.append([name, odometry, *(f"{v:.3g}" for v in p), f"{math.sqrt(p[2]) * 1e3:.3g}",
                             f"{o['anees']:.2f} [{o['lo']:.2f}, {o['hi']:.2f}] {o['verdict']}"])
    classes = list(next(iter(res["terrain"].values()))["per_class"])
    t = cfg.terrain
    noise = ", ".join(f"{v:.3g}" for v in res["motion_noise_fitted_on_flat"])
    return [f"# Odometry per terrain ({cfg.name}, {cfg.scenario}, {cfg.engine})", "",
            f"UMBmark ({cfg.umbmark.side} m square, {cfg.umbmark.runs} run(s) per direction) on each terrain gives "
            f"its own corrections (E_d, E_b); the manoeuvres are driven everywhere on the **flat floor's** corrections "
            f"{', '.join(f'{v:.5f}' for v in res['flat_scales'])}, and the per-wheel motion model is fitted on "
            f"the flat floor's even seeds (a, b, floor² = {noise}), "
            "then tested on each terrain (flat: its odd seeds; the others: every run). Cross-slope grade "
            f"{t.cross_slope_grade}, ramp grade {t.ramp_grade:.4f} (rise {t.ramp_rise} m, landing {t.ramp_landing} m).",
            "", "Heading drift: true − odometry heading at the end of the straight line per metre driven "
            "(mrad/m; negative: the chair turned right of its odometry); lateral: true − odometry y per metre; "
            "distance: (odometry − true horizontal path) / true; per turn: heading error of a full turn on the spot "
            "(mrad). NEES ratio = ANEES / its upper bound (> 1: the model is too confident there).", "",
            *report.table(["terrain", "E_d", "E_b", "heading drift (mrad/m)", "lateral drift", "distance error",
                           "heading per turn (mrad)", "NEES, flat-fitted model", "NEES / bound",
                           "scenario's own model"], rows), "",
            "Per manoeuvre class (ANEES, flat-fitted model):", "",
            *report.table(["terrain", *classes], cls_rows), "",
            "Each terrain's own per-wheel model (fitted on its even seeds, tested on its odd seeds; what the particle "
            "filter should trust there, agent.localization.motion_noise_from):", "",
            *report.table(["terrain", "odometry", "a (m)", "b", "floor² (m²)", "floor (mm)", "NEES, own model"],
                          own_rows), "",
            f"Wall time {res['wall_time_s']:.0f} s."]
