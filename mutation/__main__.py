"""Mutation audit: ``python -m mutation [--full KEY ...] [--sample N] [--budget-min M]``.

Cosmic Ray's operators make one mutant at a time on disk in a private copy of the source tree
(never in the checkout) and run that module's fast test selection (the golden test excluded); a
failing selection kills the mutant. Numba's on-disk cache does not notice a change in a kernel of
another file that a kernel inlines or calls, so each run gets the cache entries of the mutated
module and of the modules whose kernels depend on it deleted first (``mutation/runtest.py``).
Sessions are Cosmic Ray work databases under ``.mutation/`` and resume where they stopped.
``--fork`` runs each mutant in a forked child of a process that imported the third-party stack once
(``mutation/forkserver.py``) instead of a fresh pytest process: the same verdicts, a fraction of the time.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import resource
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from unittest import mock

from mutation.callmap import selection_for
from mutation.forkserver import ForkServer
from mutation.modules import MODULES, audited
from mutation.runtest import GROUP_NICE, NO_TEST, group_nice

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / ".mutation"


def _copy_tree(tree: Path) -> None:
    """A private copy of the tracked (and new, unignored) files: the mutants never touch the checkout.
    The copy's Numba cache (``tree/.mutation``) is kept from the last copy only if every file of wcnav/
    has the same size and time stamp as then (copy2 keeps the checkout's): a cold cache costs a minute
    or more of compilation, and an edited file would leave kernels that inline it stale."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    stamps = json.dumps({n: [(ROOT / n).stat().st_mtime_ns, (ROOT / n).stat().st_size] for n in files
                         if n.startswith("wcnav/") and (ROOT / n).is_file()}, sort_keys=True)
    cache, kept = tree / ".mutation", tree.parent / "tree-cache"
    if kept.exists():
        shutil.rmtree(kept)
    if (cache / "stamps.json").exists() and (cache / "stamps.json").read_text() == stamps:
        cache.rename(kept)
    if tree.exists():
        shutil.rmtree(tree)
    for name in files:
        src = ROOT / name
        if src.is_file():
            dst = tree / name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    if kept.exists():
        kept.rename(cache)
    cache.mkdir(parents=True, exist_ok=True)
    (cache / "stamps.json").write_text(stamps)


def _equivalents() -> list[dict]:
    with open(Path(__file__).parent / "equivalent.toml", "rb") as f:
        return tomllib.load(f).get("mutant", [])


def _judged(key: str, line: str, operator: str, judged: list[dict]) -> dict | None:
    for j in judged:
        if j["module"] == key and j["line"].strip() == line.strip() and operator.startswith(j["operator"]):
            return j
    return None


