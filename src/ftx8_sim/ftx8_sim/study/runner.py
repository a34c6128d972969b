"""One run of a study on a worker: config copies, the batch runner, the metrics and the flags.

:func:`run_task` is what every engine calls (Dask worker or process pool alike): it rebuilds the
nominal config directory from the shipped snapshot, writes the run's overridden copies into a
temporary directory, loads the run's scenario, plant, chain and sensor parameters from them once
(:func:`ftx8_sim.batch.params_for`), runs them (:func:`ftx8_sim.batch.simulate`: the same step
functions as the node graph; ``log=True`` without the adapted internals, for the flags) and returns
one flat record; the flags read the same loaded objects. It never raises: an exception is the
record's ``error`` (``type: message``), so a failing sample never stops the study.

Flags (not in the paper; computed from the run's log, the thresholds in the study's ``flags``):

* ``diverged``: the loop lost control: a non-finite state or command (the plant or a control block
  then refuses it and the run stops with that ``error``); after arrival (t >= T_arr) the position
  more than ``diverge_m`` from the compliant setpoint q_sp the position loop is given; at any time
  more than ``diverge_m`` outside the ball about the beam tip p_T0 that holds the start (the
  approach lags its quintic reference by up to about a metre by design: the position MRAC's
  reference model); or roll/pitch beyond ``tilt_rad``. ``e_p_max`` (m, |p_n - q_sp| after
  arrival) and ``tilt_max`` (rad) are the measured maxima.
* ``drift_max`` (m): the largest |q_sp - r| after arrival, how far the admittance moved the setpoint
  from the reference (FA: by f_hat / K, so a plant-mass error the observer reads as a contact force
  moves it by Delta m g / K, 0.7 m for +30 % at K = 4 N/m; not a loss of control, but the task is
  not done).
* ``force_limit``: the contact force reached the limit F_max,c of sim.yaml (eq. (9)'s clamp);
  ``force_limit_s``: the time it spent there (s).
* ``rotor_sat_s``: time (s) with at least one rotor command at w_min or w_max (vehicle.yaml).
* ``failsafe``: the rotor command was invalid (NaN/Inf or outside [0, 2 w_max], the simulator
  node's input guard) for more than 0.1 s in a row (its default hold): where the node graph would
  stop with exit code 4. The batch runner stops at the first non-finite command, so a run that
  stopped there is counted as failsafe too.
"""
from __future__ import annotations

import os
import shutil
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from ftx8_control.checks import BadInputError
from ftx8_sim import batch
from ftx8_sim.plant import PlantInputError
from ftx8_sim.scenario import load_scenario

from . import configs

__all__ = ["run_task", "warm", "blank_record", "METRICS", "FLAG_COLUMNS", "flags"]

#: the Section 4.1 metrics of the batch record
METRICS = ("MAE_a", "F_max", "F_MA", "xi_max")
FLAG_COLUMNS = ("diverged", "force_limit", "force_limit_s", "rotor_sat_s", "failsafe", "e_p_max", "tilt_max",
                "drift_max")
#: the simulator node's default input hold (scripts/launch.py --hold-s) before its failsafe
FAILSAFE_HOLD_S = 0.1


def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    d = np.diff(m)
    return int((np.flatnonzero(d == -1) - np.flatnonzero(d == 1)).max())


