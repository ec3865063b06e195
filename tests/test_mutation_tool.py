"""The mutation audit's call map (mutation/callmap.py): which tests judge a mutant."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

# mutation/ is a tool of the repository, not of the installed package: found at the checkout's
# root, appended so that the installed wcnav still wins (CI installs it non-editable)
sys.path.append(str(Path(__file__).resolve().parent.parent))

from mutation.__main__ import _mappable  # noqa: E402
from mutation.callmap import FILES, OUT, innermost, selection_for  # noqa: E402
from mutation.modules import MODULES  # noqa: E402
from mutation.runtest import NO_TEST  # noqa: E402
from mutation.runtest import main as runtest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

MOD = '''LIMIT = 2.0


class Box:
    size = 3

    def grow(self, k=1):
        def inner(v):
            return v + k
        return [inner(v) * 2 for v in range(self.size + 1)]


def called(x):
    return x * LIMIT


def never(x):
    return x - 1
'''

TESTS = '''from mod import Box, called


def test_box():
    assert Box().grow()[0] == 2


def test_called():
    assert called(1.0) == 2.0


def test_nothing():
    assert True
'''


def _line(text: str) -> int:
    return next(i for i, s in enumerate(MOD.splitlines(), 1) if text in s)


def test_a_mutant_is_judged_by_the_innermost_function_that_holds_its_line():
    """Module and class constants run at import (None: the whole selection); a comprehension's line
    belongs to its function (its first iterable is evaluated there); a nested function's to itself.
    A default argument's line is the function's too (the class body evaluates it, but only calls
    of the function see it). Seen failing with the outermost holder taken (``max`` -> ``min`` of
    the depth: the default ``k=1`` went to the class body) and with comprehensions kept as their
    own code (``range(self.size + 1)`` was ``<listcomp>``'s)."""
    assert innermost(MOD, "mod.py", _line("LIMIT = 2.0")) is None
    assert innermost(MOD, "mod.py", _line("size = 3")) is None
    assert innermost(MOD, "mod.py", _line("return v + k")) == (_line("def inner"), "inner")
    assert innermost(MOD, "mod.py", _line("range(self.size + 1)")) == (_line("def grow"), "grow")
    assert innermost(MOD, "mod.py", _line("def grow(self, k=1)")) == (_line("def grow"), "grow")
    assert innermost(MOD, "mod.py", _line("return x - 1")) == (_line("def never"), "never")
    assert innermost(MOD, "mod.py", 3) is None                       # a blank line: no code holds it


def test_the_call_map_names_the_tests_that_call_each_function(tmp_path, monkeypatch):
    """A real pytest run with the plugin: each function's mutants go to the tests that called it,
    in run order; a function no test calls gets none (it survives unrun); import-time code the whole
    selection. Seen failing with the trace hook left on the collecting ``current`` (every call
    recorded under ``<collect>``: no test for ``called``)."""
    (tmp_path / "mod.py").write_text(MOD)
    (tmp_path / "test_mod.py").write_text(TESTS)
    out = tmp_path / "map.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp_path)]), **{OUT: str(out), FILES: "mod.py"})
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "mutation.callmap",
                           "test_mod.py"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    callmap = json.loads(out.read_text())
    assert callmap["order"] == ["test_mod.py::test_box", "test_mod.py::test_called", "test_mod.py::test_nothing"]
    monkeypatch.chdir(tmp_path)
    assert selection_for(callmap, "mod.py", _line("return x * LIMIT")) == ["test_mod.py::test_called"]
    assert selection_for(callmap, "mod.py", _line("return v + k")) == ["test_mod.py::test_box"]
    assert selection_for(callmap, "mod.py", _line("return x - 1")) == []
    assert selection_for(callmap, "mod.py", _line("LIMIT = 2.0")) is None


def test_a_mutant_no_test_calls_survives_and_says_so(tmp_path, capsys):
    """An empty selection is a survivor (exit 0, "no test calls the mutated code"), never a kill."""
    empty = tmp_path / "select.txt"
    empty.write_text("")
    assert runtest(["arrival", "--select", str(empty)]) == 0
    assert NO_TEST in capsys.readouterr().out


def test_modules_with_numba_kernels_are_never_mapped():
    """The trace hook cannot see a compiled kernel's lines: a map would call its mutants unrun."""
    assert not _mappable(MODULES["geometry"]) and not _mappable(MODULES["kinematics"])
    assert _mappable(MODULES["arbiter"]) and _mappable(MODULES["agent_api"])


def test_a_test_run_in_its_own_session_keeps_the_audits_niceness():
    """A mutant's test run, started (as Cosmic Ray starts it) in a new session at nice 7, sets its
    scheduler group to nice 7: with Linux's autogroup a new session is a group at nice 0 and the
    process's own nice would not yield the CPU to other jobs. Bug caught: ``keep_niceness`` not
    writing the group (the child reads ``nice 0``)."""
    import pytest
    if not Path("/proc/self/autogroup").exists():
        pytest.skip("no autogroup scheduling on this kernel")
    probe = subprocess.run([sys.executable, "-c", "open('/proc/self/autogroup', 'w').write('7')"],
                           capture_output=True, start_new_session=True, preexec_fn=lambda: os.nice(7))
    if probe.returncode != 0:
        pytest.skip("this user may not set its scheduler group's nice value")
    code = ("import sys; sys.path.append(sys.argv[1]); from mutation.runtest import keep_niceness; "
            "keep_niceness(); print(open('/proc/self/autogroup').read().split()[-1])")
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).resolve().parent.parent)],
                         capture_output=True, text=True, check=True, start_new_session=True,
                         preexec_fn=lambda: os.nice(7)).stdout.split()
    assert out == ["7"]


