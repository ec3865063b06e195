"""An installed distribution written by hand, for the tests of agent discovery (entry points)."""
from __future__ import annotations

from pathlib import Path


def installed(site: Path, name: str, entry_points: str = "", version: str = "1.0", record: str | None = None) -> None:
    """``site/<name>-<version>.dist-info``: METADATA naming ``name`` and ``version``, and
    ``entry_points.txt`` and ``RECORD`` when given (put ``site`` on sys.path to install it)."""
    d = site / f"{name.replace('-', '_')}-{version}.dist-info"
    d.mkdir()
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    if entry_points:
        (d / "entry_points.txt").write_text(entry_points)
    if record is not None:
        (d / "RECORD").write_text(record)
