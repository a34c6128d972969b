"""External wrench observer (Section 3.1, ref. [16]): w_hat_e,n = [f_x,n f_y,n f_z,n m_psi].

A first-order momentum observer (Ruggiero et al., ICRA 2014; Tomic, Ott, Haddadin, T-RO 2017) on
the translational dynamics (1)-(2) and the rotational dynamics (3):

    force, F_n:  I_k = I_{k-1} + T_s (m g z_n + R_{k-1} (f_b,{k-1} - C_t v_b,{k-1}) + f_hat_{k-1})
                 f_hat_k = K_F (m R_k v_b,k - m R_0 v_b,0 - I_k)
    moment, F_b: J_k = J_{k-1} + T_s (m_b,{k-1} - C_r w_{k-1} - w_{k-1} x J w_{k-1} + tau_hat_{k-1})
                 tau_hat_k = K_tau (J w_k - J w_0 - J_k)
                 m_psi = z_n^T R_k tau_hat_k (the moment about the inertial z axis)

so that in continuous time f_hat' = K_F (f_e,n - f_hat) and tau_hat' = K_tau (tau_e,b - tau_hat):
first-order estimates with time constants 1/K_F and 1/K_tau and no steady-state error. The
rotor wrench w_b = Lambda_c k_f w^2 comes from the **actual** rotor speeds through the
controllers' rotor model Lambda_c = Lambda diag(e) (``ftx8_control.rotor_model``: the paper's
Lambda with the Section 2 effectiveness of the lower rotors, never the real rotor heights). The known terms of the
previous sample enter the integral (rectangle rule consistent with a zero-order-hold plant step).

Model bias. With the nominal Lambda (e = 1) the real rotors (eq. 4: 0.8 lower-rotor
effectiveness) lift about 10 % less than the model says, so the raw estimate shows a constant
~0.9 N "external" force in free flight; with the known effectiveness (the default) the force model
is exact (the unmodelled rotor heights move only moments) and the free-flight bias is the drag
model's few mN. ``bias_freeze_time > 0`` enables the usual force-sensor tare:
while t < bias_freeze_time a bias b follows the raw estimate through a first-order filter of time
constant ``bias_tau`` and is frozen afterwards; the output is raw - b (continuous at the freeze).
``bias_freeze_time = 0`` gives the raw observer.

Numpy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
from math import isfinite as _isfinite

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param
from .rotation import R_from_quat
from .vehicle import VehicleParams

from .checks import check_finite

__all__ = ["ObserverParams", "ObserverInputs", "ObserverState", "ObserverOutputs",
           "observer_init", "observer_step", "rotor_wrench"]


@dataclasses.dataclass(frozen=True)
class ObserverParams:
    """Gains of the momentum observer (not given in the paper: [16] only)."""

    K_F: float = param("1/s", "force observer bandwidth (time constant 1/K_F)", gt=0.0, le=500.0)
    K_tau: float = param("1/s", "moment observer bandwidth (time constant 1/K_tau)", gt=0.0, le=500.0)
    bias_freeze_time: float = param("s", "tare: bias tracked until this time, then frozen; 0 = off",
                                    ge=0.0)
    bias_tau: float = param("s", "time constant of the bias tracker before the freeze", gt=0.0)

    def validate(self) -> None:
        # forward-Euler stability of the discrete observer at 1 ms needs K dt < 2; keep K dt << 1
        for name in ("K_F", "K_tau"):
            if getattr(self, name) * 1e-3 >= 0.5:
                raise ConfigError(f"{name} = {getattr(self, name)}: K * 1 ms must be < 0.5")


@dataclasses.dataclass(slots=True)
class ObserverInputs:
    """t (s), v_b (3, m/s, F_b), omega_b (3, rad/s), q (4, wxyz body->NED), w (8, actual rad/s)."""

    t: float
    v_b: np.ndarray
    omega_b: np.ndarray
    q: np.ndarray
    w: np.ndarray


@dataclasses.dataclass(frozen=True)
class _ObserverConsts:
    mass: float
    mgz: np.ndarray       # m g z_n (3)
    C_t: np.ndarray
    J: np.ndarray
    C_r: np.ndarray
    Lam_kf: np.ndarray    # Lambda_c * k_f (6, 8): w_b = Lam_kf @ w^2
    mgz_l: tuple = ()
    Ctl: tuple = ()
    Jl: tuple = ()
    Crl: tuple = ()


@dataclasses.dataclass(slots=True)
class ObserverState:
    """Observer integrals and estimates (3-float lists: the hot path is plain Python)."""

    consts: _ObserverConsts
    h0: np.ndarray          # m R_0 v_b,0 (3)
    L0: np.ndarray          # J omega_0 (3)
    I_f: np.ndarray
    I_t: np.ndarray
    f_hat: np.ndarray       # raw force estimate F_n (3)
    tau_hat: np.ndarray     # raw moment estimate F_b (3)
    known_f: np.ndarray     # known force terms of the previous sample (3, F_n)
    known_t: np.ndarray     # known moment terms of the previous sample (3, F_b)
    bias: np.ndarray        # tare bias of [f_n, m_psi] (4)


@dataclasses.dataclass(slots=True)
class ObserverOutputs:
    """w_hat (4): [f_x,n f_y,n f_z,n m_psi] after the tare; raw (4) before it; f_b, m_b of the rotors."""

    w_hat: np.ndarray
    w_hat_raw: np.ndarray
    tau_hat_b: np.ndarray
    wrench_b: np.ndarray


def rotor_wrench(Lam_kf: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Body wrench [f_b; m_b] (6) of rotor speeds w (8): Lam_kf = Lambda_c k_f (Section 2)."""
    return Lam_kf @ (w * w)


