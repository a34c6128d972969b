"""MRAC position controller (Section 3.3): q_sp (F_n) to the acceleration command a_cmd (F_n).

Per axis q in {x_n, y_n, z_n}, with x_q = [q_n, q_n'] (task-relative: positions minus the initial
position p_n(0), a translation that changes no response, only the regressor's scale):

* model      x_q' = A x_q + B (u^p + Theta^T Phi_q + d_q),  A = [[0,1],[0,0]], B = [0, 1]
* regressor  Phi_q = [rho_q1 f_x,b, rho_q2 f_y,b, rho_q3 f_z,b] / (m g), rho_q^T = i_q^T R_b^n
  (normalised by m g, docs/paper-notes.md; f_b from the **measured** rotor speeds through the
  controllers' rotor model Lambda_c, as the observer and the allocation, so no algebraic loop with
  this step's command)
* reference  x_ref' = A_ref x_ref + B_ref q_sp, critically damped, w_p = 4/(zeta T_set^p), T_set^p = 1 s
* law        u^p = K_x^T x_q + K_r q_sp - Theta^T Phi_q - K_d
* sigma^p = e^pT P^p B, P^p A_ref + A_ref^T P^p = -Q^p;  K_x' = -G_x x_q sigma, K_r' = -G_r q_sp sigma,
  Theta' = G_Theta Phi sigma, K_d' = G_d sigma (forward Euler + projection + clamp)
* V^p = e^T P e + K~_x^T G_x^-1 K~_x + K~_r^2 / G_r: the part of the paper's V^p computable without
  the unknown Theta*, d_q (tests that know them add the rest).

The reference model is discretised exactly (ZOH on q_sp). Init with numpy/scipy; the step kernel is
compiled (:mod:`.jit`, one source: ``NUMBA_DISABLE_JIT=1`` runs it interpreted). No rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param
from .flat import flat_fields, pack
from .jit import cached_vector, njit
from .rotation import R9_from_quat, R_from_quat
from .rotor_model import lambda_w2
from .vehicle import VehicleParams

from .checks import check_finite
from .mrac import ProjBox, inner_band, lyap, proj_step, second_order_zoh, sigma_and_quad

__all__ = ["PositionParams", "PositionInputs", "PositionState", "PositionOutputs", "position_init",
           "position_step", "position_kernel", "position_ideal_gains", "POSITION_NS", "POSITION_NB"]


@dataclasses.dataclass(frozen=True)
class PositionParams:
    """Section 3.3 and Section 4 (critically damped, T_set^p = 1 s); the rest is not in the paper."""

    T_set: float = param("s", "reference model settling time T_set^p (Sec. 4: 1)", gt=0.0)
    zeta: float = param("-", "reference model damping ratio (Sec. 4: critically damped, 1)", gt=0.0)
    Q: tuple[float, ...] = param("-", "diag of Q^p in the Lyapunov equation", gt=0.0, length=2)
    Gamma_x: tuple[float, ...] = param("-", "diag of Gamma_x (position, velocity gain)", ge=0.0, length=2)
    Gamma_r: float = param("-", "adaptation gain of K_r", ge=0.0)
    Gamma_Theta: float = param("-", "adaptation gain of Theta (Phi normalised by m g)", ge=0.0)
    Gamma_d: float = param("-", "adaptation gain of K_d (acts as an integrator; < ~33 with 0.15 s lag)",
                           ge=0.0)
    Kx1_bounds: tuple[float, ...] = param("1/s^2", "projection box of the position gain K_x[0]", length=2)
    Kx2_bounds: tuple[float, ...] = param("1/s", "projection box of the velocity gain K_x[1]", length=2)
    Kr_bounds: tuple[float, ...] = param("1/s^2", "projection box of K_r", length=2)
    Theta_bounds: tuple[float, ...] = param("m/s^2", "projection box of every Theta element", length=2)
    Kd_bounds: tuple[float, ...] = param("m/s^2", "projection box of K_d", length=2)
    proj_eps: float = param("-", "projection transition band", gt=0.0, le=1.0)

    def validate(self) -> None:
        w = 4.0 / (self.zeta * self.T_set)
        ideal = {"Kx1_bounds": -w * w, "Kx2_bounds": -2.0 * self.zeta * w, "Kr_bounds": w * w,
                 "Theta_bounds": 0.0, "Kd_bounds": 0.0}
        for name, val in ideal.items():
            lo, hi = getattr(self, name)
            if not lo < val < hi:
                raise ConfigError(f"{name} = {[lo, hi]}: must contain the initial value {val:g}")


def position_ideal_gains(p: PositionParams):
    """(K_x* (2,), K_r*) of A + B K_x*^T = A_ref, B K_r* = B_ref."""
    w = 4.0 / (p.zeta * p.T_set)
    return np.array([-w * w, -2.0 * p.zeta * w]), w * w


@dataclasses.dataclass(slots=True)
class PositionInputs:
    """q_sp (3, m, F_n), p_n (3, m), v_b (3, m/s, F_b), q (4, wxyz body->NED), w (8, actual rad/s)."""

    q_sp: np.ndarray
    p_n: np.ndarray
    v_b: np.ndarray
    q: np.ndarray
    w: np.ndarray


@dataclasses.dataclass(frozen=True)
class _PosConsts:
    Phi_r: np.ndarray      # (3, 2, 2)
    Gam_r: np.ndarray      # (3, 2)
    P: np.ndarray          # (3, 2, 2)
    P00: np.ndarray
    P01: np.ndarray
    P11: np.ndarray
    Lam_f: np.ndarray      # (3, 8) nominal force rows * k_f / (m g)
    Kx_star: np.ndarray    # (2,)
    Kr_star: float
    box: ProjBox           # (3, 7): per axis [K_x1, K_x2, K_r, Theta_1..3, K_d]
    G: np.ndarray          # (7,) signed adaptation gains of those columns
    fast: object = None    # _FastPos: the arrays position_kernel takes


@flat_fields([("origin", (3,)), ("xr", (3, 2)), ("theta", (3, 7))])
@dataclasses.dataclass(slots=True)
class PositionState:
    """One flat vector ``S`` (30) viewed as origin (3, the initial position: task-relative
    coordinates), xr (3, 2): the reference model state, theta (3, 7): per axis [K_x (2), K_r,
    Theta_q (3), K_d]."""

    consts: _PosConsts
    S: np.ndarray

    Kx = property(lambda s: s.theta[:, 0:2])
    Kr = property(lambda s: s.theta[:, 2])
    Theta = property(lambda s: s.theta[:, 3:6])
    Kd = property(lambda s: s.theta[:, 6])


@flat_fields([("a_cmd", (3,)), ("e_p", (3, 2)), ("V_p", (3,)), ("Phi", (3, 3)), ("x_ref", (3, 2)),
              ("theta", (3, 7))])
@dataclasses.dataclass(slots=True)
class PositionOutputs:
    """Views of ``S`` (48): a_cmd (3, m/s^2, F_n), e_p (3, 2), V_p (3), Phi (3, 3: the regressor
    per axis), x_ref (3, 2: the reference model state, origin added to column 0), theta (3, 7: the
    gains used at t_k), and its columns K_x (3, 2), K_r, Theta (3, 3), K_d."""

    S: np.ndarray

    K_x = property(lambda s: s.theta[:, 0:2])
    K_r = property(lambda s: s.theta[:, 2])
    Theta = property(lambda s: s.theta[:, 3:6])
    K_d = property(lambda s: s.theta[:, 6])


@dataclasses.dataclass(frozen=True)
class _FastPos:
    """What :func:`position_kernel` takes (float64 arrays)."""

    KC: np.ndarray         # P00, P01, P11, Phi_r (4), Gamma_r (2) (identical for the three axes), then
    #                        G (7, the signed adaptation gains of theta's columns), K_x* (2), K_r*
    bands: np.ndarray      # (3, 7, 7): mrac.inner_band of each element's box


def position_init(params: PositionParams, vehicle: VehicleParams, p_n0, v_b0, q0, dt: float, *,
                  Lam: np.ndarray) -> PositionState:
    """MRAC at the ideal gains (Theta = K_d = 0), reference model at the initial state.

    ``Lam`` (6, 8): the controllers' rotor model Lambda_c of the regressor Phi (eq. 14's f_b).
    """
    check_finite("position_init", p_n0=p_n0, v_b0=v_b0, q0=q0)
    zeta = np.full(3, params.zeta)
    w = np.full(3, 4.0 / (params.zeta * params.T_set))
    Phi_r, Gam = second_order_zoh(w, zeta, dt)
    P = lyap(w, zeta, params.Q)
    Kx_s, Kr_s = position_ideal_gains(params)
    pb = (params.Kx1_bounds, params.Kx2_bounds, params.Kr_bounds, params.Theta_bounds,
          params.Theta_bounds, params.Theta_bounds, params.Kd_bounds)
    box = ProjBox(np.tile([b[0] for b in pb], (3, 1)), np.tile([b[1] for b in pb], (3, 1)),
                  params.proj_eps)
    G = np.array([-params.Gamma_x[0], -params.Gamma_x[1], -params.Gamma_r, params.Gamma_Theta,
                  params.Gamma_Theta, params.Gamma_Theta, params.Gamma_d])
    box_f = [[(float(box.lo[i, j]), float(box.hi[i, j]), float(box.c[i, j]), float(box.inv_h[i, j]),
               box.eps) for j in range(7)] for i in range(3)]
    flat_box = tuple(inner_band(b) for row in box_f for b in row)
    c = _PosConsts(Phi_r=Phi_r, Gam_r=Gam * (w * w)[:, None], P=P, P00=P[:, 0, 0].copy(),
                   P01=P[:, 0, 1].copy(), P11=P[:, 1, 1].copy(),
                   Lam_f=np.asarray(Lam, float)[:3] * (vehicle.k_f / (vehicle.mass * vehicle.g)),
                   Kx_star=Kx_s, Kr_star=Kr_s, box=box, G=G, fast=_FastPos(
                       KC=np.array([P[0, 0, 0], P[0, 0, 1], P[0, 1, 1], *Phi_r[0].ravel(), *(Gam[0] * w[0] ** 2),
                                    *G, Kx_s[0], Kx_s[1], Kr_s], float),
                       bands=np.array(flat_box, float).reshape(3, 7, 7)))
    p0 = np.asarray(p_n0, float)
    v_n0 = R_from_quat(q0) @ np.asarray(v_b0, float)
    xr = np.stack([np.zeros(3), v_n0], axis=1)
    theta = np.zeros((3, 7))
    theta[:, 0:2] = Kx_s
    theta[:, 2] = Kr_s
    return PositionState(c, pack(PositionState, origin=p0, xr=xr, theta=theta))


def _pos_gains(p: PositionParams) -> np.ndarray:
    return np.array([p.Gamma_x[0], p.Gamma_x[1], p.Gamma_r], float)


@njit
def position_kernel(KC, bands, Lam_f, gx, S, q_sp, p_n, v_b, q, w, dt, out):
    """One MRAC sample over arrays (module doc), into ``out`` (78): the new state (the 30 values of
    ``PositionState.S``: origin, x_ref (3 x 2), theta (3 x 7)), then the outputs
    (``PositionOutputs.S``, 48): a_cmd (3), e_p (3 x 2), V_p (3), Phi (3 x 3), x_ref at t_k (3 x 2,
    origin added), theta used (3 x 7). ``S`` the state at t_k; ``KC`` = P00 P01 P11, Phi_r (4),
    Gamma_r (2) (the same for the three axes), G (7: the signed adaptation gains of theta's
    columns), K_x* (2), K_r*; ``bands`` (3, 7, 7) the inner bands of the boxes; ``gx`` = Gamma_x
    (2), Gamma_r. Returns False (``out`` untouched) when an input is not finite."""
    tot = q[0] + q[1] + q[2] + q[3]
    for i in range(3):
        tot += v_b[i] + p_n[i] + q_sp[i]
    for i in range(8):
        tot += w[i]
    if not math.isfinite(tot):
        return False
    R = R9_from_quat(q[0], q[1], q[2], q[3])
    # f_b / (m g) of the measured rotor speeds through the controllers' rotor model
    fb = lambda_w2(Lam_f, w)
    P00, P01, P11, F00, F01, F10, F11, R0, R1 = KC[0], KC[1], KC[2], KC[3], KC[4], KC[5], KC[6], KC[7], KC[8]
    G = KC[9:16]
    kx0, kx1, krs = KC[16], KC[17], KC[18]
    gx0, gx1, gr = gx[0], gx[1], gx[2]
    origin, xr, theta = S[0:3], S[3:9].reshape((3, 2)), S[9:30].reshape((3, 7))
    nst = out[9:30]        # the new theta (3 x 7)
    o = out[3:]            # the outputs, at 27 + 3 = 30 on
    for i in range(3):
        oi = origin[i]
        out[i] = oi
        Ri = (R[3 * i], R[3 * i + 1], R[3 * i + 2])
        x1 = p_n[i] - oi
        x2 = Ri[0] * v_b[0] + Ri[1] * v_b[1] + Ri[2] * v_b[2]        # i_q^T R_b^n v_b
        qsp = q_sp[i] - oi
        ph = (Ri[0] * fb[0], Ri[1] * fb[1], Ri[2] * fb[2])            # regressor Phi_q
        t = (theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3], theta[i, 4], theta[i, 5], theta[i, 6])
        # u^p = K_x^T x_q + K_r q_sp - Theta^T Phi_q - K_d
        o[27 + i] = t[0] * x1 + t[1] * x2 + t[2] * qsp - (t[3] * ph[0] + t[4] * ph[1] + t[5] * ph[2]) - t[6]
        r1, r2 = xr[i, 0], xr[i, 1]
        e1, e2 = x1 - r1, x2 - r2
        o[30 + 2 * i], o[31 + 2 * i] = e1, e2
        sigma, V = sigma_and_quad(P00, P01, P11, e1, e2)
        if gx0 > 0:
            V += (t[0] - kx0) * (t[0] - kx0) / gx0
        if gx1 > 0:
            V += (t[1] - kx1) * (t[1] - kx1) / gx1
        if gr > 0:
            V += (t[2] - krs) * (t[2] - krs) / gr
        o[36 + i] = V
        o[39 + 3 * i], o[40 + 3 * i], o[41 + 3 * i] = ph[0], ph[1], ph[2]
        o[48 + 2 * i], o[49 + 2 * i] = r1 + oi, r2
        out[3 + 2 * i] = F00 * r1 + F01 * r2 + R0 * qsp
        out[4 + 2 * i] = F10 * r1 + F11 * r2 + R1 * qsp
        # adaptive laws (eq. 14): one forward Euler step through Proj each, then the clamp
        rates = (G[0] * x1 * sigma, G[1] * x2 * sigma, G[2] * qsp * sigma, G[3] * ph[0] * sigma,
                 G[4] * ph[1] * sigma, G[5] * ph[2] * sigma, G[6] * 1.0 * sigma)
        for j in range(7):
            o[54 + 7 * i + j] = t[j]
            nst[7 * i + j] = proj_step(t[j], rates[j], bands[i, j, 0], bands[i, j, 1], bands[i, j, 2], bands[i, j, 3],
                                       bands[i, j, 4], bands[i, j, 5], bands[i, j, 6], dt)
    return True


#: position_kernel's buffer: the new state (PositionState.S, POSITION_NS values), then the outputs
#: (PositionOutputs.S): POSITION_NB values in all
POSITION_NS = PositionState.SIZE
POSITION_NB = POSITION_NS + PositionOutputs.SIZE


def position_step(state: PositionState, inputs: PositionInputs, params: PositionParams, dt: float):
    """One MRAC sample (module doc). a_cmd at t_k; reference model and gains advanced to t_{k+1}.

    Compiled (:func:`position_kernel`); outputs and new state are views of one fresh array per step.
    """
    c = state.consts
    k = c.fast
    nb = np.empty(POSITION_NB)
    if not position_kernel(k.KC, k.bands, c.Lam_f, cached_vector(params, _pos_gains), state.S, inputs.q_sp,
                           inputs.p_n, inputs.v_b, inputs.q, inputs.w, float(dt), nb):
        check_finite("position", q_sp=inputs.q_sp, p_n=inputs.p_n, v_b=inputs.v_b, q=inputs.q,
                     w=inputs.w)
    return PositionState(c, nb[:POSITION_NS]), PositionOutputs(nb[POSITION_NS:])
