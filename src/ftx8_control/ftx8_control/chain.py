"""The controller chain of Fig. 2 in the node graph's order (docs/architecture.md):

    observer -> admittance (FA | AA) -> MRAC position -> attitude/rate + allocation

``chain_step`` is the four blocks in one compiled call, :func:`chain_kernel`: the block kernels the
ROS nodes' step functions call, each with the inputs the node gets from its messages (measurement,
reference, wrench estimate, setpoint, acceleration command), in the graph's order; the batch
runner's fused loop (``ftx8_sim.batch.fused_steps``) runs the same kernels in the same order every
step. ``test_chain.py`` checks chain_step against the block step functions called one by one,
``test/unit/test_jit_kernels.py`` the fused loop against chain_step. Numpy/scipy/numba;
no rclpy.

Each ``<block>_init`` precomputes from its parameters (exact discretisations for ``dt``, Lyapunov
solutions, projection boxes, the attitude gains): after a parameter change, call the block's init
again (a node's set-parameters callback should do so) rather than passing new params to ``step``.

Cost (``scripts/bench/bench_control.py``, README): each block is a compiled kernel behind its Python
step function; the cost of a call from Python is the call (numba checks every array argument)
and the small objects of array views it returns, not the arithmetic. Every array of a step is a view of one fresh buffer: outputs and
states of step k are never written by step k + 1, but the views of one step share memory, and a
few constant arrays (FA gains, M_hat/C_hat/K_hat of FA, the NaN placeholders) are shared by all
steps, so treat outputs as read-only.
"""
from __future__ import annotations

import dataclasses
from typing import Union

import numpy as np

from ftx8_interfaces_py.config import ConfigError, load_section, param

from .feasibility import check_vehicle  # hover inside the rotor limits
from .vehicle import VehicleParams

from .admittance import (AA_NB, AA_NS, ADM_NOUT, FA_NB, FA_NS, AAParams, AAState, AdmittanceInputs,
                         AdmittanceOutputs, FAParams, FAState, _aa_gains, _fa_fast, aa_init, aa_kernel, aa_step,
                         fa_init, fa_kernel, fa_step)
from .allocation import AllocationOutputs
from .attitude import (ATTITUDE_NB, ATTITUDE_NS, AttitudeInputs, AttitudeOutputs, AttitudeParams, AttitudeState,
                       _params_vector as _att_params, attitude_init, attitude_kernel, attitude_step)
from .jit import cached_vector, njit
from .observer import (OBSERVER_NB, OBSERVER_NS, ObserverInputs, ObserverOutputs, ObserverParams, ObserverState,
                       _params_vector as _obs_params, observer_init, observer_kernel, observer_step)
from .position import (POSITION_NB, POSITION_NS, PositionInputs, PositionOutputs, PositionParams, PositionState,
                       _pos_gains, position_init, position_kernel, position_step)
from .rotor_model import RotorModelParams, controller_lambda

__all__ = ["Measurement", "Reference", "ChainParams", "ChainState", "ChainOutputs", "load_chain_params",
           "chain_init", "chain_step", "chain_kernel", "kv_views", "kernel_consts", "NODE_SECTIONS",
           "B_LAYOUT", "KV_LAYOUT", "B_OBS", "B_OBS_OUT", "B_ADM", "B_FA_OUT", "B_AA_OUT", "B_POS", "B_POS_OUT",
           "B_ATT", "B_ATT_OUT", "B_ALLOC", "B_SIZE", "B_W_HAT", "B_W_HAT_END", "B_A_CMD", "B_A_CMD_END", "B_W_CMD",
           "B_W_CMD_END", "ADM_Q_SP", "ADM_Q_SP_END", "adm_out_start"]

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
    # (params, kernel_consts(state, params)) of the last step: the constants change only with params
    kc: object = dataclasses.field(default=None, repr=False, compare=False)


