"""Suite reports: summary.md (a table per scenario), plots, JUnit XML, and the terminal table.

Pass rates and metrics count verdicts only (``status`` ``passed`` / ``failed``); runs that could
not be carried out (``status`` ``error``) are counted and listed apart, and are ``<error>`` in JUnit.
"""
from __future__ import annotations

import math
import statistics
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wcnav import config, environment
from wcnav.metrics.result import ERROR, PASSED, status
from wcnav.report import estimators
from wcnav.report import html as html_report
from wcnav.report import plots as traj_plots
from wcnav.report.axes import value_axis

# metric -> which end is worst
METRICS = {"final_distance_m": max, "time_to_target_s": max, "collisions": max, "false_arrival": max,
           "min_clearance_m": min,
           "odom_rmse_m": max, "odom_final_error_m": max, "est_rmse_m": max, "est_final_error_m": max,
           "max_wheel_slip": max, "p95_wheel_slip": max, "real_time_factor": min}


def _farthest_from_1(vals):
    return max(vals, key=lambda v: abs(math.log(v)) if v > 0 else math.inf)


# the field-standard metrics (docs/metrics.md), a second table per scenario
FIELD_METRICS = {"odom_ape_rot_rmse_deg": max, "odom_ape_trans_rmse_origin_m": max,
                 "odom_rpe_trans_1m_rmse_m": max, "odom_drift_pct_5m": max,
                 "est_ape_trans_rmse_m": max, "est_ape_rot_rmse_deg": max, "est_rpe_trans_1m_rmse_m": max,
                 "est_drift_pct_5m": max, "est_anees": _farthest_from_1, "est_nees_in_95_frac": min,
                 "spl": min, "danger_time_frac": max, "mean_abs_accel_mps2": max, "rms_jerk_mps3": max,
                 "cmd_speed_tv_mps": max, "cmd_yaw_rate_tv_rps": max, "curvature_p95_per_m": max,
                 "total_turn_deg": max}


def _groups(results):
    g = defaultdict(list)
    for r in results:
        g[(r["scenario"], r["engine"])].append(r)
    return g


def _fmt(v):
    if v is None:
        return "–"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


class Row(NamedTuple):
    """One scenario x engine: ``runs`` verdicts of which ``passed`` passed, ``errors`` runs that
    could not be carried out, and {metric: (median, worst)} over the verdicts."""
    scenario: str
    engine: str
    runs: int
    passed: int
    stats: dict
    errors: int


def summary_rows(results, metrics=None) -> list[Row]:
    """The rows of ``metrics`` (default :data:`METRICS`)."""
    rows = []
    for (scenario, engine), rs in sorted(_groups(results).items()):
        verdicts = [r for r in rs if status(r) != ERROR]
        stats = {}
        for m, worst in (metrics or METRICS).items():
            vals = [r["metrics"].get(m) for r in verdicts if r["metrics"].get(m) is not None]
            stats[m] = (statistics.median(vals), worst(vals)) if vals else (None, None)
        rows.append(Row(scenario, engine, len(verdicts), sum(status(r) == PASSED for r in verdicts), stats,
                        len(rs) - len(verdicts)))
    return rows


def _error_text(r) -> str:
    e = r.get("error") or {"kind": "?", "reason": "; ".join(str(f["value"]) for f in r["failures"]), "attempts": 1}
    return f"{e['kind']}: {e['reason']} ({e['attempts']} attempt{'s' if e['attempts'] != 1 else ''})"


