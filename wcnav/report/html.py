"""``report.html``: one self-contained page per suite and per run (inline SVG, PNG, CSS and JS;
no network), for people judging a batch of runs by looking.

The suite page (``RESULTS_DIR/report.html``): name, description, time, versions and environment;
the failures and infrastructure errors first; the verdict grid (scenario x engine and matrix point
x seed, each cell a link to its run's page); a sortable, filterable, paged table of every run's
metrics (columns are whatever metrics the results carry); per scenario the overlaid trajectories
and the distributions of the main metrics; a side-by-side comparison when the suite sweeps
engines or matrix keys. Each run's page (``runs/<id>/report.html``, and the folder of ``wcnav
run``): its trajectory, position errors over time, failures with value and bound, all metrics,
and links to ``result.json``, ``run.mcap`` and any rendered video. See docs/report.md.
"""
from __future__ import annotations

import html
import json
import math
import platform
from collections import Counter, defaultdict
from datetime import UTC, datetime
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from wcnav import config, jsonfile
from wcnav.config import ConfigError
from wcnav.logs import reader
from wcnav.metrics.result import ResultError, read_lines, read_result, status
from wcnav.metrics.run import position_error
from wcnav.report.svg import box_chart, decimate, density_png, line_chart, number, trajectory_svg

# figures show these when present (the table shows every metric whatever its name)
MAIN_METRICS = ("final_distance_m", "min_clearance_m", "time_to_target_s", "path_length_m")
# (metric, label, colour): the localization chart
LOCALIZATION = (("odom_final_error_m", "odometry", "#d62728"), ("est_final_error_m", "estimate", "#2ca02c"))
PEOPLE_COLOURS = {"scripted": "#d62ab0", "social": "#7b3fd6"}   # the people's tracks (docs/people.md)
MAX_LINES = 150          # overlaid trajectories drawn one by one; beyond: a density and the failed runs
FAILURES_LISTED = 100    # failures (and errors) listed in full at the top; the table has them all
VIDEO_SUFFIXES = (".mp4", ".webm")
COLOURS = {"passed": "#2ca02c", "failed": "#d62728", "error": "#7f7f7f"}
STATUSES = ("failed", "error", "passed")          # failures first
_E = html.escape


def run_page(run_id: str) -> str:
    return f"runs/{run_id}/report.html"


# --------------------------------------------------------------------------- formatting

def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "∞" if math.isinf(v) else ("nan" if math.isnan(v) else f"{v:.4g}")
    return str(v)


def _short(key: str) -> str:
    return key.split(".")[-1]


class _Table(tuple):
    """A frozen table value: its (key, frozen value) pairs, sorted."""


def frozen(v):
    """A matrix value as a hashable key: a list-valued one (a point, a list of waypoints) as tuples,
    a table (e.g. ``agent.localization.recovery = [{}]``) as its sorted items."""
    if isinstance(v, dict):
        return _Table(sorted((k, frozen(x)) for k, x in v.items()))
    return tuple(frozen(x) for x in v) if isinstance(v, list | tuple) else v


def thawed(v):
    """The matrix value of a :func:`frozen` key, as written (lists, tables)."""
    if isinstance(v, _Table):
        return {k: thawed(x) for k, x in v}
    return [thawed(x) for x in v] if isinstance(v, tuple) else v


def matrix_point(r: dict) -> tuple:
    """A result's overrides as a hashable, ordered key (list values :func:`frozen`)."""
    return tuple(sorted(((k, frozen(v)) for k, v in (r.get("overrides") or {}).items()), key=str))


def _variant(r: dict) -> tuple:
    return (r.get("engine", ""), matrix_point(r))


def _variant_label(v: tuple, keys_that_vary=None) -> str:
    engine, ov = v
    parts = [f"{_short(k)}={thawed(val)}" for k, val in ov if keys_that_vary is None or k in keys_that_vary]
    if engine and (keys_that_vary is None or "engine" in keys_that_vary or not parts):
        parts.insert(0, engine)
    return " ".join(parts)


def flat_metrics(m: dict, prefix: str = "") -> dict:
    """Scalar metrics by dotted name (nested dicts flattened; lists left to result.json)."""
    out = {}
    for k, v in (m or {}).items():
        if isinstance(v, dict):
            out.update(flat_metrics(v, f"{prefix}{k}."))
        elif v is None or isinstance(v, (bool, int, float, str)):
            out[prefix + k] = v
    return out


