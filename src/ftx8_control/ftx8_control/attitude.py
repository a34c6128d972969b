"""Inner flight controller (Section 3, Fig. 2, PX4-style cascade [15]): a_cmd, psi_sp to u_b,cmd.

The FT-X8 is fully actuated (Section 2), so roll and pitch are held level and the translational
command goes straight to the body force:

* body force      f_b,cmd = m R_z(psi)^T (a_cmd - g z_n)      (from eq. 2, drag neglected)
  computed for the level attitude at the current heading psi, not with the full R_n^b: the real
  rotors sit at -h_t / +h_b (eq. 4) while the allocator's Lambda puts them in the CoM plane, so a
  lateral body force makes an unmodelled moment (m_x = -0.037 f_y, m_y = -0.056 f_x N m/N for the
  FT-X8). Compensating gravity for the measured tilt would feed roll back into m_x with
  +h_b m g ~ 86 rad/s^2 per rad, faster than the 0.15 s motors can stabilise. With the level
  frame a tilt only tilts the thrust (the position loop absorbs it) and roll/pitch stay stable.
* attitude P      q_e = q^-1 (x) q_sp, q_sp = q(0, 0, psi_sp);  w_sp = 2 K_att sgn(q_e,w) vec(q_e)
* rate PID        m_b,cmd = J (K_p e_w + K_i int e_w - K_d w'_f) + w x J w,  e_w = w_sp - w,
                  derivative on the measurement through a first-order filter, integral clamped.

The stage then calls the allocator (:mod:`.allocation`) to get rotor thrusts and speed commands.
Compiled (:mod:`.jit`, one source: ``NUMBA_DISABLE_JIT=1`` runs it interpreted); no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import param
from ftx8_interfaces_py.quaternion import yaw_from_xyzw
from .flat import flat_fields, pack
from .jit import cached_vector, njit
from .vehicle import VehicleParams

from .allocation import (ALLOCATION_NOUT, AllocationOutputs, AllocationParams, AllocationState, allocation_init,
                         allocation_kernel)
from .checks import check_finite

__all__ = ["AttitudeParams", "AttitudeInputs", "AttitudeState", "AttitudeOutputs", "attitude_init",
           "attitude_step", "ATTITUDE_NS", "ATTITUDE_NOUT", "ATTITUDE_NB"]


@dataclasses.dataclass(frozen=True)
class AttitudeParams:
    """Attitude P and rate PID gains (not in the paper) and the allocator's settings."""

    att_P: tuple[float, ...] = param("1/s", "attitude P gain (roll, pitch, yaw)", gt=0.0, length=3)
    rate_P: tuple[float, ...] = param("1/s", "rate P gain (times J)", ge=0.0, length=3)
    rate_I: tuple[float, ...] = param("1/s^2", "rate I gain (times J)", ge=0.0, length=3)
    rate_D: tuple[float, ...] = param("-", "rate D gain (times J) on the measured rate", ge=0.0, length=3)
    rate_int_limit: tuple[float, ...] = param("rad/s^2", "clamp of the I term", ge=0.0, length=3)
    rate_max: tuple[float, ...] = param("rad/s", "clamp of the rate setpoint", gt=0.0, length=3)
    d_filter_tau: float = param("s", "time constant of the D-term low-pass", gt=0.0)
    allocation: AllocationParams = param("-", "allocator settings")


@dataclasses.dataclass(slots=True)
class AttitudeInputs:
    """a_cmd (3, m/s^2, F_n), psi_sp (rad), q (4, wxyz body->NED), omega_b (3, rad/s)."""

    a_cmd: np.ndarray
    psi_sp: float
    q: np.ndarray
    omega_b: np.ndarray


@dataclasses.dataclass(frozen=True)
class _AttConsts:
    mass: float
    g: float
    J: np.ndarray
    Jl: tuple
    gains: np.ndarray   # (3, 6) per axis: att_P, rate_P, rate_I, rate_D, rate_int_limit, rate_max
    C: np.ndarray       # [m, g, J (3)]: what the kernel takes


