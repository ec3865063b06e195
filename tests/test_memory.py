"""A run's memory (docs/history/performance-rounds.md, "Round 4 (2026-12-24): the log and memory"): what a run
that does not need them does not import, and the chi-square quantile the run's metrics take
without scipy.stats."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as hs
from scipy.stats import chi2

from wcnav.metrics import consistency

ROOT = Path(__file__).parents[1]
HEAVY = ("matplotlib", "scipy.stats", "filterpy")


def _imported_by(code: str) -> list[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    probe = f"{code}\nimport json, sys; print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_physics_run_without_plots_imports_no_matplotlib_scipy_stats_or_filterpy(tmp_path):
    """The paper agent's physics run with its log, as the bench's peak_rss_mb measures it: 411 ->
    344 MB without these three. Seen to fail with each put back: report/plots.py importing
    matplotlib.pyplot at module level (execution/runner.py imports it), metrics/consistency.py's
    ``from scipy.stats import chi2``, agent/stacks.py importing agent/localizers/kalman.py
    (filterpy, scipy.stats) at module level."""
    code = (f"import wcnav; wcnav.run('paper-fig5', engine='physics', out={str(tmp_path / 'run')!r}, plot=False, "
            "overrides={'time_limit': 0.5})")
    assert _imported_by(code) == []


def test_the_probe_sees_them_where_they_are_used(tmp_path):
    """The probe above is not blind: a Kalman agent's run imports filterpy and scipy.stats, a run
    that plots imports matplotlib."""
    code = (f"import wcnav; wcnav.run('paper-fig5', engine='kinematic', out={str(tmp_path / 'run')!r}, "
            "overrides={'time_limit': 0.5, 'agent.kind': 'paper-ekf'})")
    assert _imported_by(code) == list(HEAVY)


@settings(max_examples=200, deadline=None)
@given(p=hs.floats(0.0, 1.0), dof=hs.one_of(hs.integers(1, 30_000).map(float), hs.floats(0.05, 1e5)))
def test_chi2_quantile_is_scipy_stats_chi2_ppf_bit_for_bit(p, dof):
    """scipy.stats' own chi2.ppf the oracle, to the bit (result.json's consistency metrics stay
    the same). Seen to fail: ``gammaincinv(dof, p)`` (no halving), ``1 - p``, and without the 2."""
    got = consistency.chi2_quantile(p, dof)
    want = float(chi2.ppf(p, dof))
    assert got == want or (got != got and want != want)


def test_chi2_interval_is_scipy_stats_two_sided_interval():
    """The interval as it was computed before (one vectorized chi2.ppf), for the step counts of runs."""
    level = consistency.LEVEL
    for n in (1, 2, 3, 10, 364, 365, 563, 1200, 30_000):
        lo, hi = chi2.ppf([(1.0 - level) / 2.0, (1.0 + level) / 2.0], 3 * n)
        assert consistency.chi2_interval(3 * n) == (float(lo), float(hi))
