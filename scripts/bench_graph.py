#!/usr/bin/env python3
"""Real-time factor and per-step latency of the lock-step node graph, one process per node and one process.

    scripts/bench_graph.py [--scenario yb] [--controller aa] [--t-end S | --full]

Per-step latency = wall time from the simulator publishing step k's measurement to the rotor
command of step k arriving (the whole controller chain plus transport), median and p99. Targets
(issue 5): >= 0.5x real time multi-process, >= 2x single-process; the batch runner
(scripts/simulate.py) is printed beside as the numerical core's own ceiling.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--t-end", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--full", action="store_true", help="the full scenario (40 s)")
    args = ap.parse_args(argv)
    t_end = [] if args.full else ["--t-end", str(args.t_end)]
    base = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--scenario", args.scenario,
            "--controller", args.controller, "--quiet", *t_end]
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", args.scenario,
                        "--controller", args.controller, "--quiet", *t_end], capture_output=True, text=True)
    print(f"batch runner:        {r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]}")
    for label, extra in (("one process per node", []), ("single process", ["--single-process"])):
        dom = str(161 + (os.getpid() + len(extra)) % 70)
        r = subprocess.run(base + extra + ["--domain-id", dom], capture_output=True, text=True)
        m = re.search(r"real-time factor ([\d.]+); step latency median (\d+) us, p99 (\d+) us", r.stdout)
        if r.returncode != 0 or not m:
            print(f"{label}: FAILED (exit {r.returncode})\n{r.stderr[-2000:]}")
            return 1
        print(f"{label:<20} real-time factor {float(m.group(1)):.3f}x; step latency median "
              f"{m.group(2)} us, p99 {m.group(3)} us")
    print(f"(total wall {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
