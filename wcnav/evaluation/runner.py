"""One closed-loop episode: world -> observation -> agent -> action, recorded and judged."""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

import wcnav
from wcnav import environment
from wcnav.config import ConfigError, config_hash, load_scenario
from wcnav.evaluation import metrics


class Diverged(RuntimeError):
    """The simulation produced a non-finite state."""


class OverBudget(RuntimeError):
    """The run took more wall time than its budget."""


def make_output_dir(out: Path) -> None:
    """Create an output folder; a path that cannot be one is bad input (exit 2), not a crash."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{out}: cannot create the output folder ({e.strerror or e})") from None


def run_episode(scenario, seed: int = 0, engine: str = "physics", out=None, overrides=None,
                log: bool = True, log_particles: str = "every", progress=None, plot: bool = True,
                criteria=None, wall_budget: float | None = None) -> dict:
    """Run ``scenario`` once and return the result.json object; write files under ``out``."""
    if not (log_particles in ("every", "none") or str(log_particles).isdigit()):
        raise ConfigError(f"log_particles: expected 'every', 'none' or a number (got {log_particles!r})")
    sc = load_scenario(scenario, overrides, seed=seed)
    env = wcnav.load(sc, engine=engine, seed=seed)
    agent = wcnav.make_agent(sc, seed=seed)
    out = Path(out) if out is not None else None
    if out is not None:
        make_output_dir(out)
    writer = None
    if log and out is not None:
        from wcnav.logs.writer import RunLogWriter
        writer = RunLogWriter(out / "run.mcap", sc, seed, engine, env, agent, log_particles)
    trace = metrics.Trace()
    wall0 = time.perf_counter()
    try:
        ts = env.reset()
        n_zone = 0
        while True:
            action = agent(ts)
            gt = env.ground_truth()
            if not all(math.isfinite(gt[k]) for k in ("x", "y", "theta")):
                raise Diverged(f"{sc.name}: the simulation diverged at t={float(ts.observation['time']):.3f} s")
            trace.add(ts.observation["time"], gt, agent, ts.observation["ranges"])
            if agent.mode == "avoid" and agent.deformation is not None and n_zone < 400 and len(trace.t) % 10 == 0:
                trace.zones.append((float(ts.observation["time"]), tuple(trace.truth[-1]), agent.deformation.zone))
                n_zone += 1
            if writer is not None:
                writer.step(ts, action, agent, gt)
            if progress is not None:
                progress(float(ts.observation["time"]), sc.time_limit)
            if ts.last() or agent.done:
                break
            if wall_budget is not None and time.perf_counter() - wall0 > wall_budget:
                raise OverBudget(f"{sc.name}: over its wall-time budget of {wall_budget:g} s "
                                 f"at t={float(ts.observation['time']):.1f} s of simulated time")
            ts = env.step(action)
        gt = env.ground_truth()
        if gt.get("termination") == "diverged":
            raise Diverged(f"{sc.name}: the simulation diverged ({gt.get('reason', 'MuJoCo warning')})")
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - wall0
    m = metrics.compute(trace, sc, gt, wall)
    fails = metrics.verdict(m, criteria or sc.pass_)
    result = {"scenario": sc.name, "seed": seed, "engine": engine, "passed": not fails,
              "failures": fails, "metrics": m, "termination": gt.get("termination") or
              ("stopped" if agent.done else "time_limit"),
              "config_sha256": config_hash(sc), "log": "run.mcap" if writer is not None else None,
              "environment": environment.describe()}
    if out is not None:
        (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
        a = trace.arrays()
        np.savez_compressed(out / "trace.npz", t=a["t"], truth=a["truth"], odom=a["odom"],
                            estimate=a["estimate"], mode=a["mode"].astype("U8"))
        if plot:
            from wcnav.evaluation import plots
            plots.trajectory(trace, sc, out / "trajectory.png", title=f"{sc.name} · {engine} · seed {seed}")
    return result
