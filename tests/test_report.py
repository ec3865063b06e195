"""report.html: contents from synthetic and real results, value axes, and the page in a real
headless Chromium (Debian's package, driven by Playwright): no console errors, every run link
resolves, sorting reorders rows, a 1000-run report opens (time recorded), a screenshot."""
import json
import os
import re
import shutil
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wcnav import cli, config
from wcnav.report import axes
from wcnav.report import html as html_report
from wcnav.report import summary as report
from wcnav.report import svg as svg_mod

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REQUIRE = bool(os.environ.get("WCNAV_REQUIRE_BROWSER"))        # set by .ci/run: absence is a failure


def synth_suite(out: Path, n: int, seed: int = 0) -> list[dict]:
    """``n`` runs of paper-fig3 (two engines x two particle counts x seeds) with tracks, some
    failed, some infrastructure errors, metrics no report knows (``spl``, a nested dict), half of
    the results without a ``status`` field (the fallback) and an ``environment`` record."""
    rng = np.random.default_rng(seed)
    sc = config.load_scenario("paper-fig3", seed=0)
    (out / "runs").mkdir(parents=True)
    results = []
    for i in range(n):
        engine = ("kinematic", "physics")[i % 2]
        particles = (200, 500)[(i // 2) % 2]
        s = i // 4
        rid = f"paper-fig3-{engine}-p{particles}-s{s}"
        kind = "error" if i % 97 == 13 else ("failed" if i % 17 == 5 else "passed")
        r = {"run_id": rid, "scenario": "paper-fig3", "engine": engine, "seed": s,
             "agent": {"kind": "paper", "entry_point": "wcnav.agent.stacks:paper", "source": "shipped", "version": "0"},
             "overrides": {"agent.localization.particles": particles}, "passed": kind == "passed",
             "unavailable": [], "config_sha256": None,
             "environment": {"wcnav": "0.1.0", "cpu": "synthetic", "numpy": np.__version__}}
        if kind == "error":
            r.update(status="error", stop="error", metrics={}, log=None, failures=[],
                     error={"kind": "worker-lost", "reason": "killed by signal 9", "attempts": 3})
        else:
            t = np.linspace(0.0, 20.0, 400)
            u = t / t[-1]
            bulge = rng.normal(0.6, 0.2)
            truth = np.c_[sc.start.x + (sc.target.x - sc.start.x) * u + bulge * np.sin(np.pi * u),
                          sc.start.y + (sc.target.y - sc.start.y) * u - bulge * np.sin(np.pi * u), np.zeros_like(t)]
            odom = truth + np.c_[0.02 * t * rng.normal(1, 0.3), -0.01 * t, np.zeros_like(t)]
            est = truth + rng.normal(0, 0.03, truth.shape)
            rd = out / "runs" / rid
            rd.mkdir()
            np.savez(rd / "trace.npz", t=t, truth=truth, odom=odom, estimate=est)
            final = float(rng.uniform(0.05, 0.29)) if kind == "passed" else float(rng.uniform(0.5, 2.0))
            m = {"reached_target": kind == "passed", "final_distance_m": final, "time_to_target_s": 20.0,
                 "collisions": 0 if kind == "passed" else 1, "min_clearance_m": float(rng.uniform(0.1, 0.4)),
                 "path_length_m": float(np.sum(np.hypot(*np.diff(truth[:, :2], axis=0).T))),
                 "odom_final_error_m": float(np.hypot(*(odom - truth)[-1, :2])),
                 "est_final_error_m": float(np.hypot(*(est - truth)[-1, :2])),
                 "spl": float(rng.uniform(0.5, 1.0)), "smoothness": {"jerk": float(rng.uniform(0, 3))},
                 "real_time_factor": None if i % 50 == 0 else float(rng.uniform(5, 30))}
            fails = [] if kind == "passed" else [{"criterion": "max_collisions", "value": 1, "bound": 0}]
            r.update(stop="arrived" if kind == "passed" else "collision", metrics=m, failures=fails, log=None,
                     non_finite=["real_time_factor"] if m["real_time_factor"] is None else [])
            if i % 2:
                r["status"] = kind
            (rd / "result.json").write_text(json.dumps(r))
        results.append(r)
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in results))
    (out / "suite.json").write_text(json.dumps({"name": "synthetic", "description": f"{n} synthetic runs",
                                                "scenarios": ["paper-fig3"]}))
    return results


