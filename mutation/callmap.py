"""Which tests call which functions of the audited files (``python -m mutation --callmap``).

The baseline run loads this as a pytest plugin (``-p mutation.callmap``): a trace hook records,
for each test, the functions of the audited files it called (the ``call`` events of their code
objects; collection counts as ``<collect>``). A mutant is then judged by the tests that called the
innermost function holding its line, in the selection's order; a mutant in code that runs at
import (a module or class body) by the whole selection; a mutant in a function no test calls by
no test: it survives without a run. Python code only: a Numba kernel's lines run compiled, where
no trace hook sees them, so modules with kernels are never mapped. A test that runs the module
in a subprocess is not seen either: its mutants are judged by fewer tests, never more.
"""
from __future__ import annotations

import inspect
import json
import os
import sys
import threading
from pathlib import Path
from types import CodeType

import pytest

OUT, FILES = "MUTATION_CALLMAP_OUT", "MUTATION_CALLMAP_FILES"


_INLINE = ("<listcomp>", "<setcomp>", "<dictcomp>", "<genexpr>")


def _codes(code: CodeType, parent: CodeType | None = None, depth: int = 0):
    yield code, parent, depth
    for c in code.co_consts:
        if isinstance(c, CodeType):
            yield from _codes(c, code, depth + 1)


def innermost(source: str, filename: str, line: int) -> tuple[int, str] | None:
    """(first line, name) of the innermost function whose code holds ``line`` (a comprehension's
    is its enclosing function's: its first iterable is evaluated there); None if that code is a
    module or class body (it runs at import), or if no code holds the line."""
    codes = list(_codes(compile(source, filename, "exec")))
    held = [(d, c, p) for c, p, d in codes if line in {n for _, _, n in c.co_lines()}]
    if not held:
        return None
    _, code, parent = max(held, key=lambda h: h[0])
    parents = {id(c): p for c, p, _ in codes}
    while code.co_name in _INLINE and parent is not None:
        code, parent = parent, parents[id(parent)]
    if not code.co_flags & inspect.CO_NEWLOCALS:
        return None
    return code.co_firstlineno, code.co_name


def selection_for(callmap: dict, path: str, line: int) -> list[str] | None:
    """The test ids, in run order, that called the innermost function holding ``path``:``line``;
    None for the whole selection (import-time code)."""
    where = innermost(Path(path).read_text(), path, line)
    if where is None:
        return None
    key = [path, *where]
    return [t for t in callmap["order"] if key in callmap["calls"].get(t, [])]


class _Recorder:
    def __init__(self, files: list[str], out: str):
        self.files = {os.path.abspath(f): f for f in files}
        self.out, self.current = out, "<collect>"
        self.calls: dict[str, set[tuple[str, int, str]]] = {}
        self.order: list[str] = []
        sys.settrace(self._trace)
        threading.settrace(self._trace)

    def _trace(self, frame, event, arg) -> None:
        """The global trace function: called at each Python call only (it returns None: no line events)."""
        f = self.files.get(frame.f_code.co_filename)
        if f is not None:
            self.calls.setdefault(self.current, set()).add((f, frame.f_code.co_firstlineno, frame.f_code.co_name))

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(self, item, nextitem):
        self.current = item.nodeid
        self.order.append(item.nodeid)
        yield
        self.current = "<between>"

    def pytest_sessionfinish(self, session, exitstatus) -> None:
        sys.settrace(None)
        threading.settrace(None)  # type: ignore[arg-type]
        Path(self.out).write_text(json.dumps({"order": self.order, "calls": {
            t: sorted(list(c) for c in cs) for t, cs in self.calls.items()}}))


def pytest_configure(config) -> None:
    if os.environ.get(OUT):
        config.pluginmanager.register(_Recorder(os.environ[FILES].split(os.pathsep), os.environ[OUT]),
                                      "mutation-callmap")
