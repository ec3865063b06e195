"""MuJoCo's C entry points for compiled loops: ``mj_step1``, ``mj_step2``, ``mj_geomDistance`` and
``mj_multiRay`` called from numba (the signatures of ``mujoco.h``, checked against it by
tests/test_kernels.py).

The shared library the ``mujoco`` package loaded (``libmujoco.so.<version>`` beside it) is made
visible to numba's JIT (``llvmlite.binding.load_library_permanently``: the same loaded copy, not a
second one), and the two functions are declared by name (``numba.types.ExternalFunction``), so
that compiled kernels that call them can be cached on disk (the name is resolved when a kernel is
loaded, in each process). Pointers are passed as integers (``MjModel._address``,
``MjData._address``): the C calling convention passes both in the same registers.

A MuJoCo *fatal error* (``mju_error``: in ``mj_step``, its stack out of memory) cannot be raised
through compiled code: called from here, MuJoCo prints ``ERROR: ...`` on stderr, appends it to
``MUJOCO_LOG.TXT`` and ends the process with exit status 1 (Python's bindings raise
``mujoco.FatalError`` instead). How a run contains that: docs/performance.md ("Design decisions
that still hold", the fatal error after "What is compiled"). ``AVAILABLE`` is False where the
library is not found (the callers then use the Python loop).
"""
from __future__ import annotations

import glob
import os

import mujoco
from numba import types


def _library() -> str | None:
    home = os.path.dirname(mujoco.__file__)
    for pattern in (f"libmujoco.so.{mujoco.__version__}", "libmujoco.so*", "libmujoco*.dylib"):
        found = sorted(glob.glob(os.path.join(home, pattern)))
        if found:
            return found[0]
    return None


LIBRARY = _library()
AVAILABLE = False
if LIBRARY is not None:
    try:
        import llvmlite.binding as _llvm
        _llvm.load_library_permanently(LIBRARY)
        AVAILABLE = True
    except (ImportError, RuntimeError, OSError):      # pragma: no cover - another platform's layout
        AVAILABLE = False

_P = types.uintp          # a pointer, as an integer (array.ctypes.data + offset)
# void mj_step1(const mjModel* m, mjData* d); void mj_step2(const mjModel* m, mjData* d)
mj_step1 = types.ExternalFunction("mj_step1", types.void(_P, _P))
mj_step2 = types.ExternalFunction("mj_step2", types.void(_P, _P))
# mjtNum mj_geomDistance(const mjModel* m, mjData* d, int geom1, int geom2, mjtNum distmax, mjtNum fromto[6])
mj_geomDistance = types.ExternalFunction("mj_geomDistance", types.float64(_P, _P, types.intc, types.intc,
                                                                           types.float64, _P))
# void mj_multiRay(const mjModel* m, mjData* d, const mjtNum pnt[3], const mjtNum* vec, const mjtByte* geomgroup,
#                  mjtBool flg_static, int bodyexclude, int* geomid, mjtNum* dist, mjtNum* normal, int nray,
#                  mjtNum cutoff)
mj_multiRay = types.ExternalFunction("mj_multiRay", types.void(_P, _P, _P, _P, _P, types.uint8, types.intc, _P, _P,
                                                               _P, types.intc, types.float64))


def addresses(model, data) -> tuple[int, int]:
    """The C pointers of a ``mujoco.MjModel`` and ``mujoco.MjData`` (for the compiled calls)."""
    return int(model._address), int(data._address)


