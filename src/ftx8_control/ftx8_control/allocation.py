"""Control allocation (Section 2): commanded body wrench u_b,cmd to rotor thrusts and speeds.

The allocator uses the controllers' rotor model Lambda_c = Lambda diag(e) of
``ftx8_control.rotor_model`` (the paper's Lambda with the Section 2 lower-rotor effectiveness by
default; never the real rotor heights). Feasible set: f_min <= f_i <= f_max with f_min,max = k_f w_min,max^2.

1. Fast path: the minimum-norm solution f = Lambda^+ u. If it lies in the box it reproduces u
   exactly and is returned.
2. Otherwise (pseudo-inverse out of the box): bounded least squares over all eight thrusts
   (:func:`bvls`, Stark and Parker's BVLS as scipy's ``lsq_linear`` implements it, written for the
   compiled code), min || W (Lambda f - u) ||^2 s.t. f in the box, which uses the
   two-dimensional null space of Lambda. A feasible u is still reproduced exactly. If u is not
   feasible the error is distributed by priority weights (documented degradation order, weights in
   ``AllocationParams``): first roll/pitch moments and vertical thrust (keep attitude and stay
   airborne), then the yaw moment, last the horizontal forces f_x, f_y.

w_cmd,i = sqrt(f_cmd,i / k_f) (Section 2). Never NaN, never a negative thrust.
Compiled (:mod:`.jit`; numpy's lstsq inside, no scipy); no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import param
from .flat import flat_fields
from .jit import njit
from .vehicle import VehicleParams

from .checks import check_finite

__all__ = ["AllocationParams", "AllocationState", "AllocationOutputs", "allocation_init",
           "allocation_step", "ALLOCATION_NOUT"]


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
    AL: np.ndarray = None  # [f_min, f_max, k_f]: what the attitude kernel takes


@flat_fields([("f_r_cmd", (8,)), ("w_cmd", (8,)), ("u_b_alloc", (6,)), ("sat", ())])
@dataclasses.dataclass(slots=True)
class AllocationOutputs:
    """Views of ``S`` (23): f_r_cmd (8, N), w_cmd (8, rad/s), u_b_alloc (6): Lambda f_r_cmd, the
    wrench actually requested of the rotors; saturated: the bounded least-squares fallback ran."""

    S: np.ndarray

    saturated = property(lambda s: bool(s.S[22]))


#: allocation_kernel's outputs (AllocationOutputs.S): the allocator has no state of its own
ALLOCATION_NOUT = AllocationOutputs.SIZE

def allocation_init(params: AllocationParams, vehicle: VehicleParams, *, Lam: np.ndarray) -> AllocationState:
    """Static allocator for the controllers' rotor model ``Lam`` = Lambda_c (6, 8), Section 2."""
    Lam = np.ascontiguousarray(Lam, dtype=float)
    W = np.array(params.weights, float)
    return AllocationState(Lam=Lam, Lam_pinv=np.ascontiguousarray(np.linalg.pinv(Lam)),
                           WLam=np.ascontiguousarray(W[:, None] * Lam), W=W,
                           f_min=vehicle.f_min, f_max=vehicle.f_max, k_f=vehicle.k_f,
                           AL=np.array([vehicle.f_min, vehicle.f_max, vehicle.k_f], float))


@njit
def _free_lstsq(A, b, x, on_bound, free):
    """Least squares over the free variables (on_bound == 0), the others held at x: the free
    indices go into ``free``; returns (z, their count), z minimising |A_free z - (b - A_bound x_bound)|
    (minimum norm, LAPACK gelsd)."""
    m, n = A.shape
    nf = 0
    bf = b.copy()
    for i in range(n):
        if on_bound[i] == 0.0:
            free[nf] = i
            nf += 1
        else:
            for r in range(m):
                bf[r] -= A[r, i] * x[i]
    if nf == 0:
        return np.empty(0), 0
    Af = np.empty((m, nf))
    for j in range(nf):
        for r in range(m):
            Af[r, j] = A[r, free[j]]
    return np.linalg.lstsq(Af, bf, rcond=-1.0)[0], nf


@njit
def _kkt(g, on_bound):
    worst = 0.0
    for i in range(g.shape[0]):
        v = abs(g[i]) if on_bound[i] == 0 else g[i] * on_bound[i]
        if v > worst:
            worst = v
    return worst


