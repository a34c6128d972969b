"""Control allocation (Section 2): commanded body wrench u_b,cmd to rotor thrusts and speeds.

The allocator uses the controllers' rotor model Lambda_c = Lambda diag(e) of
``ftx8_control.rotor_model`` (the paper's Lambda with the Section 2 lower-rotor effectiveness by
default; never the real rotor heights). Feasible set: f_min <= f_i <= f_max with f_min,max = k_f w_min,max^2.

1. Fast path: the minimum-norm solution f = Lambda^+ u. If it lies in the box it reproduces u
   exactly and is returned.
2. Otherwise (pseudo-inverse out of the box): bounded least squares over all eight thrusts
   (scipy ``lsq_linear``, BVLS), min || W (Lambda f - u) ||^2 s.t. f in the box, which uses the
   two-dimensional null space of Lambda. A feasible u is still reproduced exactly. If u is not
   feasible the error is distributed by priority weights (documented degradation order, weights in
   ``AllocationParams``): first roll/pitch moments and vertical thrust (keep attitude and stay
   airborne), then the yaw moment, last the horizontal forces f_x, f_y.

w_cmd,i = sqrt(f_cmd,i / k_f) (Section 2). Never NaN, never a negative thrust.
Numpy/scipy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
from math import isfinite as _isfinite

import numpy as np
from scipy.optimize import lsq_linear

from ftx8_interfaces_py.config import param
from .vehicle import VehicleParams

from .checks import check_finite

__all__ = ["AllocationParams", "AllocationState", "AllocationOutputs", "allocation_init",
           "allocation_step"]


@dataclasses.dataclass(frozen=True)
class AllocationParams:
    """Degradation weights of the saturated allocation (not in the paper)."""

    weights: tuple[float, ...] = param(
        "-", "priority weights of [f_x, f_y, f_z, m_x, m_y, m_z] when infeasible "
             "(large: kept first)", gt=0.0, length=6)
    tol: float = param("N", "box tolerance of the fast path", ge=0.0)


@dataclasses.dataclass(frozen=True)
class AllocationState:
    Lam: np.ndarray        # (6, 8)
    Lam_pinv: np.ndarray   # (8, 6)
    WLam: np.ndarray       # W Lambda
    W: np.ndarray
    f_min: float
    f_max: float
    k_f: float


@dataclasses.dataclass(slots=True)
class AllocationOutputs:
    f_r_cmd: np.ndarray    # (8,) N
    w_cmd: np.ndarray      # (8,) rad/s
    u_b_alloc: np.ndarray  # (6,) Lambda f_r_cmd: the wrench actually requested of the rotors
    saturated: bool


def allocation_init(params: AllocationParams, vehicle: VehicleParams, *, Lam: np.ndarray) -> AllocationState:
    """Static allocator for the controllers' rotor model ``Lam`` = Lambda_c (6, 8), Section 2."""
    Lam = np.asarray(Lam, float)
    W = np.array(params.weights)
    return AllocationState(Lam=Lam, Lam_pinv=np.linalg.pinv(Lam), WLam=W[:, None] * Lam, W=W,
                           f_min=vehicle.f_min, f_max=vehicle.f_max, k_f=vehicle.k_f)


def allocation_step(state: AllocationState, u_b_cmd: np.ndarray, params: AllocationParams, dt: float = 0.0):
    """Allocate u_b_cmd (6: f_b N, m_b N m, F_b). The allocator is static: state is returned unchanged.

    Hot path: one ``math.isfinite`` over the sum of u as the entry check, the box test on Python
    floats, and the clip only when a thrust is outside the box (same values as always clipping).
    """
    u_b_cmd = np.asarray(u_b_cmd, dtype=float)
    if not _isfinite(sum(u_b_cmd.tolist())):
        check_finite("allocation", u_b_cmd=u_b_cmd)
    s = state
    f = s.Lam_pinv.dot(u_b_cmd)     # ndarray.dot: the same BLAS call as @, half the overhead
    fl = f.tolist()
    lo, hi = s.f_min, s.f_max
    f_lo, f_hi = min(fl), max(fl)
    saturated = False
    if f_lo < lo - params.tol or f_hi > hi + params.tol:
        saturated = True
        res = lsq_linear(s.WLam, s.W * u_b_cmd, bounds=(lo, hi), method="bvls", tol=1e-12)
        f = res.x
        f_lo, f_hi = lo - 1.0, hi       # clip below as before
    if f_lo < lo or f_hi > hi:          # (inside the box the clip is the identity: skipped)
        f = np.clip(f, lo, hi)
    w_cmd = f / s.k_f
    np.sqrt(w_cmd, out=w_cmd)
    # AllocationOutputs(f_r_cmd, w_cmd, u_b_alloc, saturated), positional (cheaper than keywords)
    return state, AllocationOutputs(f, w_cmd, s.Lam.dot(f), saturated)
