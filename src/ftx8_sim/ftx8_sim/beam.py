"""Cantilever beam tip: decoupled mass-spring-damper on the three inertial axes (Section 4, Table 2).

    alpha M_B xi'' + alpha C_B xi' + alpha K_B xi = f_T,n,        p_T,n = p_T0,n + xi

with diagonal M_B, C_B, K_B (Table 2) and the robustness scale alpha of Section 4.1 (scaling leaves
the natural frequencies unchanged and divides the compliance by alpha). The axial mode
K_B,x = 2.6e6 N/m on 0.1 kg is 5099 rad/s (811 Hz): explicit schemes at 1 ms blow up on it
(docs/paper-notes.md, note 8), so each axis is advanced by its exact zero-order-hold discretisation (matrix
exponential of the 2x2 model with the force held over the step), which is exact at any step for a
piecewise-constant force. numpy/scipy only; no rclpy.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

from ftx8_interfaces_py.config import param

__all__ = ["BeamParams", "BeamZOH", "beam_zoh", "beam_step", "beam_natural"]


@dataclasses.dataclass(frozen=True)
class BeamParams:
    """Beam length and tip mass, damping and stiffness, unscaled (Table 2)."""

    L_B: float = param("m", "beam length L_B; base at p_T0 - L_B x_n (Table 2: 1)", gt=0.0)
    M_B: tuple[float, ...] = param("kg", "tip mass diag (Table 2: 0.10, 0.02, 0.02)", gt=0.0, length=3)
    C_B: tuple[float, ...] = param("N s/m", "tip damping diag (Table 2: 204.74, 0.25, 0.25)", ge=0.0,
                                   length=3)
    K_B: tuple[float, ...] = param("N/m", "tip stiffness diag (Table 2: 2.6e6, 10.78, 10.78)", ge=0.0,
                                   length=3)


@dataclasses.dataclass(frozen=True)
class BeamZOH:
    """Exact discretisation of the three beam axes for step h (floats, for the plant's hot path).

    For axis i with force f(t) = f0 + (f1 - f0) t / h over the step:
    ``[xi, xi'](t+h) = Phi_i [xi, xi'](t) + Gam_i f0 + Gam1_i (f1 - f0)`` (Gam1 = 0 weight for a
    held force). ``phi[i] = (p00, p01, p10, p11)``, ``gam[i]``, ``gam1[i] = (gx, gv)``.
    """

    h: float
    phi: tuple[tuple[float, float, float, float], ...]
    gam: tuple[tuple[float, float], ...]
    gam1: tuple[tuple[float, float], ...]


def beam_natural(beam: BeamParams, alpha: float = 1.0):
    """Per axis (omega_n in rad/s, zeta): omega_n = sqrt(K/M), zeta = C / (2 sqrt(K M)); alpha-free."""
    out = []
    for m, c, k in zip(beam.M_B, beam.C_B, beam.K_B):
        m, c, k = alpha * m, alpha * c, alpha * k
        wn = (k / m) ** 0.5
        out.append((wn, c / (2.0 * (k * m) ** 0.5) if k > 0 else float("inf")))
    return out


def beam_zoh(beam: BeamParams, alpha: float, h: float) -> BeamZOH:
    """Exact ZOH discretisation of the alpha-scaled beam-tip axes for step ``h`` (s).

    Uses the matrix exponential of the augmented system [[A h, B h, 0], [0, 0, 1], [0, 0, 0]],
    A = [[0, 1], [-k/m, -c/m]], B = [0, 1/m], which holds Phi, Gam (held force) and Gam1 (unit force
    ramp over the step); valid for K_B = 0 (free mass) too.
    """
    if not (h > 0.0 and np.isfinite(h)):
        raise ValueError(f"beam step h = {h!r}: must be a finite number > 0")
    if not (alpha > 0.0 and np.isfinite(alpha)):
        raise ValueError(f"beam scale alpha = {alpha!r}: must be a finite number > 0")
    phi, gam, gam1 = [], [], []
    for m, c, k in zip(beam.M_B, beam.C_B, beam.K_B):
        m, c, k = alpha * m, alpha * c, alpha * k
        aug = np.array([[0.0, h, 0.0, 0.0], [-k / m * h, -c / m * h, h / m, 0.0],
                        [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
        E = scipy.linalg.expm(aug)
        phi.append((float(E[0, 0]), float(E[0, 1]), float(E[1, 0]), float(E[1, 1])))
        gam.append((float(E[0, 2]), float(E[1, 2])))
        gam1.append((float(E[0, 3]), float(E[1, 3])))
    return BeamZOH(h=float(h), phi=tuple(phi), gam=tuple(gam), gam1=tuple(gam1))


def beam_step(xi, xi_dot, f_n, zoh: BeamZOH, f_end=None):
    """One exact step of the beam tip: returns (xi, xi_dot) as (3,) arrays after ``zoh.h``.

    ``f_n`` (N, (3,)) is the tip force in F_n at the start of the step; it is held over the step
    (ZOH), or ramps linearly to ``f_end`` (first-order hold) when that is given.
    """
    xi_new = np.empty(3)
    xd_new = np.empty(3)
    for i in range(3):
        p00, p01, p10, p11 = zoh.phi[i]
        gx, gv = zoh.gam[i]
        x, v, f = float(xi[i]), float(xi_dot[i]), float(f_n[i])
        xi_new[i] = p00 * x + p01 * v + gx * f
        xd_new[i] = p10 * x + p11 * v + gv * f
        if f_end is not None:
            hx, hv = zoh.gam1[i]
            df = float(f_end[i]) - f
            xi_new[i] += hx * df
            xd_new[i] += hv * df
    return xi_new, xd_new