FORK = r'''
import json, os, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from mutation.forkserver import ForkServer
tree = Path(sys.argv[2])
spec = dict(paths=["mod.py"], tests=["test_mod.py"], numba=[], timeout=60)
server = ForkServer(tree, "mod", spec)
out = {"baseline": server.baseline()}
out["server_imported_mod"] = "mod" in sys.modules
out["server_preloaded_pytest"] = "_pytest.python" in sys.modules
src = tree / "mod.py"
text, stat = src.read_text(), src.stat()
src.write_text(text.replace("x * LIMIT", "x / LIMIT"))      # the same size, put back to the same time stamp
os.utime(src, ns=(stat.st_atime_ns, stat.st_mtime_ns))
out["mutant"] = server.run(spec["tests"], 60)[0]
src.write_text(text)
os.utime(src, ns=(stat.st_atime_ns, stat.st_mtime_ns))
out["restored"] = server.run(spec["tests"], 60)[0]
out["no_test"] = server.run([], 60)
t0 = time.monotonic()
out["timeout"] = server.run(["test_slow.py"], 2)
out["timeout_s"] = time.monotonic() - t0
out["busy"] = server.run(["test_busy.py"], 2)
out["nap"] = server.run(["test_nap.py"], 2)[0]
spec["tests"] = ["test_mod.py"]
out["mapped"] = server.baseline(tree / "map.json")
out["map"] = json.loads((tree / "map.json").read_text())
print(json.dumps(out))
'''


