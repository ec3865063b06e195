"""One closed-loop episode of a scenario: world and agent built, rolled out, recorded and judged."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import wcnav
from wcnav import environment
from wcnav.agent import registry
from wcnav.config import ConfigError, config_hash, load_scenario
from wcnav.execution import isolation
from wcnav.execution.rollout import BudgetObserver, ProgressObserver, TraceObserver, rollout
from wcnav.logs.particles import check_log_particles
from wcnav.logs.sink import SinkError
from wcnav.logs.writer import LogObserver
from wcnav.metrics import run as metrics
from wcnav.metrics.result import RunResult
from wcnav.report import html as html_report
from wcnav.report import plots
from wcnav.world import people as walking


def make_output_dir(out: Path) -> None:
    """Create an output folder; a path that cannot be one is bad input (exit 2), not a crash."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{out}: cannot create the output folder ({e.strerror or e})") from None


KINEMATIC_TERRAIN = ("the kinematic world ignores floor.regions (terrain): it is the paper's flat floor; "
                     "run the physics world for ramps, cross-slopes, thresholds and surfaces")


def notes(sc, engine: str) -> dict:
    """``notes`` of result.json: what the world left out of the scenario (none: no key)."""
    if engine == "kinematic" and sc.floor.regions:
        return {"notes": [KINEMATIC_TERRAIN]}
    return {}


def run_episode(scenario, seed: int = 0, engine: str = "physics", out=None, overrides=None,
                log: bool = True, log_particles: str = "every", progress=None, plot: bool = True,
                criteria=None, wall_budget: float | None = None, run_id: str | None = None,
                agent_process: str | None = None) -> RunResult:
    """Run ``scenario`` once with its ``[agent] kind`` and return its :class:`RunResult` (what
    ``out/result.json`` holds); write files under ``out``. ``agent_process`` overrides ``[agent]
    process`` (auto, in, own); ``wall_budget`` (s) ends a run that takes longer with :class:`OverBudget`."""
    log_particles = check_log_particles(log_particles)
    sc = load_scenario(scenario, overrides, seed=seed)
    env = wcnav.load(sc, engine=engine, seed=seed)
    info = registry.info(sc.agent.kind)
    agent = isolation.make_agent(wcnav.AgentSpec.from_scenario(sc, engine), seed, agent_process, wall_budget)
    try:
        return _run_built(sc, env, info, agent, seed, engine, out, overrides, log, log_particles, progress,
                          plot, criteria, wall_budget, run_id)
    finally:
        isolation.close(agent)


def _run_built(sc, env, info, agent, seed, engine, out, overrides, log, log_particles, progress, plot, criteria,
               wall_budget, run_id) -> RunResult:
    out = Path(out) if out is not None else None
    if out is not None:
        make_output_dir(out)
    tracer = TraceObserver()
    observers = [tracer]
    writer = None
    if log and out is not None:
        writer = LogObserver(out / "run.mcap", sc, seed, engine, log_particles)
        observers.append(writer)
    if progress is not None:
        observers.append(ProgressObserver(progress, sc.time_limit))
    if wall_budget is not None:
        observers.append(BudgetObserver(wall_budget, sc.name))
    try:
        ep = rollout(env, agent, observers, name=sc.name, ending=sc.episode)
    finally:
        log_error = None
        if writer is not None:
            try:
                writer.close()
            except SinkError as e:       # raised once the run's files are written
                log_error = e
    trace = tracer.trace
    alone = (walking.alone(sc.people, sc.obstacles, sc.chair.footprint, seed, trace.arrays()["t"])
             if any(p.behaviour == "social" for p in sc.people) else None)
    m = metrics.compute(trace, sc, ep.final_truth, ep.wall_time, people_alone=alone)
    fails = metrics.verdict(m, criteria or sc.pass_)
    if ep.fault is not None:                 # what the agent did first: the verdict's cause
        fails.insert(0, ep.fault.failure())
    boundary = {"process": "own" if isinstance(agent, isolation.AgentProcess) else "in", "clipped_actions": ep.clipped}
    result = RunResult.judged(fails, scenario=sc.name, seed=seed, engine=engine, agent=info.as_dict(), metrics=m,
                              unavailable=metrics.unavailable(trace), stop=ep.stop, config_sha256=config_hash(sc),
                              log="run.mcap" if writer is not None else None, run_id=run_id,
                              overrides=dict(overrides or {}),
                              extra={"environment": environment.describe(), **notes(sc, engine),
                                     "agent_boundary": boundary})
    if out is not None:
        try:                             # result.json first: the verdict matters more than the rest
            (out / "result.json").write_text(result.dumps(indent=2) + "\n")
            a = trace.arrays()
            np.savez_compressed(out / "trace.npz", t=a["t"], truth=a["truth"], odom=a["odom"],
                                estimate=a["estimate"], mode=a["mode"].astype("U8"), speed=a["speed"],
                                omega=a["omega"], clearance=a["clearance"], slip=a["slip"], action=a["action"],
                                estimate_cov=a["cov"], **({"people": a["people"]} if trace.people else {}))
            if plot:
                plots.trajectory(trace, sc, out / "trajectory.png", title=f"{sc.name} · {engine} · seed {seed}")
                html_report.write_run(out, result.to_json(), sc, a)
        except OSError as e:             # a full disk: the log's error said so first; else name the folder
            raise log_error or OSError(e.errno, e.strerror, e.filename or str(out)) from e
    if log_error is not None:
        raise log_error
    return result
