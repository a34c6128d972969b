#!/usr/bin/env python3
"""Cost of the controller chain per 1 ms step (us), per block and in total; plus chain + plant.

Runs each block on a hover measurement, the chain on it, and the chain closed around the plant
(``ftx8_sim.plant`` when it exists), and reports the median cost per step over ``--steps`` steps.
The machine is shared, so timings are noisy: ``--repeat N`` runs everything N times and keeps the
lowest median of each line (the least disturbed run); the load average is printed beside it.

    .venv/bin/python scripts/bench/bench_control.py [--steps 3000] [--controller aa] [--repeat 3] [--before DIR]

``--before DIR`` repeats the measurement on another checkout (scripts/bench/benchlib.py) and prints both.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))   # scripts/bench/benchlib.py, also under runpy
from benchlib import add_before_args, child_figures, print_side_by_side  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _plant(vehicle_yaml: Path, sim_yaml: Path):
    try:
        from ftx8_sim import plant  # noqa: WPS433
    except ImportError:
        return None
    if not sim_yaml.exists():
        return None
    pp = plant.load_plant_params(vehicle_yaml, sim_yaml, a_b=np.array([0.0, 1.0, 0.0]), alpha=1.0,
                                 p_T0=np.array([1.0, 1.0, -1.0]))
    return plant, pp


def run(steps: int, controller: str, config_dir: Path) -> dict:
    from ftx8_control import admittance, attitude, observer, position
    from ftx8_control.chain import Measurement, Reference, chain_init, chain_step, load_chain_params
    from ftx8_control.vehicle import geometry_effectiveness, hover_rotor_speeds

    params = load_chain_params(config_dir / "vehicle.yaml", config_dir / "control.yaml", controller)
    vp = params.vehicle
    dt = 1e-3
    w_h = hover_rotor_speeds(vp, geometry_effectiveness(vp))
    z4 = np.zeros(4)
    meas = Measurement(0.0, np.zeros(3), np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), w_h)
    ref = Reference(z4.copy(), z4.copy(), z4.copy())
    state = chain_init(params, meas, ref, dt)
    # per block, on the hover measurement
    timers = {}
    st = state
    obs_in = observer.ObserverInputs(0.0, meas.v_b, meas.omega_b, meas.q, meas.w)
    adm_in = admittance.AdmittanceInputs(ref.r, ref.r_dot, ref.r_ddot, z4)
    pos_in = position.PositionInputs(np.zeros(3), meas.p_n, meas.v_b, meas.q, meas.w)
    att_in = attitude.AttitudeInputs(np.zeros(3), 0.0, meas.q, meas.omega_b)
    adm_step = admittance.fa_step if controller == "fa" else admittance.aa_step
    adm_par = params.fa if controller == "fa" else params.aa
    blocks = {
        "observer": (observer.observer_step, st.observer, obs_in, params.observer),
        "admittance_" + controller: (adm_step, st.admittance, adm_in, adm_par),
        "position": (position.position_step, st.position, pos_in, params.position),
        "attitude+allocation": (attitude.attitude_step, st.attitude, att_in, params.attitude),
    }
    for name, (fn, s, inp, par) in blocks.items():
        ts = np.empty(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            s, _ = fn(s, inp, par, dt)
            ts[k] = time.perf_counter() - t0
        timers[name] = float(np.median(ts) * 1e6)
    ts = np.empty(steps)
    s = state
    for k in range(steps):
        t0 = time.perf_counter()
        s, out = chain_step(s, meas, ref, params, dt)
        ts[k] = time.perf_counter() - t0
    timers["chain"] = float(np.median(ts) * 1e6)
    pl = _plant(config_dir / "vehicle.yaml", config_dir / "sim.yaml")
    if pl is not None:
        plant, pp = pl
        x = plant.initial_state(pp)
        s = state
        ts = np.empty(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            m = Measurement(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w)
            s, out = chain_step(s, m, ref, params, dt)
            x = plant.step(x, out.w_cmd, pp, dt)
            ts[k] = time.perf_counter() - t0
        timers["chain+plant"] = float(np.median(ts) * 1e6)
    return timers


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps per measurement (default 3000)")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--config", type=Path, default=ROOT / "config", help="config directory")
    ap.add_argument("--repeat", type=int, default=1, help="runs; the lowest median is kept (default 1)")
    add_before_args(ap)
    a = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    before = None
    if a.before is not None:
        before = child_figures(Path(__file__), ["--steps", str(a.steps), "--controller", a.controller,
                                                "--config", str(a.config), "--repeat", str(a.repeat)], a.before)
    timers = {}
    for _ in range(max(1, a.repeat)):
        for name, us in run(a.steps, a.controller, a.config).items():
            timers[name] = min(us, timers.get(name, float("inf")))
    if a.json_figures:
        print(json.dumps(timers))
        return 0
    print(f"load average {load0:.2f} -> {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cpus; "
          f"median of {a.steps} steps, best of {max(1, a.repeat)} runs, called from Python as a node does:")
    print_side_by_side(before, timers, "us/step")
    if "chain+plant" in timers:
        print(f"real-time factor at 1 ms (chain_step + plant.step from Python): {1000.0 / timers['chain+plant']:.1f}x"
              f"; targets: each block < 3 us, chain + plant < 10 us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
