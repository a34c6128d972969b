"""Attitude helpers: ZYX Euler angles eta = (phi, theta, psi), R_nb (= R_b^n, body to NED), quaternions.

Conventions (paper Section 2): R_b^n maps F_b (FRD) vectors into F_n (NED); R_n^b = (R_b^n)^T.
Quaternions are (w, x, y, z), Hamilton, unit, and rotate body vectors into F_n. Numpy only.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import njit

__all__ = ["R_from_euler", "euler_from_R", "quat_from_R", "R9_from_quat", "R_from_quat", "quat_from_euler",
           "euler_from_quat", "quat_mul", "quat_integrate", "T_inv"]


def R_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_b^n = Rz(psi) Ry(theta) Rx(phi) for ZYX Euler angles."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ])


def euler_from_R(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (phi, theta, psi) of R_b^n; theta clipped to [-pi/2, pi/2]."""
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi = math.atan2(R[1, 0], R[0, 0])
    return np.array([phi, theta, psi])


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    ])


@njit
def R9_from_quat(qw: float, qx: float, qy: float, qz: float) -> tuple:
    """R_b^n of a unit quaternion (w, x, y, z) as 9 floats, row-major: the one quaternion-to-R
    formula of ftx8 (the plant's and the controllers' hot paths take it as floats)."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx_, wy_, wz_ = qw * qx, qw * qy, qw * qz
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz_), 2.0 * (xz + wy_),
            2.0 * (xy + wz_), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx_),
            2.0 * (xz - wy_), 2.0 * (yz + wx_), 1.0 - 2.0 * (xx + yy))


def R_from_quat(q) -> np.ndarray:
    """R_b^n (3, 3) of a unit quaternion (w, x, y, z): :func:`R9_from_quat` as a matrix."""
    return np.array(R9_from_quat(*(float(v) for v in q))).reshape(3, 3)


def quat_from_R(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def euler_from_quat(q) -> np.ndarray:
    return euler_from_R(R_from_quat(q))


def quat_mul(a, b) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_integrate(q, omega_b, dt: float) -> np.ndarray:
    """Exact update q <- q (x) exp(omega_b dt / 2) for constant body rate over dt; renormalised."""
    wx, wy, wz = omega_b
    n = math.sqrt(wx * wx + wy * wy + wz * wz)
    if n * dt < 1e-12:
        dq = np.array([1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt])
    else:
        h = 0.5 * n * dt
        s = math.sin(h) / n
        dq = np.array([math.cos(h), wx * s, wy * s, wz * s])
    out = quat_mul(q, dq)
    return out / np.linalg.norm(out)


def T_inv(phi: float, theta: float) -> np.ndarray:
    """eta_dot = T^{-1}(phi, theta) omega_b for ZYX Euler angles (singular at theta = +-pi/2)."""
    sf, cf = math.sin(phi), math.cos(phi)
    tt, ct = math.tan(theta), math.cos(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])