def _blob(html_text: str) -> dict:
    m = re.search(r'<script type="application/json" id="runs-data">(.*?)</script>', html_text, re.S)
    return json.loads(m.group(1))


# --------------------------------------------------------------------------- the page's content

def test_every_metric_is_a_column_errors_apart_and_status_falls_back(tmp_path):
    results = synth_suite(tmp_path, 120)
    assert cli.main(["report", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text()
    data = _blob(page)
    keys = [c["k"] for c in data["cols"]]
    assert "spl" in keys and "smoothness.jerk" in keys and "final_distance_m" in keys
    st_i = keys.index("status")
    by_id = {row[0]: row[st_i] for row in data["rows"]}
    for r in results:                      # status, else passed -> "passed", not passed -> "failed"
        assert by_id[r["run_id"]] == r.get("status", "passed" if r["passed"] else "failed")
    n_err = sum(r.get("status") == "error" for r in results)
    n_fail = sum(1 for r in results if r.get("status", "x") != "error" and not r["passed"])
    assert n_err and n_fail
    assert f"Infrastructure errors (not verdicts: the run could not be carried out): {n_err}" in page
    assert f"Failed runs: {n_fail}" in page
    assert page.index("Failed runs:") < page.index('id="grid"')        # failures first
    assert f"{len(results) - n_err - n_fail}/{len(results) - n_err} passed" in page
    assert "synthetic" in page and "numpy" in page                    # environment shown
    for r in results:                      # every run has a page (errors too) linking its files
        run_page = (tmp_path / html_report.run_page(r["run_id"])).read_text()
        assert "../../report.html" in run_page
        if r.get("status") != "error":
            assert 'href="result.json"' in run_page and "<polyline" in run_page
    assert "http://" not in page.replace("http://www.w3.org/2000/svg", "") and "https://" not in page


def test_a_sweep_gets_a_side_by_side_comparison(tmp_path):
    synth_suite(tmp_path, 40)
    html_report.rebuild(tmp_path)
    page = (tmp_path / "report.html").read_text()
    assert "Side by side" in page
    for label in ("kinematic particles=200", "physics particles=500"):
        assert f"<th>{label}</th>" in page


@given(st.lists(st.floats(0.0, 1e4, allow_nan=False), min_size=1, max_size=40))
@settings(max_examples=200, deadline=None)
def test_value_axis_holds_every_value_and_no_negative_tick(values):
    scale, lo, hi = axes.value_axis(values)
    assert lo >= 0.0 and lo <= min(values) and hi >= max(values) and hi > lo
    if scale == "log":
        assert lo > 0.0
    tk = axes.ticks(scale, lo, hi)
    assert tk and all(lo - 1e-9 <= t <= hi + 1e-9 and t >= 0.0 for t in tk)


def test_svg_boxes_fit_and_log_axis_when_values_span_decades():
    odom, est = [0.8, 1.1, 2.9, 40.0], [0.01, 0.02, 0.015, 0.03]
    svg = svg_mod.box_chart([("a", [("odometry", "#d62728", odom), ("estimate", "#2ca02c", est)])], "m")
    assert 'data-scale="log"' in svg
    ticks = [float(t) for t in re.findall(r'class="tick ytick"[^>]*>([^<]+)<', svg)]
    assert ticks and min(ticks) > 0
    top, bottom = (float(re.search(f'data-plot-{w}="([0-9.]+)"', svg).group(1)) for w in ("top", "bottom"))
    ys = [float(y) for y in re.findall(r'<circle class="pt" cx="[^"]+" cy="([^"]+)"', svg)]
    assert len(ys) == 8 and all(top <= y <= bottom for y in ys)


def test_png_localization_boxplot_holds_every_box_and_no_negative_tick(tmp_path, monkeypatch):
    """The suite's localization_errors.png: was symlog with ticks below zero and cut off boxes."""
    import matplotlib.figure
    seen = {}
    orig = matplotlib.figure.Figure.savefig

    def spy(fig, fname, *a, **kw):
        if str(fname).endswith("localization_errors.png"):
            ax = fig.axes[0]
            seen["ylim"], seen["ticks"] = ax.get_ylim(), [t for t in ax.get_yticks()
                                                           if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        return orig(fig, fname, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    results = synth_suite(tmp_path, 12)
    suite = config.Suite(name="s", scenarios=["paper-fig3"])
    report.plots([r for r in results if r["metrics"]], suite, tmp_path / "suite.toml", tmp_path)
    vals = [r["metrics"][k] for r in results if r["metrics"] for k in ("odom_final_error_m", "est_final_error_m")]
    lo, hi = seen["ylim"]
    assert lo >= 0 and lo <= min(vals) and hi >= max(vals)
    assert seen["ticks"] and min(seen["ticks"]) >= 0


def test_report_of_a_bad_folder_is_bad_input(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path)]) == 2
    assert "neither a suite's results folder" in capsys.readouterr().err
    (tmp_path / "result.json").write_text("{not json")
    assert cli.main(["report", str(tmp_path)]) == 2
    assert "result.json: expected one JSON object" in capsys.readouterr().err


def test_wcnav_run_writes_a_one_run_report(tmp_path):
    out = tmp_path / "run"
    code = cli.main(["run", "paper-fig3", "--engine", "kinematic", "--out", str(out), "--set", "time_limit=3"])
    assert code in (0, 1)
    page = (out / "report.html").read_text()
    result = json.loads((out / "result.json").read_text())
    assert f"{result['metrics']['final_distance_m']:.4g}" in page
    for f in ("result.json", "run.mcap"):
        assert f'href="{f}"' in page and (out / f).exists()
    assert "reach_target" in page                 # a 3 s run fails: criterion with value and bound
    assert "time_limit=3" in page
    (out / "clip.mp4").write_bytes(b"")           # a rendered video, then `wcnav report RUN_DIR`
    assert cli.main(["report", str(out)]) == 0
    assert 'src="clip.mp4"' in (out / "report.html").read_text()


# --------------------------------------------------------------------------- in a real browser

def _browser():
    if CHROMIUM is None:
        if REQUIRE:
            pytest.fail("WCNAV_REQUIRE_BROWSER is set but no chromium is on PATH (apt-get install chromium)")
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        if REQUIRE:
            raise
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    return sync_playwright, CHROMIUM


ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--no-first-run", "--disable-sync"]


def _open(pw, exe):
    b = pw.chromium.launch(executable_path=exe, args=ARGS)
    page = b.new_page(viewport={"width": 1400, "height": 900})
    problems = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
    page.on("request", lambda r: problems.append(f"network: {r.url}") if not r.url.startswith(("file:", "data:")) else None)
    return b, page, problems


def _local(page, href_abs: str) -> Path:
    u = urlparse(href_abs)
    assert u.scheme == "file", href_abs
    return Path(unquote(u.path))


def test_real_suite_report_in_chromium(tmp_path):
    sync_playwright, exe = _browser()
    suite = tmp_path / "mini.toml"
    suite.write_text('name = "mini"\ndescription = "the paper agent against one without telemetry"\n'
                     'scenarios = ["paper-fig3"]\nseeds = [0, 1]\nengine = "kinematic"\n[matrix]\n'
                     '"agent.kind" = ["paper", "agent_fixtures:blind"]\n"time_limit" = [6.0]\n')
    out = tmp_path / "out"
    assert cli.main(["suite", str(suite), "--jobs", "1", "--out", str(out)]) in (0, 1)
    results = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    with sync_playwright() as pw:
        b, page, problems = _open(pw, exe)
        page.goto((out / "report.html").as_uri(), wait_until="load")
        assert page.inner_text("h1").startswith("Suite mini")
        compare = page.inner_text("table.compare")                 # the agent.kind sweep side by side
        assert "kind=paper" in compare and "kind=agent_fixtures:blind" in compare
        cells = page.eval_on_selector_all("#grid a.cell", "els => els.map(e => e.href)")
        assert len(cells) == len(results)
        links = page.eval_on_selector_all("a[href]", "els => els.map(e => e.href)")
        for h in links:
            if not h.split("#")[0] == page.url.split("#")[0]:
                assert _local(page, h.split("#")[0]).exists(), h
        page.click("#grid a.cell")                                 # a run's page: its files resolve
        assert "seed" in page.inner_text("h1")
        run_links = page.eval_on_selector_all("a[href]", "els => els.map(e => e.href)")
        assert any(h.endswith("run.mcap") for h in run_links) and any(h.endswith("result.json") for h in run_links)
        for h in run_links:
            assert _local(page, h).exists(), h
        shot = tmp_path / "run.png"
        page.screenshot(path=str(shot))
        assert not problems, problems
        b.close()
    _assert_picture(shot)


def _assert_picture(path: Path):
    import matplotlib.image
    img = matplotlib.image.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 300
    assert float(np.std(img[..., :3])) > 0.05          # not a blank page


def test_1000_run_report_opens_sorts_and_filters_in_chromium(tmp_path, record_property):
    sync_playwright, exe = _browser()
    results = synth_suite(tmp_path, 1000, seed=1)
    t0 = time.perf_counter()
    html_report.rebuild(tmp_path)
    build_s = time.perf_counter() - t0
    with sync_playwright() as pw:
        b, page, problems = _open(pw, exe)
        t0 = time.perf_counter()
        page.goto((tmp_path / "report.html").as_uri(), wait_until="load")
        page.wait_for_selector("#runs tbody tr")
        open_s = time.perf_counter() - t0
        record_property("report_1000_runs_open_s", round(open_s, 3))
        record_property("report_1000_runs_build_s", round(build_s, 3))
        print(f"\n1000-run report: built in {build_s:.2f} s, opened in Chromium in {open_s:.2f} s, "
              f"{(tmp_path / 'report.html').stat().st_size / 1e6:.2f} MB")
        assert open_s < 60.0                          # generous: a record, not a speed test

        cells = page.eval_on_selector_all("#grid a.cell", "els => els.map(e => e.getAttribute('href'))")
        assert len(cells) == 1000
        assert all((tmp_path / h).exists() for h in set(cells))

        data = _blob((tmp_path / "report.html").read_text())
        col = [c["k"] for c in data["cols"]].index("final_distance_m")
        assert "failed" in page.inner_text("#runs tbody tr:first-child")        # failures first

        def column():
            return page.eval_on_selector_all(f"#runs tbody tr td:nth-child({col + 1})", "els => els.map(e => e.textContent)")

        def ids():
            return page.eval_on_selector_all("#runs tbody tr td:first-child", "els => els.map(e => e.textContent)")

        before = ids()
        page.click(f"#runs thead th[data-col='{col}']")
        finals = sorted((r["metrics"]["final_distance_m"], r["run_id"]) for r in results if r["metrics"])
        assert ids() == [rid for _, rid in finals[:100]]        # the 100 least, in order
        assert ids() != before
        page.click(f"#runs thead th[data-col='{col}']")
        assert ids() == [rid for _, rid in finals[::-1][:100]]
        shown = [float(x) for x in column()]
        assert shown == sorted(shown, reverse=True)

        rtf = [c["k"] for c in data["cols"]].index("real_time_factor")      # a non-finite one (null) sorts last
        assert data["cols"][rtf]["num"]
        page.click(f"#runs thead th[data-col='{rtf}']")
        page.click(f"#runs thead th[data-col='{rtf}']")
        top = page.eval_on_selector_all(f"#runs tbody tr td:nth-child({rtf + 1})", "els => els.map(e => e.textContent)")
        assert all(x != "–" and float(x) < 30 for x in top), top

        page.select_option("#status", "error")
        n_err = sum(r.get("status") == "error" for r in results)
        assert page.inner_text("#count") == f"{n_err} of 1000 runs"
        page.select_option("#status", "")
        page.fill("#filter", "final_distance_m>1")
        n_far = sum(1 for r in results if r["metrics"] and r["metrics"]["final_distance_m"] > 1)
        assert page.inner_text("#count") == f"{n_far} of 1000 runs"
        page.fill("#filter", "")

        # every box plot's boxes and points lie inside its plot area
        outside = page.evaluate("""() => {
            const bad = [];
            for (const svg of document.querySelectorAll('svg.box')) {
              const top = +svg.dataset.plotTop, bottom = +svg.dataset.plotBottom;
              for (const el of svg.querySelectorAll('rect.box, circle.pt')) {
                const bb = el.getBBox();
                if (bb.y < top - 2 || bb.y + bb.height > bottom + 2) bad.push(el.outerHTML);
              }
              for (const t of svg.querySelectorAll('text.ytick')) if (parseFloat(t.textContent) < 0) bad.push(t.outerHTML);
            }
            return bad; }""")
        assert not outside, outside[:3]
        shot = tmp_path / "report.png"
        page.screenshot(path=str(shot))
        if os.environ.get("WCNAV_SCREENSHOT"):
            shutil.copy(shot, os.environ["WCNAV_SCREENSHOT"])
        assert not problems, problems
        b.close()
    _assert_picture(shot)


def test_a_suite_whose_matrix_key_takes_list_values_is_summarized(tmp_path):
    """A ``[matrix]`` key whose values are lists (a person's waypoints, a point): the summary's
    pass/fail grid and the HTML report keyed their columns by the overrides as a tuple of items,
    and a list in it is unhashable — `wcnav suite` crashed after writing results.jsonl (bug caught:
    TypeError: unhashable type: 'list', in report/summary.py's plots and report/html.py's grid)."""
    results = synth_suite(tmp_path, 8)
    for i, r in enumerate(results):
        r["overrides"] = {"people.0.waypoints": [[1.0, 2.0], [3.0, float(i % 2)]]}
    suite = config.Suite(name="s", scenarios=["paper-fig3"])
    report.write_all(results, suite, tmp_path / "suite.toml", tmp_path)
    assert (tmp_path / "summary.md").exists() and (tmp_path / "pass_fail.png").exists()
    page = "".join(p.read_text() for p in tmp_path.glob("*.html"))
    assert "waypoints=[[1.0, 2.0], [3.0, 0.0]]" in page and "waypoints=[[1.0, 2.0], [3.0, 1.0]]" in page


def _people_suite(out: Path) -> dict:
    """hallway-people runs (scripted and social, two seeds) with the people's poses in their traces,
    as a run writes them (``people``: time x person x (x, y, heading)); returns run_id -> people."""
    (out / "runs").mkdir(parents=True)
    rng = np.random.default_rng(3)
    results, walked = [], {}
    for behaviour in ("scripted", "social"):
        for seed in (0, 1):
            sc = config.load_scenario("hallway-people", {"generator.behaviour": behaviour}, seed=seed)
            rid = f"hallway-people-{behaviour}-s{seed}"
            t = np.linspace(0.0, 30.0, 301)
            truth = np.c_[t / 4.0, 0.1 * np.sin(t / 5.0), np.zeros_like(t)]
            start = np.array([[p.start[0], p.start[1]] for p in sc.people])
            people = np.concatenate([start[None] + np.cumsum(rng.normal(0, 0.03, (len(t), len(start), 2)), axis=0),
                                     np.zeros((len(t), len(start), 1))], axis=2)
            rd = out / "runs" / rid
            rd.mkdir()
            np.savez(rd / "trace.npz", t=t, truth=truth, odom=truth, estimate=truth, people=people)
            r = {"run_id": rid, "scenario": "hallway-people", "engine": "kinematic", "seed": seed,
                 "agent": {"kind": "paper"}, "overrides": {"generator.behaviour": behaviour},
                 "passed": seed == 0, "status": "passed" if seed == 0 else "failed", "stop": "collision",
                 "metrics": {"reached_target": seed == 0, "collisions_people": seed}, "failures": [], "log": None,
                 "unavailable": []}
            (rd / "result.json").write_text(json.dumps(r))
            results.append(r)
            walked[rid] = (behaviour, people)
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in results))
    (out / "suite.json").write_text(json.dumps({"name": "people-mini", "description": "synthetic",
                                                "scenarios": ["hallway-people"]}))
    return walked