@njit
def bvls(A, b, lo, hi, tol):
    """Bounded-variable least squares, min ||A x - b||^2 s.t. lo <= x <= hi (scalar bounds), by the
    algorithm of Stark and Parker (1995) as scipy's ``lsq_linear(method="bvls")`` implements it
    (same initialisation from the clipped unconstrained solution, same loops A and B, same tests):
    written for the compiled core, where scipy cannot be called."""
    m, n = A.shape
    x = np.linalg.lstsq(A, b, rcond=-1.0)[0]
    inside = True
    for i in range(n):
        if x[i] < lo or x[i] > hi:
            inside = False
    if inside:
        return x
    on_bound = np.zeros(n)
    for i in range(n):
        if x[i] <= lo:
            x[i] = lo
            on_bound[i] = -1.0
        elif x[i] >= hi:
            x[i] = hi
            on_bound[i] = 1.0
    free = np.empty(n, np.int64)
    # initialisation: least squares on the free variables until it is feasible there
    iteration = 0
    while True:
        z, nf = _free_lstsq(A, b, x, on_bound, free)
        if nf == 0:
            break
        iteration += 1
        violated = False
        for j in range(nf):
            i = free[j]
            if z[j] < lo:
                x[i] = lo
                on_bound[i] = -1.0
                violated = True
            elif z[j] > hi:
                x[i] = hi
                on_bound[i] = 1.0
                violated = True
            else:
                x[i] = z[j]
        if not violated:
            break
    r = A.dot(x) - b
    cost = 0.5 * np.dot(r, r)
    g = A.T.dot(r)
    max_iter = n + iteration
    optimality = _kkt(g, on_bound)
    for _ in range(iteration, max_iter):           # loop A
        if optimality < tol:
            break
        gb = g * on_bound
        on_bound[np.argmax(gb)] = 0.0
        while True:                                # loop B
            z, nf = _free_lstsq(A, b, x, on_bound, free)
            # step towards z as far as the box allows; the first variable to hit a face leaves
            best, ib, side = np.inf, -1, 0.0
            for j in range(nf):     # lower-bound violations first, then upper (scipy's order)
                xi = x[free[j]]
                if z[j] < lo:
                    a = (lo - xi) / (z[j] - xi)
                    if a < best:
                        best, ib, side = a, j, -1.0
            for j in range(nf):
                xi = x[free[j]]
                if z[j] > hi:
                    a = (hi - xi) / (z[j] - xi)
                    if a < best:
                        best, ib, side = a, j, 1.0
            if ib >= 0:
                for j in range(nf):
                    i = free[j]
                    x[i] = x[i] * (1.0 - best) + best * z[j]
                on_bound[free[ib]] = side
            else:
                for j in range(nf):
                    x[free[j]] = z[j]
                break
        r = A.dot(x) - b
        cost_new = 0.5 * np.dot(r, r)
        stop = cost - cost_new < tol * cost
        cost = cost_new
        g = A.T.dot(r)
        optimality = _kkt(g, on_bound)
        if stop:
            break
    return x


@njit
def allocation_kernel(Lam, Lam_pinv, WLam, W, lo, hi, k_f, tol, u, out):
    """Allocate u (6) into ``out`` (23): f_r_cmd (8), w_cmd (8), u_b_alloc = Lambda f (6), saturated
    (1.0 / 0.0); thrust box [lo, hi] = [f_min, f_max], fast-path tolerance ``tol``. Returns False
    (``out`` untouched) when u is not finite."""
    tot = 0.0
    for i in range(6):
        tot += u[i]
    if not math.isfinite(tot):
        return False
    f = np.zeros(8)
    for i in range(8):
        acc = 0.0
        for j in range(6):
            acc += Lam_pinv[i, j] * u[j]
        f[i] = acc
    f_lo, f_hi = f.min(), f.max()
    saturated = 0.0
    if f_lo < lo - tol or f_hi > hi + tol:
        saturated = 1.0
        f = bvls(WLam, W * u, lo, hi, 1e-12)
    for i in range(8):
        v = f[i]
        v = lo if v < lo else (hi if v > hi else v)
        out[i] = v
        out[8 + i] = math.sqrt(v / k_f)
    for r in range(6):
        acc = 0.0
        for i in range(8):
            acc += Lam[r, i] * out[i]
        out[16 + r] = acc
    out[22] = saturated
    return True


def allocation_step(state: AllocationState, u_b_cmd: np.ndarray, params: AllocationParams, dt: float = 0.0):
    """Allocate u_b_cmd (6: f_b N, m_b N m, F_b). The allocator is static: state is returned unchanged.

    Compiled (:func:`allocation_kernel`, its fallback :func:`bvls`).
    """
    u = np.asarray(u_b_cmd, dtype=float)
    out = np.empty(ALLOCATION_NOUT)
    s = state
    if not allocation_kernel(s.Lam, s.Lam_pinv, s.WLam, s.W, s.f_min, s.f_max, s.k_f, params.tol, u, out):
        check_finite("allocation", u_b_cmd=u)
    return state, AllocationOutputs(out)