# --------------------------------------------------------------------------- page shell

def _asset(name: str) -> str:
    return resources.files("wcnav.data").joinpath(name).read_text()


def _page(title: str, body: str, data: dict | None = None) -> str:
    blob = ""
    if data is not None:       # JSON inside <script>: "</" must not close the element
        blob = ('<script type="application/json" id="runs-data">'
                + json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/") + "</script>")
    return ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<link rel=\"icon\" href=\"data:,\"><title>{_E(title)}</title><style>{_asset('report.css')}</style>"
            f"</head><body>{body}{blob}<script>{_asset('report.js')}</script></body></html>\n")


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for name in ("wcnav", "numpy", "mujoco", "dm-control", "numba"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def _kv_table(d: dict, cls: str = "kv") -> str:
    rows = "".join(f"<tr><th>{_E(str(k))}</th><td>{_E(_fmt(v) if not isinstance(v, (dict, list)) else json.dumps(v))}</td></tr>"
                   for k, v in d.items())
    return f'<table class="{cls}">{rows}</table>'


def _environment_html(results) -> str:
    """The runs' ``environment`` records (distinct ones with their counts), else the builder's versions."""
    envs = Counter(json.dumps(flat_metrics(r["environment"]), sort_keys=True)
                   for r in results if isinstance(r.get("environment"), dict))
    if not envs:
        return ("<p class=\"muted\">The results carry no environment record; the report was built with:</p>"
                + _kv_table(_versions()))
    parts = []
    for i, (env, n) in enumerate(envs.most_common()):
        title = f"{n} run{'s' if n != 1 else ''}" + (f" (environment {i + 1} of {len(envs)})" if len(envs) > 1 else "")
        parts.append(f"<details{' open' if i == 0 else ''}><summary>{_E(title)}</summary>{_kv_table(json.loads(env))}</details>")
    if len(envs) > 1:
        parts.insert(0, f'<p class="warn">The runs come from {len(envs)} different environments: results agree '
                        "bit for bit only within one (docs/reproducibility.md).</p>")
    return "".join(parts)


def _failure_text(r: dict) -> str:
    return "; ".join(str(f.get("value")) if f.get("criterion") == "error" and f.get("bound") is None else
                     f"{f.get('criterion')} ({f['reason']})" if f.get("reason") else
                     f"{f.get('criterion')} (value {_fmt(f.get('value'))}, bound {_fmt(f.get('bound'))})"
                     for f in r.get("failures") or []) or str(r.get("reason") or _error_reason(r)
                                                              or r.get("stop") or "")


def _error_reason(r: dict) -> str:
    """An infrastructure error's ``error: {kind, reason, attempts}`` as one line (docs/suites.md)."""
    e = r.get("error") or {}
    return f"{e.get('kind')}: {e.get('reason')} ({e.get('attempts')} attempts)" if e else ""


def _failure_list(results, which: str, href) -> str:
    rs = [r for r in results if status(r) == which]
    if not rs:
        return ""
    head = ("Failed runs" if which == "failed" else "Infrastructure errors (not verdicts: the run could not be "
            "carried out)")
    crit = Counter(str(f.get("criterion")) for r in rs for f in r.get("failures") or [])
    tally = ('<p class="muted">by criterion: ' + ", ".join(f"{_E(c)} {n}" for c, n in crit.most_common()) + "</p>"
             if which == "failed" and crit else "")
    items = "".join(f'<li><a href="{_E(href(r))}">{_E(r["run_id"])}</a>: {_E(_failure_text(r))}</li>'
                    for r in rs[:FAILURES_LISTED])
    more = (f'<p class="muted">… and {len(rs) - FAILURES_LISTED} more: filter the table by status '
            f'“{which}”.</p>' if len(rs) > FAILURES_LISTED else "")
    return f'<section class="fails {which}"><h2>{head}: {len(rs)}</h2>{tally}<ul>{items}</ul>{more}</section>'


# --------------------------------------------------------------------------- one run

def _load_trace(run_dir: Path):
    p = run_dir / "trace.npz"
    if not p.exists():
        return None
    try:
        with np.load(p) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError):
        return None


