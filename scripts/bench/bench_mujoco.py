#!/usr/bin/env python3
"""Benchmark: real-time factor of the 40-s scenario on the MuJoCo plant in one process.

    scripts/bench/bench_mujoco.py [--beam tip|elastic] [--t-end T] [--scenario yb|zb] [--controller fa|aa]

Runs ftx8_sim.mujoco.run.run_mujoco (the controllers' step functions and MuJoCo, the world's
substeps per 1 ms) and prints its wall time and real-time factor (simulated s / wall s), the share of
the MuJoCo stepping alone (the same number of world steps at the hover command) and the same
scenario on our plant (batch runner) for scale. No target: the figure is what one process gets
here; it varies with machine load (the load average is printed with it).
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--beam", choices=("tip", "elastic"), default="tip")
    ap.add_argument("--t-end", type=float, default=40.0, help="simulated duration (default 40 s)")
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    args = ap.parse_args(argv)
    if not args.t_end > 0:
        ap.error("--t-end must be > 0")
    from ftx8_sim.batch import run, setup
    from ftx8_sim.mujoco.run import make_world, run_mujoco

    load0 = os.getloadavg()[0]
    rec, _ = run_mujoco(args.scenario, args.controller, beam=args.beam, t_end=args.t_end)
    print(f"MuJoCo plant ({args.beam} beam), {args.scenario} {args.controller.upper()}: "
          f"{rec['sim_s']:.1f} s simulated in {rec['wall_s']:.2f} s wall = "
          f"{rec['sim_s'] / rec['wall_s']:.2f}x real time")
    sc, pp, _ = setup(args.scenario, args.controller, t_end=args.t_end)
    w = make_world(sc, pp, args.beam)
    w0 = w.measurement().w.copy()
    n = int(round(args.t_end / sc.dt))
    t0 = time.perf_counter()
    for _ in range(n):
        w.step(w0)
    mj = time.perf_counter() - t0
    print(f"  MuJoCo stepping alone ({w.substeps} MuJoCo steps per 1 ms step): {mj:.2f} s "
          f"({mj / rec['wall_s']:.0%} of the run), {1e6 * mj / n:.0f} us per control step")
    ours, _ = run(args.scenario, args.controller, t_end=args.t_end)
    print(f"  our plant (batch runner, fused compiled loop): {ours['wall_s']:.2f} s wall = "
          f"{ours['sim_s'] / ours['wall_s']:.0f}x real time")
    print(f"  load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
          f"({os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
