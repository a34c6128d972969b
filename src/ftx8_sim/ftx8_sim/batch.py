"""One Section 4 scenario in one process, through the same step functions the node graph runs.

Data flow per 1 ms step k (docs/architecture.md), identical to the lock-step graph:

    x_k --sensor--> y_k --measure--> Measurement(p_n, v_b, omega_b, q, w)   (what the simulator node
                                                   publishes; ftx8_sim.sensor: y_k = x_k unless enabled)
    r_k = reference(t_k)              (quintic approach, then hold; the sysid scenario: its excitation)
    chain_step: observer -> admittance (FA | AA) -> position MRAC -> attitude/allocation -> w_cmd_k
    x_{k+1} = plant.step(x_k, w_cmd_k, params, dt)

The truth needed by the metrics (contact force, beam deformation, arm axis) is read from
``plant.outputs(x_k)`` at the same sample as the setpoint computed from x_k.

Fused loop: the whole scenario runs inside one compiled function (:func:`fused_steps`) that calls
the same kernels the block step functions (and so the nodes) call, in the order above, and logs
each step into a preallocated array; Python only sets up, calls it once per simulated second
(progress) and cuts the log into named arrays. The sensor model, when on, is in the loop too
(``ftx8_sim.sensor.sensor_kernel``, the simulator node's); its random stream is numpy's, drawn for
the whole run before the loop (the same numbers as one draw per step).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ftx8_sim import plant as plant_mod
from ftx8_sim import sensor as sensor_mod
from ftx8_sim.metrics import compute_metrics
from ftx8_sim.plant import plant_outputs_kernel, plant_step_kernel
from ftx8_sim.sensor import sensor_kernel
from ftx8_sim.scenario import ScenarioParams, load_scenario

from ftx8_control import chain as chain_mod
from ftx8_control.admittance import AA_NB, AA_NS, ADM_NOUT, FA_NB, FA_NS, AdmittanceOutputs, aa_kernel, fa_kernel
from ftx8_control.allocation import AllocationOutputs
from ftx8_control.attitude import ATTITUDE_NOUT, AttitudeOutputs, attitude_kernel
from ftx8_control.chain import (ADM_Q_SP, ADM_Q_SP_END, B_A_CMD, B_A_CMD_END, B_AA_OUT, B_ADM, B_ATT, B_ATT_OUT,
                                B_FA_OUT, B_OBS, B_OBS_OUT, B_POS, B_POS_OUT, B_SIZE, B_W_CMD, B_W_CMD_END, B_W_HAT,
                                B_W_HAT_END, kv_views)
from ftx8_control.observer import ObserverOutputs, observer_kernel
from ftx8_control.position import PositionOutputs, position_kernel
from ftx8_control.jit import cached_vector, njit
from ftx8_control.reference import reference, trajectory_kernel, trajectory_vectors

__all__ = ["RunParams", "params_for", "load", "simulate", "setup", "measure", "run", "fused_steps", "LOG_DOC"]

#: the --log time series (npz keys), documented in README
LOG_DOC = {
    "t": "s, sample time t_k (N,)",
    "p_n": "m, position in F_n (N, 3)",
    "v_n": "m/s, velocity in F_n (N, 3)",
    "eta": "rad, ZYX Euler angles phi, theta, psi (N, 3)",
    "omega_b": "rad/s, body rates (N, 3)",
    "r": "reference r_q = [x, y, z, psi] (m, rad) (N, 4)",
    "q_sp": "compliant setpoint [x, y, z, psi] (m, rad) (N, 4)",
    "q_sp_dot": "setpoint rate (N, 4)",
    "w_hat": "observer estimate [f_x,n f_y,n f_z,n (N), m_psi (N m)] (N, 4)",
    "f_T_n": "N, true contact force on the beam tip in F_n, eq. (9) (N, 3)",
    "xi": "m, beam-tip deformation in F_n (N, 3)",
    "s": "m, prescribed arm-tip offset s(t) (N,)",
    "delta": "m, contact penetration (N,)",
    "a_n": "-, contact-arm axis in F_n (N, 3)",
    "a_cmd": "m/s^2, position MRAC acceleration command in F_n (N, 3)",
    "omega": "rad/s, actual rotor speeds (N, 8)",
    "omega_cmd": "rad/s, commanded rotor speeds (N, 8)",
    "p_meas": "m, measured position (sensor model; = p_n when it is off) (N, 3)",
    "w_meas": "rad/s, measured rotor speeds (sensor model; = omega when it is off) (N, 8)",
    "f_s_b": "N, force sensor: external force on the vehicle in F_b (sensor model; NaN when off) (N, 3)",
}


@dataclasses.dataclass(frozen=True)
class RunParams:
    """Everything one run reads, loaded and checked: the scenario, the plant's parameters, the
    controller chain's (with the controller, ``chain.controller``) and the sensor model's. What
    :func:`simulate` takes; :func:`load` (names and folders) or :func:`params_for` (a loaded
    scenario) build it."""

    scenario: ScenarioParams
    plant: plant_mod.PlantParams
    chain: chain_mod.ChainParams
    sensor: sensor_mod.SensorParams


def _plant_and_chain(sc: ScenarioParams, controller: str, config_dir, plant_config_dir):
    pdir = config_dir if plant_config_dir is None else plant_config_dir
    pp = plant_mod.load_plant_params(sc.path("vehicle_file", pdir), sc.path("sim_file", pdir),
                                     a_b=sc.a_b, alpha=sc.alpha, p_T0=sc.p_T0)
    cp = chain_mod.load_chain_params(sc.path("vehicle_file", config_dir),
                                     sc.path("control_file", config_dir), controller)
    return pp, cp


def params_for(sc: ScenarioParams, controller: str, config_dir=None, *, plant_config_dir=None) -> RunParams:
    """The :class:`RunParams` of the loaded scenario ``sc`` with ``controller`` (fa | aa): the plant,
    chain and sensor parameters loaded strictly from the files ``sc`` names, once.

    ``plant_config_dir`` (default: ``config_dir``) is where the *plant* (and its sensor model) reads
    the scenario's vehicle and sim files, so a plant-model error study (``ftx8_sim.sweep``) can give
    the plant other values than the controllers, which always read ``config_dir``.
    """
    pp, cp = _plant_and_chain(sc, controller, config_dir, plant_config_dir)
    pdir = config_dir if plant_config_dir is None else plant_config_dir
    return RunParams(sc, pp, cp, sensor_mod.load_sensor_params(sc.path("sim_file", pdir)))


def load(case: str, controller: str, alpha: float | None = None, config_dir=None, *,
         plant_config_dir=None, **overrides) -> RunParams:
    """:func:`params_for` of scenario ``case`` (``yb``, ``zb`` or a .yaml path) loaded from
    ``config_dir`` with ``alpha`` and the scenario ``overrides`` (e.g. ``t_end=14.0``)."""
    return params_for(load_scenario(case, alpha=alpha, config_dir=config_dir, **overrides), controller,
                      config_dir, plant_config_dir=plant_config_dir)


def setup(case: str, controller: str, alpha: float | None = None, config_dir=None, *,
          plant_config_dir=None, **overrides):
    """(scenario, plant params, chain params) for one run, loaded strictly from ``config/``: the
    parts of :func:`load` the step functions need (no sensor model). ``plant_config_dir``: see
    :func:`params_for`.
    """
    sc = load_scenario(case, alpha=alpha, config_dir=config_dir, **overrides)
    return (sc, *_plant_and_chain(sc, controller, config_dir, plant_config_dir))


def measure(x) -> "chain_mod.Measurement":
    """What the simulator publishes (odometry + rotor speeds) of a plant state or of the sensor
    model's output (``ftx8_sim.sensor.SensorOutputs``: the same field names)."""
    return chain_mod.Measurement(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w)  # positional: field order t, p_n, v_b, omega_b, q, w


