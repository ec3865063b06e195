"""A non-editable install carries every subpackage: the explicit package list in pyproject.toml
names each folder of wcnav/ that has an __init__.py (a new subpackage left out of it installs
without its modules, and only a fresh `pip install .` would notice)."""
import tomllib
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_every_subpackage_is_in_the_package_list():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "wcnav").rglob("__init__.py")}
    assert found - listed == set(), f"pyproject.toml [tool.setuptools] packages misses {sorted(found - listed)}"