def test_the_suite_overlay_draws_each_runs_people_where_their_trace_puts_them(tmp_path):
    """Every run's people are drawn in its group's overlay, under the chair's tracks, in their
    behaviour's colour, at the trace's coordinates (read back through the SVG's own start and
    target markers). Bugs caught: no people in the overlay (before), the colours swapped, x and y
    swapped, people drawn over the chair's tracks."""
    walked = _people_suite(tmp_path)
    assert cli.main(["report", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text()
    figs = re.findall(r"<figure><figcaption>Trajectories \(truth\): (.*?)</figcaption>(<svg.*?</svg>)</figure>",
                      page, re.S)
    assert len(figs) == 1                                      # one scenario: both behaviours in one overlay
    sc = config.load_scenario("hallway-people", seed=0)
    colour = {"scripted": "#d62ab0", "social": "#7b3fd6"}
    seen = set()
    for cap, svg in figs:
        assert "pink (scripted) and violet (social)" in cap
        tx, ty = (float(v) for v in re.search(r'class="target" cx="([-\d.]+)" cy="([-\d.]+)"', svg).groups())
        sx, sy = (float(v) + 4 for v in re.search(r'class="start" x="([-\d.]+)" y="([-\d.]+)"', svg).groups())
        k = (tx - sx) / (sc.target.x - sc.start.x)             # px per m (one scale for x and y)
        lines = re.findall(r'<polyline [^>]*stroke="(#[0-9a-f]+)"[^>]*points="([-\d ]+)"><title>(.*?)</title>', svg)
        first_chair = min(i for i, (_, _, title) in enumerate(lines) if "person" not in title)
        for i, (stroke, nums, title) in enumerate(lines):
            m = re.fullmatch(r"(\S+): person (\d+) \((\w+)\)", title)
            if m is None:
                continue
            rid, j, kind = m.group(1), int(m.group(2)), m.group(3)
            behaviour, people = walked[rid]
            assert kind == behaviour and stroke == colour[behaviour] and i < first_chair
            px = np.array(nums.split(), float).reshape(-1, 2) / 10.0
            xy = np.c_[sc.start.x + (px[:, 0] - sx) / k, sc.start.y - (px[:, 1] - sy) / k]
            ref = people[:, j, :2]
            assert len(xy) == len(ref)
            assert np.abs(xy - ref).max() < 0.1 / k + 1e-9         # 0.1 px, the SVG's resolution
            seen.add((rid, j))
    assert seen == {(rid, j) for rid, (_, p) in walked.items() for j in range(p.shape[1])}


def test_a_table_valued_matrix_point_is_a_hashable_key_that_thaws_back():
    """A suite matrix may set a table (``"agent.localization.recovery" = [{}]``); its results'
    overrides then hold a dict. Caught: frozen() leaving dicts as they are (the suite's summary
    failed with "unhashable type: 'dict'" after every run had been written)."""
    from wcnav.report.html import matrix_point, thawed
    r = {"overrides": {"agent.localization.recovery": {"spread": [0.1, 0.1, 0.3], "alpha_fast": 0.2},
                       "generator.behaviour": "social"}}
    key = matrix_point(r)
    assert {key: 1}[matrix_point({"overrides": dict(reversed(list(r["overrides"].items())))})] == 1
    assert {k: thawed(v) for k, v in key} == r["overrides"]