def main(argv: list[str] | None = None) -> int:
    from cosmic_ray.commands.init import init
    from cosmic_ray.mutating import mutate_and_test
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    ap = argparse.ArgumentParser(prog="python -m mutation", description=__doc__.splitlines()[0])
    ap.add_argument("--modules", nargs="*", default=list(MODULES), help="module keys (default: all)")
    ap.add_argument("--full", nargs="*", default=[], help="keys whose every mutant runs")
    ap.add_argument("--sample", type=int, default=15, help="mutants drawn per other module (default 15)")
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--tag", default="", help="a second session of the same modules (another sample): "
                    "its databases are .mutation/KEY-TAG.sqlite")
    ap.add_argument("--budget-min", type=float, default=60.0, help="stop scheduling after this many minutes")
    ap.add_argument("--fresh", action="store_true", help="drop the sessions and start again")
    ap.add_argument("--report", action="store_true", help="only summarize the sessions")
    ap.add_argument("--rerun-survivors", action="store_true",
                    help="run the surviving mutants again first (after a test was added for them)")
    ap.add_argument("--callmap", action="store_true",
                    help="judge each mutant by the tests that call its function only (mutation/callmap.py; "
                         "modules without Numba kernels)")
    ap.add_argument("--count", action="store_true", help="only count the audited mutants of each module")
    ap.add_argument("--fork", action="store_true",
                    help="each mutant in a forked child of one process holding the imports (mutation/forkserver.py)")
    ap.add_argument("--work", default=str(WORK),
                    help="the sessions' directory and its private tree (default .mutation)")
    args = ap.parse_args(argv)
    unknown = [k for k in args.modules + args.full if k not in MODULES]
    if unknown:
        print(f"python -m mutation: unknown module key(s) {unknown}; known: {sorted(MODULES)}", file=sys.stderr)
        return 2
    if args.count:
        return _count(args.modules)
    os.environ[GROUP_NICE] = str(group_nice())        # each old-style test run's new session keeps it
    work = Path(args.work).resolve()
    tree = work / "tree"
    work.mkdir(exist_ok=True)
    if args.fresh:
        for db in work.glob("*.sqlite"):
            db.unlink()
    if not args.report:
        _copy_tree(tree)
    os.chdir(tree if tree.exists() else ROOT)
    start = time.monotonic()
    rng = random.Random(args.seed)
    judged = _equivalents()
    summary = {}
    for key in args.modules:
        spec = MODULES[key]
        db_path = work / (f"{key}-{args.tag}.sqlite" if args.tag else f"{key}.sqlite")
        new = not db_path.exists()
        with use_db(str(db_path), WorkDB.Mode.create) as db:
            if new:
                init([Path(p) for p in spec["paths"]], db, {})
                items = list(db.work_items)
                dropped = [w for w in items if not audited(w.mutations[0].operator_name)]
                db.set_multiple_results([w.job_id for w in dropped], WorkResult(worker_outcome=WorkerOutcome.SKIPPED,
                                                                                 output="operator not audited"))
                rest = sorted((w for w in items if audited(w.mutations[0].operator_name)),
                              key=lambda w: (str(w.mutations[0].module_path), w.mutations[0].operator_name,
                                             w.mutations[0].occurrence))
                if key not in args.full and len(rest) > args.sample:
                    chosen = {w.job_id for w in rng.sample(rest, args.sample)}
                    db.set_multiple_results([w.job_id for w in rest if w.job_id not in chosen],
                                            WorkResult(worker_outcome=WorkerOutcome.SKIPPED, output="not sampled"))
            command = f"{sys.executable} -m mutation.runtest {key}"
            mapped = args.callmap and _mappable(spec)
            if args.callmap and not mapped:
                print(f"[{key}] Numba kernels: no call map, every mutant runs the whole selection", flush=True)
            map_path = db_path.with_suffix(".callmap.json")
            server = ForkServer(tree, key, spec) if args.fork else None
            if not args.report and (args.rerun_survivors or any(True for _ in db.pending_work_items)):
                t0 = time.monotonic()
                if server is not None:
                    failed = server.baseline(map_path if mapped else None) != 0
                else:
                    failed = subprocess.call(command.split() + (["--map", str(map_path)] if mapped else [])) != 0
                if failed:
                    print(f"[{key}] the unmutated tree fails its selection: module skipped", flush=True)
                    summary[key] = _summarize(key, db, judged)
                    continue
                print(f"[{key}] baseline passes ({time.monotonic() - t0:.0f} s)", flush=True)
            todo = list(db.pending_work_items)
            if args.rerun_survivors:
                results = dict(db.results)
                todo = [w for w in db.work_items if results.get(w.job_id) is not None
                        and results[w.job_id].test_outcome == "survived"] + todo
            for item in todo:
                if args.report or (time.monotonic() - start) / 60 > args.budget_min:
                    break
                m = item.mutations[0]
                t0, cpu0 = time.monotonic(), _children_cpu()
                run, note, tests = command, "", spec["tests"]
                if mapped:
                    chosen = selection_for(json.loads(map_path.read_text()), str(m.module_path), m.start_pos[0])
                    if chosen is not None:
                        select = work / f"select-{key}.txt"
                        select.write_text("".join(t + "\n" for t in chosen))
                        run, note, tests = f"{command} --select {select}", f", {len(chosen)} tests", chosen
                if server is not None:
                    result = _forked(server, item.mutations, tests, spec["timeout"])
                else:
                    result = mutate_and_test(item.mutations, run, spec["timeout"])
                db.set_result(item.job_id, result)
                outcome = (result.test_outcome or result.worker_outcome).value
                print(f"[{key}] {m.module_path}:{m.start_pos[0]} {m.operator_name}#{m.occurrence}: "
                      f"{outcome} ({time.monotonic() - t0:.0f} s, cpu {_children_cpu() - cpu0:.1f} s{note})",
                      flush=True)
            summary[key] = _summarize(key, db, judged)
    out = work / (f"summary-{args.tag}.json" if args.tag else "summary.json")
    out.write_text(json.dumps(summary, indent=1))
    _print(summary)
    return 0