def summary_md(results, suite) -> str:
    errors = [r for r in results if status(r) == ERROR]
    n_ok = sum(status(r) == PASSED for r in results)
    head = f"{len(results) - len(errors)} verdicts, {n_ok} passed."
    if errors:
        head += (f" {len(errors)} of {len(results)} runs could not be carried out (infrastructure errors: "
                 "not counted in the pass rates; `wcnav suite --resume` runs them again).")
    lines = [f"# Suite `{suite.name}`", "", suite.description or "", "", head, ""]
    by_scenario = defaultdict(list)
    for row in summary_rows(results):
        by_scenario[row.scenario].append(row)
    for scenario, rows in by_scenario.items():
        lines += [f"## {scenario}", "", "| engine | verdicts | pass rate | errors | " + " | ".join(
            f"{m} (median / worst)" for m in METRICS) + " |",
            "|---|---|---|---|" + "---|" * len(METRICS)]
        for row in rows:
            cells = " | ".join(f"{_fmt(a)} / {_fmt(b)}" for a, b in row.stats.values())
            rate = f"{row.passed / row.runs:.0%}" if row.runs else "–"
            lines.append(f"| {row.engine} | {row.runs} | {rate} | {row.errors} | {cells} |")
        lines.append("")
        lines += _field_table(results, scenario)
        fails = [r for r in results if r["scenario"] == scenario and status(r) not in (PASSED, ERROR)]
        if fails:
            lines += ["Failed runs:", ""]
            for r in fails:
                why = "; ".join(f"{f['criterion']} (value {_fmt(f['value'])}, bound {_fmt(f['bound'])})"
                                for f in r["failures"])
                lines.append(f"- `{r['run_id']}`: {why}")
            lines.append("")
        errs = [r for r in errors if r["scenario"] == scenario]
        if errs:
            lines += ["Infrastructure errors (no verdict):", ""]
            lines += [f"- `{r['run_id']}`: {_error_text(r)}" for r in errs]
            lines.append("")
    lines += environment.summary_lines(results)
    lines += ["Plots: `pass_fail.png`, `localization_errors.png`, `trajectories_<scenario>.png`.",
              "Metric definitions and the evo commands that reproduce them: wcnav's docs/metrics.md.", ""]
    return "\n".join(lines)


def _field_table(results, scenario) -> list[str]:
    """The field-standard metrics of ``scenario`` (those any run has), median / worst."""
    rows = summary_rows([r for r in results if r["scenario"] == scenario], FIELD_METRICS)
    have = [m for m in FIELD_METRICS if any(row.stats[m][0] is not None for row in rows)]
    if not have:
        return []
    lines = ["| engine | " + " | ".join(f"{m} (median / worst)" for m in have) + " |",
             "|---|" + "---|" * len(have)]
    for row in rows:
        lines.append(f"| {row.engine} | " + " | ".join(f"{_fmt(row.stats[m][0])} / {_fmt(row.stats[m][1])}"
                                                         for m in have) + " |")
    return lines + [""]


def junit_xml(results, suite) -> str:
    root = ET.Element("testsuites")
    statuses = [status(r) for r in results]
    ts = ET.SubElement(root, "testsuite", name=f"wcnav.{suite.name}", tests=str(len(results)),
                       failures=str(statuses.count("failed")), errors=str(statuses.count(ERROR)))
    for r, st in zip(results, statuses):
        tc = ET.SubElement(ts, "testcase", classname=f"wcnav.{suite.name}.{r['scenario']}", name=r["run_id"],
                           time=f"{r['metrics'].get('wall_time_s', 0.0):.3f}")
        if st == ERROR:
            msg = _error_text(r)
            ET.SubElement(tc, "error", message=msg, type=(r.get("error") or {}).get("kind", "error")).text = msg
        elif st != PASSED:
            msg = "; ".join(f"{f['criterion']}: value {_fmt(f['value'])}, bound {_fmt(f['bound'])}"
                            for f in r["failures"])
            ET.SubElement(tc, "failure", message=msg, type="criteria").text = msg
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _column(r) -> tuple:
    """The pass/fail grid's column of a run: its matrix point (overrides, list values frozen) and seed."""
    return html_report.matrix_point(r), r["seed"]


