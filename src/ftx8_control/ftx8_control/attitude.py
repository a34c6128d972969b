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
Numpy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
from math import cos as _cos, isfinite as _isfinite, sin as _sin

import numpy as np

from ftx8_interfaces_py.config import param
from ftx8_interfaces_py.quaternion import yaw_from_xyzw
from .vehicle import VehicleParams

from .allocation import AllocationOutputs, AllocationParams, AllocationState, allocation_init, allocation_step
from .checks import check_finite

__all__ = ["AttitudeParams", "AttitudeInputs", "AttitudeState", "AttitudeOutputs", "attitude_init",
           "attitude_step"]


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
    gains: tuple     # per axis (att_P, rate_P, rate_I, rate_D, rate_int_limit, rate_max)


@dataclasses.dataclass(slots=True)
class AttitudeState:
    consts: _AttConsts
    alloc: AllocationState
    integ: np.ndarray       # integral term (3), rad/s^2
    omega_prev: np.ndarray
    omega_dot_f: np.ndarray


@dataclasses.dataclass(slots=True)
class AttitudeOutputs:
    u_b_cmd: np.ndarray     # (6,) requested wrench
    omega_sp: np.ndarray    # (3,)
    alloc: AllocationOutputs


def attitude_init(params: AttitudeParams, vehicle: VehicleParams, omega_b0, *, Lam: np.ndarray) -> AttitudeState:
    """Cascade at rest; ``Lam`` = Lambda_c (6, 8), the controllers' rotor model for the allocation."""
    check_finite("attitude_init", omega_b0=omega_b0)
    c = _AttConsts(mass=vehicle.mass, g=vehicle.g, J=np.array(vehicle.J), Jl=tuple(vehicle.J),
                   gains=tuple(zip(params.att_P, params.rate_P, params.rate_I, params.rate_D,
                                   params.rate_int_limit, params.rate_max)))
    return AttitudeState(consts=c, alloc=allocation_init(params.allocation, vehicle, Lam=Lam),
                         integ=np.zeros(3), omega_prev=np.array(omega_b0, float),
                         omega_dot_f=np.zeros(3))


def attitude_step(state: AttitudeState, inputs: AttitudeInputs, params: AttitudeParams, dt: float):
    """Body wrench from (a_cmd, psi_sp), then allocation (module doc). Returns (state, outputs).

    Plain floats; the entry check is one ``math.isfinite`` over the sum of every input.
    """
    q_l = inputs.q.tolist()
    om = inputs.omega_b.tolist()
    a_l = inputs.a_cmd.tolist()
    psi_sp = inputs.psi_sp
    if not _isfinite(psi_sp + sum(q_l) + sum(om) + sum(a_l)):
        check_finite("attitude", a_cmd=inputs.a_cmd, psi_sp=psi_sp, q=inputs.q,
                     omega_b=inputs.omega_b)
    c, s = state.consts, state
    w, x, y, z = q_l
    ax, ay, az = a_l
    # level frame with the current heading: R_level = Rz(psi), psi the ZYX yaw of q
    psi = yaw_from_xyzw(x, y, z, w)
    cp, sp = _cos(psi), _sin(psi)
    m = c.mass
    az = az - c.g
    # q_e = conj(q) (x) q_sp with q_sp = (cos(psi_sp/2), 0, 0, sin(psi_sp/2))
    ch, sh = _cos(0.5 * psi_sp), _sin(0.5 * psi_sp)
    ew = w * ch + z * sh
    sgn = 2.0 if ew >= 0.0 else -2.0
    ev = (-x * ch - y * sh, x * sh - y * ch, w * sh - z * ch)
    g = c.gains
    integ = s.integ.tolist()
    om_prev = s.omega_prev.tolist()
    wdf = s.omega_dot_f.tolist()
    kf = dt / (params.d_filter_tau + dt)
    J = c.Jl
    omega_sp = [0.0] * 3
    m_b = [0.0] * 3
    for i in range(3):
        kp_att, kp, ki, kd, lim, rmax = g[i]
        wsp = sgn * kp_att * ev[i]
        wsp = -rmax if wsp < -rmax else (rmax if wsp > rmax else wsp)
        omega_sp[i] = wsp
        e = wsp - om[i]
        v = integ[i] + dt * ki * e
        integ[i] = -lim if v < -lim else (lim if v > lim else v)
        wdf[i] += kf * ((om[i] - om_prev[i]) / dt - wdf[i])
        m_b[i] = J[i] * (kp * e + integ[i] - kd * wdf[i])
    Jw = (J[0] * om[0], J[1] * om[1], J[2] * om[2])
    m_b[0] += om[1] * Jw[2] - om[2] * Jw[1]
    m_b[1] += om[2] * Jw[0] - om[0] * Jw[2]
    m_b[2] += om[0] * Jw[1] - om[1] * Jw[0]
    # one fresh array per step: u_b_cmd (6), omega_sp, integ, omega_prev, omega_dot_f (3 each)
    buf = np.array([m * (cp * ax + sp * ay), m * (-sp * ax + cp * ay), m * az, m_b[0], m_b[1], m_b[2],
                    *omega_sp, *integ, *om, *wdf], float)
    u = buf[0:6]
    alloc_state, aout = allocation_step(s.alloc, u, params.allocation, dt)
    # positional construction in field order (half the cost of keywords):
    # AttitudeState(consts, alloc, integ, omega_prev, omega_dot_f), AttitudeOutputs(u_b_cmd, omega_sp, alloc)
    new = AttitudeState(c, alloc_state, buf[9:12], buf[12:15], buf[15:18])
    return new, AttitudeOutputs(u, buf[6:9], aout)
