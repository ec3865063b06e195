"""``python -m bench --compare OLD.json``: a bad earlier output is one clear error before anything
is measured, so that a long bench run is never lost to it at its end (it was, 24 Dec 2026: a
hand-edited OLD.json with a stray brace failed with a traceback after five minutes of measuring)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("text, words", [('{"a": 1}\n}\n', "Extra data"), ("[1, 2]", "a JSON list"),
                                         (None, "No such file")])
def test_a_bad_compare_file_is_one_line_before_measuring(tmp_path, text, words):
    """Exit 2 and one line naming the file and its problem; nothing measured (the profile would take
    seconds: the run must end at once). Seen failing with the file read after measuring."""
    old = tmp_path / "old.json"
    if text is not None:
        old.write_text(text)
    r = subprocess.run([sys.executable, "-m", "bench", "--profile", "--compare", str(old)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and r.stdout == ""
    last = r.stderr.strip().splitlines()[-1]
    assert str(old) in last and words in last and "Traceback" not in r.stderr
    assert "ms per control step" not in r.stderr          # the profile's table: nothing was measured


def test_compare_against_two_outputs(tmp_path):
    """--compare with --against prints each shared figure's ratio without measuring."""
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    old.write_text('{"machine": {"cpus": 2}, "kinematic_rtf": 100.0, "only_old": 1.0}')
    new.write_text('{"machine": {"cpus": 2}, "kinematic_rtf": 150.0}')
    r = subprocess.run([sys.executable, "-m", "bench", "--compare", str(old), "--against", str(new)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0
    out = json.loads(r.stdout)["compare"]["figures"]
    assert out == {"kinematic_rtf": {"new": 150.0, "old": 100.0, "ratio": 1.5}}
