"""Replay: run an agent on a log's observations, through the same rollout loop as a run.

The scenario comes from the log's ``scenario.toml`` attachment, the seed from its ``run``
metadata, the paper agent's rule base from its ``fuzzy_rules.toml`` attachment (so a changed
shipped rule file cannot silently change a replay). Each logged observation is fed to a fresh
agent as a ``dm_env.TimeStep`` with its step type, dtypes and values restored bit for bit, by
:class:`LogWorld`, a ``dm_env``-like world that plays the log back.

Without overrides the agent must reproduce the logged estimates and commands *exactly* (float
equality). With overrides (``agent.localization.particles=200``, ``agent.kind=...`` for another
agent) it is a what-if: the observations stay the logged ones — the world does not react to the
new commands (open loop) — so what it measures is the localization: the replayed estimate
against the logged ground truth.
"""
from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import wcnav
from wcnav import jsonfile
from wcnav import logs as L
from wcnav.agent import registry
from wcnav.config import config_hash, load_scenario
from wcnav.execution import isolation
from wcnav.execution.rollout import rollout
from wcnav.logs import reader
from wcnav.metrics import run as metrics
from wcnav.report import plots
from wcnav.world.truth import GroundTruth

TOPICS = [L.OBSERVATION, L.AGENT_STATE, L.GROUND_TRUTH]
RULES_KEY = "agent.rules"


@dataclass
class Replay:
    log: reader.RunLog
    scenario: object
    seed: int
    overrides: dict
    agent: dict = field(default_factory=dict)            # kind, entry point, version of the replayed agent
    t: list = field(default_factory=list)
    estimate: list = field(default_factory=list)        # replayed (NaN where the agent gives none)
    odometry: list = field(default_factory=list)
    action: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    logged_estimate: list = field(default_factory=list)
    logged_odometry: list = field(default_factory=list)
    logged_action: list = field(default_factory=list)
    logged_mode: list = field(default_factory=list)
    truth: list = field(default_factory=list)
    mismatch: dict | None = None            # the first step that differs (estimate or command)
    command_mismatch: dict | None = None    # the first step whose command differs
    notes: list = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.t)

    @property
    def identical(self) -> bool:
        return self.mismatch is None and self.steps > 0


def _same(a, b) -> bool:
    return len(a) == len(b) and all(float(x) == float(y) for x, y in zip(a, b))


_NAN3 = [math.nan] * 3


class LogWorld:
    """The logged observations as a world: ``reset()`` gives the first, ``step(action)`` the next
    whatever the action (open loop); ``ground_truth()`` the logged truth of the current step."""

    def __init__(self, log: reader.RunLog):
        states = dict(log.series(L.AGENT_STATE))
        truth = dict(log.series(L.GROUND_TRUTH))
        # a recovered prefix may end between an observation and its state: stop before that
        self.steps = []
        for t_ns, ts in reader.observations(log):
            if t_ns not in states:
                break
            g = truth.get(t_ns)
            self.steps.append((t_ns, ts, states[t_ns],
                               GroundTruth.from_message(g) if g else GroundTruth.at_pose(math.nan, math.nan, math.nan)))
        self.i = 0

    def reset(self):
        self.i = 0
        return self.steps[0][1]

    def step(self, action):
        self.i += 1
        return self.steps[self.i][1]

    @property
    def exhausted(self) -> bool:
        return self.i >= len(self.steps) - 1

    @property
    def current(self):
        return self.steps[self.i]

    def ground_truth(self):
        g = self.steps[self.i][3]
        if not g.finite:            # a step without logged truth: nothing to compare, not divergence
            return dataclasses.replace(g, x=0.0, y=0.0, theta=0.0)
        return g