def _errors(a: dict):
    """Position errors over time of odometry and the estimate against the truth."""
    truth = a.get("truth")
    if truth is None or not len(truth):
        return []
    out = []
    for key, name, colour in (("odom", "odometry", "#d62728"), ("estimate", "estimate", "#2ca02c")):
        v = a.get(key)
        if v is not None and len(v) == len(truth) and np.asarray(v).ndim == 2:
            out.append((name, position_error(v, truth), colour))
    return out


BACK_MARK = "<!--suite-report-link-->"


def _back_link(href: str) -> str:
    return f'<p><a class="back" href="{_E(href)}">← suite report</a></p>'


def run_body(result: dict, run_dir: Path, sc=None, arrays=None, back: str | None = None) -> str:
    """The components of one run: verdict, failures, links, trajectory, errors, metrics."""
    st = status(result)
    rid = result.get("run_id") or run_dir.name
    ov = result.get("overrides") or {}
    a = arrays if arrays is not None else _load_trace(run_dir)
    parts = [_back_link(back) if back else BACK_MARK]
    parts.append(f'<h1>{_E(str(result.get("scenario", "?")))} · {_E(str(result.get("engine", "")))} · seed '
                 f'{_E(str(result.get("seed", "")))} <span class="badge {st}">{st.upper()}</span></h1>')
    agent = result.get("agent") if isinstance(result.get("agent"), dict) else {}
    parts.append(f'<p class="muted">run <code>{_E(rid)}</code> · stop {_E(str(result.get("stop")))}'
                 + (f' · agent <code>{_E(str(agent.get("kind")))}</code>' if agent.get("kind") else "")
                 + "".join(f" · <code>{_E(k)}={_E(str(v))}</code>" for k, v in ov.items()) + "</p>")
    links = [("result.json", "result.json")] if (run_dir / "result.json").exists() else []
    for name in ("run.mcap", "trace.npz", "trajectory.png"):
        if (run_dir / name).exists():
            links.append((name, name))
    videos = sorted(p.name for p in run_dir.glob("*") if p.suffix in VIDEO_SUFFIXES) if run_dir.exists() else []
    links += [(v, v) for v in videos]
    if links:
        parts.append('<p class="links">' + " · ".join(f'<a class="file" href="{_E(h)}">{_E(t)}</a>' for h, t in links) + "</p>")
    fails = result.get("failures") or []
    if fails:
        rows = "".join(f"<tr><td>{_E(str(f.get('criterion')))}</td><td>{_E(_fmt(f.get('value')))}</td>"
                       f"<td>{_E(_fmt(f.get('bound')))}</td></tr>" for f in fails)
        parts.append(f'<section class="fails {st}"><h2>{"Error" if st == "error" else "Failed criteria"}</h2>'
                     f'<table class="data"><tr><th>criterion</th><th>value</th><th>bound</th></tr>{rows}</table>'
                     + (f"<pre>{_E(str(result['traceback']))}</pre>" if result.get("traceback") else "") + "</section>")
    figs = []
    if a is not None and a.get("truth") is not None and len(a["truth"]):
        tracks = [(np.asarray(a["truth"])[:, :2], "#000", 1.8, 1.0, "ground truth")]
        for key, colour, name in (("odom", "#d62728", "odometry"), ("estimate", "#2ca02c", "estimate")):
            v = a.get(key)
            if v is not None and np.asarray(v).ndim == 2 and len(v):
                tracks.append((np.asarray(v)[:, :2], colour, 1.2, 0.9, name))
        walkers = np.asarray(a.get("people", ()), float)
        for j in range(walkers.shape[1] if walkers.ndim == 3 else 0):       # the people (docs/people.md)
            kind = _person_kind(sc, j)
            tracks.append((walkers[:, j, :2], PEOPLE_COLOURS.get(kind, PEOPLE_COLOURS["social"]), 0.8, 0.6,
                           f"person {j} ({kind})"))
        figs.append('<figure><figcaption>Trajectory: truth black, odometry red, estimate green'
                    + ('; people pink (scripted) and violet (social)' if walkers.ndim == 3 else '')
                    + '; hatched obstacles are unknown to the agent\'s map</figcaption>'
                    + trajectory_svg(sc, tracks) + "</figure>")
        figs.append("<figure><figcaption>Position error against the truth over time</figcaption>"
                    + line_chart(a.get("t", np.arange(len(a["truth"]))), _errors(a), "position error (m)") + "</figure>")
    if figs:
        parts.append('<div class="figs">' + "".join(figs) + "</div>")
    for v in videos:
        parts.append(f'<figure><figcaption>{_E(v)}</figcaption><video controls preload="metadata" src="{_E(v)}" '
                     'width="640"></video></figure>')
    m = flat_metrics(result.get("metrics"))
    if m:
        parts.append("<h2>Metrics</h2>" + _kv_table(m, "kv metrics"))
    if result.get("unavailable"):
        parts.append('<p class="muted">Not available from this agent\'s telemetry: '
                     + ", ".join(f"<code>{_E(str(k))}</code>" for k in result["unavailable"]) + "</p>")
    if agent:
        parts.append("<h2>Agent</h2>" + _kv_table(agent))
    if isinstance(result.get("environment"), dict):
        parts.append("<h2>Environment</h2>" + _kv_table(flat_metrics(result["environment"])))
    return "".join(parts)


