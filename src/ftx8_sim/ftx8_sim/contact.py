"""Arm-tip / beam-tip contact law, eq. (9), with the penetration and force limits of Section 4.

With d_p = p_c,n - p_T,n and d_v = v_c,n - v_T,n (Section 4)::

    delta   = max(0, a_n . d_p)                     (penetration, m)
    delta'  = I{delta > 0} a_n . d_v                (penetration rate, m/s)
    F       = clamp(k_c min(delta, delta_max) + b_c delta', 0, F_max,c)      eq. (9) + limits
    f_T,n   = F a_n                                 (force on the beam tip, N)

The paper enforces F_max,c "by saturating the penetration at delta_max"; that alone does not bound
the damping term b_c delta' (docs/paper-notes.md, note 12), so the total is clamped to [0, F_max,c] too.
The law is passive: with F >= 0 and the potential of the saturated spring, the power dissipated,
(F - k_c min(delta, delta_max)) delta', is never negative (see test_plant_contact.py).
Compiled with numba (:mod:`ftx8_control.jit`); no rclpy.
"""
from __future__ import annotations

import dataclasses

from ftx8_control.jit import njit
from ftx8_interfaces_py.config import param

__all__ = ["ContactParams", "contact_magnitude", "contact_law"]


@dataclasses.dataclass(frozen=True)
class ContactParams:
    """Contact stiffness, damping and limits (Table 2)."""

    k_c: float = param("N/m", "contact stiffness k_c (Table 2: 600)", gt=0.0)
    b_c: float = param("N s/m", "contact damping b_c (Table 2: 2.41)", ge=0.0)
    delta_max: float = param("m", "penetration limit delta_max (Table 2: 0.02)", gt=0.0)
    F_max_c: float = param("N", "contact force limit F_max,c (Table 2: 12)", gt=0.0)


def contact_magnitude(pen: float, pen_rate: float, cp: ContactParams) -> float:
    """Contact force magnitude F (N) of eq. (9) from the raw projections along a_n.

    ``pen`` = a_n . d_p (m, negative when separated), ``pen_rate`` = a_n . d_v (m/s). Returns 0 when
    separated, otherwise ``clamp(k_c min(pen, delta_max) + b_c pen_rate, 0, F_max_c)``. Inputs must be
    finite (the plant checks its state and inputs on entry). (:func:`contact_law` with the fields of
    ``cp``: the compiled plant calls that.)
    """
    return contact_law(float(pen), float(pen_rate), cp.k_c, cp.b_c, cp.delta_max, cp.F_max_c)


@njit
def contact_law(pen: float, pen_rate: float, k_c: float, b_c: float, delta_max: float,
                F_max_c: float) -> float:
    """Eq. (9) with its limits over plain floats (compiled; see :func:`contact_magnitude`)."""
    if pen <= 0.0:
        return 0.0
    f = k_c * (pen if pen < delta_max else delta_max) + b_c * pen_rate
    if f <= 0.0:
        return 0.0
    return f if f < F_max_c else F_max_c
