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

import base64
import html
import io
import json
import math
import platform
from collections import Counter, defaultdict
from datetime import datetime, timezone
from importlib import metadata, resources
from pathlib import Path

import numpy as np

from wcnav.evaluation.axes import ticks, value_axis

# figures show these when present (the table shows every metric whatever its name)
MAIN_METRICS = ("final_distance_m", "min_clearance_m", "time_to_target_s", "path_length_m")
# (metric, label, colour): the localization chart; the estimate's name is est_* (pf_* its alias)
LOCALIZATION = (("odom_final_error_m", "odometry", "#d62728"), ("est_final_error_m", "estimate", "#2ca02c"),
                ("pf_final_error_m", "particle filter", "#2ca02c"))
MAX_LINES = 150          # overlaid trajectories drawn one by one; beyond: a density and the failed runs
TRACK_POINTS = 500       # points kept of a drawn track
FAILURES_LISTED = 100    # failures (and errors) listed in full at the top; the table has them all
VIDEO_SUFFIXES = (".mp4", ".webm")
COLOURS = {"passed": "#2ca02c", "failed": "#d62728", "error": "#7f7f7f"}
STATUSES = ("failed", "error", "passed")          # failures first
_E = html.escape


def status(r: dict) -> str:
    """passed | failed (a verdict) | error (the run could not be carried out); ``passed`` is the
    fallback when a result has no ``status`` field."""
    s = r.get("status")
    return s if s in COLOURS else ("passed" if r.get("passed") else "failed")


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


def _variant(r: dict) -> tuple:
    return (r.get("engine", ""), tuple(sorted((r.get("overrides") or {}).items(), key=str)))


def _variant_label(v: tuple, keys_that_vary=None) -> str:
    engine, ov = v
    parts = [f"{_short(k)}={val}" for k, val in ov if keys_that_vary is None or k in keys_that_vary]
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