def write_run(run_dir, result: dict, scenario=None, arrays=None, back: str | None = None) -> Path:
    """``run_dir/report.html`` for one run (``arrays``: the trace; read from trace.npz if None)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    title = f"{result.get('scenario')} · {result.get('engine')} · seed {result.get('seed')}"
    path = run_dir / "report.html"
    path.write_text(_page(title, '<main class="run">' + run_body(result, run_dir, scenario, arrays, back) + "</main>"))
    return path


# --------------------------------------------------------------------------- a suite

class _Scenarios:
    """Scenario objects for results (for their maps), resolved from the suite's references."""

    def __init__(self, refs, suite_path):
        self.refs = [config.suite_scenario_ref(r, Path(suite_path)) if suite_path else r for r in refs]
        self.cache = {}

    def get(self, r: dict):
        ov = r.get("overrides") or None
        key = (r.get("scenario"), json.dumps(ov, sort_keys=True, default=str), r.get("seed"))
        if key in self.cache:
            return self.cache[key]
        sc = None
        for ref in self.refs + [r.get("scenario")]:
            try:
                cand = config.load_scenario(ref, ov, seed=r.get("seed", 0))
            except Exception:  # noqa: BLE001 - a map is a nicety: without one the tracks still show
                continue
            if cand.name == r.get("scenario"):
                sc = cand
                break
        self.cache[key] = sc
        return sc


def _table_data(results, matrix_keys, href) -> dict:
    metric_keys = []
    seen = set()
    for r in results:
        for k in flat_metrics(r.get("metrics")):
            if k not in seen:
                seen.add(k)
                metric_keys.append(k)
    cols = ([{"k": "run", "label": "run"}, {"k": "status", "label": "status"}, {"k": "scenario", "label": "scenario"},
             {"k": "engine", "label": "engine"}, {"k": "agent", "label": "agent"},
             {"k": "seed", "label": "seed", "num": True}]
            + [{"k": f"set:{k}", "label": _short(k), "title": k} for k in matrix_keys]
            + [{"k": "stop", "label": "stop"}, {"k": "failures", "label": "failures"}]
            + [{"k": k, "label": k, "num": True} for k in metric_keys])
    rows = []
    for r in results:
        m = flat_metrics(r.get("metrics"))
        ov = r.get("overrides") or {}
        agent = r.get("agent") if isinstance(r.get("agent"), dict) else {}
        row = [r.get("run_id"), status(r), r.get("scenario"), r.get("engine"), agent.get("kind"), r.get("seed")]
        row += [_cell(ov.get(k)) for k in matrix_keys]
        row += [r.get("stop"), ", ".join(str(f.get("criterion")) for f in r.get("failures") or [])]
        row += [_cell(m.get(k)) for k in metric_keys]
        rows.append(row)
    for c in cols:                       # a column is numeric if every value in it is
        if c.get("num") or c["k"].startswith("set:"):
            i = cols.index(c)
            c["num"] = all(v is None or v in ("inf", "-inf") or (isinstance(v, (int, float)) and not isinstance(v, bool))
                           for v in (rw[i] for rw in rows))
    return {"cols": cols, "rows": rows, "href": [href(r) for r in results], "page": 100}


def _cell(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (dict, list)):
        return json.dumps(v)
    return v