# ------------------------------------------------------------------------ the chain's buffer B
# chain_kernel writes one buffer B: each block's kernel buffer (its new state, then its outputs) in
# the graph's order, at offsets that follow from the blocks' own sizes (their flat_fields layouts:
# ``<Block>State.SIZE``, ``<Block>Outputs.SIZE``, and the buffers OBSERVER_NB .. ATTITUDE_NB of their
# modules). Declared here once: chain_kernel, chain_step, ChainOutputs, the error path and the batch
# runner's fused loop (``ftx8_sim.batch.fused_steps``) all read these names, so a value added to a
# block's state or outputs moves every later offset by itself. Module-level ints: numba compiles
# them into the kernels as constants.
B_OBS = 0                                      #: observer: new ObserverState.S ...
B_OBS_OUT = B_OBS + OBSERVER_NS                #: ... then ObserverOutputs.S
B_ADM = B_OBS + OBSERVER_NB                    #: admittance: new FAState.S or AAState.S ...
B_FA_OUT = B_ADM + FA_NS                       #: ... then AdmittanceOutputs.S, here under FA
B_AA_OUT = B_ADM + AA_NS                       #: ... or here under AA
B_POS = B_ADM + max(FA_NB, AA_NB)              #: position: new PositionState.S ...
B_POS_OUT = B_POS + POSITION_NS                #: ... then PositionOutputs.S
B_ATT = B_POS + POSITION_NB                    #: attitude: new AttitudeState.S ...
B_ATT_OUT = B_ATT + ATTITUDE_NS                #: ... then AttitudeOutputs.S ...
B_ALLOC = B_ATT_OUT + AttitudeOutputs.SIZE     #: ... then the allocation's AllocationOutputs.S
B_SIZE = B_ATT + ATTITUDE_NB                   #: the whole buffer
# what one block passes to the next: B[start:end] of a field of the outputs' layouts
B_W_HAT, B_W_HAT_END = (B_OBS_OUT + i for i in ObserverOutputs.LAYOUT["w_hat"][:2])   #: observer -> admittance
B_A_CMD, B_A_CMD_END = (B_POS_OUT + i for i in PositionOutputs.LAYOUT["a_cmd"][:2])   #: position -> attitude
B_W_CMD, B_W_CMD_END = (B_ALLOC + i for i in AllocationOutputs.LAYOUT["w_cmd"][:2])   #: the rotor command
#: q_sp = [x, y, z, psi_sp] in the admittance outputs (from adm_out_start): x, y, z -> position, psi_sp ->
#: attitude
ADM_Q_SP, ADM_Q_SP_END = AdmittanceOutputs.LAYOUT["q_sp"][:2]

#: chain_kernel's buffer B: block -> (start, stop) (the admittance part holds AA's AA_NB values or
#: FA's FA_NB from its start)
B_LAYOUT = {"observer": (B_OBS, B_ADM), "admittance": (B_ADM, B_POS), "position": (B_POS, B_ATT),
            "attitude": (B_ATT, B_SIZE)}


def adm_out_start(aa: bool) -> int:
    """Where the admittance outputs start in B: after AA's state or FA's."""
    return B_AA_OUT if aa else B_FA_OUT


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
    """What one chain step produced, read through the names of :data:`FIELDS` from the chain's
    buffer ``B`` (its ``B_*`` offsets): each name is a view of the block output of its name
    (:data:`_CHAIN_OUT`), built when read, so a step that only needs w_cmd pays for nothing else.
    ``o``, ``a``, ``p``, ``t``, ``l``: the observer, admittance, position, attitude and allocation
    outputs themselves."""

    __slots__ = ("B", "aa")
    FIELDS = tuple(_CHAIN_OUT)

    def __init__(self, B, aa: bool):
        self.B, self.aa = B, aa

    o = property(lambda s: ObserverOutputs(s.B[B_OBS_OUT:B_ADM]))
    a = property(lambda s: AdmittanceOutputs(s.B[adm_out_start(s.aa):adm_out_start(s.aa) + ADM_NOUT]))
    p = property(lambda s: PositionOutputs(s.B[B_POS_OUT:B_ATT]))
    t = property(lambda s: AttitudeOutputs(s.B[B_ATT_OUT:B_SIZE]))
    l = property(lambda s: AllocationOutputs(s.B[B_ALLOC:B_SIZE]))
    psi_sp = property(lambda s: float(s.B[adm_out_start(s.aa) + ADM_Q_SP + 3]))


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


_Z_FA, _Z_AA = np.zeros(FA_NS), np.zeros(AA_NS)   # the state of the admittance not used

#: the constants of chain_kernel, packed into ONE float64 vector (numba checks every array argument
#: of a call, ~0.08 us each: 20 arrays cost more than the four blocks' arithmetic), in this order;
#: the kernel views them back at these fixed offsets (module constants, compiled in)
KV_LAYOUT = (("oC", (11,)), ("oLam", (6, 8)), ("oP", (4,)), ("faR", (4, 9)), ("fa_extra", (56,)),
             ("aaR", (4, 25)), ("aaB", (4, 7, 7)), ("aaG", (7,)), ("pKC", (19,)), ("pbands", (3, 7, 7)),
             ("pLam", (3, 8)), ("pgx", (3,)), ("aC", (5,)), ("aP", (2,)), ("agains", (3, 6)),
             ("Lam", (6, 8)), ("Lpinv", (8, 6)), ("WLam", (6, 8)), ("W", (6,)), ("AL", (3,)))
_KV_OFF = {}
_off = 0
for _name, _shape in KV_LAYOUT:
    _KV_OFF[_name] = _off
    _off += int(np.prod(_shape))