# ------------------------------------------------------------------------------ the fused loop
# one row per step: every quantity a log can hold, part after part, each part a kernel's output in
# its own layout: t, the plant state (PlantState.S), the plant outputs (plant_outputs_kernel), the
# reference (r, r', r''), then the chain's outputs as chain_kernel leaves them in its buffer B
# (ftx8_control.chain's B_* offsets): observer, admittance, position, attitude with the allocation's
# at its end (_R_ALLOC), and the measurement the chain got (ftx8_sim.sensor.N_TRUTH layout)
_N_PLANT_OUT = 63                 # plant_outputs_kernel's out
_N_REF = 12                       # reference_kernel's r, r', r''


def _parts(**sizes):
    """{name: start} of consecutive parts of the given sizes, and the total."""
    off, out = 0, {}
    for name, n in sizes.items():
        out[name] = off
        off += n
    return out, off


_PARTS, _ROW = _parts(t=1, x=plant_mod.PlantState.SIZE, out=_N_PLANT_OUT, ref=_N_REF,
                      obs=B_ADM - B_OBS_OUT, adm=ADM_NOUT, pos=B_ATT - B_POS_OUT, att=ATTITUDE_NOUT,
                      meas=sensor_mod.N_TRUTH)
_R_T, _R_X, _R_OUT, _R_REF, _R_OBS, _R_ADM, _R_POS, _R_ATT, _R_MEAS = _PARTS.values()
_R_ALLOC = _R_ATT + AttitudeOutputs.SIZE


