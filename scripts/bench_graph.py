#!/usr/bin/env python3
"""Real-time factor and per-step latency of the lock-step node graph, one process per node and one process.

    scripts/bench_graph.py [--scenario yb] [--controller aa] [--t-end S | --full] [--repeat N] [--no-free]
        [--before DIR]

Per-step latency = wall time from the simulator publishing step k's measurement to the rotor
command of step k arriving (the whole controller chain plus transport), median and p99. Targets
(issue 5): >= 0.5x real time multi-process, >= 2x single-process. The batch runner
(scripts/simulate.py, the same step functions without ROS) is measured in the same run as the
numerical core's own ceiling, and the load average is printed before and after: on a shared
2-core machine every figure moves with the load, so compare within one run.

Free-running (one process, wall clock; skip with --no-free): how closely the flight follows the
batch run (max |p_n - p_n,batch|; about 2 cm on a quiet machine, from the controllers starting a
few ms late on the moving reference), the simulator's real-time factor and its slips. These are
the machine's capacity, which is why they are printed here and not asserted in a test.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--t-end", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--full", action="store_true", help="the full scenario (40 s)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per mode; the median is printed too")
    ap.add_argument("--no-free", action="store_true", help="skip the free-running run")
    ap.add_argument("--before", type=Path, help="also run the lock-step graph on this checkout (e.g. a worktree "
                                                "of main), alternating with this one (scripts/benchlib.py)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    t_end = [] if args.full else ["--t-end", str(args.t_end)]
    base = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--scenario", args.scenario,
            "--controller", args.controller, "--quiet", *t_end]
    t0 = time.perf_counter()
    print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores")
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", args.scenario,
                        "--controller", args.controller, "--quiet", *t_end], capture_output=True, text=True)
    print(f"batch runner:        {r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]}")
    from benchlib import tree_env
    trees = [("", None)] if args.before is None else [("before ", args.before), ("after  ", None)]
    for label, extra in (("one process per node", []), ("single process", ["--single-process"])):
        rtfs = {tag: [] for tag, _ in trees}
        for i in range(args.repeat):
            for tag, tree in trees:             # before and after alternate: same machine state
                r = subprocess.run(base + extra, capture_output=True, text=True,
                                   env=tree_env(tree))  # the launcher claims a domain
                m = re.search(r"real-time factor ([\d.]+); step latency median (\d+) us, p99 (\d+) us", r.stdout)
                if r.returncode != 0 or not m:
                    print(f"{tag}{label}: FAILED (exit {r.returncode})\n{r.stderr[-2000:]}")
                    return 1
                rtfs[tag].append(float(m.group(1)))
                print(f"{tag}{label:<20} real-time factor {rtfs[tag][-1]:.3f}x; step latency median "
                      f"{m.group(2)} us, p99 {m.group(3)} us")
        if args.repeat > 1:
            for tag, _ in trees:
                print(f"{tag}{label:<20} median of {args.repeat}: {statistics.median(rtfs[tag]):.3f}x, "
                      f"min {min(rtfs[tag]):.3f}x, max {max(rtfs[tag]):.3f}x")
    if not args.no_free:
        import numpy as np

        from ftx8_sim.batch import run
        with tempfile.TemporaryDirectory(prefix="ftx8_bench_free_") as tmp:
            log, rec = Path(tmp) / "f.npz", Path(tmp) / "f.json"
            r = subprocess.run(base + ["--mode", "free", "--single-process", "--log", str(log), "--json", str(rec)],
                               capture_output=True, text=True)
            if r.returncode != 0 or not rec.exists():
                print(f"free-running, single process: ended with exit {r.returncode}: {r.stderr.strip()[-500:]}")
            else:
                g, m = np.load(log), json.loads(rec.read_text())
                t_end_s = float(g["t"][-1])
                _, b = run(args.scenario, args.controller, 1.0, log=True, t_end=t_end_s)
                dev = float(np.max(np.abs(g["p_n"] - b["p_n"])))
                print(f"free-running, single process: real-time factor {m['rtf']:.3f}x, slips {m['slips']}, "
                      f"max |p_n - p_n,batch| {dev * 100:.1f} cm over {t_end_s:.1f} s")
    print(f"load average after: {load_average()}  (total wall {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