_NKV = _off
(_K_OC, _K_OLAM, _K_OP, _K_FAR, _K_FAX, _K_AAR, _K_AAB, _K_AAG, _K_PKC, _K_PB, _K_PLAM, _K_PGX, _K_AC, _K_AP,
 _K_AG, _K_LAM, _K_LPI, _K_WLAM, _K_W, _K_AL) = (_KV_OFF[n] for n, _ in KV_LAYOUT)


@njit
def kv_views(KV):
    """The constants of the chain's kernels (oC .. AL, in :data:`KV_LAYOUT` order) as views of ``KV``."""
    return (KV[_K_OC:_K_OC + 11], KV[_K_OLAM:_K_OLAM + 48].reshape((6, 8)), KV[_K_OP:_K_OP + 4],
            KV[_K_FAR:_K_FAR + 36].reshape((4, 9)), KV[_K_FAX:_K_FAX + 56], KV[_K_AAR:_K_AAR + 100].reshape((4, 25)),
            KV[_K_AAB:_K_AAB + 196].reshape((4, 7, 7)), KV[_K_AAG:_K_AAG + 7], KV[_K_PKC:_K_PKC + 19],
            KV[_K_PB:_K_PB + 147].reshape((3, 7, 7)), KV[_K_PLAM:_K_PLAM + 24].reshape((3, 8)), KV[_K_PGX:_K_PGX + 3],
            KV[_K_AC:_K_AC + 5], KV[_K_AP:_K_AP + 2], KV[_K_AG:_K_AG + 18].reshape((3, 6)),
            KV[_K_LAM:_K_LAM + 48].reshape((6, 8)), KV[_K_LPI:_K_LPI + 48].reshape((8, 6)),
            KV[_K_WLAM:_K_WLAM + 48].reshape((6, 8)), KV[_K_W:_K_W + 6], KV[_K_AL:_K_AL + 3])


@njit
def chain_kernel(t, p_n, v_b, omega_b, q, w, r, r_dot, r_ddot, dt, is_aa, KV, O, FX, A, P, T, B):
    """observer -> admittance (AA if ``is_aa`` else FA) -> position MRAC -> attitude/allocation for one
    sample, each through its block's kernel with the inputs its node gets (measurement p_n, v_b,
    omega_b, q, w at ``t``; reference r, r', r''), into ``B`` (``B_SIZE`` values at the ``B_*``
    offsets: each block's new state then its outputs). ``KV`` the packed constants
    (:data:`KV_LAYOUT`, :func:`kernel_consts`); O, FX (FA) or A (AA), P, T the block states (read
    only). Returns 0, or the number of the block (1
    observer, 2 admittance, 3 position, 4 attitude with allocation) whose kernel refused a
    non-finite input.

    The batch runner's fused loop (``ftx8_sim.batch.fused_steps``) writes these twelve lines out
    itself, with the views of :func:`kv_views` made once per call: calling this function (or an
    inlined twin over a tuple of the constants) from the compiled loop cost a fifth of its speed
    (290-306x against 380-390x real time for the 40-s scenario, best of 10). ``test_jit`` and
    ``test_chain`` check that the two give the same numbers bit for bit."""
    (oC, oLam, oP, faR, fa_extra, aaR, aaB, aaG, pKC, pbands, pLam, pgx, aC, aP, agains, Lam, Lpinv, WLam, W,
     AL) = kv_views(KV)
    ob, pb, tb = B[B_OBS:B_ADM], B[B_POS:B_ATT], B[B_ATT:B_SIZE]
    if not observer_kernel(oC, oLam, oP, O, t, v_b, omega_b, q, w, dt, ob):
        return 1
    w_hat = B[B_W_HAT:B_W_HAT_END]
    if is_aa:
        if not aa_kernel(aaR, aaB, aaG, A, r, r_dot, r_ddot, w_hat, dt, B[B_ADM:B_ADM + AA_NB]):
            return 2
        q_sp = B[B_AA_OUT + ADM_Q_SP:B_AA_OUT + ADM_Q_SP_END]
    else:
        if not fa_kernel(faR, FX, r, r_dot, r_ddot, w_hat, fa_extra, B[B_ADM:B_ADM + FA_NB]):
            return 2
        q_sp = B[B_FA_OUT + ADM_Q_SP:B_FA_OUT + ADM_Q_SP_END]
    if not position_kernel(pKC, pbands, pLam, pgx, P, q_sp[0:3], p_n, v_b, q, w, dt, pb):
        return 3
    if not attitude_kernel(aC, aP, agains, Lam, Lpinv, WLam, W, AL, T, B[B_A_CMD:B_A_CMD_END], q_sp[3], q,
                           omega_b, dt, tb):
        return 4
    return 0