def _cols(start, shape, step=None):
    n = int(np.prod(shape)) if shape else 1
    return (list(range(start, start + n)) if step is None else step), shape


def _field(start, cls, name):
    """(row columns, shape) of field ``name`` of a flat_fields class ``cls`` whose part starts at ``start``."""
    a, _, shape = cls.LAYOUT[name]
    return _cols(start + a, shape)


def _theta_cols(base, rows, cols_of_row, width):
    """Columns of theta[:, j] (j in cols_of_row) for a row-major (rows, width) theta at ``base``."""
    return [base + width * i + j for i in range(rows) for j in cols_of_row]


#: log key -> (row columns, per-sample shape)
_LOG_COLS = {
    "t": ([_R_T], ()),
    "p_n": _field(_R_X, plant_mod.PlantState, "p_n"),
    "v_n": _cols(_R_OUT + 3, (3,)),
    "eta": _cols(_R_OUT + 9, (3,)),
    "omega_b": _cols(_R_OUT + 21, (3,)),
    "r": _cols(_R_REF, (4,)),
    "q_sp": _field(_R_ADM, AdmittanceOutputs, "q_sp"),
    "q_sp_dot": _field(_R_ADM, AdmittanceOutputs, "q_sp_dot"),
    "w_hat": _field(_R_OBS, ObserverOutputs, "w_hat"),
    "f_T_n": _cols(_R_OUT + 24, (3,)),
    "xi": _field(_R_X, plant_mod.PlantState, "xi"),
    "s": ([_R_OUT + 61], ()),
    "delta": ([_R_OUT + 59], ()),
    "a_n": _cols(_R_OUT + 33, (3,)),
    "a_cmd": _field(_R_POS, PositionOutputs, "a_cmd"),
    "omega": _cols(_R_OUT + 45, (8,)),
    "omega_cmd": _field(_R_ALLOC, AllocationOutputs, "w_cmd"),
    "p_meas": _cols(_R_MEAS + 0, (3,)),       # the measurement (ftx8_sim.sensor layout N_TRUTH)
    "w_meas": _cols(_R_MEAS + 13, (8,)),
    "f_s_b": _cols(_R_MEAS + 21, (3,)),
}
_POS_TH = _R_POS + PositionOutputs.LAYOUT["theta"][0]       # theta (3 x 7) used at t_k
_TH_ROWS, _TH_W = PositionOutputs.LAYOUT["theta"][2]
#: ChainOutputs internals (the extra log keys) -> (row columns, per-sample shape)
_EXTRA_COLS = {
    "psi_sp": ([_R_ADM + ADM_Q_SP + 3], ()),
    "u_b_cmd": _field(_R_ATT, AttitudeOutputs, "u_b_cmd"),
    "f_r_cmd": _field(_R_ALLOC, AllocationOutputs, "f_r_cmd"),
    **{name: _field(_R_ADM, AdmittanceOutputs, name)
       for name in ("K_q1", "K_q2", "K_qr", "K_qd", "a1", "a0", "b", "M_hat", "C_hat", "K_hat", "e_m", "V_m",
                    "V_c")},
    "K_x": (_theta_cols(_POS_TH, _TH_ROWS, (0, 1), _TH_W), (_TH_ROWS, 2)),
    "K_r": (_theta_cols(_POS_TH, _TH_ROWS, (2,), _TH_W), (_TH_ROWS,)),
    "Theta": (_theta_cols(_POS_TH, _TH_ROWS, (3, 4, 5), _TH_W), (_TH_ROWS, 3)),
    "K_d": (_theta_cols(_POS_TH, _TH_ROWS, (6,), _TH_W), (_TH_ROWS,)),
    "e_p": _field(_R_POS, PositionOutputs, "e_p"),
    "V_p": _field(_R_POS, PositionOutputs, "V_p"),
    "x_ref_p": _field(_R_POS, PositionOutputs, "x_ref"),
    "w_hat_raw": _field(_R_OBS, ObserverOutputs, "w_hat_raw"),
}
_METRIC_KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


