"""The house's rules (docs/architecture.md), read off the source with ``ast``: which folder may
import which, no import cycle among modules, no private name used outside its module.

A newcomer's import that breaks a rule fails here with the module, the line and the rule, e.g.
``wcnav/agent/navigator.py:12 imports wcnav.world.physics: agent may import only config,
geometry``. Seen to fail: an ``import wcnav.world.kinematic`` added to agent/fuzzy.py, an
``import wcnav.execution.plan`` added to report/html.py, ``geometry._cast`` used in agent/route.py,
and a module-level ``from wcnav.config import load`` in config/families.py (a cycle)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PKG = ROOT / "wcnav"

# what each folder may import of wcnav (besides itself and the leaf modules below): data flows one
# way, config -> world/agent -> metrics -> logs -> report -> execution -> calibration -> cli
LEAVES = {"wcnav.paths", "wcnav.status", "wcnav.engines", "wcnav.stops", "wcnav.environment", "wcnav.jsonfile",
          "wcnav.__version__"}
MAY_IMPORT = {
    "geometry": set(),
    "config": {"geometry"},
    "world": {"config", "geometry"},
    "agent": {"config", "geometry"},
    "metrics": {"config", "geometry", "agent.protocol", "agent.kinematics"},
    "logs": {"config", "geometry", "world.truth", "agent.protocol", "metrics"},
    "report": {"config", "geometry", "agent.kinematics", "logs", "metrics"},
    "execution": {"config", "geometry", "world", "agent", "metrics", "logs", "report"},
    "calibration": {"config", "geometry", "world", "agent", "metrics", "execution"},
    "cli": {"config", "geometry", "world", "agent", "metrics", "logs", "report", "execution", "calibration"},
    "data": set(),
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def imports(path: Path, top_level_only: bool = False):
    """(line, imported module or module.name) for every import of wcnav in the file."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wcnav"):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                yield node.lineno, full if full in MODULES else node.module, a.name
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("wcnav"):
                    yield node.lineno, a.name, None


def folder(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in MAY_IMPORT else ""


def allowed(src: str, dst: str) -> bool:
    a, b = folder(src), folder(dst)
    if not a or a == b or dst in LEAVES or dst == "wcnav" or not b:
        return True
    rest = dst.split(".", 1)[1]
    return any(rest == r or rest.startswith(r + ".") for r in MAY_IMPORT[a])


@pytest.mark.parametrize("mod", sorted(m for m in MODULES if folder(m)))
def test_a_folder_imports_only_the_folders_below_it(mod):
    bad = [f"{MODULES[mod].relative_to(ROOT)}:{line} imports {dst}: {folder(mod)} may import only "
           f"{', '.join(sorted(MAY_IMPORT[folder(mod)])) or 'nothing of wcnav'}"
           for line, dst, _ in imports(MODULES[mod]) if not allowed(mod, dst)]
    assert not bad, "\n".join(bad)


def test_the_agent_never_imports_the_simulator_or_the_evaluation():
    """The mission's rule, spelled out: the agent sees only what the chair's sensors see."""
    for mod, path in MODULES.items():
        if folder(mod) == "agent":
            for line, dst, _ in imports(path):
                assert folder(dst) not in {"world", "execution", "metrics", "logs", "report", "calibration", "cli"}, \
                    f"{path.relative_to(ROOT)}:{line} imports {dst}"


def test_no_import_cycle_among_modules():
    """Module-level imports form no cycle (imports inside functions are not allowed to hide one
    either: see the next test)."""
    graph = {m: {dst for _, dst, _ in imports(p, top_level_only=True) if dst in MODULES and dst != m}
             for m, p in MODULES.items()}
    # a package's __init__ is imported before its submodules: an edge to a submodule implies the package
    for m in list(graph):
        for dst in list(graph[m]):
            parent = dst.rsplit(".", 1)[0]
            if parent in MODULES and parent != m and not m.startswith(parent + "."):
                graph[m].add(parent)
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(n):] + [n]))
            if n not in state:
                visit(n)
        path.pop()
        state[m] = 2
    for m in sorted(graph):
        if m not in state:
            visit(m)


# imports inside a function that are allowed, and why (docs/architecture.md): optional or heavy
# third-party packages are not wcnav's; of wcnav's own modules only these
DEFERRED = {
    "wcnav": "the package root is the public API (load, make_agent, run): importing any wcnav module must not "
             "import MuJoCo, which must first see MUJOCO_GL",
    "wcnav.agent.stacks": "the Kalman agents' filters (agent.localizers.kalman) import filterpy and scipy.stats, 67 MB "
                          "of a run's memory: imported when such an agent is built, not by the other agents' runs",
}


def test_no_wcnav_import_inside_a_function_but_the_api_facade():
    bad = []
    for mod, path in MODULES.items():
        if mod in DEFERRED:
            continue
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in top:
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
                if any(n.startswith("wcnav") for n in names) and not _in_type_checking(tree, node):
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {names[0]} inside a function")
    assert not bad, "\n".join(bad)


def _in_type_checking(tree, target) -> bool:
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            if any(n is target for n in ast.walk(node)):
                return True
    return False


def test_no_private_name_is_used_outside_its_module():
    bad = []
    for path in MODULES.values():
        tree = ast.parse(path.read_text())
        aliases = {}
        for line, dst, name in imports(path):
            if name and name.startswith("_") and not name.startswith("__"):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {name} from {dst}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wcnav"):
                for a in node.names:
                    if f"{node.module}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("wcnav") and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    assert not bad, "\n".join(bad)
