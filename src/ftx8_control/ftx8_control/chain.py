"""The controller chain of Fig. 2 in the node graph's order (docs/architecture.md):

    observer -> admittance (FA | AA) -> MRAC position -> attitude/rate + allocation

``chain_step`` is nothing but the block step functions called with the inputs the ROS nodes get
from their messages (measurement, reference, wrench estimate, setpoint, acceleration command), so
the nodes and the tests run the same code (the batch runner calls the same kernels in one compiled
loop, ``ftx8_sim.batch.fused_steps``). Numpy/scipy/numba; no rclpy.

Each ``<block>_init`` precomputes from its parameters (exact discretisations for ``dt``, Lyapunov
solutions, projection boxes, the attitude gains): after a parameter change, call the block's init
again (a node's set-parameters callback should do so) rather than passing new params to ``step``.

Cost (``scripts/bench_control.py``, README): each block is a compiled kernel behind its Python
step function; the cost of a call from Python is the call and the dataclasses of array views it
returns, not the arithmetic. Every array of a step is a view of one fresh buffer: outputs and
states of step k are never written by step k + 1, but the views of one step share memory, and a
few constant arrays (FA gains, M_hat/C_hat/K_hat of FA, the NaN placeholders) are shared by all
steps, so treat outputs as read-only.
"""
from __future__ import annotations

import dataclasses
from typing import Union

import numpy as np

from ftx8_interfaces_py.config import ConfigError, load_section, param

from .feasibility import check_vehicle  # hover inside the rotor limits (issue 12)
from .vehicle import VehicleParams

from .admittance import (AAParams, AAState, AdmittanceInputs, FAParams, FAState, aa_init, aa_step,
                         fa_init, fa_step)
from .attitude import AttitudeInputs, AttitudeParams, AttitudeState, attitude_init, attitude_step
from .observer import ObserverInputs, ObserverParams, ObserverState, observer_init, observer_step
from .position import PositionInputs, PositionParams, PositionState, position_init, position_step
from .rotor_model import RotorModelParams, controller_lambda

__all__ = ["Measurement", "Reference", "ChainParams", "ChainState", "ChainOutputs", "load_chain_params",
           "chain_init", "chain_step", "NODE_SECTIONS"]

# control.yaml layout: node name -> (section, dataclass)
NODE_SECTIONS = {
    "observer": ("observer", ObserverParams),
    "fa": ("admittance", FAParams),
    "aa": ("admittance", AAParams),
    "position": ("position", PositionParams),
    "attitude": ("attitude", AttitudeParams),
}


@dataclasses.dataclass(slots=True)
class Measurement:
    """t (s), p_n (3, m, NED), v_b (3, m/s, F_b), omega_b (3, rad/s), q (4, wxyz body->NED),
    w (8, actual rotor speeds rad/s)."""

    t: float
    p_n: np.ndarray
    v_b: np.ndarray
    omega_b: np.ndarray
    q: np.ndarray
    w: np.ndarray


@dataclasses.dataclass(slots=True)
class Reference:
    """r, r_dot, r_ddot (4 each: x, y, z in m (NED), psi in rad)."""

    r: np.ndarray
    r_dot: np.ndarray
    r_ddot: np.ndarray


@dataclasses.dataclass(frozen=True)
class ChainParams:
    vehicle: VehicleParams
    observer: ObserverParams
    fa: FAParams
    aa: AAParams
    position: PositionParams
    attitude: AttitudeParams
    rotor_model: RotorModelParams
    controller: str = param("-", "admittance used: fixed (fa) or MRAC adaptive (aa)",
                            choices=("fa", "aa"))

    def __post_init__(self):
        if self.controller not in ("fa", "aa"):
            raise ConfigError(f"controller = {self.controller!r}: must be one of ['fa', 'aa']")


def load_chain_params(vehicle_yaml, control_yaml, controller: str) -> ChainParams:
    """Load the vehicle (``/**: vehicle``), the controllers' rotor model (``/**: rotor_model`` of
    the vehicle file: shared by observer, position and attitude) and every controller node's
    section, strictly."""
    kw = {name: load_section(control_yaml, cls, name, node=node)
          for name, (node, cls) in NODE_SECTIONS.items()}
    return ChainParams(vehicle=check_vehicle(load_section(vehicle_yaml, VehicleParams, "vehicle"),
                                             load_section(vehicle_yaml, RotorModelParams, "rotor_model"),
                                             where=vehicle_yaml),
                       rotor_model=load_section(vehicle_yaml, RotorModelParams, "rotor_model"),
                       controller=controller, **kw)


@dataclasses.dataclass(slots=True)
class ChainState:
    dt: float
    observer: ObserverState
    admittance: Union[FAState, AAState]
    position: PositionState
    attitude: AttitudeState


