"""docs/logs.md lists the topics, metadata keys and attachments a real log has, with the
schema each topic is written in."""
from __future__ import annotations

import re
from pathlib import Path

from mcap.reader import make_reader

import wcnav

DOC = (Path(__file__).parents[1] / "docs" / "logs.md").read_text()


def _table(heading: str) -> dict[str, str]:
    part = DOC.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    return {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)` \| (.*?) \|", part, re.M)}


def test_docs_logs_md_is_what_a_physics_log_of_the_paper_agent_holds(tmp_path):
    wcnav.run("paper-fig3", engine="physics", out=tmp_path, plot=False, overrides={"time_limit": 0.3})
    with open(tmp_path / "run.mcap", "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        channels = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        metadata = {m.name: set(m.metadata) for m in r.iter_metadata()}
        attachments = {a.name for a in r.iter_attachments()}
    topics = _table("Topics")
    for topic, schema in channels.items():
        row = "/sonar/<name>" if topic.startswith("/sonar/") else topic
        assert row in topics, f"docs/logs.md: topic {topic} is not documented"
        assert f"`{schema}`" in topics[row], (topic, schema, topics[row])
    assert set(topics) - {"/sonar/<name>"} <= set(channels)          # no documented topic is made up
    meta = DOC.split("## Metadata\n", 1)[1].split("\n## ", 1)[0]
    for name, keys in metadata.items():
        line = next(ln for ln in meta.splitlines() if ln.startswith(f"| `{name}` |"))
        assert keys == set(re.findall(r"`(\w+)`", line)) - {name}, (name, keys ^ set(re.findall(r"`(\w+)`", line)))
    att = DOC.split("## Attachments\n", 1)[1]
    for name in attachments:
        assert f"`{name}`" in att, name
