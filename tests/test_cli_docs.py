"""docs/cli.md shows `wcnav COMMAND --help` as it prints it, and every option says what it does
and its default: the command line is a contract, its documentation cannot drift."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from wcnav import cli

DOC = Path(__file__).parents[1] / "docs" / "cli.md"


def _commands(monkeypatch) -> dict[str, argparse.ArgumentParser]:
    monkeypatch.setenv("COLUMNS", "80")
    p = cli._parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _documented() -> dict[str, str]:
    text = DOC.read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"### `wcnav (\w+)`\n\n```\n(.*?)```", text, re.S)}


def test_every_command_is_documented_as_its_help_prints(monkeypatch):
    commands = _commands(monkeypatch)
    doc = _documented()
    assert set(doc) == set(commands)
    for name, parser in commands.items():
        assert doc[name] == parser.format_help(), f"docs/cli.md: `wcnav {name}` differs from its --help"


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_option_says_what_it_does_and_its_default(name, monkeypatch):
    parser = _commands(monkeypatch)[name]
    formatter = cli._Help(name)
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        help_ = formatter._get_help_string(action) % {"default": action.default}
        assert len(action.help or "") > 5, (name, action.dest)
        if action.option_strings and not action.required:
            assert "default" in help_, (name, action.option_strings, help_)


def regenerate() -> None:
    """Rewrite docs/cli.md's help blocks from the parser (``python tests/test_cli_docs.py``)."""
    import os
    os.environ["COLUMNS"] = "80"
    sub = next(a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = DOC.read_text()
    for name, parser in sub.choices.items():
        pattern = rf"(### `wcnav {name}`\n\n```\n)(.*?)(```)"
        if re.search(pattern, text, re.S):
            text = re.sub(pattern, lambda m, parser=parser: m.group(1) + parser.format_help() + m.group(3), text, flags=re.S)
        else:
            text += f"\n### `wcnav {name}`\n\n```\n{parser.format_help()}```\n"
    DOC.write_text(text)


if __name__ == "__main__":
    regenerate()