#: ChainOutputs' names, in order -> (the block output holding it: o observer, a admittance, p position,
#: t attitude, l allocation; its name there)
_CHAIN_OUT = {
    "w_hat": ("o", "w_hat"), "q_sp": ("a", "q_sp"), "q_sp_dot": ("a", "q_sp_dot"),
    "q_sp_ddot": ("a", "q_sp_ddot"), "a_cmd": ("p", "a_cmd"), "psi_sp": ("", "psi_sp"),
    "u_b_cmd": ("t", "u_b_cmd"), "f_r_cmd": ("l", "f_r_cmd"), "w_cmd": ("l", "w_cmd"),
    "saturated": ("l", "saturated"),
    # admittance internals (AA; NaN for the adaptive gains under FA)
    **{n: ("a", n) for n in ("K_q1", "K_q2", "K_qr", "K_qd", "a1", "a0", "b", "M_hat", "C_hat", "K_hat",
                             "e_m", "V_m", "V_c")},
    # position MRAC internals
    **{n: ("p", n) for n in ("K_x", "K_r", "Theta", "K_d", "e_p", "V_p")},
    "x_ref_p": ("p", "x_ref"), "w_hat_raw": ("o", "w_hat_raw"),
}


class ChainOutputs:
    """What one chain step produced: the block outputs (observer ``o``, admittance ``a``, position
    ``p``, attitude ``t`` with its allocation ``l``) and psi_sp, read through the names of
    :data:`FIELDS` (views, built when read: a step that only needs w_cmd pays for nothing else)."""

    __slots__ = ("o", "a", "p", "t", "l", "psi_sp")
    FIELDS = tuple(_CHAIN_OUT)

    def __init__(self, o, a, p, t, psi_sp):
        self.o, self.a, self.p, self.t, self.l, self.psi_sp = o, a, p, t, t.alloc, psi_sp


for _name, (_src, _attr) in _CHAIN_OUT.items():
    if _src:
        setattr(ChainOutputs, _name, property(lambda s, src=_src, attr=_attr: getattr(getattr(s, src), attr)))


def chain_init(params: ChainParams, meas0: Measurement, ref0: Reference, dt: float = 1e-3) -> ChainState:
    """Every block at rest on the first measurement and reference; discretisations for step dt.

    The observer, the position MRAC's regressor and the allocation share one rotor model,
    Lambda_c = ``rotor_model.controller_lambda(vehicle, params.rotor_model)``.
    """
    vp = params.vehicle
    Lam = controller_lambda(vp, params.rotor_model)
    obs = observer_init(params.observer, vp, ObserverInputs(meas0.t, meas0.v_b, meas0.omega_b,
                                                            meas0.q, meas0.w), Lam=Lam)
    if params.controller == "fa":
        adm = fa_init(params.fa, dt)
    else:
        adm = aa_init(params.aa, params.fa, ref0.r, ref0.r_dot, dt)
    pos = position_init(params.position, vp, meas0.p_n, meas0.v_b, meas0.q, dt, Lam=Lam)
    att = attitude_init(params.attitude, vp, meas0.omega_b, Lam=Lam)
    return ChainState(dt=dt, observer=obs, admittance=adm, position=pos, attitude=att)


def chain_step(state: ChainState, meas: Measurement, ref: Reference, params: ChainParams, dt: float):
    """observer -> admittance -> position -> attitude/allocation, one 1 ms sample.

    Every dataclass is built positionally, in field order; the outputs are read through
    :class:`ChainOutputs`.
    """
    if dt != state.dt:
        raise ValueError(f"chain_step: dt = {dt} differs from the dt = {state.dt} of chain_init")
    q, omega_b = meas.q, meas.omega_b
    obs, o = observer_step(state.observer, ObserverInputs(meas.t, meas.v_b, omega_b, q, meas.w),
                           params.observer, dt)
    adm_in = AdmittanceInputs(ref.r, ref.r_dot, ref.r_ddot, o.w_hat)
    if params.controller == "fa":
        adm, a = fa_step(state.admittance, adm_in, params.fa, dt)
    else:
        adm, a = aa_step(state.admittance, adm_in, params.aa, dt)
    q_sp = a.q_sp
    psi_sp = float(q_sp[3])
    pos, p = position_step(state.position, PositionInputs(q_sp[:3], meas.p_n, meas.v_b, q, meas.w),
                           params.position, dt)
    att, t = attitude_step(state.attitude, AttitudeInputs(p.a_cmd, psi_sp, q, omega_b),
                           params.attitude, dt)
    # ChainState(dt, observer, admittance, position, attitude)
    return ChainState(dt, obs, adm, pos, att), ChainOutputs(o, a, p, t, psi_sp)