def _cross(a, b):
    """a x b for 3-vectors (np.cross is ~20x slower on tiny arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _known(c: _ObserverConsts, R, v_b, omega_b, wrench_b):
    known_f = c.mgz + R @ (wrench_b[:3] - c.C_t * v_b)
    known_t = wrench_b[3:] - c.C_r * omega_b - _cross(omega_b, c.J * omega_b)
    return known_f, known_t


def observer_init(params: ObserverParams, vehicle: VehicleParams, inputs: ObserverInputs, *,
                  Lam: np.ndarray) -> ObserverState:
    """Observer at rest on the first measurement: both estimates zero, momenta referenced to it.

    ``Lam`` (6, 8): the controllers' rotor model Lambda_c (``rotor_model.controller_lambda``).
    """
    check_finite("observer_init", v_b=inputs.v_b, omega_b=inputs.omega_b, q=inputs.q, w=inputs.w)
    c = _ObserverConsts(
        mass=vehicle.mass, mgz=np.array([0.0, 0.0, vehicle.mass * vehicle.g]),
        C_t=np.array(vehicle.C_t), J=np.array(vehicle.J), C_r=np.array(vehicle.C_r),
        Lam_kf=np.asarray(Lam, float) * vehicle.k_f, mgz_l=(0.0, 0.0, vehicle.mass * vehicle.g),
        Ctl=tuple(vehicle.C_t), Jl=tuple(vehicle.J), Crl=tuple(vehicle.C_r))
    R = R_from_quat(inputs.q)
    v_b = np.asarray(inputs.v_b, float)
    om = np.asarray(inputs.omega_b, float)
    wb = rotor_wrench(c.Lam_kf, np.asarray(inputs.w, float))
    kf, kt = _known(c, R, v_b, om, wb)
    return ObserverState(consts=c, h0=(c.mass * (R @ v_b)).tolist(), L0=(c.J * om).tolist(),
                         I_f=[0.0] * 3, I_t=[0.0] * 3, f_hat=[0.0] * 3, tau_hat=[0.0] * 3,
                         known_f=kf.tolist(), known_t=kt.tolist(), bias=[0.0] * 4)


def observer_step(state: ObserverState, inputs: ObserverInputs, params: ObserverParams, dt: float):
    """One observer sample (module doc equations). Returns (state, ObserverOutputs).

    Plain floats on the hot path (numpy costs ~1 us per operation on 3-vectors here); the entry
    check is one ``math.isfinite`` over the sum of every input (a NaN or Inf anywhere makes it
    non-finite), the per-input message only when it fails.
    """
    q_l = inputs.q.tolist()
    v = inputs.v_b.tolist()
    om = inputs.omega_b.tolist()
    t = inputs.t
    if not _isfinite(t + sum(q_l) + sum(v) + sum(om) + sum(inputs.w.tolist())):
        check_finite("observer", t=t, v_b=inputs.v_b, omega_b=inputs.omega_b, q=inputs.q,
                     w=inputs.w)
    c = state.consts
    qw, qx, qy, qz = q_l
    R0 = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy))
    R1 = (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx))
    R2 = (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))
    w = inputs.w
    wb_arr = c.Lam_kf.dot(w * w)     # ndarray.dot: the same BLAS call as @, half the overhead
    wb0, wb1, wb2, wb3, wb4, wb5 = wb_arr.tolist()
    m = c.mass
    Ct0, Ct1, Ct2 = c.Ctl
    J0, J1, J2 = c.Jl
    Cr0, Cr1, Cr2 = c.Crl
    g0, g1, g2 = c.mgz_l
    KF, Kt = params.K_F, params.K_tau
    kf0, kf1, kf2 = state.known_f
    kt0, kt1, kt2 = state.known_t
    fh0, fh1, fh2 = state.f_hat
    th0, th1, th2 = state.tau_hat
    h0, h1, h2 = state.h0
    L0, L1, L2 = state.L0
    If0, If1, If2 = state.I_f
    It0, It1, It2 = state.I_t
    v0, v1, v2 = v
    o0, o1, o2 = om
    Jw0, Jw1, Jw2 = J0 * o0, J1 * o1, J2 * o2
    fd0, fd1, fd2 = wb0 - Ct0 * v0, wb1 - Ct1 * v1, wb2 - Ct2 * v2
    I_f = [If0 + dt * (kf0 + fh0), If1 + dt * (kf1 + fh1), If2 + dt * (kf2 + fh2)]
    I_t = [It0 + dt * (kt0 + th0), It1 + dt * (kt1 + th1), It2 + dt * (kt2 + th2)]
    f_hat = [KF * (m * (R0[0] * v0 + R0[1] * v1 + R0[2] * v2) - h0 - I_f[0]),
             KF * (m * (R1[0] * v0 + R1[1] * v1 + R1[2] * v2) - h1 - I_f[1]),
             KF * (m * (R2[0] * v0 + R2[1] * v1 + R2[2] * v2) - h2 - I_f[2])]
    tau_hat = [Kt * (Jw0 - L0 - I_t[0]), Kt * (Jw1 - L1 - I_t[1]), Kt * (Jw2 - L2 - I_t[2])]
    known_f = [g0 + R0[0] * fd0 + R0[1] * fd1 + R0[2] * fd2,
               g1 + R1[0] * fd0 + R1[1] * fd1 + R1[2] * fd2,
               g2 + R2[0] * fd0 + R2[1] * fd1 + R2[2] * fd2]
    known_t = [wb3 - Cr0 * o0 - (o1 * Jw2 - o2 * Jw1), wb4 - Cr1 * o1 - (o2 * Jw0 - o0 * Jw2),
               wb5 - Cr2 * o2 - (o0 * Jw1 - o1 * Jw0)]
    raw = [f_hat[0], f_hat[1], f_hat[2], R2[0] * tau_hat[0] + R2[1] * tau_hat[1] + R2[2] * tau_hat[2]]
    bias = state.bias
    if t < params.bias_freeze_time:
        a = dt / (params.bias_tau + dt)
        bias = [bias[0] + a * (raw[0] - bias[0]), bias[1] + a * (raw[1] - bias[1]),
                bias[2] + a * (raw[2] - bias[2]), bias[3] + a * (raw[3] - bias[3])]
    # positional construction, in field order (half the cost of keywords)
    new = ObserverState(c, state.h0, state.L0, I_f, I_t, f_hat, tau_hat, known_f, known_t, bias)
    # one fresh array per step, the outputs are views of it (never shared with another step)
    b0, b1, b2, b3 = bias
    buf = np.array([raw[0] - b0, raw[1] - b1, raw[2] - b2, raw[3] - b3, *raw, *tau_hat], float)
    return new, ObserverOutputs(buf[0:4], buf[4:8], buf[8:11], wb_arr)
