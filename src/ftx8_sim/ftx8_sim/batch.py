"""One Section 4 scenario in one process, through the same step functions the node graph runs.

Data flow per 1 ms step k (docs/architecture.md), identical to the lock-step graph:

    x_k --sensor--> y_k --measure--> Measurement(p_n, v_b, omega_b, q, w)   (what the simulator node
                                                   publishes; ftx8_sim.sensor: y_k = x_k unless enabled)
    r_k = reference(t_k)                                         (quintic approach, then hold)
    chain_step: observer -> admittance (FA | AA) -> position MRAC -> attitude/allocation -> w_cmd_k
    x_{k+1} = plant.step(x_k, w_cmd_k, params, dt)

The truth needed by the metrics (contact force, beam deformation, arm axis) is read from
``plant.outputs(x_k)`` at the same sample as the setpoint computed from x_k.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ftx8_sim import plant as plant_mod
from ftx8_sim import sensor as sensor_mod
from ftx8_sim.metrics import compute_metrics
from ftx8_sim.scenario import load_scenario

from ftx8_control import chain as chain_mod
from ftx8_control.reference import reference

__all__ = ["setup", "measure", "run", "LOG_DOC"]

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


def setup(case: str, controller: str, alpha: float | None = None, config_dir=None, *,
          plant_config_dir=None, **overrides):
    """(scenario, plant params, chain params) for one run, loaded strictly from ``config/``.

    ``plant_config_dir`` (default: ``config_dir``) is where the *plant* reads the scenario's vehicle
    and sim files, so a plant-model error study (``ftx8_sim.sweep``) can give the plant other
    values than the controllers, which always read ``config_dir``.
    """
    sc = load_scenario(case, alpha=alpha, config_dir=config_dir, **overrides)
    pdir = config_dir if plant_config_dir is None else plant_config_dir
    pp = plant_mod.load_plant_params(sc.path("vehicle_file", pdir), sc.path("sim_file", pdir),
                                     a_b=sc.a_b, alpha=sc.alpha, p_T0=sc.p_T0)
    cp = chain_mod.load_chain_params(sc.path("vehicle_file", config_dir),
                                     sc.path("control_file", config_dir), controller)
    return sc, pp, cp


def measure(x) -> "chain_mod.Measurement":
    """What the simulator publishes (odometry + rotor speeds) of a plant state or of the sensor
    model's output (``ftx8_sim.sensor.SensorOutputs``: the same field names)."""
    return chain_mod.Measurement(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w)  # positional: field order t, p_n, v_b, omega_b, q, w


def _extra_fields(out) -> list[str]:
    """ChainOutputs fields logged besides the fixed ones (adapted parameters, errors, Lyapunov)."""
    fixed = {"w_hat", "q_sp", "q_sp_dot", "q_sp_ddot", "a_cmd", "w_cmd"}
    names = []
    for f in dataclasses.fields(out):
        if f.name in fixed:
            continue
        v = getattr(out, f.name)
        if v is None or isinstance(v, (str, bool)):
            continue
        if isinstance(v, (float, int, np.floating, np.ndarray)):
            names.append(f.name)
    return names


