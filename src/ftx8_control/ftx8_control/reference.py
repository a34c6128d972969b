"""Reference trajectory r_q(t) = [r_x, r_y, r_z, r_psi] of Section 3 for the Section 4 task.

The paper says only that the vehicle "tracks the undeformed beam-tip reference p_T0 over T_arr = 10 s".
We use a quintic (minimum-jerk) blend from p_start to p_T0 over T_approach, then hold:

    tau = clip(t / T_approach, 0, 1),  sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,
    r(t) = p_start + (p_T0 - p_start) sigma,

which is C2 (r, r', r'' continuous, zero r', r'' at both ends), as the AA's nu_q needs r''
(docs/paper-notes.md, note 6). Yaw is held at psi0. The trajectory has its own parameters
(:class:`ReferenceParams`, ``config/reference.yaml`` for the admittance node; a Section 4 scenario
gives its own as ``ScenarioParams.reference``). Compiled (:mod:`.jit`).

The identification scenario ``sysid`` flies another reference, :mod:`.excitation` (per-axis
quintic steps about a hover point). Everything that takes a reference here takes either: a
:class:`ReferenceParams` or an :class:`~.excitation.ExcitationParams` (:func:`reference_arrays`,
:func:`reference`, :func:`load_trajectory`, :func:`trajectory_vectors` with :func:`trajectory_kernel`).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ftx8_interfaces_py.config import ConfigError, load_section, node_params, param
from .excitation import ExcitationParams, excitation_arrays, excitation_kernel, excitation_vector
from .jit import cached_vector, njit
from ftx8_interfaces_py.topics import NODE_ADMITTANCE

__all__ = ["ReferenceParams", "load_reference_params", "reference_arrays", "reference", "reference_kernel",
           "reference_vector", "load_trajectory", "trajectory_section", "trajectory_vectors",
           "trajectory_kernel"]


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


def trajectory_section(ref) -> str:
    """The section a reference file holds ``ref`` under: ``excitation`` for an
    :class:`~.excitation.ExcitationParams`, else ``reference``."""
    return "excitation" if isinstance(ref, ExcitationParams) else "reference"


def load_trajectory(path):
    """The admittance node's reference in ``path``, strictly: section ``excitation``
    (:class:`~.excitation.ExcitationParams`, the ``sysid`` scenario's) if the file has it, else
    section ``reference`` (:func:`load_reference_params`). A file with both is refused."""
    params = node_params(path, NODE_ADMITTANCE)
    if "excitation" in params:
        if "reference" in params:
            raise ConfigError(f"{path}: {NODE_ADMITTANCE}.ros__parameters has both 'reference' and "
                              "'excitation': give one reference")
        return load_section(path, ExcitationParams, "excitation", node=NODE_ADMITTANCE)
    return load_reference_params(path)


def reference_vector(sc) -> np.ndarray:
    """[T_approach, p_start (3), p_T0 - p_start (3), psi0]: what :func:`reference_kernel` takes, for
    ``sc`` a :class:`ReferenceParams` (or anything with its four fields; cached on frozen ones)."""
    def build(p):
        p0 = [float(v) for v in p.p_start]
        return np.array([float(p.T_approach), *p0, *(float(b) - a for a, b in zip(p0, p.p_T0)),
                         float(p.psi0)])
    try:
        return cached_vector(sc, build)
    except (AttributeError, TypeError):     # not a frozen dataclass: no cache
        return build(sc)


@njit
def reference_kernel(t, RC, out):
    """r, r', r'' (4 each: x, y, z, psi) at ``t`` into ``out`` (12); ``RC`` = :func:`reference_vector`.
    The quintic blend of the module doc, sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5."""
    T = RC[0]
    tau = min(max(t / T, 0.0), 1.0)
    if 0.0 < tau < 1.0:
        s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * ((1.0 - tau) * (1.0 - tau)) / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T * T)
    else:
        s, ds, dds = tau, 0.0, 0.0
    for i in range(3):
        out[i] = RC[1 + i] + RC[4 + i] * s
        out[4 + i] = RC[4 + i] * ds
        out[8 + i] = RC[4 + i] * dds
    out[3] = RC[7]
    out[7] = 0.0
    out[11] = 0.0
    return out


_NO_EXCITATION = np.empty(0)


def trajectory_vectors(ref) -> tuple[np.ndarray, np.ndarray]:
    """(RC, EV) for :func:`trajectory_kernel`: an approach ``ref`` gives (its
    :func:`reference_vector`, an empty EV), an :class:`~.excitation.ExcitationParams` (zeros, its
    :func:`~.excitation.excitation_vector`)."""
    if isinstance(ref, ExcitationParams):
        return np.zeros(8), excitation_vector(ref)
    return reference_vector(ref), _NO_EXCITATION


@njit
def trajectory_kernel(t, RC, EV, out):
    """r, r', r'' (12) at ``t``: :func:`~.excitation.excitation_kernel` of ``EV`` when it is not
    empty, else :func:`reference_kernel` of ``RC`` (:func:`trajectory_vectors`). The batch runner's
    fused loop calls this."""
    if EV.shape[0] > 0:
        return excitation_kernel(t, EV, out)
    return reference_kernel(t, RC, out)


def reference_arrays(t: float, sc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, r_dot, r_ddot), each (4,) [x, y, z, psi] in F_n, at time ``t``, for ``sc`` a
    :class:`ReferenceParams` (or anything with its four fields), or an
    :class:`~.excitation.ExcitationParams` (:func:`~.excitation.excitation_arrays`). Compiled:
    :func:`reference_kernel`, :func:`~.excitation.excitation_kernel`."""
    if isinstance(sc, ExcitationParams):
        return excitation_arrays(t, sc)
    b = reference_kernel(float(t), reference_vector(sc), np.empty(12))
    return b[0:4], b[4:8], b[8:12]


def reference(t: float, sc):
    """The reference at ``t`` as a :class:`ftx8_control.chain.Reference`."""
    from .chain import Reference

    r, r_dot, r_ddot = reference_arrays(t, sc)
    return Reference(r, r_dot, r_ddot)