@njit
def fused_steps(k0, k1, n, dt, RC, EV, pK, pB, pGk, X, is_aa, KV, O, FX, A, P, T, sens, SH, SK, SN, SP, Y, cols, L):
    """Steps k0 .. k1 - 1 of a scenario of n samples, compiled end to end: plant outputs, sensor
    model (if ``sens``), reference (``trajectory_kernel``: the approach ``RC``, or the excitation
    ``EV`` when not empty), the controller chain (``ftx8_control.chain.chain_kernel``'s
    twelve lines, written out here for speed: see its docstring; the constants ``is_aa, KV`` of
    ``chain.kernel_consts``) and the plant step, each through its block's
    kernel; row k of ``L`` gets the step's quantities at ``cols`` (layout ``_R_*``). The chain's
    buffer ``B`` and its offsets are ``ftx8_control.chain``'s (``B_*``), declared there once. The
    states X (plant: ``PlantState.S``, then t at 27), O (observer), FX (FA) or A (AA), P (position), T
    (attitude), the sensor's delay ring SH and step count SK are updated in place; Y (24,
    ``ftx8_sim.sensor.N_TRUTH`` layout) is the measurement the chain gets: the sensor's output
    (draws SN[k]; a step the sensor already took, step 0 for chain_init, is not taken again) or,
    sensor off, the true state (f NaN). Returns -1, or the step whose plant clock left the k dt
    grid (a bug), or -2 - k when a kernel met a non-finite input at step k."""
    ref = np.empty(_N_REF)
    B = np.empty(B_SIZE)              # chain_kernel's buffer (ftx8_control.chain: B_* offsets)
    obs_out = np.empty(_N_PLANT_OUT)
    xbuf = np.empty(28)
    row = np.empty(_ROW)
    truth = np.empty(24)
    ncol = cols.shape[0]
    # the chain (ftx8_control.chain.chain_kernel's order and buffer), its constants viewed once per call
    (oC, oLam, oP, faR, fa_extra, aaR, aaB, aaG, pKC, pbands, pLam, pgx, aC, aP, agains, Lam, Lpinv, WLam, W,
     AL) = kv_views(KV)
    ob, pb, tb = B[B_OBS:B_ADM], B[B_POS:B_ATT], B[B_ATT:B_SIZE]
    fb, ab = B[B_ADM:B_ADM + FA_NB], B[B_ADM:B_ADM + AA_NB]
    w_hat, a_cmd, w_cmd = B[B_W_HAT:B_W_HAT_END], B[B_A_CMD:B_A_CMD_END], B[B_W_CMD:B_W_CMD_END]
    adm_out = B_AA_OUT if is_aa else B_FA_OUT
    adm = B[adm_out:adm_out + ADM_NOUT]
    for k in range(k0, k1):
        t = k * dt
        if X[27] != t:
            return k
        S = X[0:27]
        plant_outputs_kernel(t, S, pK, pGk, obs_out)
        if sens:
            if SK[0] == k:
                truth[0:6] = X[0:6]
                truth[6:9] = X[10:13]
                truth[9:13] = X[6:10]
                truth[13:21] = X[13:21]
                truth[21:24] = obs_out[27:30]
                sensor_kernel(SH, SK, truth, SN[k], SP, Y)
        else:
            Y[0:6] = X[0:6]
            Y[6:9] = X[10:13]
            Y[9:13] = X[6:10]
            Y[13:21] = X[13:21]
            Y[21:24] = np.nan
        trajectory_kernel(t, RC, EV, ref)
        p_n, v_b, om, q, w = Y[0:3], Y[3:6], Y[6:9], Y[9:13], Y[13:21]
        ok = observer_kernel(oC, oLam, oP, O, t, v_b, om, q, w, dt, ob)
        if is_aa:
            ok &= aa_kernel(aaR, aaB, aaG, A, ref[0:4], ref[4:8], ref[8:12], w_hat, dt, ab)
        else:
            ok &= fa_kernel(faR, FX, ref[0:4], ref[4:8], ref[8:12], w_hat, fa_extra, fb)
        q_sp = adm[ADM_Q_SP:ADM_Q_SP_END]
        ok &= position_kernel(pKC, pbands, pLam, pgx, P, q_sp[0:3], p_n, v_b, q, w, dt, pb)
        ok &= attitude_kernel(aC, aP, agains, Lam, Lpinv, WLam, W, AL, T, a_cmd, q_sp[3], q, om, dt, tb)
        if not ok:
            return -2 - k
        O[:] = B[B_OBS:B_OBS_OUT]
        if is_aa:
            A[:] = B[B_ADM:B_AA_OUT]
        else:
            FX[:] = B[B_ADM:B_FA_OUT]
        P[:] = B[B_POS:B_POS_OUT]
        T[:] = B[B_ATT:B_ATT_OUT]
        row[_R_T] = t
        row[_R_X:_R_OUT] = S
        row[_R_OUT:_R_REF] = obs_out
        row[_R_REF:_R_OBS] = ref
        row[_R_OBS:_R_ADM] = B[B_OBS_OUT:B_ADM]
        row[_R_ADM:_R_POS] = adm
        row[_R_POS:_R_ATT] = B[B_POS_OUT:B_ATT]
        row[_R_ATT:_R_MEAS] = B[B_ATT_OUT:B_SIZE]      # attitude outputs, then the allocation's (_R_ALLOC)
        row[_R_MEAS:_ROW] = Y
        for j in range(ncol):
            L[k, j] = row[cols[j]]
        if k < n - 1:
            if not plant_step_kernel(X[27], S, w_cmd, dt, pK, pB, pGk, xbuf):
                return -2 - k
            X[:] = xbuf
    return -1