def flags(L: dict, pp, sc, limits: dict) -> dict:
    """The stability and safety flags of one run's log ``L`` (batch ``--log`` keys), plant ``pp``,
    scenario ``sc``."""
    vp = pp.vehicle
    dt = sc.dt
    p_n, r, q_sp = L["p_n"], L["r"][:, :3], L["q_sp"][:, :3]
    after = L["t"] >= sc.T_arr
    e_p = np.linalg.norm(p_n[after] - q_sp[after], axis=1) if after.any() else np.full(1, np.nan)
    drift = np.linalg.norm(q_sp[after] - r[after], axis=1) if after.any() else np.full(1, np.nan)
    p_T0 = np.asarray(sc.p_T0)
    radius = float(np.linalg.norm(np.asarray(sc.p_start) - p_T0)) + limits["diverge_m"]
    d_T = np.linalg.norm(p_n - p_T0, axis=1)
    outside = bool(not (np.nanmax(d_T) <= radius)) if np.isfinite(d_T).any() else True
    tilt = np.max(np.abs(L["eta"][:, :2]), axis=1)
    wc = L["omega_cmd"]
    finite = bool(np.isfinite(p_n).all() and np.isfinite(L["eta"]).all() and np.isfinite(L["omega"]).all())
    bad_cmd = ~np.isfinite(wc).all(axis=1) | (wc < 0.0).any(axis=1) | (wc > 2.0 * vp.w_max).any(axis=1)
    tol = 1e-9 * vp.w_max
    sat = (wc <= vp.w_min + tol).any(axis=1) | (wc >= vp.w_max - tol).any(axis=1)
    F = np.linalg.norm(L["f_T_n"], axis=1)
    Fmax = pp.contact.F_max_c
    at_limit = F >= Fmax * (1.0 - 1e-9)
    e_max = float(np.nanmax(e_p)) if np.isfinite(e_p).any() else float("nan")
    far = bool(after.any() and not (e_max <= limits["diverge_m"]))
    t_max = float(np.nanmax(tilt)) if np.isfinite(tilt).any() else float("nan")
    return dict(
        diverged=bool(not finite or outside or far or not (t_max <= limits["tilt_rad"])),
        force_limit=bool(at_limit.any()), force_limit_s=float(at_limit.sum() * dt),
        rotor_sat_s=float(sat.sum() * dt), failsafe=bool(_longest_run(bad_cmd) * dt > FAILSAFE_HOLD_S),
        e_p_max=e_max, tilt_max=t_max,
        drift_max=float(np.nanmax(drift)) if np.isfinite(drift).any() else float("nan"))


def _blank() -> dict:
    out = {m: float("nan") for m in METRICS}
    out.update(t_c_start=float("nan"), t_c_end=float("nan"), sim_s=float("nan"))
    out.update(dict.fromkeys(FLAG_COLUMNS))
    return out


def warm() -> None:
    """Load what a run needs, imports and compiled code, by a 10-step run of the nominal y_b FA
    scenario (an engine calls it once per worker before the first run)."""
    batch.run("yb", "fa", 1.0, log=True, log_internals=False, t_end=0.01)


def blank_record(task: dict, error: str) -> dict:
    """The record of a run that produced nothing (NaN metrics, unknown flags) with its ``error``."""
    rec = _blank()
    rec.update(alpha=task["alpha"], error=error)
    return rec


def run_task(task: dict, ctx: dict) -> dict:
    """Run one study run. ``task``: one entry of :func:`ftx8_sim.study.sampling.runs`; ``ctx``:
    ``files`` (config snapshot), ``t_end``, ``flags`` (thresholds), ``effective`` ([config key,
    column] pairs whose plant and controller values to report as ``<column>.plant`` / ``.chain``:
    the values in the files each side reads, :func:`.configs.file_values`). Returns ``{"run", "record", "wall_s", "worker"}``."""
    t0 = time.perf_counter()
    rec = _blank()
    rec["error"] = None
    over = dict(task["scenario"])
    if ctx.get("t_end") is not None:
        over["t_end"] = ctx["t_end"]
    work = Path(tempfile.mkdtemp(prefix=f"ftx8-run-{task['run']}-"))
    try:
        base = configs.materialise(ctx["files"])
        cfg, plant_cfg = configs.run_dirs(base, work, task["common"], task["plant"])
        sc = load_scenario(task["case"], alpha=task["alpha"], config_dir=cfg, **over)
        rec["alpha"] = float(sc.alpha)
        for key, col in ctx.get("effective", ()):
            rec[f"{col}.plant"], rec[f"{col}.chain"] = configs.file_values(key, sc, cfg, plant_cfg)
        rp = batch.params_for(sc, task["controller"], cfg, plant_config_dir=plant_cfg)
        r, L = batch.simulate(rp, log=True, log_internals=False)
        for m in METRICS:
            rec[m] = float(r[m])
        rec["t_c_start"], rec["t_c_end"] = (float(x) for x in r["t_c"])
        rec["sim_s"] = float(r["sim_s"])
        rec.update(flags(L, rp.plant, sc, dict(ctx["flags"])))
    except (PlantInputError, BadInputError) as exc:  # the loop produced NaN/Inf: it blew up
        rec["error"] = f"{type(exc).__name__}: {exc}"
        if "w_cmd" in str(exc) or "allocation" in str(exc):
            rec["failsafe"] = True
        rec["diverged"] = True
    except Exception as exc:  # recorded; the study goes on
        rec["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(work, ignore_errors=True)
    rec.setdefault("alpha", task["alpha"])
    if rec["error"] is not None and len(rec["error"]) > 600:
        rec["error"] = rec["error"][:600] + " ..."
    return dict(run=task["run"], record=rec, wall_s=time.perf_counter() - t0,
                worker=f"{socket.gethostname()}:{os.getpid()}")
