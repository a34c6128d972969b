"""Yaw and pure-yaw quaternions, in one place for every layer (standard library only).

Quaternions in ROS messages are (x, y, z, w); ``yaw_from_xyzw`` is the ZYX yaw psi the admittance
setpoint (paper Sec. 3, q_sp = [x, y, z, psi]) and the attitude stage (heading of the level frame)
read, and ``yaw_quat_xyzw`` its exact inverse for pure yaw. The conversions of rclpy messages
(``conversions``), the CDR codecs (``cdr``) and ``ftx8_control.attitude`` all call these.
"""
from __future__ import annotations

import math

__all__ = ["yaw_quat_xyzw", "yaw_from_xyzw"]


def yaw_quat_xyzw(psi: float):
    """Quaternion (x, y, z, w) of a pure yaw rotation psi about z_n, chosen so that
    :func:`yaw_from_xyzw` returns psi bit for bit.

    (0, 0, sin(psi/2), cos(psi/2)), with z moved by a few ulps if needed: the lock-step graph must
    hand the yaw setpoint to the attitude stage exactly as the batch runner does (a 1e-17 change
    of psi_sp is enough to shift the contact interval by a sample). The quaternion stays unit to
    1e-15.
    """
    psi = float(psi)
    h = 0.5 * psi
    z, w = math.sin(h), math.cos(h)
    if 2.0 * math.atan2(z, w) != psi:
        for direction in (math.inf, -math.inf):
            zz = z
            for _ in range(16):
                zz = math.nextafter(zz, direction)
                if 2.0 * math.atan2(zz, w) == psi:
                    return 0.0, 0.0, zz, w
    return 0.0, 0.0, z, w


def yaw_from_xyzw(x: float, y: float, z: float, w: float) -> float:
    """ZYX yaw of a quaternion (x, y, z, w): 2 atan2(z, w) for a pure yaw (x = y = 0), else
    atan2(2(wz + xy), 1 - 2(y^2 + z^2))."""
    if x == 0.0 and y == 0.0:
        return 2.0 * math.atan2(z, w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
