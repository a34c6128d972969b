#!/usr/bin/env python3
"""Cost of the FT-X8 plant per 1 ms step (ftx8_sim.plant.step, and outputs()), in microseconds.

Runs the plant in the hold phase of the Section 4 y_b case with the arm tip in contact (the vehicle thrusts
1 N into the beam, so the contact path is exercised on every step), and in free flight before T1. Prints the
median over ``--repeats`` runs of ``--steps`` steps each (and the minimum, the least disturbed run on a
shared machine). The closed loop must run at 20x real time, so the plant is compiled: target under 3 us per
call from Python; the step kernel inside a compiled loop is printed too (what the fused batch loop pays).

    .venv/bin/python scripts/bench/bench_plant.py [--steps 3000] [--repeats 7] [--case yb|zb] [--before DIR]
``--before DIR`` repeats the measurement on another checkout (scripts/bench/benchlib.py) and prints both.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ftx8_sim.plant import initial_state, load_plant_params, outputs, step

sys.path.insert(0, str(Path(__file__).resolve().parent))   # scripts/bench/benchlib.py, also under runpy
from benchlib import add_before_args, child_figures, print_side_by_side  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
AXES = {"yb": (0.0, 1.0, 0.0), "zb": (0.0, 0.0, 1.0)}


def _replace(x, **values):
    """A plant state with some pieces changed (flat states; dataclass fields in older checkouts:
    ``--before`` runs this script on an older checkout)."""
    try:
        from ftx8_control import flat
    except ImportError:
        return dataclasses.replace(x, **values)
    return flat.replace(x, **values)


def _speeds_for(pp, wrench) -> np.ndarray:
    f = np.clip(np.linalg.pinv(pp.G) @ np.asarray(wrench, float), pp.vehicle.f_min, pp.vehicle.f_max)
    return np.sqrt(f / pp.vehicle.k_f)


def bench(case: str = "yb", steps: int = 3000, repeats: int = 7, dt: float = 1e-3) -> dict:
    """Median and minimum cost (us per step) of step(), outputs() and both, in contact and in free flight."""
    pp = load_plant_params(ROOT / "config" / "vehicle.yaml", ROOT / "config" / "sim.yaml",
                           a_b=AXES[case], alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    vp = pp.vehicle
    F = 1.0  # N pushed along a_b into the beam: near the static equilibrium of the contact
    a = np.array(AXES[case])
    w_contact = _speeds_for(pp, [F * a[0], F * a[1], F * a[2] - vp.mass * vp.g, 0, 0, 0])
    t_hold = pp.arm.T1 + pp.arm.T_ramp
    K = pp.alpha * np.array(pp.beam.K_B)
    xi = F * a / K  # beam statically deflected by F, arm tip penetrating by F / k_c
    p0 = np.array(pp.p_T0) + xi + (F / pp.contact.k_c - pp.arm.s_star) * a
    x_contact = _replace(initial_state(pp, p_n0=p0), t=round(t_hold / dt) * dt, xi=xi)
    x_free = initial_state(pp, p_n0=(0.0, 0.0, -1.0))
    step(x_free, x_free.w, pp, dt)  # warm-up: builds the per-dt constants (matrix exponentials)
    res: dict = {}
    for label, x0, w in (("contact", x_contact, w_contact), ("free", x_free, x_free.w)):
        t_step, t_out, t_both, in_contact = [], [], [], 0
        for _ in range(repeats):
            x = x0
            t0 = time.perf_counter()
            for _ in range(steps):
                x = step(x, w, pp, dt)
            t_step.append((time.perf_counter() - t0) / steps * 1e6)
            t0 = time.perf_counter()
            for _ in range(steps):
                o = outputs(x, pp)
            t_out.append((time.perf_counter() - t0) / steps * 1e6)
            x = x0
            t0 = time.perf_counter()
            n_c = 0
            for _ in range(steps):
                o = outputs(x, pp)
                n_c += o.f_T_n.any()
                x = step(x, w, pp, dt)
            t_both.append((time.perf_counter() - t0) / steps * 1e6)
            in_contact = n_c / steps
        res[label] = dict(step=(statistics.median(t_step), min(t_step)),
                          outputs=(statistics.median(t_out), min(t_out)),
                          both=(statistics.median(t_both), min(t_both)), contact_fraction=in_contact)
    return res


def compiled_loop_us(case: str = "yb", steps: int = 3000, repeats: int = 7, dt: float = 1e-3):
    """Median cost (us) of the plant's step kernel inside a compiled loop (what the fused batch loop
    pays per step), in contact; None for a tree without the kernel (the --before run)."""
    try:
        from ftx8_sim.plant import _plant_kernel_loop  # noqa: F401 (present only in the compiled core)
    except ImportError:
        return None
    pp = load_plant_params(ROOT / "config" / "vehicle.yaml", ROOT / "config" / "sim.yaml",
                           a_b=AXES[case], alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    x0 = initial_state(pp, p_n0=(1.0, 1.0 - pp.arm.s_star, -1.0))
    t = round((pp.arm.T1 + pp.arm.T_ramp) / dt) * dt
    c = pp._derived.coeffs(pp, dt / pp.substeps)
    X = np.concatenate([x0.p_n, x0.v_b, x0.q, x0.omega_b, x0.w, x0.xi, x0.xi_dot, [t]])
    _plant_kernel_loop(X.copy(), x0.w, dt, c.K, c.B, c.Gk, 10)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _plant_kernel_loop(X.copy(), x0.w, dt, c.K, c.B, c.Gk, steps)
        out.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps per repeat (default 3000)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats; the median is reported (default 7)")
    ap.add_argument("--case", choices=sorted(AXES), default="yb", help="contact-arm axis (default yb)")
    add_before_args(ap)
    a = ap.parse_args(argv)
    if a.steps < 1 or a.repeats < 1:
        ap.error("--steps and --repeats must be >= 1")
    before = None
    if a.before is not None:
        before = child_figures(Path(__file__), ["--steps", str(a.steps), "--repeats", str(a.repeats),
                                                "--case", a.case], a.before)
    res = bench(a.case, a.steps, a.repeats)
    fig = {f"{label} {name}": r[key][0] for label, r in res.items()
           for name, key in (("step", "step"), ("outputs", "outputs"), ("step+outputs", "both"))}
    loop = compiled_loop_us(a.case, a.steps, a.repeats)
    if loop is not None:
        fig["contact step, compiled loop"] = loop
    if a.json_figures:
        print(json.dumps(fig))
        return 0
    print(f"plant cost per 1 ms step, case {a.case}, {a.repeats} x {a.steps} steps (median, us; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores):")
    print_side_by_side(before, fig, "us")
    for label, r in res.items():
        print(f"  {label} min step {r['step'][1]:.2f} us, outputs {r['outputs'][1]:.2f} us "
              f"(in contact {100 * r['contact_fraction']:.0f}% of steps)")
    worst = res["contact"]["step"][0]
    print(f"plant step: {worst:.2f} us per 1 ms step (median, in contact, called from Python; target < 3 us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