def kernel_consts(state: ChainState, params: ChainParams) -> tuple:
    """``(is_aa, KV)``: what :func:`chain_kernel` takes after ``dt``; KV packs (:data:`KV_LAYOUT`) the
    blocks' init-time precomputations (from their states) and the gains read per step (``params``).
    The unused admittance's part is zero."""
    ob, adm, po, at = state.observer, state.admittance, state.position, state.attitude
    is_aa = params.controller == "aa"
    parts = {"oC": ob.consts.C, "oLam": ob.consts.Lam_kf, "oP": cached_vector(params.observer, _obs_params),
             "pKC": po.consts.fast.KC, "pbands": po.consts.fast.bands, "pLam": po.consts.Lam_f,
             "pgx": cached_vector(params.position, _pos_gains), "aC": at.consts.C,
             "aP": cached_vector(params.attitude, _att_params), "agains": at.consts.gains, "Lam": at.alloc.Lam,
             "Lpinv": at.alloc.Lam_pinv, "WLam": at.alloc.WLam, "W": at.alloc.W, "AL": at.alloc.AL}
    if is_aa:
        k = adm.consts.fast
        parts.update(aaR=k.rows, aaB=k.bands, aaG=cached_vector(params.aa, _aa_gains))
    else:
        parts["faR"], parts["fa_extra"] = adm.fast or _fa_fast(adm)
    KV = np.zeros(_NKV)
    for name, shape in KV_LAYOUT:
        if name in parts:
            v = np.asarray(parts[name], dtype=float)
            if v.shape != shape:
                raise ValueError(f"kernel_consts: {name} has shape {v.shape}, expected {shape}")
            KV[_KV_OFF[name]:_KV_OFF[name] + v.size] = v.ravel()
    return is_aa, KV


def chain_step(state: ChainState, meas: Measurement, ref: Reference, params: ChainParams, dt: float):
    """observer -> admittance -> position -> attitude/allocation, one 1 ms sample, in one compiled
    call (:func:`chain_kernel`). Returns (state, ChainOutputs); the new states and the outputs are
    views of one fresh buffer. A non-finite input raises the error of the block that met it (its
    step function's, ``checks.BadInputError``)."""
    if dt != state.dt:
        raise ValueError(f"chain_step: dt = {dt} differs from the dt = {state.dt} of chain_init")
    kc = state.kc
    if kc is None or kc[0] is not params:
        kc = (params, *kernel_consts(state, params))
    aa = kc[1]
    obs, adm, pos, att = state.observer, state.admittance, state.position, state.attitude
    B = np.empty(B_SIZE)
    code = chain_kernel(float(meas.t), meas.p_n, meas.v_b, meas.omega_b, meas.q, meas.w, ref.r, ref.r_dot,
                        ref.r_ddot, float(dt), aa, kc[2], obs.S, _Z_FA if aa else adm.S, adm.S if aa else _Z_AA,
                        pos.S, att.S, B)
    if code:
        _raise_input_error(code, state, meas, ref, params, dt, B)
    if aa:
        adm = AAState(adm.consts, B[B_ADM:B_AA_OUT])
    else:
        adm = FAState(B[B_ADM:B_FA_OUT], adm.Phi, adm.Gam, adm.M, adm.C, adm.K, adm.fast)
    new = ChainState(dt, ObserverState(obs.consts, B[B_OBS:B_OBS_OUT]), adm,
                     PositionState(pos.consts, B[B_POS:B_POS_OUT]),
                     AttitudeState(att.consts, att.alloc, B[B_ATT:B_ATT_OUT]), kc)
    return new, ChainOutputs(B, aa)


def _raise_input_error(code, state, meas, ref, params, dt, B):
    """The chain kernel stopped at block ``code``: call that block's step function with the inputs
    it got (from ``B``), which raises the block's own error naming the input."""
    a0 = adm_out_start(params.controller == "aa")
    q_sp = B[a0 + ADM_Q_SP:a0 + ADM_Q_SP_END]
    if code == 1:
        observer_step(state.observer, ObserverInputs(meas.t, meas.v_b, meas.omega_b, meas.q, meas.w),
                      params.observer, dt)
    elif code == 2:
        step, par = (aa_step, params.aa) if params.controller == "aa" else (fa_step, params.fa)
        step(state.admittance, AdmittanceInputs(ref.r, ref.r_dot, ref.r_ddot, B[B_W_HAT:B_W_HAT_END]), par,
             dt)
    elif code == 3:
        position_step(state.position, PositionInputs(q_sp[:3], meas.p_n, meas.v_b, meas.q, meas.w),
                      params.position, dt)
    else:
        attitude_step(state.attitude, AttitudeInputs(B[B_A_CMD:B_A_CMD_END], float(q_sp[3]), meas.q,
                                                     meas.omega_b), params.attitude, dt)
    raise FloatingPointError(f"chain_step: block {code} refused its input at t = {meas.t}")
