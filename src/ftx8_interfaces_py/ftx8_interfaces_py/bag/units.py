"""Quantity and unit of a plotted column: a leaf of a standard message, or a named element of the
ftx8 internal states (``docs/topics.md``), for axis labels (``scripts/plot.py``).

:func:`quantity_unit` takes the message type and the column's field path (``pose.pose.position.z``,
``velocity[3]``, ``K_q1[0]``) and returns ``(quantity, unit)``; unit ``"-"`` for dimensionless or
mixed-unit values (adapted parameters: their unit differs per channel), ``"?"`` when unknown.
"""
from __future__ import annotations

import re

__all__ = ["quantity_unit"]

# (regex on the field path of a standard message, quantity, unit), first match wins
_MSG = [
    (r"(^|\.)header\.stamp\.sec$", "stamp", "s"),
    (r"(^|\.)header\.stamp\.nanosec$", "stamp", "ns"),
    (r"^clock\.sec$", "clock", "s"),
    (r"^clock\.nanosec$", "clock", "ns"),
    (r"(^|\.)pose(\.pose)?\.position(\.[xyz])?$", "position", "m"),
    (r"(^|\.)pose(\.pose)?\.orientation(\.[xyzw])?$", "orientation (quaternion)", "-"),
    (r"(^|\.)twist(\.twist)?\.linear(\.[xyz])?$", "velocity", "m/s"),
    (r"(^|\.)twist(\.twist)?\.angular(\.[xyz])?$", "angular rate", "rad/s"),
    (r"(^|\.)accel(\.accel)?\.linear(\.[xyz])?$", "acceleration", "m/s^2"),
    (r"(^|\.)accel(\.accel)?\.angular(\.[xyz])?$", "angular acceleration", "rad/s^2"),
    (r"(^|\.)wrench\.force(\.[xyz])?$", "force", "N"),
    (r"(^|\.)wrench\.torque(\.[xyz])?$", "torque", "N m"),
    (r"(^|\.)covariance(\[\d+\])?$", "covariance", "-"),
]
_JOINT = {"position": ("joint position", "rad"), "velocity": ("rotor speed", "rad/s"),
          "effort": ("effort", "N m")}

# named elements of the internal states: name -> (quantity, unit of x/y/z channels, unit of psi)
_Q4 = {  # 4-channel admittance quantities (x, y, z, psi)
    "q_sp": ("setpoint", "m", "rad"), "q_sp_dot": ("setpoint rate", "m/s", "rad/s"),
    "q_sp_ddot": ("setpoint acceleration", "m/s^2", "rad/s^2"),
    "w_hat": ("wrench estimate", "N", "N m"), "w_hat_raw": ("raw wrench estimate", "N", "N m"),
}
_WRENCH6 = {"wrench_b": "body wrench", "u_b_cmd": "body wrench command", "alloc.u_b_alloc": "allocated wrench"}
_ELEM = {
    "t": ("time", "s"), "failsafe": ("failsafe steps", "steps"), "k": ("step", "steps"),
    "rtf": ("real-time factor", "-"), "done": ("done", "-"),
    "s": ("arm offset", "m"), "s_dot": ("arm offset rate", "m/s"), "delta": ("penetration", "m"),
    "delta_dot": ("penetration rate", "m/s"), "a_n": ("arm axis", "-"),
    "tau_hat_b": ("torque estimate", "N m"), "a_cmd": ("acceleration command", "m/s^2"),
    "omega_sp": ("body-rate setpoint", "rad/s"), "alloc.f_r_cmd": ("rotor thrust command", "N"),
    "alloc.w_cmd": ("rotor speed command", "rad/s"), "alloc.saturated": ("saturated", "-"),
    "V_m": ("Lyapunov value", "-"), "V_c": ("Lyapunov value", "-"), "V_p": ("Lyapunov value", "-"),
}
_ADAPTED = ("K_q1", "K_q2", "K_qr", "K_qd", "a1", "a0", "b", "M_hat", "C_hat", "K_hat",
            "K_x", "K_r", "Theta", "K_d", "Phi")


def _index(path: str) -> tuple[str, list[int]]:
    m = re.match(r"^(.*?)((?:\[\d+\])*)$", path)
    return m.group(1), [int(i) for i in re.findall(r"\d+", m.group(2))]


def quantity_unit(msg_type: str, path: str) -> tuple[str, str]:
    """``(quantity, unit)`` of the column ``path`` of a message of type ``msg_type``."""
    base, idx = _index(path)
    if msg_type.endswith("Float64MultiArray") and not base.startswith(("data", "layout")):
        if base in _Q4:
            q, u, u_psi = _Q4[base]
            return q, (u_psi if idx and idx[0] == 3 else u)
        if base in _WRENCH6:
            return _WRENCH6[base], ("N m" if idx and idx[0] >= 3 else "N")
        if base in ("e_m", "x_ref", "e_p"):
            q = {"e_m": "admittance tracking error", "x_ref": "reference-model state",
                 "e_p": "position tracking error"}[base]
            rate = len(idx) > 1 and idx[1] == 1
            yaw = base == "e_m" and idx and idx[0] == 3
            return q, ("rad" if yaw else "m") + ("/s" if rate else "")
        if base in _ELEM:
            return _ELEM[base]
        if base in _ADAPTED:
            return f"adapted parameter {base}", "-"
        return base, "?"
    if msg_type.endswith("JointState") and base in _JOINT:
        return _JOINT[base]
    for rx, q, u in _MSG:
        if re.search(rx, base):
            return q, u
    return base, "?"