def _grid(results, href) -> str:
    by = defaultdict(lambda: defaultdict(list))
    for r in results:
        by[r.get("scenario")][_variant(r)].append(r)
    keys_vary = _varying_keys(results)
    parts = ['<div class="legend-row"><span class="cell passed"></span> passed <span class="cell failed"></span> '
             'failed <span class="cell error"></span> infrastructure error</div>']
    for scenario in sorted(by, key=str):
        rows = []
        for v in sorted(by[scenario], key=str):
            rs = sorted(by[scenario][v], key=lambda r: (r.get("seed") is None, r.get("seed")))
            c = Counter(status(r) for r in rs)
            small = len(rs) <= 60
            cells = "".join(
                f'<a class="cell {status(r)}" href="{_E(href(r))}" title="{_E(r["run_id"])}: {status(r)}'
                f'{(" — " + _E(_failure_text(r))) if status(r) != "passed" else ""}">'
                f'{_E(str(r.get("seed"))) if small else ""}</a>' for r in rs)
            tally = f'{c["passed"]}/{c["passed"] + c["failed"]} passed' + (f', {c["error"]} errors' if c["error"] else "")
            rows.append(f'<div class="grow"><div class="glabel" title="{_E(_variant_label(v))}">'
                        f'{_E(_variant_label(v, keys_vary))}<br><span class="muted">{tally}</span></div>'
                        f'<div class="cells{"" if small else " tiny"}">{cells}</div></div>')
        parts.append(f'<h3>{_E(str(scenario))}</h3>' + "".join(rows))
    return "".join(parts)


def _varying_keys(results) -> set:
    vals = defaultdict(set)
    for r in results:
        for k, v in (r.get("overrides") or {}).items():
            vals[k].add(json.dumps(v, sort_keys=True, default=str))
        vals["engine"].add(r.get("engine"))
    return {k for k, s in vals.items() if len(s) > 1}         # "engine" among them when engines vary


def _truth_xy(a):
    if a is None or a.get("truth") is None or not len(a["truth"]):
        return None
    return decimate(np.asarray(a["truth"], float)[:, :2], 2000)


def _people_xy(a) -> list:
    """Each person's path (x, y), from a run's trace (``people``: time x person x pose); [] without."""
    w = np.asarray(a.get("people", ()), float) if a is not None else np.zeros(0)
    if w.ndim != 3:
        return []
    return [decimate(w[:, j, :2], 500) for j in range(w.shape[1])]


def _person_kind(sc, j: int) -> str:
    return sc.people[j].behaviour if sc is not None and j < len(sc.people) else "person"


def _overlay(rs, sc, run_dir_of, truths: dict, walkers: dict | None = None,
             scenarios: _Scenarios | None = None) -> str:
    """Every run's true track on the group's map (``sc``), and the people of each run drawn as a
    line (thin, under the tracks, in the colour of their behaviour in that run's own scenario:
    pink scripted, violet social; docs/people.md)."""
    walkers = dict(walkers or {})
    traces = []
    for r in rs:
        a = None
        if r["run_id"] not in truths or r["run_id"] not in walkers:
            a = _load_trace(run_dir_of(r))
        xy = truths[r["run_id"]] if r["run_id"] in truths else _truth_xy(a)
        if r["run_id"] not in walkers:
            walkers[r["run_id"]] = _people_xy(a)
        if xy is not None:
            traces.append((r, xy))
    if not traces:
        return ""
    generated = sc is not None and sc.generator is not None
    note = f"; obstacles: seed {rs[0].get('seed')}'s field (each seed has its own)" if generated else ""
    order = sorted(traces, key=lambda t: STATUSES.index(status(t[0])))     # failures drawn last, on top

    def people(drawn) -> list:
        out = []
        for r, _ in drawn:
            paths = walkers.get(r["run_id"]) or []
            own = scenarios.get(r) if paths and scenarios is not None and status(r) != "error" else sc
            for j, p in enumerate(paths):
                kind = _person_kind(own, j)
                out.append((p, PEOPLE_COLOURS.get(kind, PEOPLE_COLOURS["social"]), 0.6, 0.35,
                            f"{r['run_id']}: person {j} ({kind})"))
        return out

    bad = [t for t in order if status(t[0]) != "passed"]
    if len(traces) <= MAX_LINES:
        drawn = list(reversed(order))
        tracks = people(drawn) + [(xy, COLOURS[status(r)], 1.0, 0.75, r["run_id"]) for r, xy in drawn]
        cap = f"{len(traces)} runs: green passed, red failed"
        whose = "each run's people"
        svg = trajectory_svg(sc, tracks, note=note)
    else:
        shown = bad[:MAX_LINES]
        tracks = people(shown) + [(xy, COLOURS[status(r)], 1.0, 0.8, r["run_id"]) for r, xy in shown]
        raster = density_png([xy for _, xy in traces])
        cap = (f"{len(traces)} runs: the green density is where all of them went; the {len(shown)} "
               f"{'first ' if len(bad) > len(shown) else ''}failed run{'s' if len(shown) != 1 else ''} drawn in red")
        whose = "the drawn runs' people"
        svg = trajectory_svg(sc, tracks, raster=raster, note=note)
    if any(walkers.get(r["run_id"]) for r, _ in traces):
        cap += f"; {whose} thin, pink (scripted) and violet (social)"
    return f"<figure><figcaption>Trajectories (truth): {_E(cap)}</figcaption>{svg}</figure>"