@flat_fields([("integ", (3,)), ("omega_prev", (3,)), ("omega_dot_f", (3,))])
@dataclasses.dataclass(slots=True)
class AttitudeState:
    """``S`` (9) viewed as integ (the rate integral term, 3, rad/s^2), omega_prev (the previous
    measured rate, 3) and omega_dot_f (its filtered derivative, 3); ``alloc`` the allocator."""

    consts: _AttConsts
    alloc: AllocationState
    S: np.ndarray


@flat_fields([("u_b_cmd", (6,)), ("omega_sp", (3,))])
@dataclasses.dataclass(slots=True)
class AttitudeOutputs:
    """Views of ``S`` (32): u_b_cmd (6, the requested wrench), omega_sp (3), then the allocation's
    outputs (``alloc``: :class:`.allocation.AllocationOutputs` over S[9:32])."""

    S: np.ndarray

    alloc = property(lambda s: AllocationOutputs(s.S[AttitudeOutputs.SIZE:]))


#: attitude_kernel's buffer: the new state (AttitudeState.S, ATTITUDE_NS values), then the outputs
#: (ATTITUDE_NOUT: AttitudeOutputs.S, then the allocation's AllocationOutputs.S): ATTITUDE_NB in all
ATTITUDE_NS = AttitudeState.SIZE
ATTITUDE_NOUT = AttitudeOutputs.SIZE + ALLOCATION_NOUT
ATTITUDE_NB = ATTITUDE_NS + ATTITUDE_NOUT


def attitude_init(params: AttitudeParams, vehicle: VehicleParams, omega_b0, *, Lam: np.ndarray) -> AttitudeState:
    """Cascade at rest; ``Lam`` = Lambda_c (6, 8), the controllers' rotor model for the allocation."""
    check_finite("attitude_init", omega_b0=omega_b0)
    c = _AttConsts(mass=vehicle.mass, g=vehicle.g, J=np.array(vehicle.J), Jl=tuple(vehicle.J),
                   gains=np.array([params.att_P, params.rate_P, params.rate_I, params.rate_D,
                                   params.rate_int_limit, params.rate_max], float).T.copy(),
                   C=np.array([vehicle.mass, vehicle.g, *vehicle.J], float))
    return AttitudeState(c, allocation_init(params.allocation, vehicle, Lam=Lam),
                         pack(AttitudeState, integ=np.zeros(3), omega_prev=omega_b0, omega_dot_f=np.zeros(3)))


_yaw_from_xyzw = njit(yaw_from_xyzw)


def _params_vector(p: AttitudeParams) -> np.ndarray:
    return np.array([p.d_filter_tau, p.allocation.tol], float)