def _pack_fused(sc, pp, cp, x, cs):
    """The constants and initial states of :func:`fused_steps` from a plant state and chain_init."""
    dt = sc.dt
    c = pp._derived.coeffs(pp, dt / pp.substeps)
    X = np.concatenate([x.S, [x.t]]).astype(float)
    is_aa, KV = chain_mod.kernel_consts(cs, cp)
    adm = cs.admittance
    FX, A = (np.zeros(FA_NS), adm.S.copy()) if is_aa else (adm.S.copy(), np.zeros(AA_NS))
    return (*trajectory_vectors(sc.reference), c.K, c.B, c.Gk, X, is_aa, KV, cs.observer.S.copy(), FX, A,
            cs.position.S.copy(), cs.attitude.S.copy())


def run(case: str = "yb", controller: str = "aa", alpha: float | None = None, *, log: bool = False,
        config_dir=None, progress=None, plant_config_dir=None, log_internals: bool = True, **overrides):
    """Run one scenario by name: :func:`simulate` of :func:`load` ``(case, controller, alpha,
    config_dir, plant_config_dir=..., **overrides)``; ``overrides`` go to the scenario (e.g.
    ``t_end=14.0``). Returns ``(record, log_dict_or_None)``."""
    return simulate(load(case, controller, alpha, config_dir, plant_config_dir=plant_config_dir, **overrides),
                    log=log, progress=progress, log_internals=log_internals)


