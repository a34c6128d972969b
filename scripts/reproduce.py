#!/usr/bin/env python3
"""Reproduce the paper's Tables 3 and 4 and Figures 4-11: all twelve runs, both cores.

    scripts/reproduce.py --out DIR [--jobs N] [--t-end T]

Writes DIR/results.json (list of simulate.py --json records), DIR/table3.md, DIR/table4.md (ours
beside the paper's, with ratios), DIR/claims.md (each claim of the paper PASS/FAIL with numbers),
DIR/fig*.png (Figures 4-11) and DIR/logs/*.npz (the alpha = 1 time series behind the figures),
through ``ftx8_sim.reproduction.reproduce``, with a line per run and a progress bar (runs
done, elapsed, ETA) on stderr. Exit status 0 when every run finished (whatever the
claims say), 1 when a run failed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ftx8_sim.progress import RunProgress


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2 = both cores)")
    ap.add_argument("--t-end", type=float, help="override the scenario duration (s), for quick checks")
    args = ap.parse_args(argv)
    from ftx8_sim.reproduction import reproduce, run_line
    with RunProgress(run_line, "reproduction") as bar:
        return reproduce(args.out, jobs=args.jobs, t_end=args.t_end, progress=bar)


if __name__ == "__main__":
    sys.exit(main())
