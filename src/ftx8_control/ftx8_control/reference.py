"""Reference trajectory r_q(t) = [r_x, r_y, r_z, r_psi] of Section 3 for the Section 4 task.

The paper says only that the vehicle "tracks the undeformed beam-tip reference p_T0 over T_arr = 10 s".
We use a quintic (minimum-jerk) blend from p_start to p_T0 over T_approach, then hold:

    tau = clip(t / T_approach, 0, 1),  sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,
    r(t) = p_start + (p_T0 - p_start) sigma,

which is C2 (r, r', r'' continuous, zero r', r'' at both ends), as the AA's nu_q needs r''
(paper-notes item 6). Yaw is held at psi0. Numpy only.
"""
from __future__ import annotations

import numpy as np

__all__ = ["reference_arrays", "reference"]


def reference_arrays(t: float, sc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, r_dot, r_ddot), each (4,) [x, y, z, psi] in F_n, for scenario ``sc`` at time ``t``."""
    T = sc.T_approach
    tau = min(max(t / T, 0.0), 1.0)
    if 0.0 < tau < 1.0:
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T * T)
    else:
        s, ds, dds = tau, 0.0, 0.0
    p0 = np.asarray(sc.p_start, dtype=float)
    d = np.asarray(sc.p_T0, dtype=float) - p0
    r = np.empty(4)
    r_dot = np.zeros(4)
    r_ddot = np.zeros(4)
    r[:3] = p0 + d * s
    r[3] = sc.psi0
    r_dot[:3] = d * ds
    r_ddot[:3] = d * dds
    return r, r_dot, r_ddot


def reference(t: float, sc):
    """The reference at ``t`` as a :class:`ftx8_control.chain.Reference`."""
    from .chain import Reference

    r, r_dot, r_ddot = reference_arrays(t, sc)
    return Reference(r=r, r_dot=r_dot, r_ddot=r_ddot)
