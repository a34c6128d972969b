"""Reference trajectory r_q(t) = [r_x, r_y, r_z, r_psi] of Section 3 for the Section 4 task.

The paper says only that the vehicle "tracks the undeformed beam-tip reference p_T0 over T_arr = 10 s".
We use a quintic (minimum-jerk) blend from p_start to p_T0 over T_approach, then hold:

    tau = clip(t / T_approach, 0, 1),  sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,
    r(t) = p_start + (p_T0 - p_start) sigma,

which is C2 (r, r', r'' continuous, zero r', r'' at both ends), as the AA's nu_q needs r''
(paper-notes item 6). Yaw is held at psi0. The trajectory has its own parameters
(:class:`ReferenceParams`, ``config/reference.yaml`` for the admittance node; a Section 4 scenario
gives its own as ``ScenarioParams.reference``). Numpy only.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ftx8_interfaces_py.config import load_section, param
from ftx8_interfaces_py.topics import NODE_ADMITTANCE

__all__ = ["ReferenceParams", "load_reference_params", "reference_arrays", "reference"]


@dataclasses.dataclass(frozen=True)
class ReferenceParams:
    """The approach-and-hold reference r_q(t) of Section 3 (quintic blend, module doc). m, s, rad (NED)."""

    p_start: tuple[float, ...] = param("m", "start of the approach r(0) (Sec. 4: the origin)", length=3)
    p_T0: tuple[float, ...] = param("m", "target held after the approach (Sec. 4: the undeformed beam tip "
                                         "[1 1 -1])", length=3)
    T_approach: float = param("s", "duration of the quintic (minimum-jerk) approach", gt=0.0)
    psi0: float = param("rad", "reference yaw r_psi, held", ge=-3.1416, le=3.1416)


def load_reference_params(path) -> ReferenceParams:
    """Section ``reference`` of the admittance node (``admittance: ros__parameters: reference``) in
    ``path``, strictly."""
    return load_section(path, ReferenceParams, "reference", node=NODE_ADMITTANCE)


@functools.lru_cache(maxsize=64)
def _endpoints(p_start: tuple, p_T0: tuple) -> tuple[tuple[float, ...], tuple[float, ...]]:
    p0 = tuple(float(v) for v in p_start)
    return p0, tuple(float(b) - a for a, b in zip(p0, p_T0))


def reference_arrays(t: float, sc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, r_dot, r_ddot), each (4,) [x, y, z, psi] in F_n, at time ``t``, for ``sc`` a
    :class:`ReferenceParams` (or anything with its four fields)."""
    T = sc.T_approach
    tau = min(max(t / T, 0.0), 1.0)
    if 0.0 < tau < 1.0:
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T * T)
    else:
        s, ds, dds = tau, 0.0, 0.0
    (x0, y0, z0), (dx, dy, dz) = _endpoints(sc.p_start, sc.p_T0)
    r = np.array((x0 + dx * s, y0 + dy * s, z0 + dz * s, sc.psi0))
    r_dot = np.array((dx * ds, dy * ds, dz * ds, 0.0))
    r_ddot = np.array((dx * dds, dy * dds, dz * dds, 0.0))
    return r, r_dot, r_ddot


def reference(t: float, sc):
    """The reference at ``t`` as a :class:`ftx8_control.chain.Reference`."""
    from .chain import Reference

    r, r_dot, r_ddot = reference_arrays(t, sc)
    return Reference(r, r_dot, r_ddot)
