#!/usr/bin/env python3
"""Cost of the FT-X8 plant per 1 ms step (ftx8_sim.plant.step, and outputs()), in microseconds.

Runs the plant in the hold phase of the Section 4 y_b case with the arm tip in contact (the vehicle
thrusts 1 N into the beam, so the contact path is exercised on every step), and in free flight
before T1. Prints the median over ``--repeats`` runs of ``--steps`` steps each (and the minimum, the
least disturbed run on a shared machine). The closed loop must run at 20x real time, so the plant
should stay near 25 us per 1 ms step.

    .venv/bin/python scripts/bench_plant.py [--steps 3000] [--repeats 7] [--case yb|zb]
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
AXES = {"yb": (0.0, 1.0, 0.0), "zb": (0.0, 0.0, 1.0)}


def _speeds_for(pp, wrench) -> np.ndarray:
    f = np.clip(np.linalg.pinv(pp.G) @ np.asarray(wrench, float), pp.vehicle.f_min, pp.vehicle.f_max)
    return np.sqrt(f / pp.vehicle.k_f)


def bench(case: str = "yb", steps: int = 3000, repeats: int = 7, dt: float = 1e-3) -> dict:
    """Median and minimum cost (us per step) of step(), outputs() and both, in contact and in free flight."""
    from ftx8_sim.plant import initial_state, load_plant_params, outputs, step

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
    x_contact = dataclasses.replace(initial_state(pp, p_n0=p0), t=round(t_hold / dt) * dt, xi=xi)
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps per repeat (default 3000)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats; the median is reported (default 7)")
    ap.add_argument("--case", choices=sorted(AXES), default="yb", help="contact-arm axis (default yb)")
    a = ap.parse_args(argv)
    if a.steps < 1 or a.repeats < 1:
        ap.error("--steps and --repeats must be >= 1")
    res = bench(a.case, a.steps, a.repeats)
    print(f"plant cost per 1 ms step, case {a.case}, {a.repeats} x {a.steps} steps (median / min, us):")
    for label, r in res.items():
        print(f"  {label:8s} step {r['step'][0]:6.1f} / {r['step'][1]:5.1f}   outputs {r['outputs'][0]:6.1f} / "
              f"{r['outputs'][1]:5.1f}   step+outputs {r['both'][0]:6.1f} / {r['both'][1]:5.1f}   "
              f"(in contact {100 * r['contact_fraction']:.0f}% of steps)")
    worst = res["contact"]["step"][0]
    print(f"plant step: {worst:.1f} us per 1 ms step (median, in contact) -> {1000.0 / worst:.0f}x real time "
          f"for the plant alone; target <= 25 us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
