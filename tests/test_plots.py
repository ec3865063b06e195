"""The run's and the suite's PNGs laid out by ``plots.tight_layout`` (no layout engine left on the
figure, so ``savefig`` draws once): pixel for pixel what ``Figure.tight_layout`` gave."""
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_report import synth_suite

from wcnav.execution import runner
from wcnav.report import plots
from wcnav.report import summary as report


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def _matplotlibs(fig) -> None:
    fig.tight_layout()


# a room of each kind the figure draws differently: clutter (known and unknown obstacles, three
# rooms), a long corridor (the wide figure, the legend below), the paper's room, people and doors
RUNS = [("clutter", 100, {}), ("clutter", 101, {}), ("clutter", 102, {"generator.unknown_fraction": 0.5}),
        ("hallway", 0, {}), ("paper-fig5", 0, {}), ("hallway-people", 1, {}), ("doorways", 3, {})]


@pytest.mark.parametrize("scenario,seed,overrides", RUNS)
def test_a_runs_trajectory_png_has_the_pixels_figure_tight_layout_gave(tmp_path, monkeypatch, scenario, seed,
                                                                       overrides):
    """A kinematic run's trajectory.png, then the same figure with matplotlib's own
    ``Figure.tight_layout``: the decoded pixels are equal. Seen failing with the layout's pad
    1.08 -> 1.0 in ``plots.tight_layout`` (all seven rooms differ)."""
    drawn = []
    orig = plots.trajectory

    def capture(trace, sc, path, title="", extra=None):
        drawn.append((trace, sc, title))
        orig(trace, sc, path, title=title, extra=extra)
    monkeypatch.setattr(plots, "trajectory", capture)
    runner.run_episode(scenario, seed=seed, engine="kinematic", out=tmp_path, log=False,
                       overrides={**overrides, "time_limit": 25.0})
    (trace, sc, title), = drawn
    monkeypatch.setattr(plots, "tight_layout", _matplotlibs)
    orig(trace, sc, tmp_path / "before.png", title=title)
    a, b = _pixels(tmp_path / "trajectory.png"), _pixels(tmp_path / "before.png")
    assert a.shape == b.shape and np.array_equal(a, b), f"{scenario} s{seed}: the picture changed"


def test_the_suites_pngs_have_the_pixels_figure_tight_layout_gave(tmp_path, monkeypatch):
    """summary.plots' pass/fail grid, error boxes and trajectory overlay, then the same with
    ``Figure.tight_layout``: equal pixels, each. Seen failing with the pad 1.08 -> 1.0."""
    results = synth_suite(tmp_path / "new", 24)
    synth_suite(tmp_path / "old", 24)
    suite = report.config.Suite(name="s", scenarios=["paper-fig3"])
    report.plots(results, suite, tmp_path / "suite.toml", tmp_path / "new")
    monkeypatch.setattr(plots, "tight_layout", _matplotlibs)
    report.plots(results, suite, tmp_path / "suite.toml", tmp_path / "old")
    names = sorted(p.name for p in (tmp_path / "new").glob("*.png"))
    assert names == ["localization_errors.png", "pass_fail.png", "trajectories_paper-fig3.png"]
    for n in names:
        a, b = _pixels(tmp_path / "new" / n), _pixels(tmp_path / "old" / n)
        assert a.shape == b.shape and np.array_equal(a, b), f"{n}: the picture changed"
