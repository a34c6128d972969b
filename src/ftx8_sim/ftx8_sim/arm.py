"""Body-mounted rigid contact arm and its prescribed tip offset s(t) (paper Section 4).

The arm axis a_b is fixed in F_b, its base is r_a,b and the tip sits at
``r_c,b(t) = r_a,b + s(t) a_b`` with ``r_c,b' = s'(t) a_b`` (Section 4). ``s(t)`` is zero before T1,
rises along the paper's cosine ramp ``s = s*/2 (1 - cos(pi (t - T1)/T_ramp))`` for T_ramp, holds s*
for T_hold and returns along the mirror-image ramp. Compiled with numba (:mod:`ftx8_control.jit`); no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

from ftx8_control.jit import njit
from ftx8_interfaces_py.config import param

__all__ = ["ArmParams", "arm_offset", "arm_profile"]


@dataclasses.dataclass(frozen=True)
class ArmParams:
    """Contact arm geometry and the prescribed tip-offset profile (Section 4)."""

    r_a_b: tuple[float, ...] = param("m", "arm base r_a,b in F_b (docs/paper-notes.md, note 9: 0 = at the CoM)",
                                     length=3)
    s_star: float = param("m", "hold value s* of the tip offset (Section 4: 0.02)", ge=0.0)
    T1: float = param("s", "start of the arm motion and of the contact wrench (Section 4: 10)", ge=0.0)
    T_ramp: float = param("s", "duration of each cosine ramp (Section 4: 3)", gt=0.0)
    T_hold: float = param("s", "hold time at s* between the ramps (Section 4: 20)", ge=0.0)

    @property
    def t_end(self) -> float:
        """Time at which s(t) is back to zero: T1 + 2 T_ramp + T_hold."""
        return self.T1 + 2.0 * self.T_ramp + self.T_hold


def arm_offset(t: float, arm: ArmParams) -> tuple[float, float]:
    """Prescribed tip offset ``(s(t), s'(t))`` in (m, m/s): cosine ramp up, hold, symmetric ramp down.

    The profile is C1 (velocity continuous), so the arm-tip velocity entering delta' in eq. (9) has no
    jumps. (:func:`arm_profile` with the fields of ``arm``: the compiled plant calls that.)
    """
    return arm_profile(float(t), arm.T1, arm.T_ramp, arm.T_hold, arm.s_star)


@njit
def arm_profile(t: float, T1: float, T_ramp: float, T_hold: float, s_star: float) -> tuple[float, float]:
    """:func:`arm_offset` over plain floats (compiled; module doc for the profile)."""
    tau = t - T1
    if tau <= 0.0:
        return 0.0, 0.0
    Tr = T_ramp
    half = 0.5 * s_star
    w = math.pi / Tr
    if tau < Tr:
        return half * (1.0 - math.cos(w * tau)), half * w * math.sin(w * tau)
    tau -= Tr + T_hold
    if tau <= 0.0:
        return s_star, 0.0
    if tau < Tr:
        return half * (1.0 + math.cos(w * tau)), -half * w * math.sin(w * tau)
    return 0.0, 0.0
