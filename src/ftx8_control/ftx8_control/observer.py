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

Compiled with numba (:mod:`.jit`, one source: ``NUMBA_DISABLE_JIT=1`` runs it interpreted); no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param
from .jit import cached_vector, njit
from .rotation import R9_from_quat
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
    C: np.ndarray         # [m, m g, C_t, J, C_r]: what the kernel takes


@dataclasses.dataclass(slots=True)
class ObserverState:
    """Observer integrals and estimates (float64 arrays)."""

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
    return _rotor_wrench(np.ascontiguousarray(Lam_kf, dtype=float), np.asarray(w, dtype=float))


@njit
def _rotor_wrench(Lam_kf, w):
    out = np.zeros(6)
    for r in range(6):
        acc = 0.0
        for i in range(8):
            acc += Lam_kf[r, i] * (w[i] * w[i])
        out[r] = acc
    return out


@njit
def _known_terms(R, v_b, omega_b, wb, C):
    """Known terms of the momentum balance at one sample (module doc): the force
    ``m g z_n + R (f_b - C_t v_b)`` (F_n) and the moment ``m_b - C_r w - w x J w`` (F_b).
    ``C`` = [m, m g, C_t (3), J (3), C_r (3)]; R row-major 9-tuple; wb the rotor wrench (6)."""
    fd0, fd1, fd2 = wb[0] - C[2] * v_b[0], wb[1] - C[3] * v_b[1], wb[2] - C[4] * v_b[2]
    o0, o1, o2 = omega_b[0], omega_b[1], omega_b[2]
    Jw0, Jw1, Jw2 = C[5] * o0, C[6] * o1, C[7] * o2
    kf = (0.0 + R[0] * fd0 + R[1] * fd1 + R[2] * fd2,
          0.0 + R[3] * fd0 + R[4] * fd1 + R[5] * fd2,
          C[1] + R[6] * fd0 + R[7] * fd1 + R[8] * fd2)
    kt = (wb[3] - C[8] * o0 - (o1 * Jw2 - o2 * Jw1), wb[4] - C[9] * o1 - (o2 * Jw0 - o0 * Jw2),
          wb[5] - C[10] * o2 - (o0 * Jw1 - o1 * Jw0))
    return kf, kt


def _consts_vector(vehicle: VehicleParams) -> np.ndarray:
    return np.array([vehicle.mass, vehicle.mass * vehicle.g, *vehicle.C_t, *vehicle.J, *vehicle.C_r], float)


def _params_vector(p: ObserverParams) -> np.ndarray:
    return np.array([p.K_F, p.K_tau, p.bias_freeze_time, p.bias_tau], float)


def observer_init(params: ObserverParams, vehicle: VehicleParams, inputs: ObserverInputs, *,
                  Lam: np.ndarray) -> ObserverState:
    """Observer at rest on the first measurement: both estimates zero, momenta referenced to it.

    ``Lam`` (6, 8): the controllers' rotor model Lambda_c (``rotor_model.controller_lambda``).
    """
    check_finite("observer_init", v_b=inputs.v_b, omega_b=inputs.omega_b, q=inputs.q, w=inputs.w)
    c = _ObserverConsts(
        mass=vehicle.mass, mgz=np.array([0.0, 0.0, vehicle.mass * vehicle.g]),
        C_t=np.array(vehicle.C_t), J=np.array(vehicle.J), C_r=np.array(vehicle.C_r),
        Lam_kf=np.ascontiguousarray(np.asarray(Lam, float) * vehicle.k_f), C=_consts_vector(vehicle))
    q = np.asarray(inputs.q, float)
    R = R9_from_quat(q[0], q[1], q[2], q[3])
    v_b = np.asarray(inputs.v_b, float)
    om = np.asarray(inputs.omega_b, float)
    wb = _rotor_wrench(c.Lam_kf, np.asarray(inputs.w, float))
    kf, kt = _known_terms(R, v_b, om, wb, c.C)
    Rm = np.array(R).reshape(3, 3)
    z3 = np.zeros(3)
    return ObserverState(consts=c, h0=c.mass * (Rm @ v_b), L0=c.J * om, I_f=z3.copy(), I_t=z3.copy(),
                         f_hat=z3.copy(), tau_hat=z3.copy(), known_f=np.array(kf), known_t=np.array(kt),
                         bias=np.zeros(4))


