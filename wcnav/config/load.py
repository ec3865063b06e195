"""Loading scenario and suite files: TOML, ``--set`` overrides, shipped names, generation of a
family's member, the stable hash, TOML out."""
from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import ValidationError

from wcnav import paths
from wcnav.config import families
from wcnav.config.agent import AgentSettings, BeamModel, Lane, Safety, Tracks
from wcnav.config.base import ConfigError, one_line
from wcnav.config.scenario import NAVIGATION_CRITERIA, MetricsParams, Scenario
from wcnav.config.suite import Suite

AGREEMENT = ("agreement", "agreement_window", "agreement_tolerance", "agreement_echoes")
ECHO_DEPTH = ("echo_depth", "echo_layer")             # the layers behind an echo (wcnav.agent.echoes)
ESCAPE = ("reverse_limit", "free_way", "own_reason", "side_recheck",
          "side_recheck_once")   # escape and its hold
WALL = ("wall_band", "blocked_speed", "free_time", "side_memory", "arc_radius")   # wall band ... tight arcs
PINCH = ("pinch", "pinch_floor", "pinch_lateral")   # the blind sides' gap to a wall (wcnav.agent.safety)


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``1.5``, ``true``, ``[1, 2]``, ``"s"``), else a plain string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict, overrides: dict[str, Any] | None, source: str) -> dict:
    """Set dotted keys (``agent.localization.particles``) in a copy of raw scenario data."""
    data = copy.deepcopy(data)
    for key, value in (overrides or {}).items():
        if isinstance(value, str):
            value = parse_value(value)
        node: Any = data
        parts = key.split(".")
        for p in parts[:-1]:
            if isinstance(node, list):
                try:
                    node = node[int(p)]
                    continue
                except (ValueError, IndexError):
                    raise ConfigError(f"{source}: {key}: no such element") from None
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, (dict, list)):
                raise ConfigError(f"{source}: {key}: {p} is not a table")
            node = nxt
        if isinstance(node, list):
            raise ConfigError(f"{source}: {key}: cannot set an element of a list this way")
        node[parts[-1]] = value
    return data


