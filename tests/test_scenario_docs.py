"""docs/scenarios.md documents the scenario and suite files as the pydantic schema in
wcnav.config defines them: the tables are generated from the schema, and this test fails when
they differ (regenerate with ``python tests/test_scenario_docs.py``)."""
from __future__ import annotations

import json
import typing
from pathlib import Path

from pydantic import BaseModel

from wcnav import config

DOC = Path(__file__).parents[1] / "docs" / "scenarios.md"
MARK = "<!-- generated from wcnav.config by tests/test_scenario_docs.py: do not edit below -->\n"


def _models(annotation) -> list[type[BaseModel]]:
    """The pydantic models a field holds (itself, or the items of a list, or an optional one)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out = []
    for a in typing.get_args(annotation):
        out += [m for m in _models(a) if m not in out]
    return out


def _type(prop: dict, defs: dict) -> str:
    if "$ref" in prop:
        return "table"
    if "anyOf" in prop:
        kinds = [_type(p, defs) for p in prop["anyOf"] if p.get("type") != "null"]
        return " or ".join(kinds) + (" (optional)" if len(kinds) < len(prop["anyOf"]) else "")
    if "enum" in prop or "const" in prop:
        return " \\| ".join(json.dumps(v) for v in prop.get("enum", [prop.get("const")]))
    t = prop.get("type")
    bounds = []
    for key, sym in (("exclusiveMinimum", ">"), ("minimum", "≥"), ("exclusiveMaximum", "<"), ("maximum", "≤")):
        if key in prop:
            bounds.append(f"{sym} {prop[key]}")
    if t == "array":
        if "prefixItems" in prop:
            items = [_type(p, defs) for p in prop["prefixItems"]]
            t = f"[{', '.join(items)}]" if len(set(items)) > 1 else f"{len(items)} × {items[0]}"
        else:
            t = f"array of {_type(prop.get('items', {}), defs)}"
    elif t == "object":
        t = "table"
    return (t or "any") + (f" ({', '.join(bounds)})" if bounds else "")


def _toml(v) -> str:
    """``v`` as an inline TOML value."""
    if isinstance(v, BaseModel):
        v = v.model_dump(by_alias=True, mode="json")
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return repr(v)


def _default(field) -> str:
    if field.is_required():
        return "required"
    v = field.get_default(call_default_factory=True)
    if v is None:
        return "none"
    if isinstance(v, BaseModel):
        return ""
    return f"`{_toml(v)}`"


def _section(model: type[BaseModel], title: str, level: int, out: list[str]) -> None:
    schema = model.model_json_schema(by_alias=True)
    props, defs = schema.get("properties", {}), schema.get("$defs", {})
    out += [f"{'#' * level} {title}", ""]
    if model.__doc__ and model.__doc__ != BaseModel.__doc__ and not model.__doc__.startswith(model.__name__ + "("):
        out += [" ".join(model.__doc__.split()), ""]
    out += ["| key | type | default | meaning |", "|---|---|---|---|"]
    nested = []
    for name, field in model.model_fields.items():
        key = field.alias or name
        sub = _models(field.annotation)
        kind = _type(props.get(key, {}), defs)
        if sub:
            listed = typing.get_origin(field.annotation) is list
            kind = "array of tables" if listed else ("table (optional)" if "optional" in kind else "table")
            nested.append((key, sub, listed))
        desc = (field.description or "").replace("|", "\\|")
        out.append(f"| `{key}` | {kind} | {_default(field)} | {desc} |")
    out.append("")
    for key, sub, listed in nested:
        path = f"{title.strip('`[]')}.{key}" if level > 2 else key
        if len(sub) == 1:
            _section(sub[0], f"`[[{path}]]`" if listed else f"`[{path}]`", level + 1, out)
        else:
            out += [f"{'#' * (level + 1)} `[[{path}]]`", "", "One of (by `kind`):", ""]
            for m in sub:
                kind_field = m.model_fields["kind"].default
                _section(m, f'`[[{path}]]` with `kind = "{kind_field}"`', level + 2, out)


def generate() -> str:
    out: list[str] = []
    _section(config.Scenario, "Scenario file", 2, out)
    _section(config.Suite, "Suite file", 2, out)
    return "\n".join(out).rstrip() + "\n"


def test_docs_scenarios_md_is_the_schema():
    text = DOC.read_text()
    assert MARK in text, f"{DOC}: the generated part's marker is missing"
    assert text.split(MARK, 1)[1] == generate(), \
        "docs/scenarios.md differs from wcnav.config's schema: run `python tests/test_scenario_docs.py`"


def test_every_field_of_the_schema_is_documented():
    """Every key of every model reachable from Scenario and Suite has a row (no silent omission)."""
    text = DOC.read_text().split(MARK, 1)[1]
    seen, todo = set(), [config.Scenario, config.Suite]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        for name, field in m.model_fields.items():
            assert f"| `{field.alias or name}` |" in text, (m.__name__, name)
            todo += _models(field.annotation)
    assert {config.Chair, config.ChairErrors, config.Wall, config.Box, config.Cylinder, config.DVZ} <= seen


def regenerate() -> None:
    text = DOC.read_text() if DOC.exists() else MARK
    head = text.split(MARK, 1)[0] if MARK in text else text
    DOC.write_text(head + MARK + generate())


if __name__ == "__main__":
    regenerate()
