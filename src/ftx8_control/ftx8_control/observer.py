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
from .flat import flat_fields, pack
from .jit import cached_vector, njit
from .rotation import R9_from_quat
from .rotor_model import lambda_w2
from .vehicle import VehicleParams

from .checks import check_finite

__all__ = ["ObserverParams", "ObserverInputs", "ObserverState", "ObserverOutputs",
           "observer_init", "observer_step", "rotor_wrench", "OBSERVER_NS", "OBSERVER_NB"]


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


@flat_fields([("h0", (3,)), ("L0", (3,)), ("I_f", (3,)), ("I_t", (3,)), ("f_hat", (3,)), ("tau_hat", (3,)),
              ("known_f", (3,)), ("known_t", (3,)), ("bias", (4,))])
@dataclasses.dataclass(slots=True)
class ObserverState:
    """Observer integrals and estimates: one flat vector ``S`` (:mod:`.flat`) viewed as h0 = m R_0
    v_b,0 (3), L0 = J omega_0 (3), I_f, I_t (3 each), f_hat (raw force estimate, F_n, 3), tau_hat
    (raw moment estimate, F_b, 3), known_f (F_n), known_t (F_b): the known terms of the previous
    sample (3 each), bias: the tare bias of [f_n, m_psi] (4)."""

    consts: _ObserverConsts
    S: np.ndarray


@flat_fields([("w_hat", (4,)), ("w_hat_raw", (4,)), ("tau_hat_b", (3,)), ("wrench_b", (6,))])
@dataclasses.dataclass(slots=True)
class ObserverOutputs:
    """w_hat (4): [f_x,n f_y,n f_z,n m_psi] after the tare; w_hat_raw (4) before it; tau_hat_b (3);
    wrench_b (6): f_b, m_b of the rotors. Views of ``S``."""

    S: np.ndarray


def rotor_wrench(Lam_kf: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Body wrench [f_b; m_b] (6) of rotor speeds w (8): Lam_kf = Lambda_c k_f (Section 2)."""
    return lambda_w2(np.ascontiguousarray(Lam_kf, dtype=float), np.asarray(w, dtype=float))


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
    wb = lambda_w2(c.Lam_kf, np.asarray(inputs.w, float))
    kf, kt = _known_terms(R, v_b, om, wb, c.C)
    Rm = np.array(R).reshape(3, 3)
    z3 = np.zeros(3)
    return ObserverState(c, pack(ObserverState, h0=c.mass * (Rm @ v_b), L0=c.J * om, I_f=z3, I_t=z3, f_hat=z3,
                                 tau_hat=z3, known_f=kf, known_t=kt, bias=np.zeros(4)))


#: the kernel's buffer: the new state (ObserverState.S, OBSERVER_NS values), then the outputs
#: (ObserverOutputs.S): OBSERVER_NB values in all
OBSERVER_NS = ObserverState.SIZE
OBSERVER_NB = OBSERVER_NS + ObserverOutputs.SIZE


@njit
def observer_kernel(C, Lam_kf, P, S, t, v_b, omega_b, q, w, dt, out):
    """One observer sample over arrays (module doc equations), into ``out`` (45): the new state
    (the 28 values of ``ObserverState.S``: h0, L0, I_f, I_t, f_hat, tau_hat, known_f, known_t,
    bias), then w_hat (4), w_hat_raw (4), tau_hat (3), rotor wrench (6). ``S`` the state, ``C``
    see :func:`_known_terms`; ``P`` = [K_F, K_tau, bias_freeze_time, bias_tau]. Returns False
    (``out`` untouched) when an input is not finite."""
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
    wb = lambda_w2(Lam_kf, w)
    for i in range(6):
        out[i] = S[i]                                                         # h0, L0
    # integrals of the known terms of the previous sample plus the previous estimate
    for i in range(3):
        out[6 + i] = S[6 + i] + dt * (S[18 + i] + S[12 + i])                  # I_f
        out[9 + i] = S[9 + i] + dt * (S[21 + i] + S[15 + i])                  # I_t
    v_n = (R[0] * v_b[0] + R[1] * v_b[1] + R[2] * v_b[2], R[3] * v_b[0] + R[4] * v_b[1] + R[5] * v_b[2],
           R[6] * v_b[0] + R[7] * v_b[1] + R[8] * v_b[2])
    for i in range(3):
        out[12 + i] = KF * (m * v_n[i] - S[i] - out[6 + i])                  # f_hat = K_F (p - p_0 - I_f)
        out[15 + i] = Kt * (C[5 + i] * omega_b[i] - S[3 + i] - out[9 + i])   # tau_hat = K_tau (L - L_0 - I_t)
    kf, kt = _known_terms(R, v_b, omega_b, wb, C)
    for i in range(3):
        out[18 + i] = kf[i]
        out[21 + i] = kt[i]
    raw3 = R[6] * out[15] + R[7] * out[16] + R[8] * out[17]                  # m_psi = z_n^T R tau_hat
    raw = (out[12], out[13], out[14], raw3)
    a = dt / (P[3] + dt)
    track = t < P[2]
    for i in range(4):
        bias = S[24 + i]
        b = bias + a * (raw[i] - bias) if track else bias
        out[24 + i] = b
        out[28 + i] = raw[i] - b
        out[32 + i] = raw[i]
    for i in range(3):
        out[36 + i] = out[15 + i]
    for i in range(6):
        out[39 + i] = wb[i]
    return True


def observer_step(state: ObserverState, inputs: ObserverInputs, params: ObserverParams, dt: float):
    """One observer sample (module doc equations). Returns (state, ObserverOutputs).

    Compiled (:func:`observer_kernel`); the outputs and the new state are views of one fresh
    array per step (never shared with another step).
    """
    c = state.consts
    b = np.empty(OBSERVER_NB)
    if not observer_kernel(c.C, c.Lam_kf, cached_vector(params, _params_vector), state.S, float(inputs.t),
                           inputs.v_b, inputs.omega_b, inputs.q, inputs.w, float(dt), b):
        check_finite("observer", t=inputs.t, v_b=inputs.v_b, omega_b=inputs.omega_b, q=inputs.q,
                     w=inputs.w)
    return ObserverState(c, b[:OBSERVER_NS]), ObserverOutputs(b[OBSERVER_NS:])