@njit
def attitude_kernel(C, P, gains, Lam, Lam_pinv, WLam, W, AL, S, a_cmd, psi_sp, q, omega_b, dt, out):
    """Body wrench from (a_cmd, psi_sp) (module doc), then its allocation, into ``out`` (41): the
    new state (the 9 values of ``AttitudeState.S``: integ, omega_prev, omega_dot_f), then the
    outputs (``AttitudeOutputs.S``): u_b_cmd (6), omega_sp (3), and the allocation's 23
    (:func:`.allocation.allocation_kernel`: f_r_cmd, w_cmd, u_b_alloc, saturated). ``C`` = [m, g,
    J (3)]; ``P`` = [d_filter_tau, allocation tol]; ``gains`` (3, 6) per axis: att_P, rate_P,
    rate_I, rate_D, rate_int_limit, rate_max; the allocator's Lam, Lam_pinv, WLam, W and ``AL`` =
    [f_min, f_max, k_f]; ``S`` the state. Returns False (``out`` untouched) when an input is not
    finite."""
    tot = psi_sp + q[0] + q[1] + q[2] + q[3]
    for i in range(3):
        tot += omega_b[i] + a_cmd[i]
    if not math.isfinite(tot):
        return False
    m, g, d_tau = C[0], C[1], P[0]
    J = C[2:5]
    integ, omega_prev, omega_dot_f = S[0:3], S[3:6], S[6:9]
    w, x, y, z = q[0], q[1], q[2], q[3]
    # level frame with the current heading: R_level = Rz(psi), psi the ZYX yaw of q (the one
    # yaw-from-quaternion, ftx8_interfaces_py.quaternion, compiled in)
    psi = _yaw_from_xyzw(x, y, z, w)
    cp, sp = math.cos(psi), math.sin(psi)
    ax, ay, az = a_cmd[0], a_cmd[1], a_cmd[2] - g
    # q_e = conj(q) (x) q_sp with q_sp = (cos(psi_sp/2), 0, 0, sin(psi_sp/2))
    ch, sh = math.cos(0.5 * psi_sp), math.sin(0.5 * psi_sp)
    ew = w * ch + z * sh
    sgn = 2.0 if ew >= 0.0 else -2.0
    ev = (-x * ch - y * sh, x * sh - y * ch, w * sh - z * ch)
    kf = dt / (d_tau + dt)
    # body force f_b,cmd = m R_z(psi)^T (a_cmd - g z_n)
    out[9] = m * (cp * ax + sp * ay)
    out[10] = m * (-sp * ax + cp * ay)
    out[11] = m * az
    om = omega_b
    Jw = (J[0] * om[0], J[1] * om[1], J[2] * om[2])
    wxJw = (om[1] * Jw[2] - om[2] * Jw[1], om[2] * Jw[0] - om[0] * Jw[2], om[0] * Jw[1] - om[1] * Jw[0])
    for i in range(3):
        kp_att, kp, ki, kd, lim, rmax = gains[i, 0], gains[i, 1], gains[i, 2], gains[i, 3], gains[i, 4], gains[i, 5]
        # attitude P: w_sp = 2 K_att sgn(q_e,w) vec(q_e), clamped
        wsp = sgn * kp_att * ev[i]
        wsp = -rmax if wsp < -rmax else (rmax if wsp > rmax else wsp)
        out[15 + i] = wsp
        # rate PID: m_b = J (K_p e + K_i int e - K_d w'_f) + w x J w
        e = wsp - om[i]
        v = integ[i] + dt * ki * e
        I = -lim if v < -lim else (lim if v > lim else v)
        wdf = omega_dot_f[i] + kf * ((om[i] - omega_prev[i]) / dt - omega_dot_f[i])
        out[i] = I
        out[3 + i] = om[i]
        out[6 + i] = wdf
        out[12 + i] = J[i] * (kp * e + I - kd * wdf) + wxJw[i]
    return allocation_kernel(Lam, Lam_pinv, WLam, W, AL[0], AL[1], AL[2], P[1], out[9:15], out[18:41])


def attitude_step(state: AttitudeState, inputs: AttitudeInputs, params: AttitudeParams, dt: float):
    """Body wrench from (a_cmd, psi_sp), then allocation (module doc). Returns (state, outputs).

    Compiled (:func:`attitude_kernel`, which calls :func:`.allocation.allocation_kernel`); the
    outputs and the new state are views of one fresh array per step. The allocator is static
    (its state is carried over unchanged).
    """
    c, al = state.consts, state.alloc
    buf = np.empty(ATTITUDE_NB)
    if not attitude_kernel(c.C, cached_vector(params, _params_vector), c.gains, al.Lam, al.Lam_pinv, al.WLam,
                           al.W, al.AL, state.S, inputs.a_cmd, float(inputs.psi_sp), inputs.q, inputs.omega_b,
                           float(dt), buf):
        check_finite("attitude", a_cmd=inputs.a_cmd, psi_sp=inputs.psi_sp, q=inputs.q,
                     omega_b=inputs.omega_b)
        check_finite("allocation", u_b_cmd=buf[9:15])     # the inputs were finite: u overflowed
    return AttitudeState(c, al, buf[:ATTITUDE_NS]), AttitudeOutputs(buf[ATTITUDE_NS:])
