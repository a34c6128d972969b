#!/usr/bin/env python3
"""Benchmark: real-time factor of one scenario in one process, and the full reproduction.

    scripts/bench/bench_scenario.py [--no-reproduce] [--t-end T] [--before DIR]

Prints the wall time and real-time factor (simulated s / wall s) of the default scenario (y_b, AA,
alpha = 1) through the batch runner, with and without the full log, and the wall time of
`scripts/reproduce.py` (twelve runs, two worker processes). Targets: >= 20x real time for one
scenario, < 60 s for the reproduction; >= 300x (``wall_s``), simulate.py
under 2 s as a whole process with a warm cache, reproduction under 8 s. Figures vary with machine
load; compare within one run (``--before DIR`` measures another checkout in the same run).
"""
from __future__ import annotations

import argparse
import os
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # scripts/bench/benchlib.py, also under runpy
from benchlib import add_before_args, child_figures, print_side_by_side  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def figures(t_end, reproduce: bool) -> dict:
    from ftx8_sim.batch import run

    ov = {} if t_end is None else {"t_end": t_end}
    fig = {}
    for log in (False, True):
        rec, _ = run("yb", "aa", 1.0, log=log, **ov)
        fig[f"scenario rtf (log={log})"] = rec["sim_s"] / rec["wall_s"]
        fig[f"scenario wall_s (log={log})"] = rec["wall_s"]
    cmd = [sys.executable, str(ROOT / "scripts" / "simulate.py"), "--quiet", *(["--t-end", str(t_end)] if t_end else [])]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    fig["simulate.py process s"] = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(r.stdout + r.stderr)
    if reproduce:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            cmd = [sys.executable, str(ROOT / "scripts" / "reproduce.py"), "--out", d]
            if t_end is not None:
                cmd += ["--t-end", str(t_end)]
            res = subprocess.run(cmd, capture_output=True, text=True)
            fig["reproduction s (12 runs)"] = time.perf_counter() - t0
            if res.returncode != 0:
                raise SystemExit(res.stdout + res.stderr)
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-reproduce", action="store_true", help="skip the twelve-run reproduction")
    ap.add_argument("--t-end", type=float, default=None, help="scenario duration override (s)")
    add_before_args(ap)
    args = ap.parse_args(argv)
    before = None
    if args.before is not None:
        before = child_figures(Path(__file__), (["--no-reproduce"] if args.no_reproduce else [])
                               + ([] if args.t_end is None else ["--t-end", str(args.t_end)]), args.before)
    fig = figures(args.t_end, not args.no_reproduce)
    if args.json_figures:
        print(json.dumps(fig))
        return 0
    print(f"default scenario (yb, AA, alpha 1) through batch.run, simulate.py as a whole process (warm cache), "
          f"and reproduce.py (12 runs, 2 processes); load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores:")
    if before is None:
        for k, v in fig.items():
            print(f"  {k:<28} {v:9.2f}")
    else:
        print(f"  {'':<28} {'before':>9} {'after':>9}")
        for k, v in fig.items():
            b = before.get(k)
            print(f"  {k:<28} {b if b is not None else float('nan'):9.2f} {v:9.2f}")
    for log in (False, True):
        wall = fig[f"scenario wall_s (log={log})"]
        sim_s = wall * fig[f"scenario rtf (log={log})"]
        print(f"scenario yb AA alpha 1 (log={log}): {sim_s:.1f} s simulated in {wall:.3f} s wall -> "
              f"{sim_s / wall:.1f}x real time ({1e3 * wall / sim_s:.2f} us per 1 ms step; target >= 300x)")
    print("targets: simulate.py < 2 s as a whole process (warm cache), reproduction < 8 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