def _children_cpu() -> float:
    """CPU seconds of every finished child and its finished descendants: a mutant's cost apart from the load."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _forked(server: ForkServer, mutations, tests: list[str], timeout: float):
    """Cosmic Ray's own mutate-and-test (the mutant on disk, its diff, its errors), its test command a
    forked child of the server instead of a process."""
    import cosmic_ray.mutating
    from cosmic_ray.work_item import TestOutcome

    def run_tests(command, timeout):
        killed, output = server.run(tests, timeout)
        return (TestOutcome.KILLED if killed else TestOutcome.SURVIVED), output

    with mock.patch.object(cosmic_ray.mutating, "run_tests", run_tests):
        return cosmic_ray.mutating.mutate_and_test(mutations, "fork", timeout)


def _mappable(spec: dict) -> bool:
    """A call map sees Python code only: not a module with Numba kernels (their lines run compiled)."""
    return not spec["numba"] and not any("njit" in (ROOT / p).read_text() for p in spec["paths"])


def _count(keys: list[str]) -> int:
    """The audited mutants of each module, per file (Cosmic Ray's init in a scratch database)."""
    import tempfile

    from cosmic_ray.commands.init import init
    from cosmic_ray.work_db import WorkDB, use_db

    total = 0
    with tempfile.TemporaryDirectory() as d:
        for key in keys:
            with use_db(str(Path(d) / f"{key}.sqlite"), WorkDB.Mode.create) as db:
                init([ROOT / p for p in MODULES[key]["paths"]], db, {})
                per = {p: 0 for p in MODULES[key]["paths"]}
                for w in db.work_items:
                    if audited(w.mutations[0].operator_name):
                        per[str(Path(w.mutations[0].module_path).relative_to(ROOT))] += 1
            total += sum(per.values())
            print(f"{key:16s} {sum(per.values()):5d}  " + ", ".join(f"{p} {n}" for p, n in per.items()), flush=True)
    print(f"total            {total:5d}")
    return 0


def _original_line(diff: str | None) -> str | None:
    """The mutated line as it was, from the mutant's diff (the file may have changed since)."""
    for line in (diff or "").splitlines():
        if line.startswith("-") and not line.startswith("---"):
            return line[1:]
    return None


def _summarize(key: str, db, judged: list[dict]) -> dict:
    names = ("killed", "survived", "equivalent", "pending", "sampled_out", "not_audited", "no_test", "uncalled")
    counts = dict.fromkeys(names, 0)
    survivors = []
    results = dict(db.results)
    for item in db.work_items:
        r = results.get(item.job_id)
        m = item.mutations[0]
        if r is None:
            counts["pending"] += 1
            continue
        if r.worker_outcome == "skipped":
            counts["not_audited" if r.output == "operator not audited" else "sampled_out"] += 1
            continue
        if r.worker_outcome == "no-test":
            counts["no_test"] += 1
            continue
        if r.is_killed:
            counts["killed"] += 1
            continue
        line = _original_line(r.diff) or Path(m.module_path).read_text().splitlines()[m.start_pos[0] - 1]
        j = _judged(key, line, m.operator_name, judged)
        if j is not None and j.get("verdict") == "equivalent":
            counts["equivalent"] += 1
            continue
        counts["survived"] += 1
        if NO_TEST in (r.output or ""):
            counts["uncalled"] += 1
        survivors.append({"uncalled": NO_TEST in (r.output or ""), "where": f"{m.module_path}:{m.start_pos[0]}",
                          "operator": m.operator_name,
                          "occurrence": m.occurrence, "line": line.strip(),
                          "verdict": j.get("verdict") if j else "unjudged",
                          "reason": j.get("reason") if j else "", "diff": r.diff})
    run = counts["killed"] + counts["survived"]
    return {"counts": counts, "score": round(counts["killed"] / run, 3) if run else None, "survivors": survivors}


def _print(summary: dict) -> None:
    k = sum(s["counts"]["killed"] for s in summary.values())
    s_ = sum(s["counts"]["survived"] for s in summary.values())
    e = sum(s["counts"]["equivalent"] for s in summary.values())
    for key, s in summary.items():
        c = s["counts"]
        print(f"{key:16s} killed {c['killed']:4d}  survived {c['survived']:3d}  equivalent {c['equivalent']:3d}  "
              f"pending {c['pending']:4d}  sampled-out {c['sampled_out']:4d}  score {s['score']}")
        for v in s["survivors"]:
            uncalled = " (no test calls it)" if v.get("uncalled") else ""
            print(f"    SURVIVED{uncalled} {v['where']} {v['operator']}#{v['occurrence']} [{v['verdict']}]: "
                  f"{v['line']}")
    if k + s_:
        print(f"total: {k} killed of {k + s_} non-equivalent mutants run ({k / (k + s_):.1%}); {e} equivalent")
    return None


if __name__ == "__main__":
    sys.exit(main())
