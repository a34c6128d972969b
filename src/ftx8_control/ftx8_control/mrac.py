"""The MRAC machinery the adaptive admittance (Sec. 3.2) and the position MRAC (Sec. 3.3) share:
the second-order reference model, its Lyapunov matrix, the tracking error's sigma and quadratic
form, and the adaptive-law step through the parameter projection. One implementation of each,
called by both blocks (the bad-input check is in :mod:`ftx8_control.checks`).

Reference model (Sec. 3.2, 3.3): x_ref' = A x_ref + B r per channel, A = [[0, 1], [-w^2, -2 zeta w]],
B = [0, w^2]^T (the input column is scaled by the caller), discretised exactly (zero-order hold,
:func:`second_order_zoh`). P solves P A + A^T P = -Q (:func:`lyap`); with e = x - x_ref,
sigma = e^T P B_u (B_u = [0, 1]^T, the caller multiplies by its input gain) drives every adaptive
law, and e^T P e is the tracking part of the Lyapunov function (:func:`sigma_and_quad`).

Projection: Lavretsky & Wise, *Robust and Adaptive Control* (2013), ch. 11: for a parameter theta
with the convex function f(theta) of a bounded set, the projected update

    Proj(theta, y) = y - grad f grad f^T y f / |grad f|^2   if f > 0 and y^T grad f > 0
                   = y                                     otherwise

keeps theta inside {f <= 1} and leaves the Lyapunov derivative of the MRAC law unchanged inside
{f <= 0}. Here every adapted quantity has a box [lo, hi] (element-wise), so f is applied per
element with the scalar convex function

    f(theta) = ((1 + eps) ((theta - c) / h)^2 - 1) / eps,   c = (lo + hi)/2, h = (hi - lo)/2,

which is 0 at c +- h / sqrt(1 + eps) and 1 at the box faces. For a scalar the formula reduces to
``y (1 - f)`` on the outward side of the transition band. Every adaptive law theta' = y
(Sec. 3.2's K1' ... b', Sec. 3.3's eq. 14 laws) is advanced by :func:`proj_euler`: one forward
Euler step through Proj, then a clamp to the box (forward Euler can overshoot the face by O(dt);
no effect inside). :func:`euler_project` applies the same step to every element of an array.

Numpy/scipy at init; the per-step pieces (:func:`sigma_and_quad`, :func:`proj_euler`) are compiled
(:mod:`.jit`).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from .jit import njit

__all__ = ["ProjBox", "inner_band", "proj_euler", "proj_step", "euler_project", "second_order_zoh", "lyap",
           "sigma_and_quad"]


_MEMO: dict = {}


def _memo(name, key, compute):
    """Results of the init-time matrix functions below, kept per process by their exact inputs
    (floats): the same discretisation is asked for by ``warm_core`` at a node's construction and
    again by the node's first step, which is then not a 10-60 ms scipy call inside the 1 kHz loop
    (measured: the admittance's and position's first free-running steps, under load). Returned as
    copies, so a caller may modify its arrays."""
    k = (name, key)
    v = _MEMO.get(k)
    if v is None:
        v = _MEMO[k] = compute()
    return tuple(a.copy() for a in v) if isinstance(v, tuple) else v.copy()


def second_order_zoh(w: np.ndarray, zeta: np.ndarray, dt: float):
    """Exact ZOH of x' = [[0, 1], [-w^2, -2 zeta w]] x + [0, 1] u per channel.

    Returns Phi (n, 2, 2) and Gamma (n, 2) (the input column for a unit input on x2).
    """
    key = (tuple(float(v) for v in np.ravel(w)), tuple(float(v) for v in np.ravel(zeta)), float(dt))
    return _memo("zoh", key, lambda: _second_order_zoh(np.asarray(w, float), np.asarray(zeta, float), float(dt)))


def _second_order_zoh(w, zeta, dt):
    n = len(w)
    Phi = np.empty((n, 2, 2))
    Gam = np.empty((n, 2))
    for i in range(n):
        A = np.array([[0.0, 1.0], [-w[i] ** 2, -2.0 * zeta[i] * w[i]]])
        big = np.zeros((3, 3))
        big[:2, :2] = A
        big[1, 2] = 1.0
        E = expm(big * dt)
        Phi[i] = E[:2, :2]
        Gam[i] = E[:2, 2]
    return Phi, Gam


def lyap(w: np.ndarray, zeta: np.ndarray, Qd) -> np.ndarray:
    """P (n, 2, 2) solving P A + A^T P = -Q for each channel's A = [[0,1],[-w^2,-2 zeta w]]."""
    key = tuple(tuple(float(v) for v in np.ravel(a)) for a in (w, zeta, Qd))
    return _memo("lyap", key, lambda: _lyap(np.asarray(w, float), np.asarray(zeta, float), Qd))


