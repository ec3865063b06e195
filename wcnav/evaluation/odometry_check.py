"""``wcnav odometry``: validate the odometry error models against physics (docs/odometry.md).

1. **UMBmark** (:mod:`wcnav.evaluation.umbmark`) in the physics world on an open floor: E_d and
   E_b by Borenstein's formulas, iterated with the corrections applied, against the chair's true
   radius ratio and the effective track measured from ground truth over the same turns.
2. **Monte Carlo**: seeded physics runs of standard manoeuvres (straight line, arc, turn on the
   spot, the UMBmark square both ways, the scenario's own path driven by the navigator) with the
   seeded non-systematic error sources of ``physics.disturbances``, on the corrected odometry.
   The per-wheel and Thrun models are fitted by maximum likelihood on half the seeds and tested
   by NEES on the other half (:mod:`wcnav.evaluation.error_model`), together with a
   deliberately too-confident model and the naive (default) one; the same in the kinematic world.
3. **Localization**: the scenario itself (paper-fig5) in physics with the naive and the fitted
   motion model, side by side.

Writes ``odometry.md``, ``motion_model.toml`` (a table to paste into a scenario, or ``--set``
flags), ``ellipses.png``, ``error_vs_distance.png`` and ``results.json`` under ``--out``.

The config file (``suites/odometry/default.toml`` by default) is a TOML table checked by
:class:`OdometryConfig`. ``--set KEY=VALUE`` overrides it: keys starting with ``umbmark.``,
``montecarlo.``, ``localization.`` or a top-level field change the check; any other key is a
scenario override applied to every run (``--set chair.errors.track_scale=1.05``).
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError

from wcnav import config, paths
from wcnav.agent import odometry as odo
from wcnav.config import ConfigError, PosFloat, Strict
from wcnav.evaluation import error_model, manoeuvres, umbmark

MANOEUVRES = ("straight", "arc", "spin", "square_cw", "square_ccw", "scenario")
CHECK_KEYS = ("name", "description", "scenario", "engine", "workers", "umbmark", "montecarlo", "localization", "set")


class UMBmarkConfig(Strict):
    side: PosFloat = Field(4.0, description="m, side of the square (Borenstein: 4 m)")
    runs: Annotated[int, Field(ge=1)] = Field(3, description="runs per direction (Borenstein: 5)")
    iterations: Annotated[int, Field(ge=1, le=5)] = Field(2, description="calibrate, apply, repeat; then one check experiment")
    speed: PosFloat = Field(0.4, description="m/s along the legs")
    yaw_rate: PosFloat = Field(0.5, description="rad/s in the turns")
    disturbances: bool = Field(False, description="drive on the disturbed floor (false: a clean floor)")


class MonteCarloConfig(Strict):
    seeds: Annotated[int, Field(ge=2)] = Field(16, description="runs per manoeuvre (seeds 0..N-1); even seeds fit, odd seeds test")
    manoeuvres: list[Literal[MANOEUVRES]] = Field(list(MANOEUVRES), min_length=1)
    straight_length: PosFloat = Field(5.0, description="m")
    arc_radius: PosFloat = Field(2.0, description="m")
    arc_angle: PosFloat = Field(math.pi, description="rad")
    spin_angle: PosFloat = Field(2 * math.pi, description="rad, turned on the spot (in two halves)")
    square_side: PosFloat = Field(3.0, description="m")
    speed: PosFloat = Field(0.4, description="m/s (like UMBmark's: the effective track depends on the turn rate)")
    yaw_rate: PosFloat = Field(0.5, description="rad/s")
    scenario_particles: Annotated[int, Field(ge=1)] = Field(200, description="filter size in the scenario's own path (speed)")
    confidence: Annotated[float, Field(gt=0, lt=1)] = Field(0.95, description="two-sided chi-square interval of the NEES test")
    overconfidence: PosFloat = Field(25.0, description="the too-confident model: fitted variances / this")
    kinematic: bool = Field(True, description="also run the Monte Carlo in the kinematic world")


class LocalizationConfig(Strict):
    seeds: list[int] = Field([0, 1, 2], min_length=1, description="runs of the scenario per motion model")
    enabled: bool = True


class OdometryConfig(Strict):
    name: str = "odometry"
    description: str = ""
    scenario: str = Field("paper-fig5", description="the chair, sensors and agent; also run for the localization check")
    engine: Literal["physics", "kinematic"] = "physics"
    workers: Annotated[int, Field(ge=0)] = Field(0, description="processes (0: the CPU count)")
    set: dict[str, Any] = Field(default_factory=dict, description="scenario overrides for every run")
    umbmark: UMBmarkConfig = Field(default_factory=UMBmarkConfig)
    montecarlo: MonteCarloConfig = Field(default_factory=MonteCarloConfig)
    localization: LocalizationConfig = Field(default_factory=LocalizationConfig)


def load_config(path=None, sets: dict[str, str] | None = None) -> OdometryConfig:
    path = Path(path) if path else paths.suites_dir() / "odometry" / "default.toml"
    data = config.read_toml(path)
    for k, v in (sets or {}).items():
        v = config.parse_value(v) if isinstance(v, str) else v
        if k.split(".")[0] in CHECK_KEYS and k.split(".")[0] != "set":
            data = config.apply_overrides(data, {k: v}, str(path))
        else:
            data.setdefault("set", {})[k.removeprefix("set.")] = v
    try:
        return OdometryConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(config._one_line(str(path), e)) from None


# --------------------------------------------------------------------------- scenarios

OPEN = {"obstacles": [], "waypoints": [], "start.x": 0.0, "start.y": 0.0, "start.theta": 0.0,
        "target.x": 500.0, "target.y": 500.0, "time_limit": 600.0, "episode.settle_time": 600.0,
        "chair.errors.initial_pose_std": [0.0, 0.0, 0.0], "physics.disturbances.area": [-6.0, 10.0, -8.0, 8.0]}
DISTURBANCE_DEFAULTS = config.Disturbances()


def open_floor(cfg: OdometryConfig, disturbed: bool = True) -> config.Scenario:
    """The scenario's chair on an open floor at the origin, heading +x (the manoeuvres' arena)."""
    over = dict(cfg.set)
    if not disturbed:
        over = {k: v for k, v in over.items() if not k.startswith("physics.disturbances")}
    return config.load_scenario(cfg.scenario, {**over, **OPEN})


def with_model(sc: config.Scenario, model: dict) -> config.Scenario:
    return config.load_scenario(sc, model)


def model_overrides(scales, kind: str, params) -> dict:
    """Scenario overrides that select a motion model (what motion_model.toml holds)."""
    p = [float(v) for v in params]
    out = {"agent.localization.motion_model.kind": kind,
           "agent.localization.motion_model.left_radius_scale": float(scales[0]),
           "agent.localization.motion_model.right_radius_scale": float(scales[1]),
           "agent.localization.motion_model.track_scale": float(scales[2])}
    if kind == "wheel":
        out["agent.localization.motion_noise"] = [p[0], p[1]]
        out["agent.localization.motion_floor_std"] = math.sqrt(p[2])
    else:
        out["agent.localization.motion_model.alpha"] = p[:4]
        out["agent.localization.motion_model.floor_std"] = [math.sqrt(p[4]), math.sqrt(p[5])]
    return out


# --------------------------------------------------------------------------- one Monte Carlo run

def run_manoeuvre(job) -> dict:
    """One seeded run of a manoeuvre on the corrected odometry; returns errors and increments."""
    import wcnav
    name, seed, sc, engine, scales, mc = job
    sc = config.load_scenario(sc, {"agent.localization.motion_model.left_radius_scale": scales[0],
                                   "agent.localization.motion_model.right_radius_scale": scales[1],
                                   "agent.localization.motion_model.track_scale": scales[2]})
    if name == "scenario":
        sc = config.load_scenario(sc, {"agent.localization.particles": mc.scenario_particles})
        agent = wcnav.make_agent(sc, seed=seed)
    else:
        agent = manoeuvres.Driver(sc, manoeuvres.programme(name, mc), scales=scales,
                                  speed=mc.speed, yaw_rate=mc.yaw_rate)
    env = wcnav.load(sc, engine=engine, seed=seed)
    rec = manoeuvres.record(env, agent)
    a = rec.arrays()
    c = sc.chair
    o = odo.Odometry((0, 0, 0), c.wheel_radius, c.track, c.errors.encoder_ticks_per_rev, scales)
    inc = np.diff(a["ticks"], axis=0) * o._m_per_tick[None, :]
    err = a["truth"] - a["odom"]
    err[:, 2] = np.remainder(err[:, 2] + np.pi, 2 * np.pi) - np.pi
    dist = np.concatenate([[0.0], np.cumsum(0.5 * np.abs(inc).sum(axis=1))])
    return {"name": name, "seed": seed, "engine": engine, "inc": inc, "odom": a["odom"], "err": err,
            "dist": dist, "track": o.track, "termination": rec.termination, "sim_time": float(a["t"][-1])}


def _pool(workers: int):
    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(n) if n > 1 else None


def _map(pool, fn, jobs):
    return list(pool.map(fn, jobs)) if pool is not None else [fn(j) for j in jobs]


def monte_carlo(cfg: OdometryConfig, scales, engine: str, pool=None, seeds=None) -> list[dict]:
    mc = cfg.montecarlo
    seeds = range(mc.seeds) if seeds is None else seeds
    jobs = []
    for name in mc.manoeuvres:
        sc = (config.load_scenario(cfg.scenario, {**cfg.set, "chair.errors.initial_pose_std": [0.0, 0.0, 0.0]})
              if name == "scenario" else open_floor(cfg))
        jobs += [(name, s, sc, engine, tuple(scales), mc) for s in seeds]
    return _map(pool, run_manoeuvre, jobs)


def bases(runs, kind: str, every: int = 10) -> tuple[np.ndarray, list]:
    """Final-pose covariance bases (N, k, 3, 3) of each run, and per-run checkpoint bases."""
    model = odo.ThrunNoise if kind == "thrun" else odo.WheelNoise
    finals, paths_ = [], []
    for r in runs:
        n = len(r["inc"])
        cps = sorted(set(range(every - 1, n, every)) | {n - 1})
        B = odo.covariance_basis(model, r["inc"], r["odom"][0], r["track"], checkpoints=cps)
        finals.append(B[-1])
        paths_.append((np.asarray(cps) + 1, B))
    return np.array(finals), paths_


def final_errors(runs) -> np.ndarray:
    return np.array([r["err"][-1] for r in runs])


# --------------------------------------------------------------------------- the analysis

def effective_track_table(cfg: OdometryConfig, pool=None, rates=(0.25, 0.5, 1.0, 1.5)) -> list[dict]:
    """Turns on the spot (360 deg) at several yaw rates: L_eff from ground truth vs geometric."""
    sc = open_floor(cfg, disturbed=False)
    jobs = [(sc, r) for r in rates]
    return _map(pool, _spin_job, jobs)


def _spin_job(job):
    import wcnav
    sc, rate = job
    segs = [manoeuvres.Segment(manoeuvres.TURN, angle=math.pi)] * 2
    env = wcnav.load(sc, engine="physics", seed=0)
    drv = manoeuvres.Driver(sc, segs, speed=0.3, yaw_rate=rate, yaw_accel=1.0)
    rec = manoeuvres.record(env, drv)
    num, den = umbmark._turn_sums(rec, segs, umbmark.true_radii(env, sc), sc.chair.errors.encoder_ticks_per_rev)
    e = sc.chair.errors
    return {"yaw_rate": rate, "L_eff": num / den, "geometric": sc.chair.track * e.track_scale,
            "ratio": num / den / (sc.chair.track * e.track_scale)}


def analyse(runs, kind: str, fit_idx, test_idx, naive_params, mc: MonteCarloConfig) -> dict:
    errs = final_errors(runs)
    B, paths_ = bases(runs, kind)
    if kind == "wheel":
        x0 = np.array([1e-4, 1e-4, 1e-8])
    else:
        x0 = np.array([1e-3, 1e-4, 1e-4, 1e-5, 1e-8, 1e-8])
    p = error_model.fit(errs[fit_idx], B[fit_idx], x0)
    P = error_model.covariances(p, B)
    out = {"kind": kind, "params": p.tolist(), "B": B, "paths": paths_,
           "nll_test": error_model.nll(p, errs[test_idx], B[test_idx]),
           "fitted": error_model.consistency(errs[test_idx], P[test_idx], mc.confidence),
           "fitted_in_sample": error_model.consistency(errs[fit_idx], P[fit_idx], mc.confidence),
           "overconfident": error_model.consistency(errs[test_idx], P[test_idx] / mc.overconfidence, mc.confidence)}
    if naive_params is not None:
        out["naive"] = error_model.consistency(errs[test_idx], error_model.covariances(naive_params, B)[test_idx],
                                               mc.confidence)
    names = sorted({r["name"] for r in runs}, key=lambda n: MANOEUVRES.index(n))
    out["per_manoeuvre"] = {}
    for name in names:
        idx = [i for i in test_idx if runs[i]["name"] == name]
        if idx:
            out["per_manoeuvre"][name] = error_model.consistency(errs[idx], P[idx], mc.confidence)
    return out


def summary(runs) -> dict:
    """Per manoeuvre: distance, mean error and covariance of the final errors."""
    out = {}
    for name in sorted({r["name"] for r in runs}, key=lambda n: MANOEUVRES.index(n)):
        rs = [r for r in runs if r["name"] == name]
        e = final_errors(rs)
        out[name] = {"n": len(rs), "distance": float(np.mean([r["dist"][-1] for r in rs])),
                     "mean": e.mean(axis=0).tolist(), "std": e.std(axis=0, ddof=1).tolist() if len(rs) > 1 else [0, 0, 0],
                     "cov": np.cov(e.T).tolist() if len(rs) > 1 else None,
                     "terminations": sorted({str(r["termination"]) for r in rs})}
    return out


def localization(cfg: OdometryConfig, fitted: dict, pool=None) -> list[dict]:
    jobs = []
    for label, model in (("naive", {}), ("fitted", fitted)):
        for s in cfg.localization.seeds:
            jobs.append((cfg.scenario, {**cfg.set, **model}, s, label))
    return _map(pool, _loc_job, jobs)


def _loc_job(job):
    import wcnav
    name, over, seed, label = job
    r = wcnav.run(name, seed=seed, engine="physics", overrides=over, log=False)
    m = r["metrics"]
    return {"model": label, "seed": seed, "passed": r["passed"], "reached": m["reached_target"],
            "pf_rmse": m["pf_rmse_m"], "pf_final": m["pf_final_error_m"], "odom_rmse": m["odom_rmse_m"],
            "odom_final": m["odom_final_error_m"], "collisions": m["collisions"]}


# --------------------------------------------------------------------------- outputs

def write_motion_model(path: Path, over: dict, header: str) -> None:
    loc = {k.removeprefix("agent.localization."): v for k, v in over.items()}
    mm = {k.removeprefix("motion_model."): v for k, v in loc.items() if k.startswith("motion_model.")}
    rest = {k: v for k, v in loc.items() if not k.startswith("motion_model.")}

    def fmt(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
        return f"{v:.8g}"

    lines = [f"# {line}" for line in header.splitlines()]
    lines += ["", "[agent.localization]"] + [f"{k} = {fmt(v)}" for k, v in rest.items()]
    lines += ["", "[agent.localization.motion_model]"] + [f"{k} = {fmt(v)}" for k, v in mm.items()]
    path.write_text("\n".join(lines) + "\n")


def set_flags(over: dict) -> str:
    def fmt(v):
        if isinstance(v, str):
            return f'\'"{v}"\''
        if isinstance(v, (list, tuple)):
            return "'[" + ",".join(f"{x:.6g}" for x in v) + "]'"
        return f"{v:.8g}"
    return " ".join(f"--set {k}={fmt(v)}" for k, v in over.items())


def plots(out: Path, runs, res: dict, naive_params) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    names = [n for n in MANOEUVRES if any(r["name"] == n for r in runs)]
    B = res["B"]
    p = np.asarray(res["params"])
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.8), squeeze=False)
    for ax, name in zip(axes[0], names):
        idx = [i for i, r in enumerate(runs) if r["name"] == name]
        e = final_errors([runs[i] for i in idx])
        ax.plot(e[:, 0] * 100, e[:, 1] * 100, "k.", ms=5, label="physics (final error)")
        for params, style, label in ((p, "tab:green", "fitted model"), (naive_params, "tab:red", "naive model"),
                                     (p / 25.0, "tab:purple", "fitted / 25")):
            if params is None:
                continue
            P = error_model.covariances(params, B[idx]).mean(axis=0)[:2, :2] * 1e4
            w, v = np.linalg.eigh(P)
            k = math.sqrt(5.991)                       # 95 % of a 2-D Gaussian
            ang = math.degrees(math.atan2(v[1, 1], v[0, 1]))
            ax.add_patch(Ellipse((0, 0), 2 * k * math.sqrt(max(w[1], 0)), 2 * k * math.sqrt(max(w[0], 0)),
                                 angle=ang, fill=False, color=style, lw=1.3, label=f"{label} (95 %)"))
        lim = max(np.abs(e[:, :2]).max() * 100 * 1.6, 0.5)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title(name)
        ax.set_xlabel("x error (cm)")
    axes[0][0].set_ylabel("y error (cm)")
    axes[0][0].legend(fontsize=6, loc="lower left")
    fig.suptitle(f"Final odometry error: physics scatter vs the {res['kind']} model's 95 % ellipse "
                 "(mean predicted covariance)")
    fig.tight_layout()
    fig.savefig(out / "ellipses.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names):
        idx = [i for i, r in enumerate(runs) if r["name"] == name]
        for i in idx:
            r = runs[i]
            ax.plot(r["dist"], np.hypot(r["err"][:, 0], r["err"][:, 1]) * 100, "k-", lw=0.5, alpha=0.5)
        # model: sqrt(trace P_xy) along a representative run (the first)
        steps, Bp = res["paths"][idx[0]]
        d = runs[idx[0]]["dist"][steps]
        for params, style, label in ((p, "tab:green", "fitted: sqrt(tr P_xy)"),
                                     (naive_params, "tab:red", "naive: sqrt(tr P_xy)")):
            if params is None:
                continue
            P = np.einsum("k,nkij->nij", params, Bp)
            ax.plot(d, np.sqrt(P[:, 0, 0] + P[:, 1, 1]) * 100, color=style, lw=1.4, label=label)
        ax.set_title(name)
        ax.set_xlabel("distance rolled (m)")
        ax.grid(alpha=0.3)
        ax.set_yscale("symlog", linthresh=0.1)
    axes[0][0].set_ylabel("position error (cm)")
    axes[0][0].legend(fontsize=6)
    fig.suptitle("Odometry position error vs distance: physics runs (black) and model RMS")
    fig.tight_layout()
    fig.savefig(out / "error_vs_distance.png", dpi=110)
    plt.close(fig)


def _c(c: error_model.Consistency) -> str:
    return f"{c.anees:.2f} (bounds {c.lo:.2f}–{c.hi:.2f}, N = {c.n}): **{c.verdict}**"


def report(out: Path, cfg, ctx: dict) -> str:
    um, sc = ctx["umbmark"], ctx["scenario"]
    e = sc.chair.errors
    E_d_conf = e.right_radius_scale / e.left_radius_scale
    L_eff, Eb_true = ctx["effective"]
    first = um[0]
    E_d, E_b = umbmark.compose(um)
    lines = [f"# Odometry error models against physics — {cfg.name}", "",
             f"Generated by `wcnav odometry` in {ctx['wall']:.0f} s. Chair and agent: `{cfg.scenario}`"
             f" with {json.dumps(cfg.set)}. Engine: {cfg.engine}. Method and equations: docs/odometry.md.", "",
             "## 1. UMBmark (Borenstein & Feng 1996)", "",
             f"Bidirectional square, side {cfg.umbmark.side} m, {cfg.umbmark.runs} run(s) per direction, "
             f"{cfg.umbmark.speed} m/s legs, {cfg.umbmark.yaw_rate} rad/s turns, driven on the chair's own odometry "
             f"({'disturbed' if cfg.umbmark.disturbances else 'clean'} floor); "
             f"{cfg.umbmark.iterations} calibration experiment(s), each applying the last one's corrections, then a check.", "",
             "| experiment | odometry (c_L, c_R, b-scale) | x_cg,cw (m) | x_cg,ccw (m) | α (rad) | β (rad) | E_d | E_b | E_max,syst (m) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for i, est in enumerate(um):
        tag = "check" if i == len(um) - 1 else str(i + 1)
        lines.append(f"| {tag} | {est.scales[0]:.5f}, {est.scales[1]:.5f}, {est.scales[2]:.5f} | {est.cg_cw[0]:+.4f} | "
                     f"{est.cg_ccw[0]:+.4f} | {est.alpha:+.5f} | {est.beta:+.5f} | {est.E_d:.6f} | {est.E_b:.5f} | {est.e_max:.4f} |")
    shrink = um[0].e_max / max(um[-1].e_max, 1e-12)
    lines += ["",
              "| quantity | UMBmark, one experiment | UMBmark, iterated | truth | error (iterated) |", "|---|---|---|---|---|",
              f"| E_d = D_R / D_L | {first.E_d:.6f} | {E_d:.6f} | {E_d_conf:.6f} (configured radius ratio) | "
              f"{(E_d / E_d_conf - 1) * 100:+.3f} % |",
              f"| E_b = b_actual / b_nominal | {first.E_b:.5f} | {E_b:.5f} | {Eb_true:.5f} (effective track, measured) | "
              f"{(E_b / Eb_true - 1) * 100:+.3f} % |", "",
              f"Effective track over the UMBmark turns, from ground truth: L_eff = Σ(r_R Δφ_R − r_L Δφ_L)/ΣΔψ = "
              f"**{L_eff:.4f} m**, against the geometric {sc.chair.track * e.track_scale:.4f} m "
              f"(nominal {sc.chair.track} m × track_scale {e.track_scale}); ratio {L_eff / (sc.chair.track * e.track_scale):.4f}. "
              f"E_b,true = L_eff / (s̄ b) with s̄ = {0.5 * (e.left_radius_scale + e.right_radius_scale):.4f} the true mean radius scale.", "",
              f"The corrections shrink the UMBmark error E_max,syst from {um[0].e_max:.4f} m to {um[-1].e_max:.4f} m: "
              f"**×{shrink:.1f}**.", ""]
    if ctx.get("spins"):
        lines += ["Turns on the spot (360°, clean floor), effective vs geometric track:", "",
                  "| yaw rate command (rad/s) | L_eff (m) | geometric (m) | ratio |", "|---|---|---|---|"]
        lines += [f"| {s['yaw_rate']} | {s['L_eff']:.4f} | {s['geometric']:.4f} | {s['ratio']:.4f} |" for s in ctx["spins"]]
        lines.append("")
    lines += ["## 2. Monte Carlo: the odometry error and its model", "",
              f"{cfg.montecarlo.seeds} seeds per manoeuvre, physics disturbances "
              f"`{json.dumps({k: v for k, v in cfg.set.items() if k.startswith('physics.')})}`, odometry corrected "
              "with the UMBmark result. Error = truth − odometry at the end of each run (world frame).", "",
              "| manoeuvre | runs | distance (m) | mean error x, y (cm), θ (mrad) | std x, y (cm), θ (mrad) | endings |",
              "|---|---|---|---|---|---|"]
    for name, s in ctx["summary"].items():
        m, sd = s["mean"], s["std"]
        lines.append(f"| {name} | {s['n']} | {s['distance']:.2f} | {m[0] * 100:+.2f}, {m[1] * 100:+.2f}, {m[2] * 1000:+.1f} | "
                     f"{sd[0] * 100:.2f}, {sd[1] * 100:.2f}, {sd[2] * 1000:.1f} | {', '.join(s['terminations'])} |")
    lines += ["", "Fitted by maximum likelihood on the even seeds, tested on the odd seeds (held out). "
              "NEES = eᵀP⁻¹e over (x, y, θ); consistent when the average lies in the two-sided "
              f"{cfg.montecarlo.confidence:.0%} χ²(3N)/N interval.", ""]
    for res in ctx["models"]:
        p = res["params"]
        if res["kind"] == "wheel":
            desc = (f"var(ds_i) = a|ds_i| + b ds_i² + f²: a = {p[0]:.3g} m, b = {p[1]:.3g}, f = {math.sqrt(p[2]):.3g} m "
                    f"(naive: a = {ctx['naive'][0]:.3g}, b = {ctx['naive'][1]:.3g}, f = {math.sqrt(ctx['naive'][2]):.3g})")
        else:
            desc = (f"α1 = {p[0]:.3g}, α2 = {p[1]:.3g} rad²/m², α3 = {p[2]:.3g}, α4 = {p[3]:.3g} m²/rad², "
                    f"floor = {math.sqrt(p[4]):.3g} m, {math.sqrt(p[5]):.3g} rad (variances)")
        lines += [f"**{res['kind']} model** — {desc}; held-out NLL {res['nll_test']:.1f}.", "",
                  "| model | average NEES (held out) |", "|---|---|",
                  f"| fitted | {_c(res['fitted'])} |",
                  f"| fitted (in sample) | {_c(res['fitted_in_sample'])} |",
                  f"| fitted / {cfg.montecarlo.overconfidence:g} (too confident) | {_c(res['overconfident'])} |"]
        if "naive" in res:
            lines.append(f"| naive (scenario default) | {_c(res['naive'])} |")
        for name, c in res["per_manoeuvre"].items():
            lines.append(f"| fitted, {name} only | {_c(c)} |")
        lines.append("")
    best = ctx["best"]
    lines += [f"Chosen for `motion_model.toml`: the **{best['kind']}** model (consistent first, then the lower held-out NLL). "
              f"Consistency verdict: **{best['fitted'].verdict}** (average NEES {best['fitted'].anees:.2f}, "
              f"bounds {best['fitted'].lo:.2f}–{best['fitted'].hi:.2f}); the too-confident model: "
              f"**{best['overconfident'].verdict}** ({best['overconfident'].anees:.1f}).", "",
              "![ellipses](ellipses.png)", "", "![error vs distance](error_vs_distance.png)", ""]
    if ctx.get("kinematic"):
        k = ctx["kinematic"]
        lines += ["### The kinematic world", "",
                  f"UMBmark in the kinematic world gives (c_L, c_R, b-scale) = "
                  f"({k['scales'][0]:.5f}, {k['scales'][1]:.5f}, {k['scales'][2]:.5f}) — no scrub there, so E_b is the "
                  "geometric track ratio. Its only random error is `chair.errors.wheel_slip_std` = "
                  f"{e.wheel_slip_std} per substep, i.e. a per-wheel model with a = 0, b = σ²/n_sub = {k['b_true']:.3g}.", "",
                  f"- wheel model fitted to the kinematic world: a = {k['params'][0]:.3g}, b = {k['params'][1]:.3g} "
                  f"(expected {k['b_true']:.3g}), f = {math.sqrt(k['params'][2]):.3g}; NEES {_c(k['fitted'])}",
                  f"- too confident (/{cfg.montecarlo.overconfidence:g}): {_c(k['overconfident'])}",
                  f"- the model fitted to physics, in the kinematic world: {_c(k['physics_model'])}", ""]
    if ctx.get("localization"):
        lines += [f"## 3. Localization: `{cfg.scenario}` in physics, naive vs fitted motion model", "",
                  "| model | seed | reached | PF RMSE (m) | PF final (m) | odometry RMSE (m) | odometry final (m) | collisions |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in ctx["localization"]:
            lines.append(f"| {r['model']} | {r['seed']} | {r['reached']} | {r['pf_rmse']:.3f} | {r['pf_final']:.3f} | "
                         f"{r['odom_rmse']:.3f} | {r['odom_final']:.3f} | {r['collisions']} |")
        for label in ("naive", "fitted"):
            rs = [r for r in ctx["localization"] if r["model"] == label]
            lines.append(f"| **{label} mean** | | {sum(r['reached'] for r in rs)}/{len(rs)} | "
                         f"{np.mean([r['pf_rmse'] for r in rs]):.3f} | {np.mean([r['pf_final'] for r in rs]):.3f} | "
                         f"{np.mean([r['odom_rmse'] for r in rs]):.3f} | {np.mean([r['odom_final'] for r in rs]):.3f} | |")
        lines.append("")
    lines += ["## Using the fitted model", "", "Paste `motion_model.toml` into a scenario, or pass:", "",
              "```", f"wcnav run {cfg.scenario} {set_flags(ctx['fitted_over'])}", "```", ""]
    text = "\n".join(lines)
    (out / "odometry.md").write_text(text)
    return text


def run_check(cfg: OdometryConfig, out: Path, progress=print) -> dict:
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    pool = _pool(cfg.workers)
    try:
        sc = open_floor(cfg, disturbed=cfg.umbmark.disturbances)
        drive = {"speed": cfg.umbmark.speed, "yaw_rate": cfg.umbmark.yaw_rate}
        progress("UMBmark ...")
        um = umbmark.calibrate(sc, cfg.umbmark.side, cfg.umbmark.runs, list(range(cfg.umbmark.runs)),
                               engine=cfg.engine, iterations=cfg.umbmark.iterations, drive=drive, pool=pool)
        eff = umbmark.effective_track([r for est in um for r in est.runs], sc)
        scales = um[-1].scales
        spins = effective_track_table(cfg, pool) if cfg.engine == "physics" else []
        progress(f"UMBmark: E_d {umbmark.compose(um)[0]:.6f}, E_b {umbmark.compose(um)[1]:.5f}; Monte Carlo ...")
        runs = monte_carlo(cfg, scales, cfg.engine, pool)
        seeds = np.array([r["seed"] for r in runs])
        fit_idx, test_idx = np.flatnonzero(seeds % 2 == 0), np.flatnonzero(seeds % 2 == 1)
        loc0 = config.load_scenario(cfg.scenario, cfg.set).agent.localization
        naive = np.array([loc0.motion_noise[0], loc0.motion_noise[1], loc0.motion_floor_std ** 2])
        models = [analyse(runs, "wheel", fit_idx, test_idx, naive, cfg.montecarlo),
                  analyse(runs, "thrun", fit_idx, test_idx, None, cfg.montecarlo)]
        # consistent models first, then the better held-out likelihood
        best = min(models, key=lambda m: (not m["fitted"].passed, m["nll_test"]))
        fitted_over = model_overrides(scales, best["kind"], best["params"])
        ctx = {"umbmark": um, "scenario": sc, "effective": eff, "spins": spins, "summary": summary(runs),
               "models": models, "best": best, "naive": naive, "fitted_over": fitted_over}
        if cfg.montecarlo.kinematic:
            progress("kinematic world ...")
            ctx["kinematic"] = kinematic_check(cfg, models[0], pool)
        if cfg.localization.enabled:
            progress(f"{cfg.scenario}: naive vs fitted motion model ...")
            ctx["localization"] = localization(cfg, fitted_over, pool)
    finally:
        if pool is not None:
            pool.shutdown()
    plots(out, runs, models[0] if best["kind"] == "wheel" else best, naive if best["kind"] == "wheel" else None)
    ctx["wall"] = time.perf_counter() - t0
    header = (f"Motion model fitted by `wcnav odometry` ({cfg.name}) for {cfg.scenario}: UMBmark corrections "
              f"and the {best['kind']} noise model.\nPaste into a scenario, or use: {set_flags(fitted_over)}")
    write_motion_model(out / "motion_model.toml", fitted_over, header)
    report(out, cfg, ctx)
    E_d, E_b = umbmark.compose(um)
    e = sc.chair.errors
    results = {"E_d": E_d, "E_d_one_shot": um[0].E_d, "E_d_configured": e.right_radius_scale / e.left_radius_scale,
               "E_b": E_b, "E_b_one_shot": um[0].E_b, "E_b_true": eff[1], "L_eff": eff[0],
               "e_max_before": um[0].e_max, "e_max_after": um[-1].e_max, "scales": list(scales),
               "models": {m["kind"]: {"params": m["params"], "nees": m["fitted"].anees, "nees_bounds": [m["fitted"].lo, m["fitted"].hi],
                                      "passed": m["fitted"].passed, "overconfident_nees": m["overconfident"].anees,
                                      "overconfident_passed": m["overconfident"].passed,
                                      "naive_nees": m["naive"].anees if "naive" in m else None} for m in models},
               "best": best["kind"], "motion_model": fitted_over, "spins": spins,
               "localization": ctx.get("localization"),
               "kinematic": {k: v for k, v in ctx.get("kinematic", {}).items() if k in ("scales", "params", "b_true")} or None,
               "wall_time_s": ctx["wall"]}
    for k in ("fitted", "overconfident", "physics_model"):
        if ctx.get("kinematic"):
            results["kinematic"][k + "_nees"] = ctx["kinematic"][k].anees
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    return {"ctx": ctx, "results": results}


def kinematic_check(cfg: OdometryConfig, physics_wheel: dict, pool=None) -> dict:
    sc = open_floor(cfg)
    um = umbmark.calibrate(sc, cfg.umbmark.side, 1, [0], engine="kinematic", iterations=2,
                           drive={"speed": cfg.umbmark.speed, "yaw_rate": cfg.umbmark.yaw_rate})
    scales = um[-1].scales
    runs = monte_carlo(cfg, scales, "kinematic", pool)
    seeds = np.array([r["seed"] for r in runs])
    fit_idx, test_idx = np.flatnonzero(seeds % 2 == 0), np.flatnonzero(seeds % 2 == 1)
    res = analyse(runs, "wheel", fit_idx, test_idx, None, cfg.montecarlo)
    errs = final_errors(runs)
    P_phys = error_model.covariances(physics_wheel["params"], res["B"])
    n_sub = max(1, int(round(sc.agent.control_period / sc.kinematic_substep)))
    return {"scales": scales, "params": res["params"], "fitted": res["fitted"], "overconfident": res["overconfident"],
            "physics_model": error_model.consistency(errs[test_idx], P_phys[test_idx], cfg.montecarlo.confidence),
            "b_true": sc.chair.errors.wheel_slip_std ** 2 / n_sub}


def main(args) -> int:
    sets = config.parse_set_args(getattr(args, "set", None))
    cfg = load_config(getattr(args, "config", None), sets)
    out = Path(args.out) if getattr(args, "out", None) else Path("runs") / f"odometry-{cfg.name}"
    quiet = not sys.stderr.isatty()
    res = run_check(cfg, out, progress=(lambda m: None) if quiet else (lambda m: print(m, file=sys.stderr)))
    r = res["results"]
    best = r["models"][r["best"]]
    print(f"UMBmark: E_d {r['E_d']:.6f} (configured {r['E_d_configured']:.6f}), E_b {r['E_b']:.5f} "
          f"(effective track {r['E_b_true']:.5f}); error {r['e_max_before']:.4f} -> {r['e_max_after']:.4f} m")
    print(f"{r['best']} model: NEES {best['nees']:.2f} in [{best['nees_bounds'][0]:.2f}, {best['nees_bounds'][1]:.2f}] "
          f"({'consistent' if best['passed'] else 'NOT consistent'}); too confident: {best['overconfident_nees']:.1f}")
    print(f"wrote {out}/odometry.md, {out}/motion_model.toml, {out}/ellipses.png, {out}/error_vs_distance.png")
    return 0 if best["passed"] and not best["overconfident_passed"] else 1
