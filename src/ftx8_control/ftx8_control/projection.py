"""Parameter projection for the adaptive laws (the bad-input check is in :mod:`ftx8_control.checks`).

Lavretsky & Wise, *Robust and Adaptive Control* (2013), ch. 11: for a parameter theta with the
convex function f(theta) of a bounded set, the projected update

    Proj(theta, y) = y - grad f grad f^T y f / |grad f|^2   if f > 0 and y^T grad f > 0
                   = y                                     otherwise

keeps theta inside {f <= 1} and leaves the Lyapunov derivative of the MRAC law unchanged inside
{f <= 0}. Here every adapted quantity has a box [lo, hi] (element-wise), so f is applied per
element with the scalar convex function

    f(theta) = ((1 + eps) ((theta - c) / h)^2 - 1) / eps,   c = (lo + hi)/2, h = (hi - lo)/2,

which is 0 at c +- h / sqrt(1 + eps) and 1 at the box faces. For a scalar the formula reduces to
``y (1 - f)`` on the outward side of the transition band. Forward Euler can still overshoot the
face by O(dt), so :func:`euler_project` also clamps to the box after the step (no effect inside).

Numpy only.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ProjBox", "proj", "euler_project"]


class ProjBox:
    """Element-wise box [lo, hi] of an adapted parameter array, with the projection constants."""

    __slots__ = ("lo", "hi", "c", "inv_h", "eps")

    def __init__(self, lo, hi, eps: float):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        if not np.all(self.lo < self.hi):
            raise ValueError(f"projection box needs lo < hi: {self.lo} {self.hi}")
        self.c = 0.5 * (self.lo + self.hi)
        self.inv_h = 2.0 / (self.hi - self.lo)
        self.eps = float(eps)


def proj(theta: np.ndarray, y: np.ndarray, box: ProjBox) -> np.ndarray:
    """Element-wise Lavretsky-Wise projection Proj(theta, y) for the box (see module doc)."""
    z = (theta - box.c) * box.inv_h
    f = ((1.0 + box.eps) * z * z - 1.0) * (1.0 / box.eps)
    outward = (f > 0.0) & (y * z > 0.0)
    return y * (1.0 - outward * np.minimum(f, 1.0))


def euler_project(theta: np.ndarray, rate: np.ndarray, box: ProjBox, dt: float) -> np.ndarray:
    """One forward-Euler step theta + dt Proj(theta, rate), then clamped to the box."""
    return (theta + dt * proj(theta, rate, box)).clip(box.lo, box.hi)