def _lyap(w, zeta, Qd):
    out = np.empty((len(w), 2, 2))
    for i in range(len(w)):
        A = np.array([[0.0, 1.0], [-w[i] ** 2, -2.0 * zeta[i] * w[i]]])
        out[i] = solve_continuous_lyapunov(A.T, -np.diag(Qd))
    return out


@njit
def sigma_and_quad(P00: float, P01: float, P11: float, e1: float, e2: float) -> tuple[float, float]:
    """(sigma, e^T P e) of one channel's error e = (e1, e2): sigma = e^T P [0, 1]^T = P01 e1 + P11 e2
    (the adaptive laws' common factor, Sec. 3.2 sigma_q and sigma^c, Sec. 3.3 sigma_p) and the
    tracking term of the Lyapunov function."""
    return P01 * e1 + P11 * e2, P00 * e1 * e1 + 2.0 * P01 * e1 * e2 + P11 * e2 * e2


class ProjBox:
    """Element-wise box [lo, hi] of an adapted parameter array, with the projection constants."""

    __slots__ = ("lo", "hi", "c", "inv_h", "eps", "bands")

    def __init__(self, lo, hi, eps: float):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        if not np.all(self.lo < self.hi):
            raise ValueError(f"projection box needs lo < hi: {self.lo} {self.hi}")
        self.c = 0.5 * (self.lo + self.hi)
        self.inv_h = 2.0 / (self.hi - self.lo)
        self.eps = float(eps)
        #: :func:`inner_band` of every element, row-major (what :func:`proj_euler` takes)
        self.bands = tuple(inner_band((float(lo_), float(hi_), float(c_), float(ih_), self.eps))
                           for lo_, hi_, c_, ih_ in zip(self.lo.ravel(), self.hi.ravel(), self.c.ravel(),
                                                        self.inv_h.ravel()))


def inner_band(box):
    """(in_lo, in_hi, lo, hi, c, inv_h, eps) of a scalar box (lo, hi, c, inv_h, eps): in_lo < theta <
    in_hi implies f(theta) < 0 in floats, where Proj(theta, y) = y and :func:`proj_euler` skips the
    formula (the same result)."""
    lo, hi, cen, inv_h, eps = box
    half = 0.99 / (inv_h * (1.0 + eps) ** 0.5)      # 1 % inside the f = 0 level: margin >> round-off
    in_lo, in_hi = cen - half, cen + half
    for t in (in_lo, in_hi):
        z = (t - cen) * inv_h
        assert ((1.0 + eps) * z * z - 1.0) / eps < 0.0
    return (in_lo, in_hi, lo, hi, cen, inv_h, eps)


@njit
def proj_euler(theta: float, y: float, band, dt: float) -> float:
    """One step of an adaptive law theta' = y: theta + dt Proj(theta, y), clamped to [lo, hi]
    (module doc). ``band`` is :func:`inner_band` of the parameter's box (a 7-tuple or array)."""
    return proj_step(theta, y, band[0], band[1], band[2], band[3], band[4], band[5], band[6], dt)


@njit
def proj_step(theta, y, in_lo, in_hi, lo, hi, cen, inv_h, eps, dt):
    """:func:`proj_euler` with the band's seven values as scalars (what the compiled blocks call,
    reading them from their (.., 7) band arrays)."""
    if not in_lo < theta < in_hi:
        z = (theta - cen) * inv_h
        fz = ((1.0 + eps) * z * z - 1.0) / eps
        if fz > 0.0 and y * z > 0.0:
            y *= 1.0 - (fz if fz < 1.0 else 1.0)
    v = theta + dt * y
    return lo if v < lo else (hi if v > hi else v)


def euler_project(theta: np.ndarray, rate: np.ndarray, box: ProjBox, dt: float) -> np.ndarray:
    """:func:`proj_euler` on every element: theta + dt Proj(theta, rate), clamped to the box."""
    out = [proj_euler(t, y, np.array(b), dt) for t, y, b in zip(np.ravel(theta).tolist(),
                                                                 np.ravel(rate).tolist(), box.bands)]
    return np.array(out, dtype=float).reshape(np.shape(theta))
