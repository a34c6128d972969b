"""One Section 4 scenario on the MuJoCo plant in one process: the controllers' step functions and MuJoCo.

The in-process twin of :func:`ftx8_sim.batch.run` (the same scenario, chain and metrics, the same
record), with MuJoCo (:class:`ftx8_sim.mujoco.world.MujocoWorld`) in place of our plant. Per 1 ms
step k, in the node graph's data-flow order (docs/architecture.md)::

    y_k = world.measurement()            (p_n, v_b, omega_b, q, w: MuJoCo's state, the true one)
    r_k = reference(t_k)
    chain_step: observer -> admittance (FA | AA) -> position MRAC -> attitude/allocation -> w_cmd_k
    world.step(w_cmd_k)                  (substeps MuJoCo steps; only MuJoCo integrates)

The metrics' truth is MuJoCo's: the contact force from ``mj_contactForce`` projected on a_n, the
beam-tip deformation of MuJoCo's beam. The sensor model is not applied (the paper's simulation
measures the true state; ``sim.yaml: sensor: enabled`` must be false, else an error).

``simulate.py --plant mujoco [--beam tip|elastic] [--mjcf-out FILE]`` calls
:func:`run_mujoco` with the script's case, controller, alpha, config_dir and overrides (``t_end``);
it returns ``(record, log)`` like ``batch.run`` (record keys ``metrics.RECORD_KEYS`` plus ``plant``
= "mujoco" and ``beam``; log keys of ``batch.LOG_DOC`` except the sensor's, p_meas = p_n, w_meas =
omega, f_s_b NaN).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ftx8_control.chain import chain_init, chain_step
from ftx8_control.chain import Reference
from ftx8_control.reference import reference, reference_kernel, reference_vector
from ftx8_interfaces_py.config import ConfigError
from ftx8_sim import sensor as sensor_mod
from ftx8_sim.batch import setup
from ftx8_sim.metrics import compute_metrics

from .mjcf import BEAMS, load_mujoco_params
from .world import MujocoWorld

__all__ = ["run_mujoco", "make_world", "write_mjcf", "MUJOCO_FILE"]

#: the MuJoCo settings file, relative to the config directory
MUJOCO_FILE = "mujoco.yaml"


def make_world(sc, pp, beam: str = "tip", config_dir=None, mjcf_out=None) -> MujocoWorld:
    """The scenario's :class:`MujocoWorld` from the loaded scenario ``sc`` and plant params ``pp``
    (``batch.setup``), with ``mujoco.yaml`` of ``config_dir`` (default: the scenario's)."""
    if beam not in BEAMS:
        raise ConfigError(f"beam = {beam!r}: expected one of {list(BEAMS)}")
    path = sc.path("sim_file", config_dir).with_name(MUJOCO_FILE)
    mjp = load_mujoco_params(path)
    return MujocoWorld(pp, sc.p_start, sc.psi0, sc.dt, mjp, beam, mjcf_out=mjcf_out)


def run_mujoco(case: str = "yb", controller: str = "aa", alpha: float | None = None, *, beam: str = "tip",
               log: bool = False, config_dir=None, progress=None, mjcf_out=None, **overrides):
    """Run one scenario on MuJoCo. Returns ``(record, log_dict_or_None)`` (module doc).

    ``case``, ``controller``, ``alpha``, ``config_dir``, ``overrides`` (e.g. ``t_end=14.0``) as in
    ``batch.run``; ``beam`` "tip" | "elastic"; ``mjcf_out`` a path for the generated MJCF;
    ``progress(t, t_end)`` about once per simulated second. ``wall_s``: the loop's wall time (model
    generation excluded).
    """
    sc, pp, cp = setup(case, controller, alpha, config_dir, **overrides)
    sp = sensor_mod.load_sensor_params(sc.path("sim_file", config_dir))
    if sp.enabled:
        raise ConfigError(f"{sc.path('sim_file', config_dir)}: sensor.enabled = true: the MuJoCo plant runs "
                          f"with the true state only (set it false)")
    world = make_world(sc, pp, beam, config_dir, mjcf_out)
    dt = sc.dt
    n = int(round(sc.t_end / dt)) + 1
    cs = chain_init(cp, world.measurement(), reference(0.0, sc.reference), dt)
    keys = ("t", "p_n", "v_n", "eta", "omega_b", "r", "q_sp", "q_sp_dot", "w_hat", "f_T_n", "xi", "s", "delta",
            "a_n", "a_cmd", "omega", "omega_cmd")
    shapes = {"t": (), "r": (4,), "q_sp": (4,), "q_sp_dot": (4,), "w_hat": (4,), "s": (), "delta": (),
              "omega": (8,), "omega_cmd": (8,)}
    L = {k: np.empty((n, *shapes.get(k, (3,)))) for k in keys}
    every = max(1, int(round(1.0 / dt)))
    RC = reference_vector(sc.reference)
    wall0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        if progress is not None and k % every == 0:
            progress(t, sc.t_end)
        y = world.measurement()
        tr = world.truth()
        rb = np.empty(12)
        reference_kernel(t, RC, rb)      # reference(t, sc.reference), as the batch runner calls it
        ref = Reference(rb[0:4], rb[4:8], rb[8:12])
        cs, out = chain_step(cs, y, ref, cp, dt)
        R = world.rotation()
        L["t"][k] = t
        L["p_n"][k] = y.p_n
        L["v_n"][k] = R @ y.v_b
        L["eta"][k] = (math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                       math.atan2(R[1, 0], R[0, 0]))
        L["omega_b"][k] = y.omega_b
        L["r"][k] = ref.r
        L["q_sp"][k] = out.q_sp
        L["q_sp_dot"][k] = out.q_sp_dot
        L["w_hat"][k] = out.w_hat
        L["f_T_n"][k] = tr.f_T_n
        L["xi"][k] = tr.xi
        L["s"][k] = tr.s
        L["delta"][k] = tr.delta
        L["a_n"][k] = tr.a_n
        L["a_cmd"][k] = out.a_cmd
        L["omega"][k] = y.w
        w_cmd = np.array(out.w_cmd, dtype=float)
        L["omega_cmd"][k] = w_cmd
        if k < n - 1:
            world.step(w_cmd)
    wall = time.perf_counter() - wall0
    m = compute_metrics(L["t"], L["a_n"], L["p_n"], L["q_sp"], L["f_T_n"], L["xi"], pp.arm)
    record = dict(case=sc.name, controller=controller, alpha=float(sc.alpha), **m, wall_s=float(wall),
                  sim_s=float(sc.t_end), plant="mujoco", beam=beam)
    for key in ("MAE_a", "F_max", "F_MA", "xi_max"):
        if not math.isfinite(record[key]):
            record[key] = float("nan")
    if not log:
        return record, None
    L["p_meas"] = L["p_n"].copy()
    L["w_meas"] = L["omega"].copy()
    L["f_s_b"] = np.full((n, 3), np.nan)
    return record, L


def write_mjcf(case: str, beam: str, path, alpha: float | None = None, config_dir=None) -> Path:
    """Write the scenario's MJCF (``--mjcf-out FILE`` without a run)."""
    sc, pp, _ = setup(case, "aa", alpha, config_dir)
    make_world(sc, pp, beam, config_dir, mjcf_out=path)
    return Path(path)