class _Compare:
    """Rollout observer: the replayed telemetry and command against the logged ones."""

    def __init__(self, rp: Replay, world: LogWorld):
        self.rp, self.world = rp, world

    def step(self, ts, action, tel, gt):
        rp = self.rp
        t_ns, _, st, g = self.world.current
        action = np.asarray(action, float).tolist()
        est = _NAN3 if tel.estimate is None else np.asarray(tel.estimate, float).tolist()
        odo = _NAN3 if tel.odometry is None else np.asarray(tel.odometry, float).tolist()
        rp.t.append(t_ns / 1e9)
        rp.action.append(action)
        rp.estimate.append(est)
        rp.odometry.append(odo)
        rp.mode.append(tel.mode)
        rp.logged_action.append(st["action"])
        rp.logged_estimate.append(st.get("estimate", _NAN3))
        rp.logged_odometry.append(st.get("odometry", st.get("estimate", _NAN3)))
        rp.logged_mode.append(st.get("mode"))
        rp.truth.append((g.x, g.y, g.theta))
        if rp.mismatch is None or rp.command_mismatch is None:
            diff = {}
            if not _same(action, st["action"]):
                diff["action"] = (st["action"], action)
            if "estimate" in st and tel.estimate is not None and not _same(est, st["estimate"]):
                diff["estimate"] = (st["estimate"], est)
            if tel.mode != st.get("mode"):
                diff["mode"] = (st.get("mode"), tel.mode)
            if diff and rp.mismatch is None:
                rp.mismatch = {"step": len(rp.t) - 1, "t": t_ns / 1e9, **diff}
            if "action" in diff and rp.command_mismatch is None:
                rp.command_mismatch = {"step": len(rp.t) - 1, "t": t_ns / 1e9, "action": diff["action"]}
        return self.world.exhausted


class UntrustedAgent(registry.AgentError):
    """A log whose scenario names a ``module:factory`` agent the user did not ask for."""


def check_trusted(kind: str, where, trust: bool) -> None:
    """A log is data: the ``module:factory`` agent its scenario attachment names is not imported
    unless the user asked for it (``--set agent.kind=...`` or ``trust``); shipped and
    entry-point names are installed code, fine."""
    if trust or registry.info(kind).source != "module:factory":
        return
    raise UntrustedAgent(f"{where}: the log's scenario names agent {kind!r}, a module:factory that replaying "
                         f"would import and run; to allow it pass --set agent.kind={kind} or --trust-log")


def run(path, overrides: dict | None = None, trust: bool = False) -> Replay:
    """Replay the log at ``path`` with optional scenario ``overrides`` (dotted keys; ``agent.kind``
    replays another agent). A ``module:factory`` agent named only by the log is imported only when
    ``trust`` (or when ``overrides`` names it): see :func:`check_trusted`."""
    log = reader.read(path, topics=TOPICS)
    meta = log.run
    seed = log.seed
    sc = log.scenario()
    rp = Replay(log=log, scenario=sc, seed=seed, overrides=dict(overrides or {}))
    if meta.get("config_sha256") and config_hash(sc) != meta["config_sha256"]:
        rp.notes.append("the scenario attachment does not hash to the logged config_sha256 "
                        "(written by another wcnav version?)")
    if not log.complete:
        rp.notes.append(f"the log is incomplete ({log.problem}); replaying the recovered prefix")
    ov = dict(overrides or {})
    rules = log.text_attachment(L.RULES_ATTACHMENT)
    with tempfile.TemporaryDirectory() as tmp:
        sc = load_scenario(sc, ov or None, seed=seed)
        check_trusted(sc.agent.kind, log.path, trust or "agent.kind" in ov)
        if (rules is not None and RULES_KEY not in ov and sc.agent.kind == "paper"
                and wcnav.make_agent(sc, seed=seed).rules.text != rules):
            p = Path(tmp) / "fuzzy_rules.toml"
            p.write_text(rules)
            sc = load_scenario(sc, {RULES_KEY: str(p)}, seed=seed)
            rp.notes.append("the fuzzy rule base differs from the current file: replaying with the logged one")
        rp.scenario = sc
        rp.agent = registry.info(sc.agent.kind).as_dict()
        agent = isolation.make_agent(wcnav.AgentSpec.from_scenario(sc, meta.get("engine")), seed)
        try:
            world = LogWorld(log)
            if world.steps:
                ep = rollout(world, agent, [_Compare(rp, world)], name=sc.name)
                if ep.fault is not None:
                    rp.notes.append(f"the replayed agent stopped it ({ep.stop}): {ep.fault.message}")
        finally:
            isolation.close(agent)
    return rp


