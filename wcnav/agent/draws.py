"""Normal draws inside compiled code, the very ones ``numpy.random.Generator.standard_normal`` makes.

The motion model (eq. 17) draws two normals a particle a step. ``Generator.standard_normal`` is
numpy's 256-step ziggurat (its ``random_standard_normal``) on the generator's bit generator; here
the same ziggurat, with the same tables (numba's copy of numpy's, ``numba.np.random._constants``),
calls the same bit generator through the function pointers numpy exposes for compiled code
(``BitGenerator.ctypes``). So a compiled loop draws into its own arithmetic, without an array of
draws, and leaves the generator in the state numpy's call would (tests/test_motion_fused.py).
Passing the two addresses costs a compiled call nothing; passing the Generator itself to numba
(its own support) costs ~7 µs a call, the saving.
"""
from __future__ import annotations

import ctypes

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r


@intrinsic
def _call_u64(typingctx, fn, state):
    """``fn(state)`` for a bit generator's ``next_uint64`` at address ``fn``."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [ir.IntType(8).as_pointer()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], ir.IntType(8).as_pointer())])
    return types.uint64(types.intp, types.intp), codegen


@intrinsic
def _call_double(typingctx, fn, state):
    """``fn(state)`` for a bit generator's ``next_double`` at address ``fn``."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.DoubleType(), [ir.IntType(8).as_pointer()])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(args[1], ir.IntType(8).as_pointer())])
    return types.float64(types.intp, types.intp), codegen


def bit_source(rng: np.random.Generator) -> np.ndarray:
    """The addresses (state, next_uint64, next_double) of ``rng``'s bit generator, for
    :func:`standard_normal` (valid while ``rng`` lives)."""
    c = rng.bit_generator.ctypes
    return np.array([c.state_address, ctypes.cast(c.next_uint64, ctypes.c_void_p).value,
                     ctypes.cast(c.next_double, ctypes.c_void_p).value], np.intp)


@numba.njit(cache=True, inline="always")
def standard_normal(src):
    """One draw of ``Generator.standard_normal`` from the bit generator at ``src`` (:func:`bit_source`):
    numpy's ziggurat step by step (52 bits of the draw, 8 of the layer, 1 of the sign; the tail
    beyond ``ziggurat_nor_r`` by Marsaglia's exponential pair; the wedges by one more uniform)."""
    state, next_u64, next_dbl = src[0], src[1], src[2]
    while True:
        r = _call_u64(next_u64, state)
        idx = r & 0xff
        r >>= 8
        sign = r & 0x1
        rabs = (r >> 1) & 0x000fffffffffffff
        x = rabs * wi_double[idx]
        if sign & 0x1:
            x = -x
        if rabs < ki_double[idx]:
            return x
        if idx == 0:
            while True:
                xx = -ziggurat_nor_inv_r * np.log1p(-_call_double(next_dbl, state))
                yy = -np.log1p(-_call_double(next_dbl, state))
                if yy + yy > xx * xx:
                    return -(ziggurat_nor_r + xx) if (rabs >> 8) & 0x1 else ziggurat_nor_r + xx
        else:
            u = _call_double(next_dbl, state)
            if (fi_double[idx - 1] - fi_double[idx]) * u + fi_double[idx] < np.exp(-0.5 * x * x):
                return x


@numba.njit(cache=True)
def standard_normals(src, out):
    """``out`` (1-D) filled with :func:`standard_normal` draws in order (as ``Generator.standard_normal(out=)``)."""
    for i in range(out.shape[0]):
        out[i] = standard_normal(src)
