"""MRAC position controller (Section 3.3): q_sp (F_n) to the acceleration command a_cmd (F_n).

Per axis q in {x_n, y_n, z_n}, with x_q = [q_n, q_n'] (task-relative: positions minus the initial
position p_n(0), a translation that changes no response, only the regressor's scale):

* model      x_q' = A x_q + B (u^p + Theta^T Phi_q + d_q),  A = [[0,1],[0,0]], B = [0, 1]
* regressor  Phi_q = [rho_q1 f_x,b, rho_q2 f_y,b, rho_q3 f_z,b] / (m g), rho_q^T = i_q^T R_b^n
  (normalised by m g, paper-notes; f_b from the **measured** rotor speeds through the
  controllers' rotor model Lambda_c, as the observer and the allocation, so no algebraic loop with
  this step's command)
* reference  x_ref' = A_ref x_ref + B_ref q_sp, critically damped, w_p = 4/(zeta T_set^p), T_set^p = 1 s
* law        u^p = K_x^T x_q + K_r q_sp - Theta^T Phi_q - K_d
* sigma^p = e^pT P^p B, P^p A_ref + A_ref^T P^p = -Q^p;  K_x' = -G_x x_q sigma, K_r' = -G_r q_sp sigma,
  Theta' = G_Theta Phi sigma, K_d' = G_d sigma (forward Euler + projection + clamp)
* V^p = e^T P e + K~_x^T G_x^-1 K~_x + K~_r^2 / G_r: the part of the paper's V^p computable without
  the unknown Theta*, d_q (tests that know them add the rest).

The reference model is discretised exactly (ZOH on q_sp). Numpy/scipy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
from math import isfinite as _isfinite

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param
from .rotation import R9_from_quat, R_from_quat
from .vehicle import VehicleParams

from .checks import check_finite
from .mrac import ProjBox, euler_project, inner_band, lyap, proj_euler, second_order_zoh, sigma_and_quad

__all__ = ["PositionParams", "PositionInputs", "PositionState", "PositionOutputs", "position_init",
           "position_step", "position_step_numpy", "position_ideal_gains"]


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
    fast: object = None    # float constants for the plain-Python step


@dataclasses.dataclass(slots=True)
class PositionState:
    consts: _PosConsts
    origin: np.ndarray
    xr: np.ndarray         # (3, 2) reference model state
    theta: np.ndarray      # (3, 7): per axis [K_x (2), K_r, Theta_q (3), K_d]

    Kx = property(lambda s: s.theta[:, 0:2])
    Kr = property(lambda s: s.theta[:, 2])
    Theta = property(lambda s: s.theta[:, 3:6])
    Kd = property(lambda s: s.theta[:, 6])


@dataclasses.dataclass(slots=True)
class PositionOutputs:
    a_cmd: np.ndarray      # (3,) m/s^2, F_n
    x_ref: np.ndarray      # (3, 2), task-relative... plus origin in column 0
    e_p: np.ndarray        # (3, 2)
    V_p: np.ndarray        # (3,)
    K_x: np.ndarray
    K_r: np.ndarray
    Theta: np.ndarray
    K_d: np.ndarray
    Phi: np.ndarray        # (3, 3)


@dataclasses.dataclass(frozen=True)
class _FastPos:
    G: tuple
    Kx_star: tuple
    ax: tuple      # P00, P01, P11, Phi_r (4), Gamma_r (2): identical for the three axes
    box: list
    flat_box: tuple = ()   # row-major (3, 7) of mrac.inner_band tuples
    ax_box: tuple = ()     # the same per axis: 3 tuples of 7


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
                       G=tuple(float(g) for g in G), Kx_star=(float(Kx_s[0]), float(Kx_s[1]), float(Kr_s)),
                       ax=tuple(float(v) for v in (P[0, 0, 0], P[0, 0, 1], P[0, 1, 1], *Phi_r[0].ravel(),
                                                   *(Gam[0] * w[0] ** 2))),
                       box=box_f, flat_box=flat_box,
                       ax_box=tuple(flat_box[7 * i:7 * i + 7] for i in range(3))))
    p0 = np.asarray(p_n0, float)
    v_n0 = R_from_quat(q0) @ np.asarray(v_b0, float)
    xr = np.stack([np.zeros(3), v_n0], axis=1)
    theta = np.zeros((3, 7))
    theta[:, 0:2] = Kx_s
    theta[:, 2] = Kr_s
    return PositionState(consts=c, origin=p0.copy(), xr=xr, theta=theta)


def position_step(state: PositionState, inputs: PositionInputs, params: PositionParams, dt: float):
    """One MRAC sample (module doc). a_cmd at t_k; reference model and gains advanced to t_{k+1}.

    Plain Python floats per axis (numpy costs ~1 us per operation on 3-vectors); same arithmetic
    as :func:`position_step_numpy`, which the tests compare it with. The entry check is one
    ``math.isfinite`` over the sum of every input; outputs and new state are views of one fresh
    array per step.
    """
    q_l = inputs.q.tolist()
    vb = inputs.v_b.tolist()
    p_l = inputs.p_n.tolist()
    qs_l = inputs.q_sp.tolist()
    if not _isfinite(sum(q_l) + sum(vb) + sum(p_l) + sum(qs_l) + sum(inputs.w.tolist())):
        check_finite("position", q_sp=inputs.q_sp, p_n=inputs.p_n, v_b=inputs.v_b, q=inputs.q,
                     w=inputs.w)
    c, s = state.consts, state
    k = c.fast
    R9 = R9_from_quat(*q_l)
    R = (R9[0:3], R9[3:6], R9[6:9])
    w = inputs.w
    fb0, fb1, fb2 = c.Lam_f.dot(w * w).tolist()     # ndarray.dot: same BLAS call as @, cheaper
    vb0, vb1, vb2 = vb
    o_l = s.origin.tolist()
    xr = s.xr.ravel().tolist()
    th = s.theta.tolist()               # per axis [K_x1, K_x2, K_r, Theta_1..3, K_d]
    g0, g1, g2, g3, g4, g5, g6 = k.G
    gx0, gx1, gr = params.Gamma_x[0], params.Gamma_x[1], params.Gamma_r
    kx0, kx1, krs = k.Kx_star
    # out: a_cmd (3), e_p (3 x 2), V_p (3), Phi (3 x 3), x_ref (3 x 2)
    out = [0.0] * 27
    ns = []                             # new theta (3 x 7, row-major), then x_ref (3 x 2)
    xr_n = [0.0] * 6
    P00, P01, P11, F00, F01, F10, F11, R0, R1 = k.ax
    for i, Ri, ti, bxi in zip(range(3), R, th, k.ax_box):
        oi = o_l[i]
        x1 = p_l[i] - oi
        x2 = Ri[0] * vb0 + Ri[1] * vb1 + Ri[2] * vb2
        qsp = qs_l[i] - oi
        ph0, ph1, ph2 = Ri[0] * fb0, Ri[1] * fb1, Ri[2] * fb2
        t0, t1, t2, t3, t4, t5, t6 = ti
        out[i] = t0 * x1 + t1 * x2 + t2 * qsp - (t3 * ph0 + t4 * ph1 + t5 * ph2) - t6
        r1, r2 = xr[2 * i], xr[2 * i + 1]
        e1, e2 = x1 - r1, x2 - r2
        out[3 + 2 * i], out[4 + 2 * i] = e1, e2
        sigma, V = sigma_and_quad(P00, P01, P11, e1, e2)
        if gx0 > 0:
            V += (t0 - kx0) ** 2 / gx0
        if gx1 > 0:
            V += (t1 - kx1) ** 2 / gx1
        if gr > 0:
            V += (t2 - krs) ** 2 / gr
        out[9 + i] = V
        out[12 + 3 * i], out[13 + 3 * i], out[14 + 3 * i] = ph0, ph1, ph2
        out[21 + 2 * i], out[22 + 2 * i] = r1 + oi, r2
        xr_n[2 * i] = F00 * r1 + F01 * r2 + R0 * qsp
        xr_n[2 * i + 1] = F10 * r1 + F11 * r2 + R1 * qsp
        # adaptive laws (eq. 14): one forward Euler step through Proj each, then the clamp
        for t, y, bx in zip(ti, (g0 * x1 * sigma, g1 * x2 * sigma, g2 * qsp * sigma, g3 * ph0 * sigma,
                                 g4 * ph1 * sigma, g5 * ph2 * sigma, g6 * 1.0 * sigma), bxi):
            ns.append(proj_euler(t, y, bx, dt))
    nb = np.array(ns + xr_n, float)
    # positional construction in field order (half the cost of keywords):
    # PositionState(consts, origin, xr, theta)
    new = PositionState(c, s.origin, nb[21:27].reshape(3, 2), nb[0:21].reshape(3, 7))
    T = s.theta
    ob = np.array(out, float)
    # PositionOutputs(a_cmd, x_ref, e_p, V_p, K_x, K_r, Theta, K_d, Phi)
    res = PositionOutputs(ob[0:3], ob[21:27].reshape(3, 2), ob[3:9].reshape(3, 2), ob[9:12], T[:, 0:2],
                          T[:, 2], T[:, 3:6], T[:, 6], ob[12:21].reshape(3, 3))
    return new, res


def position_step_numpy(state: PositionState, inputs: PositionInputs, params: PositionParams, dt: float):
    """Vectorised numpy reference of :func:`position_step` (identical arithmetic)."""
    check_finite("position", q_sp=inputs.q_sp, p_n=inputs.p_n, v_b=inputs.v_b, q=inputs.q, w=inputs.w)
    c, s = state.consts, state
    R = R_from_quat(inputs.q)
    x1 = inputs.p_n - s.origin
    x2 = R @ inputs.v_b
    qsp = inputs.q_sp - s.origin
    Phi = R * (c.Lam_f @ (inputs.w * inputs.w))[None, :]      # Phi[q, j] = R[q, j] f_b[j] / (m g)
    th = s.theta
    a_cmd = (th[:, 0] * x1 + th[:, 1] * x2 + th[:, 2] * qsp - (th[:, 3:6] * Phi).sum(axis=1)
             - th[:, 6])
    xr = s.xr
    e1, e2 = x1 - xr[:, 0], x2 - xr[:, 1]
    P = c.P
    sigma = c.P01 * e1 + c.P11 * e2
    gx = params.Gamma_x
    V = c.P00 * e1 * e1 + 2.0 * c.P01 * e1 * e2 + c.P11 * e2 * e2
    if gx[0] > 0:
        V = V + (th[:, 0] - c.Kx_star[0]) ** 2 / gx[0]
    if gx[1] > 0:
        V = V + (th[:, 1] - c.Kx_star[1]) ** 2 / gx[1]
    if params.Gamma_r > 0:
        V = V + (th[:, 2] - c.Kr_star) ** 2 / params.Gamma_r
    Pr, Gr = c.Phi_r, c.Gam_r
    xr_n = np.empty((3, 2))
    xr_n[:, 0] = Pr[:, 0, 0] * xr[:, 0] + Pr[:, 0, 1] * xr[:, 1] + Gr[:, 0] * qsp
    xr_n[:, 1] = Pr[:, 1, 0] * xr[:, 0] + Pr[:, 1, 1] * xr[:, 1] + Gr[:, 1] * qsp
    reg = np.empty((3, 7))
    reg[:, 0] = x1
    reg[:, 1] = x2
    reg[:, 2] = qsp
    reg[:, 3:6] = Phi
    reg[:, 6] = 1.0
    theta_n = euler_project(th, c.G * reg * sigma[:, None], c.box, dt)
    new = PositionState(consts=c, origin=s.origin, xr=xr_n, theta=theta_n)
    e_p = np.empty((3, 2))
    e_p[:, 0] = e1
    e_p[:, 1] = e2
    x_ref = xr.copy()
    x_ref[:, 0] += s.origin
    out = PositionOutputs(a_cmd=a_cmd, x_ref=x_ref, e_p=e_p, V_p=V, K_x=th[:, 0:2], K_r=th[:, 2],
                          Theta=th[:, 3:6], K_d=th[:, 6], Phi=Phi)
    return new, out
