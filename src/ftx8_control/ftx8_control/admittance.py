"""Admittance layer (Section 3.1, 3.2): fixed admittance (FA, eq. 5) and MRAC adaptive admittance (AA).

Four decoupled channels q in {x_n, y_n, z_n, psi}, vectorised as arrays of shape (4,). Inputs are
the reference r_q and its first two derivatives and the wrench estimate w_hat_e,n; outputs are the
compliant setpoint q_sp and its two derivatives.

FA, eq. (5): M_q (q_sp'' - r'') + C_q (q_sp' - r') + K_q (q_sp - r) = f_hat, i.e. a linear filter on
e^c = q_sp - r driven by f_hat, discretised exactly (zero-order hold on f_hat). The outputs of a
step are the samples (e^c, e^c', e^c'') at t_k; the state then advances to t_{k+1}.

AA, Section 3.2, as written (docs/paper-notes.md, note 1: the estimated force cancels, do not "fix" it):

* adaptive filter  M_hat e'' + C_hat e' + K_hat e = f_hat + u                      (Sec. 3.2, last eq.)
* direct-MRAC input u = K1 q_sp + K2 q_sp' + Kr r - nu - Kd,                          [17]
  nu = f_hat + M_hat r'' + C_hat r' + K_hat r (the "known matched term" with the current
  (M_hat, C_hat, K_hat), so that x_q' = A_q x_q + B_q (u + nu) holds with A_q, B_q of the hats)
* reference model x_ref' = A_ref x_ref + B_ref r, w' = 4 / (zeta T_set), T_set = 1.5 x 2 s
* sigma_q = e^mT P_q B_q, P_q A_ref + A_ref^T P_q = -Q_q; K1' = -G1 q_sp sigma,
  K2' = -G2 q_sp' sigma, Kr' = -Gr r sigma, Kd' = Gd sigma                           (adaptive laws)
* eq. (8) compliance adaptation: x_m' = A_c* x_m + B_c b* f_hat, e^cm = x^c - x_m,
  sigma^c = e^cmT P^c B_c; a1' = Ga1 e^c' sigma^c, a0' = Ga0 e^c sigma^c, b' = -Gb f_hat sigma^c,
  M_hat = 1/b, C_hat = a1/b, K_hat = a0/b.

Discretisation: the reference and compliance models are linear and discretised exactly (ZOH). The
adaptive filter is advanced as x_{k+1} = Phi x_k + Gamma_r r_k + Gamma_u delta_k, where
x' = A_ref x + B_ref r + [0, delta] is the filter rewritten around the reference model (delta = 0
at the ideal gains K1* = K_hat - M_hat w'^2, K2* = C_hat - 2 zeta w' M_hat, Kr* = M_hat w'^2,
Kd* = 0): exact in the matched case, so e^m stays zero there. The adaptive laws are forward Euler
through the projection operator plus a clamp (:mod:`.mrac`), which keeps every gain inside
its box and M_hat, C_hat, K_hat, b_hat > 0 whatever the input. Positions enter the regressors
relative to the initial reference r(0) (task-relative coordinates; the filter is translation
invariant, so this changes no response, only the scale of the regressor).

Init with numpy/scipy; the step kernels are compiled (:mod:`.jit`, one source: ``NUMBA_DISABLE_JIT=1``
runs them interpreted). No rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param

from .checks import check_finite
from .flat import flat_fields, pack
from .jit import cached_vector, njit
from .mrac import ProjBox, inner_band, lyap, proj_step, second_order_zoh, sigma_and_quad

__all__ = ["FAParams", "AAParams", "AdmittanceInputs", "AdmittanceOutputs", "FAState", "AAState",
           "fa_init", "fa_step", "fa_kernel", "aa_init", "aa_step", "aa_kernel", "fa_gains",
           "second_order_zoh", "FA_NS", "FA_NB", "AA_NS", "AA_NB", "ADM_NOUT"]


@dataclasses.dataclass(frozen=True)
class FAParams:
    """Fixed admittance, Section 4: M_q = 1, zeta_q = 1, T_set^c = 2 s for every channel."""

    M: tuple[float, ...] = param("kg (kg m^2 for psi)", "virtual mass M_q per channel x, y, z, psi",
                                 gt=0.0, length=4)
    zeta: tuple[float, ...] = param("-", "damping ratio zeta_q", gt=0.0, length=4)
    T_set: tuple[float, ...] = param("s", "settling time T_set^c; w_n = 4 / (zeta T_set)", gt=0.0,
                                     length=4)


def fa_gains(p: FAParams):
    """(M, C, K, w_n) arrays (4,) of eq. (5): w_n = 4/(zeta T_set), K = M w_n^2, C = 2 zeta M w_n."""
    M, z, T = (np.array(v, float) for v in (p.M, p.zeta, p.T_set))
    w = 4.0 / (z * T)
    return M, 2.0 * z * M * w, M * w * w, w


@dataclasses.dataclass(frozen=True)
class AAParams:
    """MRAC adaptive admittance (Section 3.2). Bounds are [lo, hi] boxes for the projection."""

    ref_T_set: tuple[float, ...] = param("s", "reference model settling time (Sec. 4: 1.5 T_set^c = 3)",
                                         gt=0.0, length=4)
    ref_zeta: tuple[float, ...] = param("-", "reference model damping (Sec. 4: 1)", gt=0.0, length=4)
    Q: tuple[float, ...] = param("-", "diag of Q_q in the Lyapunov equation (not in paper)", gt=0.0,
                                 length=2)
    Gamma_1: float = param("-", "adaptation gain of K_q1 (Sec. 4: 50)", gt=0.0)
    Gamma_2: float = param("-", "adaptation gain of K_q2 (Sec. 4: 50)", gt=0.0)
    Gamma_r: float = param("-", "adaptation gain of K_qr (Sec. 4: 50)", gt=0.0)
    Gamma_d: float = param("-", "adaptation gain of K_qd (Sec. 4: 50)", gt=0.0)
    comp_omega: tuple[float, ...] = param("rad/s", "ideal compliance model w_n: a0* = w^2, a1* = 2 zeta w",
                                          gt=0.0, length=4)
    comp_zeta: tuple[float, ...] = param("-", "ideal compliance model damping ratio", gt=0.0, length=4)
    b_star: tuple[float, ...] = param("1/kg", "ideal compliance model input gain b*", gt=0.0, length=4)
    Q_c: tuple[float, ...] = param("-", "diag of Q^c in the compliance Lyapunov equation", gt=0.0,
                                   length=2)
    Gamma_a1: float = param("-", "adaptation gain of a1 (eq. 8 misses u: keep small)", ge=0.0)
    Gamma_a0: float = param("-", "adaptation gain of a0", ge=0.0)
    Gamma_b: float = param("-", "adaptation gain of b", ge=0.0)
    K1_bounds: tuple[float, ...] = param("N/m", "projection box of K_q1", length=2)
    K2_bounds: tuple[float, ...] = param("N s/m", "projection box of K_q2", length=2)
    Kr_bounds: tuple[float, ...] = param("N/m", "projection box of K_qr", length=2)
    Kd_bounds: tuple[float, ...] = param("N", "projection box of K_qd", length=2)
    a1_bounds: tuple[float, ...] = param("1/s", "box of a1 = C/M (lo > 0 keeps C_hat > 0)", gt=0.0,
                                         length=2)
    a0_bounds: tuple[float, ...] = param("1/s^2", "box of a0 = K/M (lo > 0 keeps K_hat > 0)", gt=0.0,
                                         length=2)
    b_bounds: tuple[float, ...] = param("1/kg", "box of b = 1/M (M_hat in [1/hi, 1/lo])", gt=0.0,
                                        length=2)
    proj_eps: float = param("-", "projection transition band (f = 0 at 1/sqrt(1+eps) of the box)",
                            gt=0.0, le=1.0)

    def validate(self) -> None:
        for name in ("K1_bounds", "K2_bounds", "Kr_bounds", "Kd_bounds", "a1_bounds", "a0_bounds",
                     "b_bounds"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ConfigError(f"{name} = {[lo, hi]}: need lo < hi")


@dataclasses.dataclass(slots=True)
class AdmittanceInputs:
    """r, r_dot, r_ddot (4 each: x, y, z m; psi rad) and w_hat (4: f_n N, m_psi N m)."""

    r: np.ndarray
    r_dot: np.ndarray
    r_ddot: np.ndarray
    w_hat: np.ndarray


@flat_fields([("q_sp", (4,)), ("q_sp_dot", (4,)), ("q_sp_ddot", (4,)), ("K_q1", (4,)), ("K_q2", (4,)),
              ("K_qr", (4,)), ("K_qd", (4,)), ("a1", (4,)), ("a0", (4,)), ("b", (4,)), ("M_hat", (4,)),
              ("C_hat", (4,)), ("K_hat", (4,)), ("e_m", (4, 2)), ("V_m", (4,)), ("V_c", (4,))])
@dataclasses.dataclass(slots=True)
class AdmittanceOutputs:
    """q_sp, q_sp_dot, q_sp_ddot (4) and the adapted internals K_q1, K_q2, K_qr, K_qd, a1, a0, b,
    M_hat, C_hat, K_hat (4 each), e_m (4, 2), V_m, V_c (4 each): views of ``S`` (68); for FA the
    MRAC gains, e_m, V_m and V_c are NaN and a1, a0, b, M_hat, C_hat, K_hat the fixed values."""

    S: np.ndarray


def _check_inputs(block, inp: AdmittanceInputs):
    check_finite(block, r=inp.r, r_dot=inp.r_dot, r_ddot=inp.r_ddot, w_hat=inp.w_hat)


# ------------------------------------------------------------------------------------------- FA
@flat_fields([("e", (4,)), ("e_dot", (4,))])
@dataclasses.dataclass(slots=True)
class FAState:
    S: np.ndarray        # e = e^c = q_sp - r (4), e_dot = e^c' (4)
    Phi: np.ndarray      # (4, 2, 2) exact ZOH
    Gam: np.ndarray      # (4, 2), input f / M
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    # per-channel floats derived from the fields above by fa_init (None: derived on the next step);
    # like every init-time precomputation, re-run fa_init after changing Phi, Gam, M, C or K
    fast: object = dataclasses.field(default=None, repr=False, compare=False)


#: the admittance outputs (AdmittanceOutputs.S), the same for FA and AA
ADM_NOUT = AdmittanceOutputs.SIZE
#: fa_kernel's buffer: the new state (FAState.S, FA_NS values), then the outputs: FA_NB values in all
FA_NS = FAState.SIZE
FA_NB = FA_NS + ADM_NOUT


def fa_init(params: FAParams, dt: float) -> FAState:
    """FA filter at rest (q_sp = r), with its exact ZOH discretisation for step dt."""
    M, C, K, w = fa_gains(params)
    Phi, Gam = second_order_zoh(w, np.array(params.zeta, float), dt)
    st = FAState(S=np.zeros(8), Phi=Phi, Gam=Gam / M[:, None], M=M, C=C, K=K)
    st.fast = _fa_fast(st)
    return st


@njit
def fa_kernel(rows, S, r, r_dot, r_ddot, f_hat, extra, out):
    """Eq. (5) per channel over arrays, into ``out`` (76): the filter state e, e' at t_{k+1} (the 8
    values of ``FAState.S``): ``e+ = Phi00 e + Phi01 e' + Gam0 f``, ``e'+ = Phi10 e + Phi11 e' + Gam1
    f``, then the outputs (``AdmittanceOutputs.S``): q_sp, q_sp', q_sp'' at t_k with ``e'' = (f - C
    e' - K e) / M``, then ``extra`` (56, the constant internals). ``S`` = [e, e'] at t_k; ``rows``
    (4, 9): Phi00 Phi01 Phi10 Phi11 Gam0 Gam1 M C K. Returns False (``out`` untouched) when an input
    is not finite."""
    tot = 0.0
    for i in range(4):
        tot += r[i] + r_dot[i] + r_ddot[i] + f_hat[i]
    if not math.isfinite(tot):
        return False
    for i in range(4):
        P00, P01, P10, P11, G0, G1, M, C, K = (rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3], rows[i, 4],
                                               rows[i, 5], rows[i, 6], rows[i, 7], rows[i, 8])
        ei, edi, f = S[i], S[4 + i], f_hat[i]
        out[i] = P00 * ei + P01 * edi + G0 * f
        out[4 + i] = P10 * ei + P11 * edi + G1 * f
        out[8 + i] = r[i] + ei
        out[12 + i] = r_dot[i] + edi
        out[16 + i] = r_ddot[i] + (f - C * edi - K * ei) / M
    out[20:76] = extra
    return True


def fa_step(state: FAState, inputs: AdmittanceInputs, params: FAParams, dt: float):
    """Eq. (5): outputs the setpoint at t_k, advances the filter to t_{k+1} (exact ZOH on f_hat).

    Compiled (:func:`fa_kernel`); the outputs and the new state are views of one fresh array.
    """
    k = state.fast
    if k is None:
        k = _fa_fast(state)
    ob = np.empty(FA_NB)
    if not fa_kernel(k[0], state.S, inputs.r, inputs.r_dot, inputs.r_ddot, inputs.w_hat, k[1], ob):
        _check_inputs("fa_admittance", inputs)
    # FAState(S, Phi, Gam, M, C, K, fast)
    return (FAState(ob[:FA_NS], state.Phi, state.Gam, state.M, state.C, state.K, k),
            AdmittanceOutputs(ob[FA_NS:]))


def _fa_fast(state: FAState):
    """(rows (4, 9), extra (56)): the constants of :func:`fa_kernel`; extra = the internals of
    ``AdmittanceOutputs`` from K_q1 on: NaN for the MRAC gains, a1 = C/M, a0 = K/M, b = 1/M, M, C,
    K, NaN for e_m, V_m, V_c."""
    P, G = state.Phi, state.Gam
    rows = np.array([[P[i, 0, 0], P[i, 0, 1], P[i, 1, 0], P[i, 1, 1], G[i, 0], G[i, 1], state.M[i],
                      state.C[i], state.K[i]] for i in range(len(state.M))], float)
    nan = np.full(16, np.nan)
    extra = np.concatenate([nan, state.C / state.M, state.K / state.M, 1.0 / state.M, state.M, state.C,
                            state.K, nan])
    return rows, extra


# ------------------------------------------------------------------------------------------- AA
@dataclasses.dataclass(frozen=True)
class _AAConsts:
    w: np.ndarray          # reference model w' (4)
    zeta: np.ndarray
    Phi_r: np.ndarray      # (4, 2, 2)
    Gam_r: np.ndarray      # (4, 2) input r (includes w'^2)
    Gam_u: np.ndarray      # (4, 2) unit input on x2
    P01: np.ndarray        # P_q B direction: sigma = (P01 e1 + P11 e2) b
    P11: np.ndarray
    P: np.ndarray          # (4, 2, 2)
    Phi_c: np.ndarray
    Gam_c: np.ndarray      # (4, 2) input f (includes b*)
    Pc: np.ndarray
    a1_star: np.ndarray
    a0_star: np.ndarray
    b_star: np.ndarray
    box: ProjBox           # (7, 4) rows K1, K2, Kr, Kd, a1, a0, b
    G: np.ndarray          # (7, 1) signed adaptation gains of those rows
    fast: object = None    # _FastAA: the arrays aa_kernel takes


@flat_fields([("origin", (4,)), ("x1", (4,)), ("x2", (4,)), ("xr1", (4,)), ("xr2", (4,)), ("xm1", (4,)),
              ("xm2", (4,)), ("theta", (7, 4))])
@dataclasses.dataclass(slots=True)
class AAState:
    """One flat vector ``S`` (56) viewed as origin = r(0) (task-relative coordinates), x1 = q_sp -
    origin, x2 = q_sp', xr1, xr2 (reference model state), xm1, xm2 (compliance reference model
    state), 4 each, and theta (7, 4): the adapted K1, K2, Kr, Kd, a1, a0, b per channel."""

    consts: _AAConsts
    S: np.ndarray

    K1 = property(lambda s: s.theta[0])
    K2 = property(lambda s: s.theta[1])
    Kr = property(lambda s: s.theta[2])
    Kd = property(lambda s: s.theta[3])
    a1 = property(lambda s: s.theta[4])
    a0 = property(lambda s: s.theta[5])
    b = property(lambda s: s.theta[6])


AA_ROWS = ("K1", "K2", "Kr", "Kd", "a1", "a0", "b")
#: aa_kernel's buffer: the new state (AAState.S, AA_NS values), then the outputs: AA_NB values in all
AA_NS = AAState.SIZE
AA_NB = AA_NS + ADM_NOUT


class _FastAA:
    """What :func:`aa_kernel` takes, per channel: ``rows`` (4, 25) = w, zeta, P00 P01 P11, Pc00 Pc01
    Pc11, Phi_r (4), Gamma_r (2, incl. w^2), Gamma_u (2), Phi_c (4), Gamma_c (2, incl. b*), a1*, a0*,
    b*; ``bands`` (4, 7, 7): the :func:`.mrac.inner_band` of parameter row j of channel i."""

    __slots__ = ("rows", "bands")

    def __init__(self, rows, box):
        self.rows = np.array(rows, float)
        n = len(self.rows)
        flat = [[inner_band(tuple(float(v) for v in b)) for b in row] for row in box]   # [j][i]
        self.bands = np.array([[flat[j][i] for j in range(7)] for i in range(n)], float)


def aa_ideal_gains(M_hat, C_hat, K_hat, w, zeta):
    """Matching gains of Section 3.2: A_q + B_q [K1* K2*] = A_ref, B_q Kr* = B_ref, Kd* = 0."""
    return K_hat - M_hat * w * w, C_hat - 2.0 * zeta * w * M_hat, M_hat * w * w, np.zeros_like(w)


def aa_init(params: AAParams, fa: FAParams, r0, r_dot0, dt: float) -> AAState:
    """AA at rest on the reference: q_sp = x_ref = r(0), hats at the FA values, gains at the ideal.

    (The paper initialises "at the fixed-admittance values"; for the MRAC gains the values that make
    the filter equal its reference model are the ideal gains, docs/paper-notes.md, note 5.)
    """
    r0 = np.asarray(r0, float)
    r_dot0 = np.asarray(r_dot0, float)
    check_finite("aa_init", r0=r0, r_dot0=r_dot0)
    zeta = np.array(params.ref_zeta, float)
    w = 4.0 / (zeta * np.array(params.ref_T_set, float))
    Phi_r, Gam_u = second_order_zoh(w, zeta, dt)
    P = lyap(w, zeta, params.Q)
    cw, cz, bs = (np.array(v, float) for v in (params.comp_omega, params.comp_zeta, params.b_star))
    Phi_c, Gam_c = second_order_zoh(cw, cz, dt)
    Pc = lyap(cw, cz, params.Q_c)
    names = {"K1": params.K1_bounds, "K2": params.K2_bounds, "Kr": params.Kr_bounds,
             "Kd": params.Kd_bounds, "a1": params.a1_bounds, "a0": params.a0_bounds,
             "b": params.b_bounds}
    lo = {k: np.full(4, v[0]) for k, v in names.items()}
    hi = {k: np.full(4, v[1]) for k, v in names.items()}
    box = ProjBox(np.array([lo[k] for k in AA_ROWS]), np.array([hi[k] for k in AA_ROWS]),
                  params.proj_eps)
    G = np.array([[-params.Gamma_1], [-params.Gamma_2], [-params.Gamma_r], [params.Gamma_d],
                  [params.Gamma_a1], [params.Gamma_a0], [-params.Gamma_b]])
    c = _AAConsts(w=w, zeta=zeta, Phi_r=Phi_r, Gam_r=Gam_u * (w * w)[:, None], Gam_u=Gam_u,
                  P01=P[:, 0, 1].copy(), P11=P[:, 1, 1].copy(), P=P, Phi_c=Phi_c,
                  Gam_c=Gam_c * bs[:, None], Pc=Pc, a1_star=2.0 * cz * cw, a0_star=cw * cw,
                  b_star=bs, box=box, G=G, fast=_FastAA(
                      [(w[i], zeta[i], P[i, 0, 0], P[i, 0, 1], P[i, 1, 1], Pc[i, 0, 0], Pc[i, 0, 1],
                        Pc[i, 1, 1], *Phi_r[i].ravel(), *(Gam_u[i] * w[i] ** 2), *Gam_u[i],
                        *Phi_c[i].ravel(), *(Gam_c[i] * bs[i]), 2.0 * cz[i] * cw[i], cw[i] ** 2, bs[i])
                       for i in range(4)],
                      [[(box.lo[j, i], box.hi[j, i], box.c[j, i], box.inv_h[j, i], box.eps)
                        for i in range(4)] for j in range(7)]))
    M, C, K, _ = fa_gains(fa)
    a1, a0, b = C / M, K / M, 1.0 / M
    for name, val in (("a1", a1), ("a0", a0), ("b", b)):
        if np.any(val < lo[name]) or np.any(val > hi[name]):
            raise ConfigError(f"aa: initial {name} = {val.tolist()} (from FA) outside {name}_bounds")
    K1, K2, Kr, Kd = aa_ideal_gains(M, C, K, w, zeta)
    for name, val in (("K1", K1), ("K2", K2), ("Kr", Kr), ("Kd", Kd)):
        if np.any(val < lo[name]) or np.any(val > hi[name]):
            raise ConfigError(f"aa: ideal {name} = {val.tolist()} outside {name}_bounds")
    z = np.zeros(4)
    return AAState(c, pack(AAState, origin=r0, x1=z, x2=r_dot0, xr1=z, xr2=r_dot0, xm1=z, xm2=z,
                           theta=np.array([K1, K2, Kr, Kd, a1, a0, b])))


def _aa_gains(p: AAParams) -> np.ndarray:
    return np.array([p.Gamma_1, p.Gamma_2, p.Gamma_r, p.Gamma_d, p.Gamma_a1, p.Gamma_a0, p.Gamma_b], float)


@njit
def aa_kernel(rows, bands, G, S, r, r_dot, r_ddot, f_hat, dt, out):
    """One AA sample over arrays (module doc), into ``out`` (124): the new state (the 56 values of
    ``AAState.S``: origin, x1, x2, xr1, xr2, xm1, xm2 (4 each), theta (7 x 4, row-major)), then the
    outputs at t_k (``AdmittanceOutputs.S``, 68): q_sp, q_sp', q_sp'' (4 each), theta (28, the gains
    used), M_hat, C_hat, K_hat (4 each), e_m (4 x 2), V_m, V_c. ``S`` the state at t_k; ``G`` = the
    seven adaptation gains Gamma_1, Gamma_2, Gamma_r, Gamma_d, Gamma_a1, Gamma_a0, Gamma_b. Returns
    False (``out`` untouched) when an input is not finite."""
    tot = 0.0
    for i in range(4):
        tot += r[i] + r_dot[i] + r_ddot[i] + f_hat[i]
    if not math.isfinite(tot):
        return False
    G1, G2, Gr_, Gd, Ga1, Ga0, Gb = G[0], G[1], G[2], G[3], G[4], G[5], G[6]
    iG1, iG2, iGr, iGd = 1.0 / G1, 1.0 / G2, 1.0 / Gr_, 1.0 / Gd
    origin, x1, x2, xr1, xr2, xm1, xm2 = S[0:4], S[4:8], S[8:12], S[12:16], S[16:20], S[20:24], S[24:28]
    theta = S[28:56].reshape((7, 4))
    o = out[4:]           # after the origin: the layout of the new state and outputs from x1 on
    for i in range(4):
        out[i] = origin[i]
        w, zeta, P00, P01, P11, Pc00, Pc01, Pc11 = (rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3], rows[i, 4],
                                                    rows[i, 5], rows[i, 6], rows[i, 7])
        F00, F01, F10, F11, R0, R1, U0, U1 = (rows[i, 8], rows[i, 9], rows[i, 10], rows[i, 11], rows[i, 12],
                                              rows[i, 13], rows[i, 14], rows[i, 15])
        C00, C01, C10, C11, M0, M1, a1s, a0s, bs = (rows[i, 16], rows[i, 17], rows[i, 18], rows[i, 19], rows[i, 20],
                                                    rows[i, 21], rows[i, 22], rows[i, 23], rows[i, 24])
        w2 = w * w
        nw2 = -(w * w)
        tzw = 2.0 * zeta * w
        K1, K2, Kr, Kd, a1, a0, b = (theta[0, i], theta[1, i], theta[2, i], theta[3, i], theta[4, i],
                                     theta[5, i], theta[6, i])
        oi = origin[i]
        rr, rd, rdd, f = r[i] - oi, r_dot[i], r_ddot[i], f_hat[i]
        q, qd = x1[i], x2[i]
        # the hats of the compliance parameters: M = 1/b, C = a1/b, K = a0/b (eq. 8)
        M_hat = 1.0 / b
        C_hat = a1 * M_hat
        K_hat = a0 * M_hat
        ec, ecd = q - rr, qd - rd
        # direct-MRAC input with the known matched term nu (module doc)
        nu = f + M_hat * rdd + C_hat * rd + K_hat * rr
        u = K1 * q + K2 * qd + Kr * rr - nu - Kd
        qdd = (u + nu - C_hat * qd - K_hat * q) * b
        delta = qdd - (nw2 * q - tzw * qd + w2 * rr)
        e1, e2 = q - xr1[i], qd - xr2[i]
        sigma, V_e = sigma_and_quad(P00, P01, P11, e1, e2)
        sigma *= b
        c1, c2 = ec - xm1[i], ecd - xm2[i]
        sigma_c, vc = sigma_and_quad(Pc00, Pc01, Pc11, c1, c2)
        # Lyapunov values with the ideal gains of the current hats / the compliance model
        d1 = K1 - (K_hat - M_hat * w2)
        d2 = K2 - (C_hat - tzw * M_hat)
        d3 = Kr - M_hat * w2
        o[112 + i] = V_e + d1 * d1 * iG1 + d2 * d2 * iG2 + d3 * d3 * iGr + Kd * Kd * iGd
        if Ga1 > 0.0:
            vc += (a1 - a1s) * (a1 - a1s) / Ga1
        if Ga0 > 0.0:
            vc += (a0 - a0s) * (a0 - a0s) / Ga0
        if Gb > 0.0:
            vc += (b - bs) * (b - bs) / Gb
        o[116 + i] = vc
        # advance: filter around the reference model, both reference models exactly
        o[i] = F00 * q + F01 * qd + R0 * rr + U0 * delta
        o[4 + i] = F10 * q + F11 * qd + R1 * rr + U1 * delta
        o[8 + i] = F00 * xr1[i] + F01 * xr2[i] + R0 * rr
        o[12 + i] = F10 * xr1[i] + F11 * xr2[i] + R1 * rr
        o[16 + i] = C00 * xm1[i] + C01 * xm2[i] + M0 * f
        o[20 + i] = C10 * xm1[i] + C11 * xm2[i] + M1 * f
        o[52 + i] = q + oi
        o[56 + i] = qd
        o[60 + i] = qdd
        o[92 + i], o[96 + i], o[100 + i] = M_hat, C_hat, K_hat
        o[104 + 2 * i], o[105 + 2 * i] = e1, e2
        # adaptive laws (module doc): one forward Euler step through Proj each, then the clamp
        rates = ((-G1) * q * sigma, (-G2) * qd * sigma, (-Gr_) * rr * sigma, Gd * sigma,
                 Ga1 * ecd * sigma_c, Ga0 * ec * sigma_c, (-Gb) * f * sigma_c)
        for j in range(7):
            o[64 + 4 * j + i] = theta[j, i]
            o[24 + 4 * j + i] = proj_step(theta[j, i], rates[j], bands[i, j, 0], bands[i, j, 1], bands[i, j, 2],
                                            bands[i, j, 3], bands[i, j, 4], bands[i, j, 5], bands[i, j, 6], dt)
    return True


def aa_step(state: AAState, inputs: AdmittanceInputs, params: AAParams, dt: float):
    """One AA sample (module doc). Outputs at t_k, state advanced to t_{k+1}.

    Compiled (:func:`aa_kernel`); the outputs and the new state are views of one fresh array per
    step (never shared with another step).
    """
    c = state.consts
    k = c.fast
    nb = np.empty(AA_NB)
    if not aa_kernel(k.rows, k.bands, cached_vector(params, _aa_gains), state.S, inputs.r, inputs.r_dot,
                     inputs.r_ddot, inputs.w_hat, float(dt), nb):
        _check_inputs("aa_admittance", inputs)
    return AAState(c, nb[:AA_NS]), AdmittanceOutputs(nb[AA_NS:])
