"""``RunResult``: the result of one run, built in one place (``result.json`` and each line of a
suite's ``results.jsonl`` are its :meth:`RunResult.as_dict`; fields in docs/results.md)."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RunResult:
    scenario: str
    seed: int
    engine: str
    agent: dict                    # kind, entry_point, source, version (wcnav.agent.registry.AgentInfo)
    passed: bool
    failures: list
    metrics: dict
    unavailable: list              # metrics this agent's telemetry cannot give
    termination: str
    config_sha256: str | None
    log: str | None
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = {"scenario": self.scenario, "seed": self.seed, "engine": self.engine, "agent": self.agent,
             "passed": self.passed, "failures": self.failures, "metrics": self.metrics,
             "unavailable": self.unavailable, "termination": self.termination,
             "config_sha256": self.config_sha256, "log": self.log}
        d.update(self.extra)
        return d