@njit
def observer_kernel(C, Lam_kf, P, h0, L0, I_f, I_t, f_hat, tau_hat, known_f, known_t, bias,
                    t, v_b, omega_b, q, w, dt, out):
    """One observer sample over arrays (module doc equations), into ``out`` (39): new I_f, I_t,
    f_hat, tau_hat, known_f, known_t (3 each), bias (4), then w_hat (4), w_hat_raw (4), tau_hat (3),
    rotor wrench (6). ``C`` see :func:`_known_terms`; ``P`` = [K_F, K_tau, bias_freeze_time,
    bias_tau]. Returns False (``out`` untouched) when an input is not finite."""
    tot = t + q[0] + q[1] + q[2] + q[3]
    for i in range(3):
        tot += v_b[i] + omega_b[i]
    for i in range(8):
        tot += w[i]
    if not math.isfinite(tot):
        return False
    m = C[0]
    KF, Kt = P[0], P[1]
    R = R9_from_quat(q[0], q[1], q[2], q[3])
    wb = _rotor_wrench(Lam_kf, w)
    # integrals of the known terms of the previous sample plus the previous estimate
    for i in range(3):
        out[i] = I_f[i] + dt * (known_f[i] + f_hat[i])
        out[3 + i] = I_t[i] + dt * (known_t[i] + tau_hat[i])
    v_n = (R[0] * v_b[0] + R[1] * v_b[1] + R[2] * v_b[2], R[3] * v_b[0] + R[4] * v_b[1] + R[5] * v_b[2],
           R[6] * v_b[0] + R[7] * v_b[1] + R[8] * v_b[2])
    for i in range(3):
        out[6 + i] = KF * (m * v_n[i] - h0[i] - out[i])                       # f_hat = K_F (p - p_0 - I_f)
        out[9 + i] = Kt * (C[5 + i] * omega_b[i] - L0[i] - out[3 + i])        # tau_hat = K_tau (L - L_0 - I_t)
    kf, kt = _known_terms(R, v_b, omega_b, wb, C)
    for i in range(3):
        out[12 + i] = kf[i]
        out[15 + i] = kt[i]
    raw3 = R[6] * out[9] + R[7] * out[10] + R[8] * out[11]                    # m_psi = z_n^T R tau_hat
    raw = (out[6], out[7], out[8], raw3)
    a = dt / (P[3] + dt)
    track = t < P[2]
    for i in range(4):
        b = bias[i] + a * (raw[i] - bias[i]) if track else bias[i]
        out[18 + i] = b
        out[22 + i] = raw[i] - b
        out[26 + i] = raw[i]
    for i in range(3):
        out[30 + i] = out[9 + i]
    for i in range(6):
        out[33 + i] = wb[i]
    return True


def observer_step(state: ObserverState, inputs: ObserverInputs, params: ObserverParams, dt: float):
    """One observer sample (module doc equations). Returns (state, ObserverOutputs).

    Compiled (:func:`observer_kernel`); the outputs and the new state are views of one fresh
    array per step (never shared with another step).
    """
    c = state.consts
    s = state
    b = np.empty(39)
    if not observer_kernel(c.C, c.Lam_kf, cached_vector(params, _params_vector), s.h0, s.L0, s.I_f, s.I_t,
                           s.f_hat, s.tau_hat, s.known_f, s.known_t, s.bias, float(inputs.t), inputs.v_b,
                           inputs.omega_b, inputs.q, inputs.w, float(dt), b):
        check_finite("observer", t=inputs.t, v_b=inputs.v_b, omega_b=inputs.omega_b, q=inputs.q,
                     w=inputs.w)
    # positional construction, in field order
    new = ObserverState(c, s.h0, s.L0, b[0:3], b[3:6], b[6:9], b[9:12], b[12:15], b[15:18], b[18:22])
    return new, ObserverOutputs(b[22:26], b[26:30], b[30:33], b[33:39])
