#!/usr/bin/env python3
"""Benchmark issue 4: real-time factor of one scenario in one process, and the full reproduction.

    scripts/bench_scenario.py [--no-reproduce] [--t-end T]

Prints the wall time and real-time factor (simulated s / wall s) of the default scenario (y_b, AA,
alpha = 1) through the batch runner, with and without the full log, and the wall time of
`scripts/reproduce.py` (twelve runs, two worker processes). Targets: >= 20x real time for one
scenario, < 60 s for the reproduction. Figures vary with machine load; compare within one run.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-reproduce", action="store_true", help="skip the twelve-run reproduction")
    ap.add_argument("--t-end", type=float, default=None, help="scenario duration override (s)")
    args = ap.parse_args(argv)

    from ftx8_sim.batch import run

    ov = {} if args.t_end is None else {"t_end": args.t_end}
    for log in (False, True):
        rec, _ = run("yb", "aa", 1.0, log=log, **ov)
        rtf = rec["sim_s"] / rec["wall_s"]
        print(f"scenario yb AA alpha 1 (log={log}): {rec['sim_s']:.1f} s simulated in {rec['wall_s']:.2f} s "
              f"wall -> {rtf:.1f}x real time ({1e6 * rec['wall_s'] / (rec['sim_s'] * 1000):.1f} us per 1 ms step; "
              f"target >= 20x)")
    if not args.no_reproduce:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            cmd = [sys.executable, str(ROOT / "scripts" / "reproduce.py"), "--out", d]
            if args.t_end is not None:
                cmd += ["--t-end", str(args.t_end)]
            res = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if res.returncode != 0:
                print(res.stdout + res.stderr)
                return 1
        print(f"full reproduction (12 runs, 2 processes): {wall:.1f} s wall (target < 60 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
