"""Flat state vectors with named views: how a block keeps its state for its compiled kernel.

A block's state is one float64 vector ``S`` (what its kernel takes and returns, one argument
instead of one per quantity: numba checks the type of every array argument of a call, about
0.1 us each, so a kernel of 19 arrays cost more to call than to run). The state class names the
pieces of ``S`` as read-only properties (views, reshaped where the quantity is a matrix), so code
and tests still read ``state.I_f`` or ``state.theta``; :func:`pack` builds ``S`` from named values
in the same layout. Outputs use the same scheme over the output part of the kernel's buffer.

    @flat_fields([("h0", (3,)), ("theta", (7, 4))])
    @dataclasses.dataclass(slots=True)
    class MyState:
        consts: ...
        S: np.ndarray          # the flat vector; MyState.SIZE values, layout MyState.LAYOUT

Numpy only.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["flat_fields", "pack", "replace"]


def _view(a: int, b: int, shape: tuple):
    if shape == ():
        return property(lambda self: float(self.S[a]), doc="a scalar of S")
    if len(shape) == 1:
        return property(lambda self: self.S[a:b], doc=f"S[{a}:{b}]")
    return property(lambda self: self.S[a:b].reshape(shape), doc=f"S[{a}:{b}] as {shape}")


def flat_fields(layout):
    """Class decorator: a read-only property per ``(name, shape)`` of ``layout``, in order, viewing
    the instance's flat vector (attribute ``S``); sets ``LAYOUT`` ({name: (start, stop, shape)})
    and ``SIZE`` on the class."""
    def deco(cls):
        off = 0
        lay = {}
        for name, shape in layout:
            shape = tuple(shape)
            n = math.prod(shape) if shape else 1
            lay[name] = (off, off + n, shape)
            setattr(cls, name, _view(off, off + n, shape))
            off += n
        cls.LAYOUT = lay
        cls.SIZE = off
        return cls
    return deco


def pack(cls, **values) -> np.ndarray:
    """The flat vector of ``cls`` (decorated by :func:`flat_fields`) from every named value."""
    missing = set(cls.LAYOUT) - set(values)
    extra = set(values) - set(cls.LAYOUT)
    if missing or extra:
        raise TypeError(f"pack({cls.__name__}): missing {sorted(missing)}, unknown {sorted(extra)}")
    S = np.empty(cls.SIZE)
    for name, (a, b, shape) in cls.LAYOUT.items():
        S[a:b] = np.asarray(values[name], dtype=float).reshape(-1)
    return S


def replace(obj, **values):
    """A copy of ``obj`` (a :func:`flat_fields` class) with the named pieces of ``S`` set; other
    dataclass fields may be given too (``dataclasses.replace``)."""
    lay = type(obj).LAYOUT
    S = np.array(obj.S, dtype=float)
    rest = {}
    for name, v in values.items():
        if name in lay:
            a, b, _ = lay[name]
            S[a:b] = np.asarray(v, dtype=float).reshape(-1)
        else:
            rest[name] = v
    return dataclasses.replace(obj, S=S, **rest)
