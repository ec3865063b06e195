"""One mutant's test run: ``python -m mutation.runtest KEY`` (called by ``python -m mutation``).

Runs the module's fast selection in the private tree, with Numba's cache in ``.mutation/numba``
and the entries of the mutated module and of its dependent kernels deleted first: Numba checks a
cached kernel against its own file's time stamp only, so a kernel that inlines another file's
kernel would otherwise run the unmutated code (and a mutant's compilation would outlive it).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mutation.modules import MODULES

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    spec = MODULES[sys.argv[1]]
    cache = ROOT / ".mutation" / "numba"          # ROOT is the private tree here
    cache.mkdir(parents=True, exist_ok=True)
    for stem in spec["numba"] + [Path(p).stem for p in spec["paths"]]:
        for f in cache.rglob(f"{stem}.*"):
            f.unlink()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "--ignore=tests/test_golden.py", *spec["tests"]]
    return subprocess.call(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    sys.exit(main())
