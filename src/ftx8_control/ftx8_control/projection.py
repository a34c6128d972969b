"""Parameter projection for the adaptive laws and the shared bad-input check.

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

import math

import numpy as np

__all__ = ["BadInputError", "check_finite", "proj", "euler_project"]


class BadInputError(ValueError):
    """A NaN or Inf reached a control block's entry; the message names the block and the input."""


def check_finite(block: str, **arrays) -> None:
    """Raise :class:`BadInputError` if any named input holds a NaN or Inf (one reduction each)."""
    for name, value in arrays.items():
        s = float(np.sum(value))
        if not math.isfinite(s):
            arr = np.asarray(value, dtype=float)
            if np.all(np.isfinite(arr)):      # finite but overflowing sum
                continue
            raise BadInputError(f"{block}: input {name!r} is not finite: {arr.tolist()}")


def proj(theta: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float) -> np.ndarray:
    """Element-wise Lavretsky-Wise projection Proj(theta, y) for the box [lo, hi] (see module doc)."""
    c = 0.5 * (lo + hi)
    h = 0.5 * (hi - lo)
    z = (theta - c) / h
    f = ((1.0 + eps) * z * z - 1.0) / eps
    outward = (f > 0.0) & (y * z > 0.0)
    return np.where(outward, y * (1.0 - np.minimum(f, 1.0)), y)


def euler_project(theta: np.ndarray, rate: np.ndarray, lo: np.ndarray, hi: np.ndarray, eps: float,
                  dt: float) -> np.ndarray:
    """One forward-Euler step theta + dt Proj(theta, rate), then clamped to [lo, hi]."""
    return np.clip(theta + dt * proj(theta, rate, lo, hi, eps), lo, hi)
