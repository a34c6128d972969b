"""Admittance layer (Section 3.1, 3.2): fixed admittance (FA, eq. 5) and MRAC adaptive admittance (AA).

Four decoupled channels q in {x_n, y_n, z_n, psi}, vectorised as arrays of shape (4,). Inputs are
the reference r_q and its first two derivatives and the wrench estimate w_hat_e,n; outputs are the
compliant setpoint q_sp and its two derivatives.

FA, eq. (5): M_q (q_sp'' - r'') + C_q (q_sp' - r') + K_q (q_sp - r) = f_hat, i.e. a linear filter on
e^c = q_sp - r driven by f_hat, discretised exactly (zero-order hold on f_hat). The outputs of a
step are the samples (e^c, e^c', e^c'') at t_k; the state then advances to t_{k+1}.

AA, Section 3.2, as written (paper-notes item 1: the estimated force cancels, do not "fix" it):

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

Numpy/scipy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
from math import isfinite as _isfinite

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param

from .checks import check_finite
from .mrac import ProjBox, euler_project, inner_band, lyap, proj_euler, second_order_zoh, sigma_and_quad

__all__ = ["FAParams", "AAParams", "AdmittanceInputs", "AdmittanceOutputs", "FAState", "AAState",
           "fa_init", "fa_step", "aa_init", "aa_step", "aa_step_numpy", "fa_gains", "second_order_zoh"]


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


@dataclasses.dataclass(slots=True)
class AdmittanceOutputs:
    """q_sp, q_sp_dot, q_sp_ddot (4) and, for AA, the adapted internals (NaN for FA)."""

    q_sp: np.ndarray
    q_sp_dot: np.ndarray
    q_sp_ddot: np.ndarray
    K_q1: np.ndarray
    K_q2: np.ndarray
    K_qr: np.ndarray
    K_qd: np.ndarray
    a1: np.ndarray
    a0: np.ndarray
    b: np.ndarray
    M_hat: np.ndarray
    C_hat: np.ndarray
    K_hat: np.ndarray
    e_m: np.ndarray     # (4, 2)
    V_m: np.ndarray     # (4,)
    V_c: np.ndarray     # (4,)


def _check_inputs(block, inp: AdmittanceInputs):
    check_finite(block, r=inp.r, r_dot=inp.r_dot, r_ddot=inp.r_ddot, w_hat=inp.w_hat)


def _pair(a, b):
    out = np.empty((len(a), 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


_NAN4 = np.full(4, np.nan)
_NAN42 = np.full((4, 2), np.nan)


# ------------------------------------------------------------------------------------------- FA
@dataclasses.dataclass(slots=True)
class FAState:
    e: np.ndarray        # e^c = q_sp - r (4)
    e_dot: np.ndarray    # e^c' (4)
    Phi: np.ndarray      # (4, 2, 2) exact ZOH
    Gam: np.ndarray      # (4, 2), input f / M
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    # per-channel floats derived from the fields above by fa_init (None: derived on the next step);
    # like every init-time precomputation, re-run fa_init after changing Phi, Gam, M, C or K
    fast: object = dataclasses.field(default=None, repr=False, compare=False)


def fa_init(params: FAParams, dt: float) -> FAState:
    """FA filter at rest (q_sp = r), with its exact ZOH discretisation for step dt."""
    M, C, K, w = fa_gains(params)
    Phi, Gam = second_order_zoh(w, np.array(params.zeta, float), dt)
    st = FAState(e=np.zeros(4), e_dot=np.zeros(4), Phi=Phi, Gam=Gam / M[:, None], M=M, C=C, K=K)
    st.fast = _fa_fast(st)
    return st


def fa_step(state: FAState, inputs: AdmittanceInputs, params: FAParams, dt: float):
    """Eq. (5): outputs the setpoint at t_k, advances the filter to t_{k+1} (exact ZOH on f_hat).

    Plain floats per channel (the same IEEE operations as the numpy form
    ``e_n = Phi00 e + Phi01 e' + Gam0 f`` ...); the entry check is one ``math.isfinite`` over the
    sum of every input.
    """
    r_l = inputs.r.tolist()
    rd_l, rdd_l, f_l = inputs.r_dot.tolist(), inputs.r_ddot.tolist(), inputs.w_hat.tolist()
    if not _isfinite(sum(r_l) + sum(rd_l) + sum(rdd_l) + sum(f_l)):
        _check_inputs("fa_admittance", inputs)
    k = state.fast
    if k is None:
        k = _fa_fast(state)
    rows, a1, a0, b = k
    e_l, ed_l = state.e.tolist(), state.e_dot.tolist()
    out = [0.0] * 20    # q_sp, q_sp_dot, q_sp_ddot, new e, new e_dot
    for i in range(4):
        P00, P01, P10, P11, G0, G1, M, C, K = rows[i]
        e, ed, f = e_l[i], ed_l[i], f_l[i]
        out[i] = r_l[i] + e
        out[4 + i] = rd_l[i] + ed
        out[8 + i] = rdd_l[i] + (f - C * ed - K * e) / M
        out[12 + i] = P00 * e + P01 * ed + G0 * f
        out[16 + i] = P10 * e + P11 * ed + G1 * f
    ob = np.array(out, float)
    # positional construction in field order (half the cost of keywords):
    # FAState(e, e_dot, Phi, Gam, M, C, K, fast)
    new = FAState(ob[12:16], ob[16:20], state.Phi, state.Gam, state.M, state.C, state.K, k)
    # AdmittanceOutputs(q_sp, q_sp_dot, q_sp_ddot, K_q1, K_q2, K_qr, K_qd, a1, a0, b, M_hat, C_hat,
    # K_hat, e_m, V_m, V_c); a1, a0, b are constant arrays shared between steps, as M_hat, C_hat,
    # K_hat always were
    res = AdmittanceOutputs(ob[0:4], ob[4:8], ob[8:12], _NAN4, _NAN4, _NAN4, _NAN4, a1, a0, b, state.M,
                            state.C, state.K, _NAN42, _NAN4, _NAN4)
    return new, res


def _fa_fast(state: FAState):
    """(per-channel float tuples, a1 = C/M, a0 = K/M, b = 1/M): the constants of :func:`fa_step`."""
    P, G = state.Phi, state.Gam
    rows = [tuple(float(v) for v in (P[i, 0, 0], P[i, 0, 1], P[i, 1, 0], P[i, 1, 1], G[i, 0], G[i, 1],
                                     state.M[i], state.C[i], state.K[i])) for i in range(len(state.M))]
    return rows, state.C / state.M, state.K / state.M, 1.0 / state.M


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
    fast: tuple = ()       # per-channel float tuples for the plain-Python step


@dataclasses.dataclass(slots=True)
class AAState:
    consts: _AAConsts
    origin: np.ndarray     # r(0): task-relative coordinates
    x1: np.ndarray         # q_sp - origin
    x2: np.ndarray         # q_sp'
    xr1: np.ndarray        # reference model state
    xr2: np.ndarray
    xm1: np.ndarray        # compliance reference model state
    xm2: np.ndarray
    theta: np.ndarray      # (7, 4) adapted K1, K2, Kr, Kd, a1, a0, b per channel

    K1 = property(lambda s: s.theta[0])
    K2 = property(lambda s: s.theta[1])
    Kr = property(lambda s: s.theta[2])
    Kd = property(lambda s: s.theta[3])
    a1 = property(lambda s: s.theta[4])
    a0 = property(lambda s: s.theta[5])
    b = property(lambda s: s.theta[6])


AA_ROWS = ("K1", "K2", "Kr", "Kd", "a1", "a0", "b")


class _FastAA(list):
    """Per-channel constants as floats (list of 4 tuples) plus the projection boxes.

    ``box[j][i]`` is the (lo, hi, c, inv_h, eps) tuple of parameter row j, channel i; ``flat_box``
    holds the same for the row-major flat index 4 j + i, as (in_lo, in_hi, lo, hi, c, inv_h, eps)
    where (in_lo, in_hi) is a band strictly inside {f <= 0}: there Proj(theta, y) = y exactly and
    the step skips the projection formula (same result, see :func:`.mrac.proj_euler`).
    """

    def __init__(self, rows, box):
        super().__init__(tuple(float(v) for v in r) for r in rows)
        self.box = [[tuple(float(v) for v in b) for b in row] for row in box]
        self.flat_box = tuple(inner_band(b) for row in self.box for b in row)
        n = len(self)
        # per channel: (w^2, -w^2, 2 zeta w), each computed exactly as the step's expressions
        # evaluate them left to right, so hoisting them changes no bit
        self.derived = tuple((r[0] * r[0], -(r[0] * r[0]), 2.0 * r[1] * r[0]) for r in self)
        # per channel: the 7 inner-band boxes and the flat index 24 + 4 j + i of theta_j in the new state
        self.ch_box = tuple(tuple(self.flat_box[n * j + i] for j in range(7)) for i in range(n))
        self.ch_idx = tuple(tuple(6 * n + n * j + i for j in range(7)) for i in range(n))


def aa_ideal_gains(M_hat, C_hat, K_hat, w, zeta):
    """Matching gains of Section 3.2: A_q + B_q [K1* K2*] = A_ref, B_q Kr* = B_ref, Kd* = 0."""
    return K_hat - M_hat * w * w, C_hat - 2.0 * zeta * w * M_hat, M_hat * w * w, np.zeros_like(w)


def aa_init(params: AAParams, fa: FAParams, r0, r_dot0, dt: float) -> AAState:
    """AA at rest on the reference: q_sp = x_ref = r(0), hats at the FA values, gains at the ideal.

    (The paper initialises "at the fixed-admittance values"; for the MRAC gains the values that make
    the filter equal its reference model are the ideal gains, paper-notes item 5.)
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
    return AAState(consts=c, origin=r0.copy(), x1=z.copy(), x2=r_dot0.copy(), xr1=z.copy(),
                   xr2=r_dot0.copy(), xm1=z.copy(), xm2=z.copy(),
                   theta=np.array([K1, K2, Kr, Kd, a1, a0, b]))


def aa_step(state: AAState, inputs: AdmittanceInputs, params: AAParams, dt: float):
    """One AA sample (module doc). Outputs at t_k, state advanced to t_{k+1}.

    Plain Python floats per channel (numpy costs ~1 us per operation on 4-vectors); the same
    arithmetic as :func:`aa_step_numpy`, which the tests compare it with. The entry check is one
    ``math.isfinite`` over the sum of every input; the outputs and the new state are each views of
    one fresh array per step (never shared with another step).
    """
    r_l = inputs.r.tolist()
    rd_l, rdd_l, f_l = inputs.r_dot.tolist(), inputs.r_ddot.tolist(), inputs.w_hat.tolist()
    if not _isfinite(sum(r_l) + sum(rd_l) + sum(rdd_l) + sum(f_l)):
        _check_inputs("aa_admittance", inputs)
    c = state.consts
    s = state
    k = c.fast
    o_l = s.origin.tolist()
    th = s.theta.T.tolist()                 # per channel [K1, K2, Kr, Kd, a1, a0, b]
    x1_l, x2_l, xr1_l, xr2_l = s.x1.tolist(), s.x2.tolist(), s.xr1.tolist(), s.xr2.tolist()
    xm1_l, xm2_l = s.xm1.tolist(), s.xm2.tolist()
    G1, G2, Gr_, Gd, Ga1, Ga0, Gb = params.Gamma_1, params.Gamma_2, params.Gamma_r, params.Gamma_d, \
        params.Gamma_a1, params.Gamma_a0, params.Gamma_b
    iG1, iG2, iGr, iGd = 1.0 / G1, 1.0 / G2, 1.0 / Gr_, 1.0 / Gd
    nG1, nG2, nGr, nGb = -G1, -G2, -Gr_, -Gb
    # out: q_sp, q_sp_ddot, M_hat, C_hat, K_hat, V_m, V_c (4 each), e_m (4 x 2)
    out = [0.0] * 36
    # new state: x1, x2, xr1, xr2, xm1, xm2 (4 each), theta (7 x 4, row-major)
    ns = [0.0] * 52
    for i, cst, dv, thi, bxi, ixi in zip(range(4), k, k.derived, th, k.ch_box, k.ch_idx):
        (w, zeta, P00, P01, P11, Pc00, Pc01, Pc11, F00, F01, F10, F11, R0, R1, U0, U1, C00, C01,
         C10, C11, M0, M1, a1s, a0s, bs) = cst
        w2, nw2, tzw = dv
        K1, K2, Kr, Kd, a1, a0, b = thi
        oi = o_l[i]
        rr, rd, rdd, f = r_l[i] - oi, rd_l[i], rdd_l[i], f_l[i]
        q, qd = x1_l[i], x2_l[i]
        M_hat = 1.0 / b
        C_hat = a1 * M_hat
        K_hat = a0 * M_hat
        ec, ecd = q - rr, qd - rd
        nu = f + M_hat * rdd + C_hat * rd + K_hat * rr
        u = K1 * q + K2 * qd + Kr * rr - nu - Kd
        qdd = (u + nu - C_hat * qd - K_hat * q) * b
        delta = qdd - (nw2 * q - tzw * qd + w2 * rr)
        xr1, xr2 = xr1_l[i], xr2_l[i]
        e1, e2 = q - xr1, qd - xr2
        sigma, V_e = sigma_and_quad(P00, P01, P11, e1, e2)
        sigma *= b
        xm1, xm2 = xm1_l[i], xm2_l[i]
        c1, c2 = ec - xm1, ecd - xm2
        sigma_c, vc = sigma_and_quad(Pc00, Pc01, Pc11, c1, c2)
        d1 = K1 - (K_hat - M_hat * w2)
        d2 = K2 - (C_hat - tzw * M_hat)
        d3 = Kr - M_hat * w2
        out[20 + i] = V_e + d1 * d1 * iG1 + d2 * d2 * iG2 + d3 * d3 * iGr + Kd * Kd * iGd
        if Ga1 > 0.0:
            vc += (a1 - a1s) ** 2 / Ga1
        if Ga0 > 0.0:
            vc += (a0 - a0s) ** 2 / Ga0
        if Gb > 0.0:
            vc += (b - bs) ** 2 / Gb
        out[24 + i] = vc
        ns[i] = F00 * q + F01 * qd + R0 * rr + U0 * delta
        ns[4 + i] = F10 * q + F11 * qd + R1 * rr + U1 * delta
        ns[8 + i] = F00 * xr1 + F01 * xr2 + R0 * rr
        ns[12 + i] = F10 * xr1 + F11 * xr2 + R1 * rr
        ns[16 + i] = C00 * xm1 + C01 * xm2 + M0 * f
        ns[20 + i] = C10 * xm1 + C11 * xm2 + M1 * f
        out[i] = q + oi
        out[4 + i] = qdd
        out[8 + i], out[12 + i], out[16 + i] = M_hat, C_hat, K_hat
        out[28 + 2 * i], out[29 + 2 * i] = e1, e2
        # adaptive laws (module doc): one forward Euler step through Proj each, then the clamp
        for t, y, bx, ix in zip(thi, (nG1 * q * sigma, nG2 * qd * sigma, nGr * rr * sigma, Gd * sigma,
                                      Ga1 * ecd * sigma_c, Ga0 * ec * sigma_c, nGb * f * sigma_c),
                                bxi, ixi):
            ns[ix] = proj_euler(t, y, bx, dt)
    nb = np.array(ns, float)
    # positional construction in field order (half the cost of keywords):
    # AAState(consts, origin, x1, x2, xr1, xr2, xm1, xm2, theta)
    new = AAState(c, s.origin, nb[0:4], nb[4:8], nb[8:12], nb[12:16], nb[16:20], nb[20:24],
                  nb[24:52].reshape(7, 4))
    T = s.theta                             # outputs: the gains used at t_k (row views)
    ob = np.array(out, float)
    # AdmittanceOutputs(q_sp, q_sp_dot, q_sp_ddot, K_q1, K_q2, K_qr, K_qd, a1, a0, b, M_hat, C_hat,
    # K_hat, e_m, V_m, V_c)
    res = AdmittanceOutputs(ob[0:4], s.x2, ob[4:8], T[0], T[1], T[2], T[3], T[4], T[5], T[6], ob[8:12],
                            ob[12:16], ob[16:20], ob[28:36].reshape(4, 2), ob[20:24], ob[24:28])
    return new, res


def aa_step_numpy(state: AAState, inputs: AdmittanceInputs, params: AAParams, dt: float):
    """Vectorised numpy reference of :func:`aa_step` (identical arithmetic; slower on 4 channels)."""
    _check_inputs("aa_admittance", inputs)
    c = state.consts
    s = state
    rr = inputs.r - s.origin
    rd, rdd, f = inputs.r_dot, inputs.r_ddot, inputs.w_hat
    th = s.theta
    K1, K2, Kr, Kd, a1, a0, b = th
    M_hat = 1.0 / b
    C_hat = a1 * M_hat
    K_hat = a0 * M_hat
    q, qd = s.x1, s.x2
    ec, ecd = q - rr, qd - rd
    nu = f + M_hat * rdd + C_hat * rd + K_hat * rr
    u = K1 * q + K2 * qd + Kr * rr - nu - Kd
    qdd = (u + nu - C_hat * qd - K_hat * q) * b          # = r'' + (f + u - C e' - K e) / M
    w2 = c.w * c.w
    delta = qdd - (-w2 * q - 2.0 * c.zeta * c.w * qd + w2 * rr)
    em1, em2 = q - s.xr1, qd - s.xr2
    sigma = (c.P01 * em1 + c.P11 * em2) * b
    ecm1, ecm2 = ec - s.xm1, ecd - s.xm2
    sigma_c = c.Pc[:, 0, 1] * ecm1 + c.Pc[:, 1, 1] * ecm2
    # Lyapunov functions with the ideal values of the current hats / of the compliance model
    K1s, K2s, Krs, _ = aa_ideal_gains(M_hat, C_hat, K_hat, c.w, c.zeta)
    P = c.P
    V_m = (P[:, 0, 0] * em1 * em1 + 2.0 * P[:, 0, 1] * em1 * em2 + P[:, 1, 1] * em2 * em2
           + (K1 - K1s) ** 2 / params.Gamma_1 + (K2 - K2s) ** 2 / params.Gamma_2
           + (Kr - Krs) ** 2 / params.Gamma_r + Kd ** 2 / params.Gamma_d)
    Pc = c.Pc
    V_c = Pc[:, 0, 0] * ecm1 * ecm1 + 2.0 * Pc[:, 0, 1] * ecm1 * ecm2 + Pc[:, 1, 1] * ecm2 * ecm2
    for g, val, star in ((params.Gamma_a1, a1, c.a1_star), (params.Gamma_a0, a0, c.a0_star),
                         (params.Gamma_b, b, c.b_star)):
        if g > 0.0:
            V_c = V_c + (val - star) ** 2 / g
    # advance: filter (around the reference model), reference models exactly, laws by Euler + Proj
    Pr, Gr, Gu = c.Phi_r, c.Gam_r, c.Gam_u
    x1n = Pr[:, 0, 0] * q + Pr[:, 0, 1] * qd + Gr[:, 0] * rr + Gu[:, 0] * delta
    x2n = Pr[:, 1, 0] * q + Pr[:, 1, 1] * qd + Gr[:, 1] * rr + Gu[:, 1] * delta
    xr1n = Pr[:, 0, 0] * s.xr1 + Pr[:, 0, 1] * s.xr2 + Gr[:, 0] * rr
    xr2n = Pr[:, 1, 0] * s.xr1 + Pr[:, 1, 1] * s.xr2 + Gr[:, 1] * rr
    Pm, Gm = c.Phi_c, c.Gam_c
    xm1n = Pm[:, 0, 0] * s.xm1 + Pm[:, 0, 1] * s.xm2 + Gm[:, 0] * f
    xm2n = Pm[:, 1, 0] * s.xm1 + Pm[:, 1, 1] * s.xm2 + Gm[:, 1] * f
    rates = c.G * np.array([q * sigma, qd * sigma, rr * sigma, sigma, ecd * sigma_c, ec * sigma_c,
                            f * sigma_c])
    theta_n = euler_project(s.theta, rates, c.box, dt)
    new = AAState(consts=c, origin=s.origin, x1=x1n, x2=x2n, xr1=xr1n, xr2=xr2n, xm1=xm1n, xm2=xm2n,
                  theta=theta_n)
    out = AdmittanceOutputs(q_sp=q + s.origin, q_sp_dot=qd, q_sp_ddot=qdd, K_q1=K1, K_q2=K2,
                            K_qr=Kr, K_qd=Kd, a1=a1, a0=a0, b=b, M_hat=M_hat, C_hat=C_hat,
                            K_hat=K_hat, e_m=_pair(em1, em2), V_m=V_m, V_c=V_c)
    return new, out
