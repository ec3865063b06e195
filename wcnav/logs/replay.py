"""Replay: re-run the agent on a log's observations (DESIGN section 6).

The scenario comes from the log's ``scenario.toml`` attachment, the seed from its ``run``
metadata, the rule base from its ``fuzzy_rules.toml`` attachment (so a changed shipped rule file
cannot silently change a replay). Each logged observation is fed to a fresh agent as a
``dm_env.TimeStep`` with its step type, dtypes and values restored bit for bit.

Without overrides the agent must reproduce the logged estimates and commands *exactly* (float
equality). With overrides (``agent.localization.particles=200`` ...) it is a what-if: the
observations stay the logged ones — the world does not react to the new commands (open loop) —
so what it measures is the localization: the replayed estimate against the logged ground truth.
"""
from __future__ import annotations

import json
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import wcnav
from wcnav import logs as L
from wcnav.config import config_hash
from wcnav.evaluation import metrics
from wcnav.logs import reader

TOPICS = [L.OBSERVATION, L.AGENT_STATE, L.GROUND_TRUTH]


@dataclass
class Replay:
    log: reader.RunLog
    scenario: object
    seed: int
    overrides: dict
    t: list = field(default_factory=list)
    estimate: list = field(default_factory=list)        # replayed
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


def run(path, overrides: dict | None = None) -> Replay:
    """Replay the log at ``path`` with optional scenario ``overrides`` (dotted keys)."""
    log = reader.read(path, topics=TOPICS)
    meta = log.run
    seed = int(meta["seed"])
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
        agent = wcnav.make_agent(sc, seed=seed, overrides=ov or None)
        if rules is not None and "agent.rules" not in ov and agent.rules.text != rules:
            p = Path(tmp) / "fuzzy_rules.toml"
            p.write_text(rules)
            agent = wcnav.make_agent(sc, seed=seed, overrides={**ov, "agent.rules": str(p)})
            rp.notes.append("the fuzzy rule base differs from the current file: replaying with the logged one")
        rp.scenario = agent.scenario
        logged = dict(log.series(L.AGENT_STATE))
        truth = dict(log.series(L.GROUND_TRUTH))
        for t_ns, ts in reader.observations(log):
            st = logged.get(t_ns)
            if st is None:                  # the prefix ends between the observation and the state
                break
            action = np.asarray(agent(ts), float).tolist()
            est = np.asarray(agent.estimate, float).tolist()
            odo = np.asarray(agent.odometry_pose, float).tolist()
            rp.t.append(t_ns / 1e9)
            rp.action.append(action)
            rp.estimate.append(est)
            rp.odometry.append(odo)
            rp.mode.append(agent.mode)
            rp.logged_action.append(st["action"])
            rp.logged_estimate.append(st["estimate"])
            rp.logged_odometry.append(st.get("odometry", st["estimate"]))
            rp.logged_mode.append(st["mode"])
            g = truth.get(t_ns)
            rp.truth.append((g["x"], g["y"], g["theta"]) if g else (math.nan,) * 3)
            if rp.mismatch is None or rp.command_mismatch is None:
                diff = {}
                if not _same(action, st["action"]):
                    diff["action"] = (st["action"], action)
                if not _same(est, st["estimate"]):
                    diff["estimate"] = (st["estimate"], est)
                if agent.mode != st["mode"]:
                    diff["mode"] = (st["mode"], agent.mode)
                if diff and rp.mismatch is None:
                    rp.mismatch = {"step": len(rp.t) - 1, "t": t_ns / 1e9, **diff}
                if "action" in diff and rp.command_mismatch is None:
                    rp.command_mismatch = {"step": len(rp.t) - 1, "t": t_ns / 1e9, "action": diff["action"]}
            if ts.last() or agent.done:
                break
    return rp





def what_if(rp: Replay, out) -> dict:
    """Write ``out/result.json`` and ``out/whatif.png``; return the result object."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    logged = metrics.localization(rp.logged_estimate, rp.logged_odometry, rp.truth)
    replayed = metrics.localization(rp.estimate, rp.odometry, rp.truth)
    meta = rp.log.run
    result = {
        "kind": "what-if replay", "log": str(rp.log.path), "scenario": rp.scenario.name, "seed": rp.seed,
        "engine": meta.get("engine"), "overrides": {k: str(v) for k, v in rp.overrides.items()},
        "open_loop": True,
        "note": "observations are the logged ones: the world did not react to the replayed commands",
        "steps": rp.steps, "sim_time_s": rp.t[-1] if rp.t else 0.0,
        "metrics": {"logged": logged, "replayed": replayed,
                    "delta": {k: replayed[k] - logged[k] for k in replayed if k in logged}},
        "commands_identical": rp.command_mismatch is None,
        "first_command_divergence_s": rp.command_mismatch["t"] if rp.command_mismatch else None,
        "mode_agreement": float(np.mean([a == b for a, b in zip(rp.mode, rp.logged_mode)])) if rp.mode else None,
        "config_sha256": config_hash(rp.scenario), "notes": rp.notes,
    }
    (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rp, out / "whatif.png")
    return result


def plot(rp: Replay, path):
    """Trajectory (truth, logged odometry and estimate, replayed estimate) and both errors vs time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wcnav.evaluation import plots
    t = np.asarray(rp.t)
    truth, est, lest = (np.asarray(a, float).reshape(-1, 3) for a in (rp.truth, rp.estimate, rp.logged_estimate))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.1, 1]})
    plots.draw_map(ax, rp.scenario)
    ax.plot(truth[:, 0], truth[:, 1], "k-", lw=1.6, label="ground truth (logged)")
    ax.plot(np.asarray(rp.logged_odometry)[:, 0], np.asarray(rp.logged_odometry)[:, 1], "r-", lw=1.0,
            label="odometry (logged)")
    ax.plot(lest[:, 0], lest[:, 1], "g-", lw=1.2, label="estimate (logged)")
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