def _num(v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


# --------------------------------------------------------------------------- SVG figures

class _Axis:
    """A linear or log map from values to pixels."""

    def __init__(self, scale, lo, hi, p0, p1):
        self.scale, self.lo, self.hi, self.p0, self.p1 = scale, lo, hi, p0, p1

    def __call__(self, v):
        if self.scale == "log":
            v = max(v, self.lo)
            f = (math.log10(v) - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        else:
            f = (v - self.lo) / ((self.hi - self.lo) or 1.0)
        return self.p0 + f * (self.p1 - self.p0)


def _pts(xy) -> str:
    return " ".join(f"{x:.1f},{y:.1f}" for x, y in xy)


def _polyline(xy: np.ndarray, attrs: str, title: str = "") -> str:
    """A polyline of pixel coordinates (N, 2), written as tenths of a pixel (short and fast)."""
    if not len(xy):
        return ""
    nums = " ".join(map(str, np.rint(np.asarray(xy, float) * 10).astype(np.int64).ravel().tolist()))
    return (f'<polyline fill="none" transform="scale(0.1)" vector-effect="non-scaling-stroke" {attrs} '
            f'points="{nums}">' + (f"<title>{_E(title)}</title>" if title else "") + "</polyline>")


def _decimate(a: np.ndarray, n: int = TRACK_POINTS) -> np.ndarray:
    if len(a) <= n:
        return a
    idx = np.unique(np.r_[np.linspace(0, len(a) - 1, n).astype(int), len(a) - 1])
    return a[idx]


def _map_shapes(sc):
    """(polygons, circles, patches) of a scenario's map in world metres."""
    if sc is None:
        return [], [], []
    from wcnav import geometry
    polys, circles = [], []
    for ob in sc.obstacles:
        if ob.kind == "cylinder":
            circles.append((ob.center, ob.radius, ob.known))
        else:
            polys.append((geometry.Map.from_obstacles([ob]).rect_polygons[0], ob.known))
    patches = [geometry.rect_vertices(p.center[0], p.center[1], p.size[0] / 2, p.size[1] / 2, 0.0)
               for p in sc.floor.patches]
    return polys, circles, patches


def trajectory_svg(sc, tracks, raster=None, width: int = 520, note: str = "") -> str:
    """The map (grey known, hatched unknown obstacles), start, target and ``tracks``:
    [(xy (N, 2), colour, line width, opacity, title)]; ``raster``: (rgba PNG bytes, extent)."""
    polys, circles, patches = _map_shapes(sc)
    tracks = [(xy[np.all(np.isfinite(xy), axis=1)], *rest)           # an agent may not give a track
              for xy, *rest in ((np.asarray(t[0], float).reshape(-1, 2), *t[1:]) for t in tracks)]
    xs, ys = [], []
    for p, _ in polys:
        xs += list(p[:, 0]); ys += list(p[:, 1])
    for (cx, cy), r, _ in circles:
        xs += [cx - r, cx + r]; ys += [cy - r, cy + r]
    for xy, *_ in tracks:
        if len(xy):
            xs += [float(np.min(xy[:, 0])), float(np.max(xy[:, 0]))]
            ys += [float(np.min(xy[:, 1])), float(np.max(xy[:, 1]))]
    if sc is not None:
        xs += [sc.start.x, sc.target.x]; ys += [sc.start.y, sc.target.y]
    if raster is not None:
        x0, x1, y0, y1 = raster[1]
        xs += [x0, x1]; ys += [y0, y1]
    if not xs:
        return '<p class="muted">no trajectory recorded</p>'
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pad = 0.04 * max(x1 - x0, y1 - y0, 1.0)
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    m = 34
    k = (width - 2 * m) / (x1 - x0)
    height = int(min(width, (y1 - y0) * k + 2 * m))
    k = min(k, (height - 2 * m) / (y1 - y0))
    X = lambda x: m + (x - x0) * k                     # noqa: E731
    Y = lambda y: height - m - (y - y0) * k            # noqa: E731
    out = [f'<svg class="fig traj" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
           f'xmlns="http://www.w3.org/2000/svg" role="img">',
           '<defs><pattern id="hatch" width="6" height="6" patternUnits="userSpaceOnUse" '
           'patternTransform="rotate(45)"><line x1="0" y1="0" x2="0" y2="6" stroke="#555" stroke-width="1"/>'
           '</pattern></defs>']
    for t in ticks("linear", x0, x1, 6):
        out.append(f'<line class="grid" x1="{X(t):.1f}" y1="{m}" x2="{X(t):.1f}" y2="{height - m}"/>'
                   f'<text class="tick" x="{X(t):.1f}" y="{height - m + 13}" text-anchor="middle">{t:g}</text>')
    for t in ticks("linear", y0, y1, 6):
        out.append(f'<line class="grid" x1="{m}" y1="{Y(t):.1f}" x2="{width - m}" y2="{Y(t):.1f}"/>'
                   f'<text class="tick" x="{m - 4}" y="{Y(t) + 3:.1f}" text-anchor="end">{t:g}</text>')
    for p in patches:
        out.append(f'<polygon class="patch" points="{_pts((X(x), Y(y)) for x, y in p)}"/>')
    if raster is not None:
        png, (rx0, rx1, ry0, ry1) = raster
        out.append(f'<image x="{X(rx0):.1f}" y="{Y(ry1):.1f}" width="{(rx1 - rx0) * k:.1f}" '
                   f'height="{(ry1 - ry0) * k:.1f}" preserveAspectRatio="none" '
                   f'href="data:image/png;base64,{base64.b64encode(png).decode()}"/>')
    for p, known in polys:
        out.append(f'<polygon class="{"ob" if known else "ob unknown"}" points="{_pts((X(x), Y(y)) for x, y in p)}"/>')
    for (cx, cy), r, known in circles:
        out.append(f'<circle class="{"ob" if known else "ob unknown"}" cx="{X(cx):.1f}" cy="{Y(cy):.1f}" r="{r * k:.1f}"/>')
    for xy, colour, lw, alpha, title in tracks:
        if len(xy):
            d = _decimate(np.asarray(xy, float))
            out.append(_polyline(np.c_[m + (d[:, 0] - x0) * k, height - m - (d[:, 1] - y0) * k],
                                 f'stroke="{colour}" stroke-width="{lw}" stroke-opacity="{alpha}"', title))
    if sc is not None:
        tx, ty = X(sc.target.x), Y(sc.target.y)
        out.append(f'<circle class="target" cx="{tx:.1f}" cy="{ty:.1f}" r="{max(sc.target.tolerance * k, 3):.1f}">'
                   f'<title>target ({sc.target.x:g}, {sc.target.y:g}) ± {sc.target.tolerance:g} m</title></circle>')
        out.append(f'<rect class="start" x="{X(sc.start.x) - 4:.1f}" y="{Y(sc.start.y) - 4:.1f}" width="8" height="8">'
                   f'<title>start ({sc.start.x:g}, {sc.start.y:g})</title></rect>')
    out.append(f'<text class="tick" x="{width - m}" y="{m - 8}" text-anchor="end">x, y in m{_E(note)}</text></svg>')
    return "".join(out)


def density_png(tracks, bins: int = 160) -> tuple[bytes, tuple]:
    """Where many runs went: a log-scaled count of track points per cell, as an RGBA PNG."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import colormaps
    from matplotlib.image import imsave
    pts = np.concatenate([_decimate(t, 2000) for t in tracks if len(t)])
    x0, x1 = float(pts[:, 0].min()), float(pts[:, 0].max())
    y0, y1 = float(pts[:, 1].min()), float(pts[:, 1].max())
    x1, y1 = max(x1, x0 + 1e-6), max(y1, y0 + 1e-6)
    h, _, _ = np.histogram2d(pts[:, 1], pts[:, 0], bins=bins, range=[[y0, y1], [x0, x1]])
    v = np.log1p(h) / max(np.log1p(h).max(), 1e-12)
    rgba = colormaps["Greens"](0.35 + 0.65 * v)
    rgba[..., 3] = np.where(h > 0, 0.25 + 0.75 * v, 0.0)
    buf = io.BytesIO()
    imsave(buf, rgba[::-1], format="png")
    return buf.getvalue(), (x0, x1, y0, y1)


def line_chart(t, series, ylabel: str, width: int = 520, height: int = 220) -> str:
    """Lines over time: [(name, values, colour)] on a 0-based axis (nonnegative quantities)."""
    series = [(n, np.asarray(v, float), c) for n, v, c in series if v is not None and len(v)]
    t = np.asarray(t, float)
    if not series or not len(t):
        return '<p class="muted">no time series recorded</p>'
    ml, mr, mt, mb = 48, 10, 22, 30
    allv = np.concatenate([v[np.isfinite(v)] for _, v, _ in series])
    scale, lo, hi = value_axis(allv if len(allv) else [0.0])
    ys = _Axis("linear" if scale == "log" else scale, min(lo, 0.0) if scale != "log" else 0.0,
               hi if scale != "log" else float(np.max(allv)) * 1.08, height - mb, mt)
    xs = _Axis("linear", float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0, ml, width - mr)
    out = [f'<svg class="fig" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
           'xmlns="http://www.w3.org/2000/svg" role="img">']
    for v in ticks("linear", ys.lo, ys.hi):
        out.append(f'<line class="grid" x1="{ml}" x2="{width - mr}" y1="{ys(v):.1f}" y2="{ys(v):.1f}"/>'
                   f'<text class="tick" x="{ml - 4}" y="{ys(v) + 3:.1f}" text-anchor="end">{v:g}</text>')
    for v in ticks("linear", xs.lo, xs.hi, 8):
        out.append(f'<text class="tick" x="{xs(v):.1f}" y="{height - mb + 13}" text-anchor="middle">{v:g}</text>')
    out.append(f'<text class="label" x="{width - mr}" y="{height - 3}" text-anchor="end">t (s)</text>'
               f'<text class="label" x="{ml}" y="12">{_E(ylabel)}</text>')
    lx = ml + 8
    for name, v, colour in series:
        ok = np.isfinite(v)
        pts = _decimate(np.c_[t[: len(v)][ok[: len(t)]], v[: len(t)][ok[: len(t)]]])
        px = xs.p0 + (pts[:, 0] - xs.lo) / ((xs.hi - xs.lo) or 1.0) * (xs.p1 - xs.p0)
        py = ys.p0 + (pts[:, 1] - ys.lo) / ((ys.hi - ys.lo) or 1.0) * (ys.p1 - ys.p0)
        out.append(_polyline(np.c_[px, py], f'stroke="{colour}" stroke-width="1.4"', name))
        out.append(f'<text class="legend" x="{lx + 120}" y="{mt + 12}" fill="{colour}">{_E(name)}</text>')
        lx += 130
    out.append("</svg>")
    return "".join(out)


def _box_stats(v: np.ndarray):
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    iqr = q3 - q1
    lo_w = float(v[v >= q1 - 1.5 * iqr].min())
    hi_w = float(v[v <= q3 + 1.5 * iqr].max())
    return float(q1), float(med), float(q3), lo_w, hi_w


def box_chart(groups, ylabel: str, height: int = 260) -> str:
    """Box plots: [(group label, [(series name, colour, values)])], on one axis that holds every
    value and has no tick below zero for a nonnegative metric (:func:`value_axis`)."""
    groups = [(g, [(n, c, np.asarray([x for x in (_num(y) for y in vals) if x is not None], float))
                   for n, c, vals in series]) for g, series in groups]
    allv = [x for _, series in groups for _, _, v in series for x in v]
    if not allv:
        return ""
    scale, lo, hi = value_axis(allv)
    k = max(len(s) for _, s in groups)
    slot = 30
    ml, mr, mt, mb = 52, 60, 24, 64
    width = max(300, ml + mr + len(groups) * (k * slot + 18))
    ys = _Axis(scale, lo, hi, height - mb, mt)
    out = [f'<svg class="fig box" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
           f'xmlns="http://www.w3.org/2000/svg" role="img" data-scale="{scale}" '
           f'data-plot-top="{mt}" data-plot-bottom="{height - mb}">']
    for v in ticks(scale, lo, hi):
        out.append(f'<line class="grid" x1="{ml}" x2="{width - mr}" y1="{ys(v):.1f}" y2="{ys(v):.1f}"/>'
                   f'<text class="tick ytick" x="{ml - 4}" y="{ys(v) + 3:.1f}" text-anchor="end">{v:g}</text>')
    out.append(f'<text class="label" x="{ml}" y="13">{_E(ylabel)}{" (log scale)" if scale == "log" else ""}</text>')
    x = ml + 10
    for label, series in groups:
        gx = x
        for j, (name, colour, v) in enumerate(series):
            cx = x + slot / 2
            if len(v):
                q1, med, q3, lw, hw = _box_stats(v)
                tip = (f"{label} · {name}: n={len(v)}, median {med:.4g}, IQR {q1:.4g}–{q3:.4g}, "
                       f"min {v.min():.4g}, max {v.max():.4g}")
                out.append(f'<g class="boxg"><title>{_E(tip)}</title>'
                           f'<line class="whisker" x1="{cx}" x2="{cx}" y1="{ys(lw):.1f}" y2="{ys(hw):.1f}"/>'
                           f'<rect class="box" x="{cx - 9}" width="18" y="{ys(q3):.1f}" '
                           f'height="{max(ys(q1) - ys(q3), 1.0):.1f}" fill="{colour}"/>'
                           f'<line class="median" x1="{cx - 9}" x2="{cx + 9}" y1="{ys(med):.1f}" y2="{ys(med):.1f}"/>')
                pts = v if len(v) <= 60 else v[(v < lw) | (v > hw)]
                for i, p in enumerate(pts[:400]):
                    jitter = ((i * 0.618034) % 1.0 - 0.5) * 12
                    out.append(f'<circle class="pt" cx="{cx + jitter:.1f}" cy="{ys(p):.1f}" r="1.8" fill="{colour}"/>')
                out.append("</g>")
            x += slot
        out.append(f'<text class="tick xlab" transform="translate({(gx + x) / 2:.1f},{height - mb + 12}) rotate(20)">'
                   f'{_E(label[:40])}</text>')
        x += 18
    out.append("</svg>")
    return "".join(out)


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
                     f"{f.get('criterion')} (value {_fmt(f.get('value'))}, bound {_fmt(f.get('bound'))})"
                     for f in r.get("failures") or []) or str(r.get("reason") or r.get("termination") or "")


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
    from wcnav.evaluation.metrics import position_error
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
    parts.append(f'<p class="muted">run <code>{_E(rid)}</code> · termination {_E(str(result.get("termination")))}'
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
        figs.append('<figure><figcaption>Trajectory: truth black, odometry red, estimate green; '
                    'hatched obstacles are unknown to the agent\'s map</figcaption>'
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
        from wcnav.evaluation.suite import _scenario_ref
        self.refs = [_scenario_ref(r, Path(suite_path)) if suite_path else r for r in refs]
        self.cache = {}

    def get(self, r: dict):
        from wcnav import config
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
             {"k": "engine", "label": "engine"}, {"k": "seed", "label": "seed", "num": True}]
            + [{"k": f"set:{k}", "label": _short(k), "title": k} for k in matrix_keys]
            + [{"k": "termination", "label": "termination"}, {"k": "failures", "label": "failures"}]
            + [{"k": k, "label": k, "num": True} for k in metric_keys])
    rows = []
    for r in results:
        m = flat_metrics(r.get("metrics"))
        ov = r.get("overrides") or {}
        row = [r.get("run_id"), status(r), r.get("scenario"), r.get("engine"), r.get("seed")]
        row += [_cell(ov.get(k)) for k in matrix_keys]
        row += [r.get("termination"), ", ".join(str(f.get("criterion")) for f in r.get("failures") or [])]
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
    return _decimate(np.asarray(a["truth"], float)[:, :2], 2000)


def _overlay(rs, sc, run_dir_of, truths: dict) -> str:
    traces = []
    for r in rs:
        xy = truths[r["run_id"]] if r["run_id"] in truths else _truth_xy(_load_trace(run_dir_of(r)))
        if xy is not None:
            traces.append((r, xy))
    if not traces:
        return ""
    generated = sc is not None and sc.generator is not None
    note = f"; obstacles: seed {rs[0].get('seed')}'s field (each seed has its own)" if generated else ""
    order = sorted(traces, key=lambda t: STATUSES.index(status(t[0])))     # failures drawn last, on top
    bad = [t for t in order if status(t[0]) != "passed"]
    if len(traces) <= MAX_LINES:
        tracks = [(xy, COLOURS[status(r)], 1.0, 0.75, r["run_id"]) for r, xy in reversed(order)]
        cap = f"{len(traces)} runs: green passed, red failed"
        svg = trajectory_svg(sc, tracks, note=note)
    else:
        shown = bad[:MAX_LINES]
        tracks = [(xy, COLOURS[status(r)], 1.0, 0.8, r["run_id"]) for r, xy in shown]
        raster = density_png([xy for _, xy in traces])
        cap = (f"{len(traces)} runs: the green density is where all of them went; the {len(shown)} "
               f"{'first ' if len(bad) > len(shown) else ''}failed run{'s' if len(shown) != 1 else ''} drawn in red")
        svg = trajectory_svg(sc, tracks, raster=raster, note=note)
    return f"<figure><figcaption>Trajectories (truth): {_E(cap)}</figcaption>{svg}</figure>"


def _distributions(rs, variants, keys_vary) -> str:
    figs = []
    m_of = [flat_metrics(r.get("metrics")) for r in rs]
    loc = [(k, n, c) for k, n, c in LOCALIZATION if any(_num(m.get(k)) is not None for m in m_of)]
    if any(k == "est_final_error_m" for k, _, _ in loc):
        loc = [t for t in loc if t[0] != "pf_final_error_m"]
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
        if any(_num(m.get(k)) is not None for m in m_of):
            svg = box_chart(groups_of((k, k, "#1f77b4")), k.rsplit("_", 1)[-1] if k.endswith(("_m", "_s")) else "")
            if svg:
                figs.append(f"<figure><figcaption>{_E(k)}</figcaption>{svg}</figure>")
    return "".join(figs)


def _comparison(variants, keys_vary) -> str:
    """Variants side by side: runs, verdicts, and the median of each main metric (best bold)."""
    metrics = [k for k in MAIN_METRICS + tuple(k for k, _, _ in LOCALIZATION)
               if any(_num(flat_metrics(r.get("metrics")).get(k)) is not None for rs in variants.values() for r in rs)]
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
            vals = [x for x in (_num(flat_metrics(r.get("metrics")).get(k)) for r in rs) if x is not None]
            med[v] = float(np.median(vals)) if vals else None
        have = [x for x in med.values() if x is not None]
        b = best.get(k, min)(have) if len(have) > 1 else None
        rows.append(f"<tr><th>{_E(k)} (median)</th>" + "".join(
            f'<td{" class=best" if med[v] is not None and med[v] == b else ""}>{_fmt(med[v])}</td>' for v in variants) + "</tr>")
    return ('<figure class="wide"><figcaption>Side by side (median over seeds; bold: the best of the row — '
            'least, or most for min_clearance_m)</figcaption><div class="scroll"><table class="data compare">'
            f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div></figure>")


def suite_html(results, meta: dict, out: Path, scenarios: _Scenarios | None = None,
               truths: dict | None = None) -> str:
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
        parts.append('<div class="figs">' + _overlay(rs, sc, run_dir_of, truths or {}) + _distributions(rs, variants, keys_vary) + "</div>")
        if len(variants) > 1:
            parts.append(_comparison(variants, keys_vary))
    parts.append("</section>")
    parts.append(f'<section id="environment"><h2>Environment and versions</h2>{_environment_html(results)}</section>')
    data = _table_data(results, matrix_keys, href)
    return _page(f"wcnav suite {meta.get('name', '')}", "<main>" + "".join(parts) + "</main>", data)


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")


def _mtime(p: Path) -> str:
    try:
        return datetime.fromtimestamp(p.stat().st_mtime, timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    except OSError:
        return "?"


def build_suite(out: Path, results, meta: dict, scenarios: _Scenarios | None = None,
                rewrite_runs: bool = False) -> Path:
    """Write ``out/report.html`` and every run's page that is missing (all, if ``rewrite_runs``)."""
    out = Path(out)
    meta = {**meta, "built": _now(), "results_time": _mtime(out / "results.jsonl")}
    truths = {}
    for r in results:
        run_dir = out / "runs" / r["run_id"]
        page = run_dir / "report.html"
        if rewrite_runs or not page.exists():
            a = _load_trace(run_dir)
            truths[r["run_id"]] = _truth_xy(a)
            write_run(run_dir, r, scenarios.get(r) if scenarios is not None and status(r) != "error" else None,
                      arrays=a, back="../../report.html")
        else:                            # written by the run's worker, which did not know its suite
            text = page.read_text()
            if BACK_MARK in text:
                page.write_text(text.replace(BACK_MARK, _back_link("../../report.html"), 1))
    path = out / "report.html"
    path.write_text(suite_html(results, meta, out, scenarios, truths))
    return path


def write_suite(results, suite, suite_path, out: Path) -> Path:
    """Called at the end of ``wcnav suite``: ``suite.json`` (for ``wcnav report``) and report.html."""
    out = Path(out)
    meta = {"name": suite.name, "description": suite.description, "suite_file": str(suite_path),
            "scenarios": list(suite.scenarios)}
    (out / "suite.json").write_text(json.dumps(meta, indent=2) + "\n")
    return build_suite(out, results, meta, _Scenarios(suite.scenarios, suite_path))


def rebuild(path) -> Path:
    """``wcnav report DIR``: a suite folder (results.jsonl) or a run folder (result.json)."""
    from wcnav.config import ConfigError
    path = Path(path)
    if (path / "results.jsonl").exists():
        from wcnav.evaluation.suite import read_results
        results = read_results(path / "results.jsonl")
        for i, r in enumerate(results):
            if not isinstance(r, dict) or "run_id" not in r:
                raise ConfigError(f"{path / 'results.jsonl'}: line {i + 1}: not a run result (no run_id)")
        meta = {"name": path.name}
        if (path / "suite.json").exists():
            try:
                meta = json.loads((path / "suite.json").read_text())
            except json.JSONDecodeError as e:
                raise ConfigError(f"{path / 'suite.json'}: not JSON ({e})") from None
        suite_file = meta.get("suite_file")
        refs = meta.get("scenarios") or sorted({r.get("scenario") for r in results}, key=str)
        scenarios = _Scenarios(refs, suite_file if suite_file and Path(suite_file).exists() else None)
        return build_suite(path, results, meta, scenarios, rewrite_runs=True)
    if (path / "result.json").exists():
        try:
            result = json.loads((path / "result.json").read_text())
        except json.JSONDecodeError as e:
            raise ConfigError(f"{path / 'result.json'}: not JSON ({e})") from None
        if not isinstance(result, dict):
            raise ConfigError(f"{path / 'result.json'}: not a run result")
        return write_run(path, result, _run_scenario(path, result))
    raise ConfigError(f"{path}: neither a suite's results folder (results.jsonl) nor a run folder (result.json)")


def _run_scenario(run_dir: Path, result: dict):
    """The scenario of a lone run: from its log's scenario attachment, else its shipped name."""
    if (run_dir / "run.mcap").exists():
        try:
            from wcnav.logs import reader
            return reader.read(run_dir / "run.mcap").scenario()
        except Exception:  # noqa: BLE001 - fall back to the name
            pass
    return _Scenarios([], None).get(result)


def main(args) -> int:
    path = rebuild(args.results)
    print(f"wrote {path}")
    return 0