def parse_set_args(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set {item}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: TOML syntax error: {e}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text (UTF-8) TOML file") from None


def resolve(name_or_path: str | Path, kind: Literal["scenario", "suite"]) -> Path:
    """A shipped name (``paper-fig5``) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or "/" in str(name_or_path):
        return p
    found = paths.shipped(kind, str(name_or_path))
    if found is None:
        names = ", ".join(paths.shipped_names(kind))
        raise ConfigError(f"{name_or_path}: no such {kind} (shipped: {names})")
    return found


def scenario_from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ConfigError(one_line(source, e)) from None


def load_scenario(scenario: str | Path | Scenario, overrides: dict[str, Any] | None = None,
                  seed: int | None = None) -> Scenario:
    """Load, override, (for generator families, generate with ``seed``) and validate a scenario."""
    if isinstance(scenario, Scenario):
        pending = scenario.generator is not None and scenario.generated_seed is None and seed is not None
        if not overrides and not pending:
            return scenario
        data, source = scenario.model_dump(by_alias=True, mode="json"), scenario.name
    else:
        path = resolve(scenario, "scenario")
        data, source = read_toml(path), str(path)
    data = apply_overrides(data, overrides, source)
    gen = data.get("generator")
    if gen and seed is not None and data.get("generated_seed") is None:
        try:
            data = families.generate(data, seed)
        except (ValidationError, ValueError) as e:
            if isinstance(e, ValidationError):
                raise ConfigError(one_line(source, e)) from None
            raise ConfigError(f"{source}: generator: {e}") from None
    return scenario_from_dict(data, source)


def load_suite(suite: str | Path) -> tuple[Suite, Path]:
    path = resolve(suite, "suite")
    data = read_toml(path)
    try:
        s = Suite.model_validate(data)
    except ValidationError as e:
        raise ConfigError(one_line(str(path), e)) from None
    return s, path


def config_hash(scenario: Scenario) -> str:
    """sha256 of the resolved scenario as canonical JSON (sorted keys, no whitespace).

    ``agent.kind`` and ``agent.params`` at their defaults ("paper", empty) are left out, so that a
    scenario hashes as it did before agents could be chosen; so are the ``[metrics]`` table at its
    defaults, the navigation ``[pass]`` criteria while unset, an empty ``floor.regions``, and
    ``people`` (with the generator's ``people``, ``behaviour``, ``detour`` and
    ``max_collisions_people``, and each person's ``detour``) while empty or unset, ``agent.lane``
    at its defaults, ``agent.localization.free_space``,
    ``.recovery``, ``.update_min`` and ``.beam.skip_error_threshold`` while unset, and
    ``beam.skip_window``, ``beam.edge_blur``, ``safety.agreement*``, ``safety.echo_depth`` /
    ``echo_layer``, ``safety.reverse_limit``, ``safety.tracks``, ``safety.pinch`` / ``pinch_floor``,
    ``dvz.goal_behind``, ``dvz.pivot_limit`` and ``episode.wait_near`` at their defaults (they came later too);
    ``agent.localization.motion_noise_from`` is never hashed (the values it sets are)."""
    data = scenario.model_dump(by_alias=True, mode="json")
    if data["agent"]["kind"] == "paper" and not data["agent"]["params"]:
        del data["agent"]["kind"], data["agent"]["params"]
    del data["agent"]["process"]                        # where it runs, not what it is
    if data["agent"]["step_timeout"] == AgentSettings.model_fields["step_timeout"].default:
        del data["agent"]["step_timeout"]
    if data["metrics"] == MetricsParams().model_dump(mode="json"):
        del data["metrics"]
    if not data["floor"]["regions"]:                      # terrain came later too
        del data["floor"]["regions"]
    if not data["people"]:
        del data["people"]
    # the motion noise's values are what a run computes with; where they came from is not hashed
    del data["agent"]["localization"]["motion_noise_from"]
    if data["agent"]["localization"]["free_space"] is None:   # the map prior came later too
        del data["agent"]["localization"]["free_space"]
    if data["agent"]["localization"]["recovery"] is None:   # augmented MCL came later too
        del data["agent"]["localization"]["recovery"]
    if data["agent"]["localization"]["update_min"] is None:   # the motion gate came later too
        del data["agent"]["localization"]["update_min"]
    if data["agent"]["lane"] == Lane().model_dump(mode="json"):   # the lane came later too
        del data["agent"]["lane"]
    elif data["agent"]["lane"]["wait_filter"] is None:   # and the wait's filter after it
        del data["agent"]["lane"]["wait_filter"]
    beam = data["agent"]["localization"]["beam"]
    if beam["skip_error_threshold"] is None:             # the gate's fallback came later too
        del beam["skip_error_threshold"]
    if beam["skip_window"] == BeamModel.model_fields["skip_window"].default:
        del beam["skip_window"]
    if beam["edge_blur"] == BeamModel.model_fields["edge_blur"].default:   # the soft edge came later too
        del beam["edge_blur"]
    if not data["episode"]["wait_near"]:                 # waiting beside people came later too
        del data["episode"]["wait_near"]
    if not data["agent"]["dvz"]["goal_behind"]:          # the goal-behind rule came later too
        del data["agent"]["dvz"]["goal_behind"]
    if not data["agent"]["dvz"]["pivot_limit"]:          # the pivot's limit came later too
        del data["agent"]["dvz"]["pivot_limit"]
    safety = data["agent"]["safety"]
    if safety["tracks"] == Tracks().model_dump(mode="json"):   # the tracks came later too
        del safety["tracks"]
    if not data["agent"]["replan_unseen"]:               # the stuck re-plan without memory came later too
        del data["agent"]["replan_unseen"]
    for k in (*AGREEMENT, *ECHO_DEPTH, *ESCAPE, *WALL, *PINCH):   # agreement ... pinch: later too
        if safety[k] == Safety.model_fields[k].default:
            del safety[k]
    for k in ("people", "behaviour", "detour"):
        if data.get("generator") and data["generator"].get(k) is None:
            data["generator"].pop(k, None)
    for person in data.get("people", []):              # the people's detour came later too
        if person.get("detour") is None:
            person.pop("detour", None)
    for k in (*NAVIGATION_CRITERIA, "max_collisions_people"):
        if data["pass"].get(k) is None:
            data["pass"].pop(k, None)
    blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def to_toml(scenario: Scenario) -> str:
    data = scenario.model_dump(by_alias=True, mode="json", exclude_none=True)
    return tomli_w.dumps(data)


def suite_scenario_ref(name: str, suite_path: Path) -> str:
    """A suite's scenario entry: a shipped name as it is, a path made absolute against the suite file."""
    p = Path(name)
    if p.suffix == ".toml" or "/" in name:
        return str(p if p.is_absolute() else (suite_path.parent / p).resolve())
    return name
