"""The one compiler switch of the numerical core: ``njit`` = numba's nopython JIT, cached on disk.

Every block of ftx8_control and ftx8_sim keeps ONE source: its step kernel is plain Python over
floats, tuples and small float64 arrays, decorated with :func:`njit`. Compiled, it runs at C speed
(the batch runner fuses plant and chain into one compiled loop, ``ftx8_sim.batch``); with the
environment variable ``NUMBA_DISABLE_JIT=1`` numba returns the undecorated function, so the same
source runs interpreted (for debugging, and for ``test/test_jit.py``, which compares the two).

Compiled code is cached next to each module (``__pycache__/*.nbi, *.nbc``; numba's
``cache=True``), so a process loads the machine code instead of compiling it (about 2 ms per
function against seconds). numba checks only the defining file's time stamp, not the files of the
kernels it calls, so ``make`` clears and re-warms the cache whenever a source file changes
(``scripts/warm_jit.py``, the Makefile's ``.venv/.ftx8-jit`` stamp).

Arithmetic: no ``fastmath`` (no re-association, no fused multiply-add contraction), so a kernel
gives the IEEE results of the same expressions evaluated by CPython in the same order.
"""
from __future__ import annotations

import os

import numba

__all__ = ["njit", "JIT_ENABLED", "cached_vector"]

#: False when NUMBA_DISABLE_JIT=1 (the same source runs interpreted)
JIT_ENABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


def njit(fn=None, **kw):
    """``numba.njit(cache=True, ...)``: usable bare (``@njit``) or with options (``@njit(inline=...)``)."""
    kw.setdefault("cache", True)
    if fn is None:
        return lambda f: numba.njit(**kw)(f)
    return numba.njit(**kw)(fn)


def cached_vector(obj, build):
    """``build(obj)`` (a float64 array of a frozen parameter dataclass's values, what a kernel
    takes), computed once and kept on ``obj`` (a new object, e.g. from ``dataclasses.replace``,
    gets its own). The blocks' step functions call this with the ``params`` they are given."""
    key = "_jit_" + build.__name__
    v = obj.__dict__.get(key)
    if v is None:
        v = build(obj)
        object.__setattr__(obj, key, v)
    return v