def run(case: str = "yb", controller: str = "aa", alpha: float | None = None, *, log: bool = False,
        config_dir=None, progress=None, plant_config_dir=None, log_internals: bool = True, **overrides):
    """Run one scenario. Returns ``(record, log_dict_or_None)``.

    ``record`` = {"case", "controller", "alpha", "MAE_a", "F_max", "F_MA", "xi_max", "t_c", "wall_s",
    "sim_s"} (SI). ``overrides`` go to the scenario (e.g. ``t_end=14.0``). ``progress(t, t_end)`` is
    called about once per simulated second. ``plant_config_dir``: see :func:`setup`.
    ``log_internals=False`` leaves the adapted parameters, errors and Lyapunov values out of the log
    (LOG_DOC's fixed keys only; about 1 s less per 40-s run, for callers that only plot those).
    """
    sc, pp, cp = setup(case, controller, alpha, config_dir, plant_config_dir=plant_config_dir, **overrides)
    dt = sc.dt
    n = int(round(sc.t_end / dt)) + 1
    x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    sp = sensor_mod.load_sensor_params(sc.path("sim_file", plant_config_dir or config_dir))
    ss = sensor_mod.sensor_init(sp)
    nan3 = np.full(3, np.nan)

    def sense(x):
        nonlocal ss
        f_e_b = plant_mod.outputs(x, pp).w_e_b[:3] if sp.enabled else None
        ss, y = sensor_mod.sensor_step(ss, x, sp, f_e_b)
        return y
    y = sense(x)
    ref_p = sc.reference  # the controllers' reference parameters of this scenario
    cs = chain_mod.chain_init(cp, measure(y), reference(0.0, ref_p))

    keep = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")
    T = {k: [] for k in (LOG_DOC if log else keep)}
    extra: dict[str, list] = {}
    wall0 = time.perf_counter()
    every = max(1, int(round(1.0 / dt)))
    for k in range(n):
        t = k * dt
        if x.t != t:  # plant.step keeps t on the k*dt grid; anything else is a bug, not drift
            raise RuntimeError(f"plant clock {x.t!r} left the step grid at k = {k} (t = {t!r})")
        ref = reference(t, ref_p)
        if k > 0:
            y = sense(x)      # step 0's measurement was taken for chain_init
        cs, co = chain_mod.chain_step(cs, measure(y), ref, cp, dt)
        T["t"].append(t)
        T["p_n"].append(x.p_n)
        T["q_sp"].append(co.q_sp)
        T["xi"].append(x.xi)
        if log:
            o = plant_mod.outputs(x, pp)
            T["f_T_n"].append(o.f_T_n)
            T["a_n"].append(o.a_n)
        else:  # the metrics need only these two of the truth: about half the cost of outputs()
            f_T_n, a_n = plant_mod.contact_truth(x, pp)
            T["f_T_n"].append(f_T_n)
            T["a_n"].append(a_n)
        if log:
            T["v_n"].append(o.v_n)
            T["eta"].append(o.eta)
            T["omega_b"].append(o.omega_b)
            T["r"].append(ref.r)
            T["q_sp_dot"].append(co.q_sp_dot)
            T["w_hat"].append(co.w_hat)
            T["s"].append(o.s)
            T["delta"].append(o.delta)
            T["a_cmd"].append(co.a_cmd)
            T["omega"].append(o.w)
            T["omega_cmd"].append(co.w_cmd)
            T["p_meas"].append(y.p_n)
            T["w_meas"].append(y.w)
            T["f_s_b"].append(nan3 if y.f_s_b is None else y.f_s_b)
            if k == 0 and log_internals:
                extra = {name: [] for name in _extra_fields(co)}
            for name, buf in extra.items():
                buf.append(np.array(getattr(co, name), dtype=float))
        if progress is not None and k % every == 0:
            progress(t, sc.t_end)
        if k < n - 1:
            x = plant_mod.step(x, co.w_cmd, pp, dt)
    wall = time.perf_counter() - wall0

    arrays = {k: np.array(v, dtype=float) for k, v in T.items()}
    m = compute_metrics(arrays["t"], arrays["a_n"], arrays["p_n"], arrays["q_sp"], arrays["f_T_n"],
                        arrays["xi"], pp.arm)
    record = dict(case=sc.name, controller=controller, alpha=float(sc.alpha), **m,
                  wall_s=float(wall), sim_s=float(sc.t_end))
    for key in ("MAE_a", "F_max", "F_MA", "xi_max"):
        if not math.isfinite(record[key]):
            record[key] = float("nan")
    if not log:
        return record, None
    arrays.update({name: np.array(buf) for name, buf in extra.items()})
    return record, arrays
