"""Where the shipped files live: ``models/`` and ``suites/`` (packaged as ``wcnav.models`` and
``wcnav.suites``; in a source checkout, the folders at the top of the repository)."""
from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def _root(name: str) -> Path:
    installed = _PKG / name          # not present: setuptools maps wcnav.<name> to ./<name>
    if installed.is_dir():
        return installed
    try:
        import importlib.util
        spec = importlib.util.find_spec(f"wcnav.{name}")
        if spec and spec.submodule_search_locations:
            return Path(list(spec.submodule_search_locations)[0])
    except ModuleNotFoundError:
        pass
    return _PKG.parent / name


def models_dir() -> Path:
    return _root("models")


def suites_dir() -> Path:
    return _root("suites")


def data_dir() -> Path:
    return _PKG / "data"


def _folder(kind: str) -> Path:
    return suites_dir() / "scenarios" if kind == "scenario" else suites_dir()


def shipped_names(kind: str) -> list[str]:
    return sorted(p.stem for p in _folder(kind).glob("*.toml"))


def shipped(kind: str, name: str) -> Path | None:
    p = _folder(kind) / f"{name}.toml"
    return p if p.is_file() else None
