"""The one compiler switch of the numerical core: ``njit`` = numba's nopython JIT, cached on disk.

Every block of ftx8_control and ftx8_sim keeps ONE source: its step kernel is plain Python over
floats, tuples and small float64 arrays, decorated with :func:`njit`. Compiled, it runs at C speed
(the batch runner fuses plant and chain into one compiled loop, ``ftx8_sim.batch``); with the
environment variable ``NUMBA_DISABLE_JIT=1`` numba returns the undecorated function, so the same
source runs interpreted (for debugging, and for ``test/sim/test_jit.py``, which compares the two).

Compiled code is cached next to each module (``__pycache__/*.nbi, *.nbc``; numba's
``cache=True``), so a process loads the machine code instead of compiling it (milliseconds per
function against seconds). numba would check only the defining file of a kernel, not the files of
the kernels it calls (the fused batch loop calls every block's), so :func:`njit` stamps each
cache entry with a hash of every kernel source of its own package and of ftx8_control below it:
any edit of any kernel invalidates the cache of every kernel that may call it. ``make`` compiles
the cache once after a change (``scripts/warm_jit.py``, the ``.venv/.ftx8-jit`` stamp).

Arithmetic: no ``fastmath`` (no re-association, no fused multiply-add contraction), so a kernel
gives the IEEE results of the same expressions evaluated by CPython in the same order.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

__all__ = ["njit", "JIT_ENABLED", "cached_vector", "KERNELS", "loaded_overloads"]

#: False when NUMBA_DISABLE_JIT=1 (the same source runs interpreted)
JIT_ENABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


_HERE = Path(__file__).resolve().parent
_DIR_HASH: dict[Path, str] = {}
# plain-Python functions of the layer below that kernels compile in (``njit(f)``) are part of every
# ftx8_control kernel's cache key too: ftx8_interfaces_py.quaternion (yaw_from_xyzw in the attitude
# kernel, one yaw-from-quaternion), hashed in _kernel_sources_hash


def _kernel_sources_hash(d: Path) -> str:
    """sha256 over the modules of package directory ``d`` that define kernels (name and text)."""
    h = _DIR_HASH.get(d)
    if h is None:
        m = hashlib.sha256()
        for f in sorted(d.glob("*.py")):
            text = f.read_bytes()
            if b"@njit" in text:
                m.update(f.name.encode() + b"\0" + text)
        if d == _HERE:
            import ftx8_interfaces_py.quaternion as _q
            m.update(Path(_q.__file__).read_bytes())
        h = _DIR_HASH[d] = m.hexdigest()
    return h


def _stamp(disp) -> None:
    """Key the dispatcher's cache on every kernel source it may call (module doc)."""
    cache = getattr(disp, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None:
        return
    d = Path(disp.py_func.__code__.co_filename).resolve().parent
    cache_file._source_stamp = (_kernel_sources_hash(_HERE), _kernel_sources_hash(d))
    _tolerate_storage_errors(cache)


_CACHE_WARNED: list = []


def _tolerate_storage_errors(cache) -> None:
    """A cache that cannot be written (full disk, file-size limit, read-only install) is not an error:
    the kernel is compiled in memory and runs; one warning line says so (numba writes each cache file
    through a temporary and a rename, so a failed write leaves no half file)."""
    save = getattr(cache, "save_overload", None)
    if save is None:
        return

    def save_overload(sig, data):
        try:
            save(sig, data)
        except OSError as exc:
            if not _CACHE_WARNED:
                _CACHE_WARNED.append(exc)
                import sys
                print(f"[ftx8] warning: numba cache not written ({exc.strerror or exc}); compiled kernels "
                      "are kept in memory only", file=sys.stderr, flush=True)
    cache.save_overload = save_overload


#: every dispatcher :func:`njit` made in this process (compiled mode only), for :func:`loaded_overloads`
KERNELS: list = []


def loaded_overloads() -> dict:
    """``{kernel qualname: number of compiled or cache-loaded signatures}`` in this process. A node
    takes this snapshot when it starts stepping and compares at exit: a kernel loaded (from the
    disk cache, ~0.1-0.2 s) or compiled in the middle of a free-running loop is a stall of that
    length, past the 120 ms input age of its consumers (observed: the reference kernel, first
    called by the admittance node's first step)."""
    return {f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.overloads) for d in KERNELS}


def njit(fn=None, **kw):
    """``numba.njit(cache=True, ...)``: usable bare (``@njit``) or with options (``@njit(inline=...)``)."""
    kw.setdefault("cache", True)

    def deco(f):
        disp = numba.njit(**kw)(f)
        if JIT_ENABLED:
            _stamp(disp)
            KERNELS.append(disp)
        return disp
    return deco if fn is None else deco(fn)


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


@njit
def _runtime_ready(x: float) -> float:
    """A trivial kernel, loaded at import: see below."""
    return x + 1.0


# numba sets up its compiler target (some 250 registries, ~0.5-1 s) at the first load or compile in
# a process. Do it here, at import (a node's start-up), not in a node's first lock-step step, where
# the simulator would wait for it (the cache holds this kernel after ``make``).
_runtime_ready(0.0)