def test_the_fork_server_judges_the_mutant_on_disk_and_counts_a_timeout_as_killed(tmp_path):
    """``--fork``'s runner (mutation/forkserver.py) in a fresh interpreter on a small tree: the baseline
    passes and the server imports pytest but never the audited module; a mutant of the same size and
    time stamp as the file the baseline compiled (so its cached bytecode looks current) is killed, the
    file put back survives; an empty selection survives unrun; a selection still running at the
    timeout is killed with its process group, as Cosmic Ray counts it — the timeout is CPU seconds (a busy
    loop), with ten times that of wall time for one that blocks (a sleep; round 12), so a run slow only in
    wall time (a loaded machine) survives; seen failing with the wall-time timeout (the 4-s nap killed at
    2 s); with ``--callmap`` the baseline
    child records which test called which function. Seen failing with the mutated
    file's bytecode left in place (the mutant survived: the child ran the baseline's module) and with
    a timed-out child given exit status 0 (the timed-out mutant survived), and with the call map's
    environment not passed to the baseline child (no map written)."""
    (tmp_path / "mod.py").write_text(MOD)
    (tmp_path / "test_mod.py").write_text(TESTS)
    (tmp_path / "test_slow.py").write_text("import time\n\n\ndef test_slow():\n    time.sleep(60)\n")
    (tmp_path / "test_busy.py").write_text("def test_busy():\n    while True:\n        pass\n")
    (tmp_path / "test_nap.py").write_text("import time\n\n\ndef test_nap():\n    time.sleep(4)\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}   # the baseline writes .pyc
    done = subprocess.run([sys.executable, "-c", FORK, str(ROOT), str(tmp_path)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert done.returncode == 0, done.stdout + done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["baseline"] == 0
    assert not out["server_imported_mod"] and out["server_preloaded_pytest"]
    assert out["mutant"] is True and out["restored"] is False
    assert out["no_test"] == [False, NO_TEST]
    assert out["timeout"] == [True, "timeout"] and out["timeout_s"] < 55   # a sleep: the wall backstop, 10 x 2 s
    assert out["busy"] == [True, "timeout"]                                 # 2 s of CPU (round 12)
    assert out["nap"] is False          # 4 s of wall time but no CPU: a slow machine, not a hang (round 12)
    assert out["mapped"] == 0                                   # --callmap: the baseline child records the map
    assert out["map"]["order"] == ["test_mod.py::test_box", "test_mod.py::test_called", "test_mod.py::test_nothing"]
    assert ["mod.py", _line("def called"), "called"] in out["map"]["calls"]["test_mod.py::test_called"]


def test_the_private_trees_numba_cache_is_kept_only_while_no_wcnav_file_changed(tmp_path, monkeypatch):
    """A new session's copy of the tree keeps the last copy's compiled kernels (a cold cache is a minute
    or more of compilation a session) while every wcnav/ file has the size and time stamp it had then;
    an edited file drops the whole cache (a kernel that inlines another file's is not recompiled by
    Numba when only that file changes). Seen failing with the stamps' comparison left out (the
    cache outlived an edit)."""
    import mutation.__main__ as tool
    root = tmp_path / "repo"
    (root / "wcnav").mkdir(parents=True)
    (root / "wcnav" / "k.py").write_text("X = 1\n")
    (root / "README.md").write_text("r\n")
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    monkeypatch.setattr(tool, "ROOT", root)
    tree = tmp_path / "work" / "tree"
    tool._copy_tree(tree)
    (tree / ".mutation" / "numba").mkdir()
    (tree / ".mutation" / "numba" / "k.nbi").write_text("compiled")
    (root / "README.md").write_text("edited docs\n")                 # not a wcnav file: the cache stays
    tool._copy_tree(tree)
    assert (tree / ".mutation" / "numba" / "k.nbi").read_text() == "compiled"
    assert (tree / "wcnav" / "k.py").read_text() == "X = 1\n" and (tree / "README.md").read_text() == "edited docs\n"
    st = (root / "wcnav" / "k.py").stat()
    os.utime(root / "wcnav" / "k.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    tool._copy_tree(tree)
    assert not (tree / ".mutation" / "numba").exists()


def test_a_test_run_in_its_own_session_keeps_the_audits_group_niceness():
    """The audit niced by its scheduler group only (``echo 19 > /proc/self/autogroup``, process nice 0)
    passes the group's niceness on (``MUTATION_GROUP_NICE``) and each test run's new session takes it.
    Bug caught (seen in round 11): ``keep_niceness`` reading only the process's ``nice`` — the runs of a
    group-niced audit ran at nice 0 in their own groups, a full share of the CPU."""
    import pytest
    if not Path("/proc/self/autogroup").exists():
        pytest.skip("no autogroup scheduling on this kernel")
    code = ("import sys; sys.path.append(sys.argv[1]); from mutation.runtest import keep_niceness; "
            "keep_niceness(); print(open('/proc/self/autogroup').read().split()[-1])")
    out = subprocess.run([sys.executable, "-c", code, str(ROOT)], capture_output=True, text=True, check=True,
                         start_new_session=True, env=dict(os.environ, MUTATION_GROUP_NICE="6")).stdout.split()
    assert out == ["6"]


def test_a_test_run_has_no_pytest_timeout_of_its_own(tmp_path):
    """A selection run by the tool (the baseline, a mutant; both runners take ``pytest_args``) is not
    stopped by pytest-timeout's wall-time hang guard (``timeout`` in the project's ini: 1200 s):
    the tool times a mutant's run itself. Bug caught (round 12): at group niceness 19 at load 15–20
    one fixture of localization's selection took over 1200 s of wall time and its baseline failed
    ("the unmutated tree fails its selection: module skipped"; truth's the same way in round 9).
    Here an ini timeout of 1 s and a test that sleeps 1.5 s; seen failing without ``--timeout=0``."""
    pytest = __import__("pytest")
    pytest.importorskip("pytest_timeout")
    from mutation.runtest import pytest_args
    (tmp_path / "pytest.ini").write_text("[pytest]\ntimeout = 1\n")
    (tmp_path / "test_sleep.py").write_text("import time\n\n\ndef test_sleep():\n    time.sleep(1.5)\n")
    done = subprocess.run([sys.executable, "-m", "pytest", *pytest_args(["test_sleep.py"], [])], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