def what_if(rp: Replay, out) -> dict:
    """Write ``out/result.json`` and ``out/whatif.png``; return the result object."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    logged = {**metrics.localization(rp.logged_estimate, rp.logged_odometry, rp.truth),
              **metrics.trajectory_errors(rp.logged_estimate, rp.logged_odometry, rp.truth)}
    replayed = {**metrics.localization(rp.estimate, rp.odometry, rp.truth),
                **metrics.trajectory_errors(rp.estimate, rp.odometry, rp.truth)}
    meta = rp.log.run
    result = {
        "kind": "what-if replay", "log": str(rp.log.path), "scenario": rp.scenario.name, "seed": rp.seed,
        "engine": meta.get("engine"), "agent": rp.agent,
        "unavailable": sorted(k for k in set(logged) | set(metrics.NEEDS) if k.endswith("_m") and k not in replayed),
        "overrides": {k: str(v) for k, v in rp.overrides.items()},
        "open_loop": True,
        "note": "observations are the logged ones: the world did not react to the replayed commands",
        "steps": rp.steps, "sim_time_s": rp.t[-1] if rp.t else 0.0,
        "metrics": {"logged": logged, "replayed": replayed,
                    "delta": {k: replayed[k] - logged[k] for k in replayed
                              if logged.get(k) is not None and replayed[k] is not None}},
        "commands_identical": rp.command_mismatch is None,
        "first_command_divergence_s": rp.command_mismatch["t"] if rp.command_mismatch else None,
        "mode_agreement": (float(np.mean([a == b for a, b in zip(rp.mode, rp.logged_mode)]))
                           if rp.mode and rp.mode[0] is not None else None),
        "config_sha256": config_hash(rp.scenario), "notes": rp.notes,
    }
    (out / "result.json").write_text(jsonfile.dumps(result, indent=2) + "\n")
    plot(rp, out / "whatif.png")
    return result


def plot(rp: Replay, path):
    """Trajectory (truth, logged odometry and estimate, replayed estimate) and both errors vs time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(rp.t)
    truth, est, lest = (np.asarray(a, float).reshape(-1, 3) for a in (rp.truth, rp.estimate, rp.logged_estimate))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1]})
    plots.draw_map(ax, rp.scenario)
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1.6, label="ground truth (logged)")
    ax.plot(np.asarray(rp.logged_odometry)[:, 0], np.asarray(rp.logged_odometry)[:, 1], "r-", lw=1.0,
            label="odometry (logged)")
    ax.plot(lest[:, 0], lest[:, 1], "g-", lw=1.2, label="estimate (logged)")
    if not np.isnan(est).all():
        ax.plot(est[:, 0], est[:, 1], "m--", lw=1.2, label="estimate (replayed)")
    ax.plot(rp.scenario.target.x, rp.scenario.target.y, "b*", ms=12, label="target")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ov = ", ".join(f"{k}={v}" for k, v in rp.overrides.items()) or "no overrides"
    ax.set_title(f"{rp.scenario.name} · what-if: {ov}", fontsize=9)
    ax2.plot(t, metrics.position_error(lest, truth), "g-", label="estimate error (logged)")
    ax2.plot(t, metrics.position_error(est, truth), "m--", label="estimate error (replayed)")
    ax2.plot(t, metrics.position_error(rp.logged_odometry, truth), "r-", lw=0.8, label="odometry error (logged)")
    ax2.set_xlabel("simulated time (s)")
    ax2.set_ylabel("position error (m)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