def plots(results, suite, suite_path: Path, out: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    # pass/fail grid: rows scenario x engine, columns matrix point x seed
    rows = sorted({(r["scenario"], r["engine"]) for r in results})
    col_of = sorted({_column(r) for r in results}, key=str)
    grid = np.full((len(rows), len(col_of)), np.nan)
    for r in results:
        grid[rows.index((r["scenario"], r["engine"])), col_of.index(_column(r))] = {PASSED: 1.0, ERROR: 0.5}.get(
            status(r), 0.0)
    fig, ax = plt.subplots(figsize=(max(4, 0.35 * len(col_of) + 2), max(2, 0.4 * len(rows) + 1)))
    ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_yticks(range(len(rows)), [f"{s} ({e})" for s, e in rows], fontsize=7)
    ax.set_xticks(range(len(col_of)), [(" ".join(f"{k.split('.')[-1]}={html_report.thawed(v)}" for k, v in o) + f" s{s}").strip()
                                       for o, s in col_of], rotation=90, fontsize=6)
    ax.set_title(f"{suite.name}: pass (green) / fail (red)"
                 + (" / infrastructure error (yellow)" if ERROR in map(status, results) else ""))
    traj_plots.tight_layout(fig)
    fig.savefig(out / "pass_fail.png", dpi=100)
    plt.close(fig)

    # localization error distributions
    groups = _groups(results)
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(groups) + 2), 4))
    labels, odom, pf = [], [], []
    for (s, e), rs in sorted(groups.items()):
        labels.append(f"{s}\n{e}")
        odom.append([r["metrics"].get("odom_final_error_m", np.nan) for r in rs])
        pf.append([r["metrics"].get("est_final_error_m", np.nan) for r in rs])
    pos = np.arange(len(labels))
    ax.boxplot([np.asarray(o)[np.isfinite(o)] for o in odom], positions=pos - 0.18, widths=0.3,
               patch_artist=True, boxprops={"facecolor": "tab:red", "alpha": 0.5})
    ax.boxplot([np.asarray(p)[np.isfinite(p)] for p in pf], positions=pos + 0.18, widths=0.3,
               patch_artist=True, boxprops={"facecolor": "tab:green", "alpha": 0.5})
    ax.set_xticks(pos, labels, fontsize=7)
    ax.set_ylabel("final position error (m): odometry red, filter green")
    scale, lo, hi = value_axis(np.concatenate([np.ravel(x) for x in odom + pf]))   # every box inside, none below 0
    ax.set_yscale(scale)
    ax.set_ylim(lo, hi)
    traj_plots.tight_layout(fig)
    fig.savefig(out / "localization_errors.png", dpi=100)
    plt.close(fig)

    # all trajectories of a scenario overlaid
    for scenario in sorted({r["scenario"] for r in results}):
        rs = [r for r in results if r["scenario"] == scenario and (out / "runs" / r["run_id"] / "trace.npz").exists()]
        if not rs:
            continue
        first = rs[0]
        sc = None
        for ref in suite.scenarios:
            try:
                cand = config.load_scenario(config.suite_scenario_ref(ref, suite_path), first.get("overrides") or None,
                                            seed=first["seed"])
            except config.ConfigError:
                continue
            if cand.name == scenario:
                sc = cand
                break
        fig, ax = plt.subplots(figsize=(7, 7))
        if sc is not None:
            traj_plots.draw_map(ax, sc)
            ax.plot(sc.target.x, sc.target.y, "b*", ms=12)
        for r in rs:
            tr = np.load(out / "runs" / r["run_id"] / "trace.npz")["truth"]
            ax.plot(tr[:, 0], tr[:, 1], "-", lw=0.9, color="tab:green" if r["passed"] else "tab:red", alpha=0.7)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.grid(alpha=0.3)
        generated = sc is not None and sc.generator is not None
        ax.set_title(f"{scenario}: {len(rs)} runs (green passed, red failed)"
                     + (f"\nobstacles drawn: seed {first['seed']}'s field (each seed has its own)" if generated else ""))
        traj_plots.tight_layout(fig)
        fig.savefig(out / f"trajectories_{scenario}.png", dpi=100)
        plt.close(fig)


def write_all(results, suite, suite_path: Path, out: Path, junit: str | None = None):
    text = summary_md(results, suite)
    if results and estimators.applies(results):          # agent kinds compared (the estimators suite)
        text += "\n" + estimators.write(results, out)
    (out / "summary.md").write_text(text)
    if junit:
        Path(junit).parent.mkdir(parents=True, exist_ok=True)
        Path(junit).write_text(junit_xml(results, suite))
    if results:
        plots(results, suite, suite_path, out)
    html_report.write_suite(results, suite, suite_path, out)


def print_table(results, rich_terminal: bool):
    rows = summary_rows(results)
    cols = ("final_distance_m", "collisions", "min_clearance_m", "odom_rmse_m", "est_rmse_m", "est_final_error_m")
    if rich_terminal:
        from rich.console import Console
        from rich.table import Table
        t = Table(title="verdicts (median / worst)")
        for c in ("scenario", "engine", "passed", "errors") + cols:
            t.add_column(c)
        for s, e, n, ok, stats, err in rows:
            t.add_row(s, e, f"[{'green' if ok == n else 'red'}]{ok}/{n}[/]",
                      f"[{'yellow' if err else 'default'}]{err}[/]",
                      *(f"{_fmt(stats[c][0])} / {_fmt(stats[c][1])}" for c in cols))
        Console().print(t)
        return
    print(f"{'scenario':14s} {'engine':9s} {'passed':>7s} {'errors':>6s}  " + "  ".join(f"{c:>18s}" for c in cols))
    for s, e, n, ok, stats, err in rows:
        print(f"{s:14s} {e:9s} {ok:>3d}/{n:<3d} {err:>6d}  " + "  ".join(
            f"{_fmt(stats[c][0]) + ' / ' + _fmt(stats[c][1]):>18s}" for c in cols))