def simulate(params: RunParams, *, log: bool = False, progress=None, log_internals: bool = True):
    """Run the loaded scenario ``params`` (:class:`RunParams`). Returns ``(record, log_dict_or_None)``.

    ``record`` = {"case", "controller", "alpha", "MAE_a", "F_max", "F_MA", "xi_max", "t_c", "wall_s",
    "sim_s"} (SI). ``progress(t, t_end)`` is called about once per simulated second.
    ``log_internals=False`` leaves the adapted parameters, errors and Lyapunov values out of the log
    (LOG_DOC's fixed keys only). ``wall_s`` is the loop's wall time (set-up and compilation
    excluded).
    """
    sc, pp, cp, sp = params.scenario, params.plant, params.chain, params.sensor
    controller = cp.controller
    dt = sc.dt
    n = int(round(sc.t_end / dt)) + 1
    x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    ss = sensor_mod.sensor_init(sp)
    if sp.enabled:   # the whole run's draws at once: numpy gives the stream of n draws of 23 (sensor doc)
        draws = ss.rng.standard_normal((n, sensor_mod.N_DRAWS))
        _, y0 = sensor_mod.sensor_step(ss, x, sp, plant_mod.outputs(x, pp).w_e_b[:3], draws=draws[0])
    else:
        draws, y0 = np.zeros((1, sensor_mod.N_DRAWS)), x
    cs = chain_mod.chain_init(cp, measure(y0), reference(0.0, sc.reference))
    keys = list(LOG_DOC) if log else list(_METRIC_KEYS)
    spec = {k: _LOG_COLS[k] for k in keys if k in _LOG_COLS}
    if log and log_internals:
        spec.update(_EXTRA_COLS)
    cols = np.array([c for cs_, _ in spec.values() for c in cs_], dtype=np.int64)
    L = np.empty((n, len(cols)))
    Y = np.empty(sensor_mod.N_TRUTH)
    if sp.enabled:
        Y[0:3], Y[3:6], Y[6:9], Y[9:13], Y[13:21], Y[21:24] = y0.p_n, y0.v_b, y0.omega_b, y0.q, y0.w, y0.f_s_b
    args = (*_pack_fused(sc, pp, cp, x, cs), sp.enabled, ss.hist, ss.k, draws,
            cached_vector(sp, sensor_mod.params_vector), Y)
    every = max(1, int(round(1.0 / dt)))
    fused_steps(0, 0, n, dt, *args, cols, L)     # compiles or loads the cached code: not timed
    wall0 = time.perf_counter()
    for k0 in range(0, n, every):
        k1 = min(n, k0 + every)
        if progress is not None:
            progress(k0 * dt, sc.t_end)
        status = fused_steps(k0, k1, n, dt, *args, cols, L)
        if status == -1:
            continue
        if status >= 0:
            raise RuntimeError(f"plant clock {args[5][27]!r} left the step grid at k = {status}")
        raise FloatingPointError(f"{sc.name} {controller}: a block met a non-finite input at step "
                                 f"k = {-2 - status} (t = {(-2 - status) * dt:.3f} s)")
    wall = time.perf_counter() - wall0
    arrays = {}
    j = 0
    for key, (c_, shape) in spec.items():
        arrays[key] = L[:, j:j + len(c_)].reshape((n, *shape)).copy()
        j += len(c_)
    m = compute_metrics(arrays["t"], arrays["a_n"], arrays["p_n"], arrays["q_sp"], arrays["f_T_n"],
                        arrays["xi"], pp.arm)
    record = dict(case=sc.name, controller=controller, alpha=float(sc.alpha), **m,
                  wall_s=float(wall), sim_s=float(sc.t_end))
    for key in ("MAE_a", "F_max", "F_MA", "xi_max"):
        if not math.isfinite(record[key]):
            record[key] = float("nan")
    if not log:
        return record, None
    return record, arrays
