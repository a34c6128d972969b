"""Identification excitation: a reference r_q(t) of smooth per-axis steps, for the ``sysid`` scenario.

The controllers fly it unchanged (it replaces the approach-and-hold reference of
:mod:`.reference`, which can only approach one point and hold it): a quintic climb from ``p_start``
to ``p_hover`` over ``T_climb``, a hover of ``T_hover``, then for each channel of ``axes`` in turn
(x, y, z in m, psi in rad) a sequence of levels ``levels`` times that channel's amplitude, each
reached by a quintic blend of ``T_move`` and held for ``T_dwell``; the last level of every channel
should be 0 (back to the hover point). Each move from level a to b is

    tau = (t - t_i) / T_move in [0, 1],  sigma = 10 tau^3 - 15 tau^4 + 6 tau^5,
    r = a + (b - a) sigma,  r' = (b - a) sigma' / T_move,  r'' = (b - a) sigma'' / T_move^2,

C2 like the approach (the AA's nu_q needs r''); peak |r''| = 5.77 |b - a| / T_move^2 and peak
|r'| = 1.875 |b - a| / T_move, which bound what the excitation asks of the rotors (a step of
0.3 m over 0.9 s asks 2.1 m/s^2). Several ``T_move`` values (``T_move_alt``, used on every second
move) widen the spectrum of the excitation. Numpy only; no rclpy. Compiled (:mod:`.jit`): the one
implementation is :func:`excitation_kernel` over the table of :func:`excitation_vector`; the
admittance node (through :func:`ftx8_control.reference.reference_arrays`), the batch runner's fused
loop (through :func:`ftx8_control.reference.trajectory_kernel`) and :mod:`ftx8_sim.sysid.flight`
all call it.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param
from .jit import cached_vector, njit

__all__ = ["ExcitationParams", "excitation_schedule", "excitation_arrays", "excitation_duration",
           "excitation_vector", "excitation_kernel"]

_AXES = ("x", "y", "z", "psi")


@dataclasses.dataclass(frozen=True)
class ExcitationParams:
    """Per-axis step excitation about a hover point (module doc). m, rad, s; NED."""

    p_start: tuple[float, ...] = param("m", "start of the climb r(0) (the vehicle's initial position)", length=3)
    p_hover: tuple[float, ...] = param("m", "hover point the steps are taken about", length=3)
    psi0: float = param("rad", "yaw held outside the yaw steps", ge=-3.1416, le=3.1416)
    T_climb: float = param("s", "duration of the quintic climb from p_start to p_hover", gt=0.0)
    T_hover: float = param("s", "hover before the first step (the controllers settle)", ge=0.0)
    axes: tuple[str, ...] = param("-", "channels stepped, in order (x, y, z, psi)", choices=_AXES)
    amplitude: tuple[float, ...] = param("m, m, m, rad", "step amplitude of x, y, z, psi", ge=0.0, le=1.0,
                                         length=4)
    levels: tuple[float, ...] = param("-", "levels of each channel's sequence, in units of its amplitude",
                                      ge=-1.0, le=1.0)
    T_move: float = param("s", "duration of a quintic move between two levels", gt=0.05)
    T_move_alt: float = param("s", "duration of every second move (a second time scale)", gt=0.05)
    T_dwell: float = param("s", "hold at each level after its move", ge=0.0)
    T_tail: float = param("s", "hover after the last step", ge=0.0)

    def validate(self) -> None:
        if not self.axes:
            raise ConfigError("axes = []: name at least one of x, y, z, psi")
        if not self.levels or self.levels[-1] != 0.0:
            raise ConfigError(f"levels = {list(self.levels)!r}: the last level must be 0 (back to hover)")


def excitation_schedule(p: ExcitationParams):
    """The moves as rows ``(t_start, T, channel, from, to)`` (channel 0..3 = x, y, z, psi), in time
    order, the climb first (one row per position channel)."""
    rows = [(0.0, p.T_climb, c, p.p_start[c], p.p_hover[c]) for c in range(3)]
    t = p.T_climb + p.T_hover
    base = (*p.p_hover, p.psi0)
    k = 0
    for name in p.axes:
        c = _AXES.index(name)
        prev = 0.0
        for lv in p.levels:
            T = p.T_move if k % 2 == 0 else p.T_move_alt
            a = p.amplitude[c]
            rows.append((t, T, c, base[c] + a * prev, base[c] + a * lv))
            t += T + p.T_dwell
            prev = lv
            k += 1
    return rows


def excitation_duration(p: ExcitationParams) -> float:
    """End of the last move plus ``T_tail`` (s): the flight's shortest sensible t_end."""
    rows = excitation_schedule(p)
    return max(t0 + T for t0, T, *_ in rows) + p.T_tail


def excitation_vector(p: ExcitationParams) -> np.ndarray:
    """[p_start (3), psi0, then per move of :func:`excitation_schedule` t_start, T, channel, from,
    to]: the table :func:`excitation_kernel` takes (cached on the frozen ``p``)."""
    def build(q):
        rows = [v for row in excitation_schedule(q) for v in row]
        return np.array([*q.p_start, q.psi0, *rows], dtype=float)
    return cached_vector(p, build)


@njit
def excitation_kernel(t, EV, out):
    """r, r', r'' (4 each: x, y, z, psi) at ``t`` into ``out`` (12); ``EV`` =
    :func:`excitation_vector`. The moves in time order: the last move begun on a channel sets it
    (module doc: sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 over each move)."""
    for i in range(4):
        out[i] = EV[i]
    for i in range(4, 12):
        out[i] = 0.0
    n = (EV.shape[0] - 4) // 5
    for j in range(n):
        o = 4 + 5 * j
        t0, T, c, a, b = EV[o], EV[o + 1], int(EV[o + 2]), EV[o + 3], EV[o + 4]
        if t < t0:
            continue
        tau = min((t - t0) / T, 1.0)
        s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        out[c] = a + (b - a) * s
        if tau < 1.0:
            out[4 + c] = (b - a) * 30.0 * tau * tau * ((1.0 - tau) * (1.0 - tau)) / T
            out[8 + c] = (b - a) * 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T * T)
        else:
            out[4 + c] = 0.0
            out[8 + c] = 0.0
    return out


def excitation_arrays(t: float, p: ExcitationParams):
    """(r, r_dot, r_ddot), each (4,) [x, y, z, psi], at time ``t`` (module doc). Compiled:
    :func:`excitation_kernel`."""
    b = excitation_kernel(float(t), excitation_vector(p), np.empty(12))
    return b[0:4], b[4:8], b[8:12]