def _distributions(rs, variants, keys_vary) -> str:
    figs = []
    m_of = [flat_metrics(r.get("metrics")) for r in rs]
    loc = [(k, n, c) for k, n, c in LOCALIZATION if any(number(m.get(k)) is not None for m in m_of)]
    groups_of = lambda key: [(_variant_label(v, keys_vary) or v[0], [(key[1], key[2],  # noqa: E731
                              [flat_metrics(r.get("metrics")).get(key[0]) for r in variants[v]])]) for v in variants]
    if loc:
        groups = [(_variant_label(v, keys_vary) or v[0],
                   [(n, c, [flat_metrics(r.get("metrics")).get(k) for r in variants[v]]) for k, n, c in loc])
                  for v in variants]
        svg = box_chart(groups, "m")
        if svg:
            names = " vs ".join(f'<b style="color:{c}">{_E(n)}</b>' for _, n, c in loc)
            figs.append(f"<figure><figcaption>Final position error: {names}</figcaption>{svg}</figure>")
    for k in MAIN_METRICS:
        if any(number(m.get(k)) is not None for m in m_of):
            svg = box_chart(groups_of((k, k, "#1f77b4")), k.rsplit("_", 1)[-1] if k.endswith(("_m", "_s")) else "")
            if svg:
                figs.append(f"<figure><figcaption>{_E(k)}</figcaption>{svg}</figure>")
    return "".join(figs)


