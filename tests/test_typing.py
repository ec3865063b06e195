"""wcnav ships its contracts typed (py.typed; mypy strict on protocol, result, truth): a user's
agent is checked against them with mypy, as a user would run it on their own package."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_mypy_accepts_a_conforming_agent_and_names_what_is_wrong_with_another(tmp_path):
    env = dict(os.environ, MYPYPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent", "--no-incremental",
                          "--config-file=/dev/null", str(ROOT / "tests/data/typing/user_agent.py")],
                         capture_output=True, text=True, env=env, cwd=tmp_path).stdout
    errors = [line for line in out.splitlines() if ": error:" in line]
    assert len(errors) == 2, out
    assert any('"AgentSpec" has no attribute "telemetry"' in e for e in errors), out
    assert any('got "Bad", expected "Agent"' in e for e in errors), out
    assert "def __call__(self, timestep: object) -> list[float]" in out