def _comparison(variants, keys_vary) -> str:
    """Variants side by side: runs, verdicts, and the median of each main metric (best bold)."""
    metrics = [k for k in MAIN_METRICS + tuple(k for k, _, _ in LOCALIZATION)
               if any(number(flat_metrics(r.get("metrics")).get(k)) is not None for rs in variants.values() for r in rs)]
    best = {"min_clearance_m": max}
    head = "".join(f"<th>{_E(_variant_label(v, keys_vary) or v[0])}</th>" for v in variants)
    rows = []
    c = {v: Counter(status(r) for r in rs) for v, rs in variants.items()}
    rows.append("<tr><th>runs</th>" + "".join(f"<td>{len(rs)}</td>" for rs in variants.values()) + "</tr>")
    rows.append("<tr><th>passed (of verdicts)</th>" + "".join(
        f"<td>{c[v]['passed']}/{c[v]['passed'] + c[v]['failed']}</td>" for v in variants) + "</tr>")
    if any(c[v]["error"] for v in variants):
        rows.append("<tr><th>infrastructure errors</th>" + "".join(f"<td>{c[v]['error']}</td>" for v in variants) + "</tr>")
    for k in metrics:
        med = {}
        for v, rs in variants.items():
            vals = [x for x in (number(flat_metrics(r.get("metrics")).get(k)) for r in rs) if x is not None]
            med[v] = float(np.median(vals)) if vals else None
        have = [x for x in med.values() if x is not None]
        b = best.get(k, min)(have) if len(have) > 1 else None
        rows.append(f"<tr><th>{_E(k)} (median)</th>" + "".join(
            f'<td{" class=best" if med[v] is not None and med[v] == b else ""}>{_fmt(med[v])}</td>' for v in variants) + "</tr>")
    return ('<figure class="wide"><figcaption>Side by side (median over seeds; bold: the best of the row — '
            'least, or most for min_clearance_m)</figcaption><div class="scroll"><table class="data compare">'
            f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div></figure>")


def suite_html(results, meta: dict, out: Path, scenarios: _Scenarios | None = None,
               truths: dict | None = None, walkers: dict | None = None) -> str:
    """The suite page's HTML (``meta``: name, description, written, suite file)."""
    href = lambda r: run_page(r["run_id"])   # noqa: E731
    run_dir_of = lambda r: out / "runs" / r["run_id"]   # noqa: E731
    c = Counter(status(r) for r in results)
    matrix_keys = list(dict.fromkeys(k for r in results for k in (r.get("overrides") or {})))
    keys_vary = _varying_keys(results)
    verdicts = c["passed"] + c["failed"]
    parts = [f'<header><h1>Suite <code>{_E(meta.get("name", "?"))}</code></h1>'
             f'<p>{_E(meta.get("description") or "")}</p>'
             f'<p class="counts"><span class="badge passed">{c["passed"]} passed</span> '
             f'<span class="badge failed">{c["failed"]} failed</span> '
             + (f'<span class="badge error">{c["error"]} infrastructure errors</span> ' if c["error"] else "")
             + f'of {len(results)} runs' + (f" · pass rate {c['passed'] / verdicts:.0%} of verdicts" if verdicts else "")
             + "</p>"
             f'<p class="muted">results written {_E(meta.get("results_time", "?"))} · report built {_E(meta["built"])}'
             + (f' · suite file <code>{_E(meta["suite_file"])}</code>' if meta.get("suite_file") else "")
             + f' · {_E(", ".join(f"{k} {v}" for k, v in _versions().items()))}</p>'
             '<nav><a href="#grid">verdict grid</a> · <a href="#table">all runs</a> · <a href="#scenarios">per scenario</a>'
             ' · <a href="#environment">environment</a> · files: <a class="file" href="results.jsonl">results.jsonl</a>'
             + "".join(f' · <a class="file" href="{n}">{n}</a>' for n in ("summary.md", "pass_fail.png",
                                                                          "localization_errors.png") if (out / n).exists())
             + "</nav></header>"]
    parts.append(_failure_list(results, "failed", href) + _failure_list(results, "error", href))
    parts.append(f'<section id="grid"><h2>Verdicts</h2>{_grid(results, href)}</section>')
    parts.append('<section id="table"><h2>All runs</h2><div class="controls"><input id="filter" type="search" '
                 'placeholder="filter: text, or metric&gt;value (e.g. final_distance_m>0.3)"> <select id="status">'
                 '<option value="">any status</option><option>failed</option><option>error</option>'
                 '<option>passed</option></select> <span id="count"></span> <span id="pager"></span></div>'
                 '<div class="scroll tablebox"><table class="data runs" id="runs"><thead></thead><tbody></tbody></table></div></section>')
    parts.append('<section id="scenarios"><h2>Per scenario</h2>')
    by = defaultdict(list)
    for r in results:
        by[r.get("scenario")].append(r)
    for scenario in sorted(by, key=str):
        rs = by[scenario]
        variants = defaultdict(list)
        for r in sorted(rs, key=lambda r: str(_variant(r))):
            variants[_variant(r)].append(r)
        first = next((r for r in rs if status(r) != "error"), rs[0])
        sc = scenarios.get(first) if scenarios is not None else None
        cs = Counter(status(r) for r in rs)
        parts.append(f'<h3>{_E(str(scenario))} <span class="muted">{cs["passed"]}/{cs["passed"] + cs["failed"]} passed'
                     + (f', {cs["error"]} errors' if cs["error"] else "") + "</span></h3>"
                     + (f'<p class="muted">{_E(sc.description)}</p>' if sc is not None and sc.description else ""))
        parts.append('<div class="figs">' + _overlay(rs, sc, run_dir_of, truths or {}, walkers, scenarios) + _distributions(rs, variants, keys_vary) + "</div>")
        if len(variants) > 1:
            parts.append(_comparison(variants, keys_vary))
    parts.append("</section>")
    parts.append(f'<section id="environment"><h2>Environment and versions</h2>{_environment_html(results)}</section>')
    data = _table_data(results, matrix_keys, href)
    return _page(f"wcnav suite {meta.get('name', '')}", "<main>" + "".join(parts) + "</main>", data)


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def _mtime(p: Path) -> str:
    try:
        return datetime.fromtimestamp(p.stat().st_mtime, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    except OSError:
        return "?"


def build_suite(out: Path, results, meta: dict, scenarios: _Scenarios | None = None,
                rewrite_runs: bool = False) -> Path:
    """Write ``out/report.html`` and every run's page that is missing (all, if ``rewrite_runs``)."""
    out = Path(out)
    meta = {**meta, "built": _now(), "results_time": _mtime(out / "results.jsonl")}
    truths, walkers = {}, {}
    for r in results:
        run_dir = out / "runs" / r["run_id"]
        page = run_dir / "report.html"
        if rewrite_runs or not page.exists():
            a = _load_trace(run_dir)
            truths[r["run_id"]] = _truth_xy(a)
            walkers[r["run_id"]] = _people_xy(a)
            write_run(run_dir, r, scenarios.get(r) if scenarios is not None and status(r) != "error" else None,
                      arrays=a, back="../../report.html")
        else:                            # written by the run's worker, which did not know its suite
            text = page.read_text()
            if BACK_MARK in text:
                page.write_text(text.replace(BACK_MARK, _back_link("../../report.html"), 1))
    path = out / "report.html"
    path.write_text(suite_html(results, meta, out, scenarios, truths, walkers))
    return path


def write_suite(results, suite, suite_path, out: Path) -> Path:
    """Called at the end of ``wcnav suite``: ``suite.json`` (for ``wcnav report``) and report.html."""
    out = Path(out)
    meta = {"name": suite.name, "description": suite.description, "suite_file": str(suite_path),
            "scenarios": list(suite.scenarios)}
    (out / "suite.json").write_text(jsonfile.dumps(meta, indent=2) + "\n")
    return build_suite(out, results, meta, _Scenarios(suite.scenarios, suite_path))


def rebuild(path, lenient: bool = False, warn=None) -> Path:
    """``wcnav report DIR``: a suite folder (results.jsonl) or a run folder (result.json), every
    result parsed and validated. A line of results.jsonl that is not a result is bad input
    (:class:`ConfigError` naming the file, the line and what was expected, and how many more);
    with ``lenient`` each is skipped and named through ``warn`` (one line each)."""
    path = Path(path)
    if (path / "results.jsonl").exists():
        file = path / "results.jsonl"
        try:
            parsed, bad = read_lines(file)
        except ResultError as e:
            raise ConfigError(str(e)) from None
        if bad and not lenient:
            lines = ", ".join(str(b.line) for b in bad)
            raise ConfigError(f"{file}: line {bad[0].line}: {bad[0].reason} ({len(bad)} unreadable "
                              f"line{'s' if len(bad) > 1 else ''}: {lines}; --lenient skips them)")
        for b in bad:
            if warn is not None:
                warn(f"{file}: line {b.line}: {b.reason} (skipped)")
        for r in parsed:
            if r.run_id is None:
                raise ConfigError(f"{file}: a result without run_id: expected the suite's run id on every line")
        results = [r.to_json() for r in parsed]
        meta = {"name": path.name}
        if (path / "suite.json").exists():
            try:
                meta = jsonfile.loads((path / "suite.json").read_bytes().decode("utf-8"))
            except ValueError as e:                     # not UTF-8, not JSON, NaN or Infinity
                raise ConfigError(f"{path / 'suite.json'}: not JSON ({e})") from None
            if not isinstance(meta, dict) or not all(isinstance(meta.get(k, ""), str) for k in ("name", "suite_file")) \
                    or not isinstance(meta.get("scenarios", []), list):
                raise ConfigError(f"{path / 'suite.json'}: expected an object with name, suite_file, scenarios")
        suite_file = meta.get("suite_file")
        refs = meta.get("scenarios") or sorted({r.get("scenario") for r in results}, key=str)
        scenarios = _Scenarios(refs, suite_file if suite_file and Path(suite_file).exists() else None)
        return build_suite(path, results, meta, scenarios, rewrite_runs=True)
    if (path / "result.json").exists():
        try:
            result = read_result(path / "result.json").to_json()
        except ResultError as e:
            raise ConfigError(str(e)) from None
        return write_run(path, result, _run_scenario(path, result))
    raise ConfigError(f"{path}: neither a suite's results folder (results.jsonl) nor a run folder (result.json)")


def _run_scenario(run_dir: Path, result: dict):
    """The scenario of a lone run: from its log's scenario attachment, else its shipped name."""
    if (run_dir / "run.mcap").exists():
        try:
            return reader.read(run_dir / "run.mcap").scenario()
        except Exception:  # noqa: BLE001 - fall back to the name
            pass
    return _Scenarios([], None).get(result)
