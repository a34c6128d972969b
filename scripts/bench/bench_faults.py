#!/usr/bin/env python3
"""Faults a free-running flight must survive: each process of a layout stopped in turn, then continued.

    scripts/bench/bench_faults.py [--layout per-node|controllers|single] [--processes P,...] [--kinds stop,kill]
        [--stop-s N] [--fault-at S] [--t-end S] [--runs N] [--baseline] [--bridge] [--config-dir DIR]
        [--json FILE]

Per case (process x kind) and run: one ``launch.py --mode free`` run of ``--t-end`` s (default 22);
once the run reaches sim time ``--fault-at`` (default 11 s, inside the contact) the process is
stopped for ``--stop-s`` s (SIGSTOP, then SIGCONT; kind ``stop``) or killed (SIGKILL; kind ``kill``:
the launcher then names the dead node and stops the run); ``--baseline`` adds a run without a
fault to each round (case ``no fault``: the same figures under the same load). Printed per run:
the world's (the simulator's or the bridge's) loop period max, the record's ``command_lost_s`` (the longest time the
vehicle had no fresh rotor command), ``failsafe_s`` (the controllers' longest failsafe) and
``command_loss_reaction`` (what the vehicle did of its own, sim.yaml ``command_loss``), the vehicle's
largest excursion from where it was when the fault began and the peak contact force after it (from
the run's log), MAE_a and the status; then per case the worst of its runs. ``--json FILE``: every
run's figures, by case.

Targets (4-s stop of any one controller process, per-node layout, docs/benchmarks.md): the world's
period max at most 10 ms in every run; with ``hold`` the vehicle within 5 cm of where the fault
began and the contact force under F_max,c = 12 N; the record says what happened. On a shared
machine every figure moves with the load: these are printed, never asserted.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ftx8_sim.bench.faults import KINDS, bench_faults

ROOT = Path(__file__).resolve().parents[2]


def _csv(choices=None):
    def parse(text: str) -> list[str]:
        items = [t for t in text.split(",") if t]
        bad = [t for t in items if choices is not None and t not in choices]
        if not items or bad:
            raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated list"
                                             + (f" of {', '.join(choices)}" if choices else ""))
        return items
    return parse


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--layout", choices=("per-node", "controllers", "single"), default="per-node")
    ap.add_argument("--processes", type=_csv(), default=None,
                    help="the processes to fault, by the layout's names (default: every one)")
    ap.add_argument("--kinds", type=_csv(KINDS), default=["stop"], help="stop (SIGSTOP/SIGCONT), kill (SIGKILL)")
    ap.add_argument("--stop-s", type=float, default=4.0, help="s of wall time a stopped process stays stopped")
    ap.add_argument("--fault-at", type=float, default=11.0, help="s of sim time at which the fault begins")
    ap.add_argument("--t-end", type=float, default=22.0, help="s, the run's duration")
    ap.add_argument("--runs", type=int, default=1, help="runs per case (interleaved)")
    ap.add_argument("--baseline", action="store_true", help="also a run without a fault in each round (case: no fault)")
    ap.add_argument("--bridge", action="store_true", help="the stand-in bridge instead of the simulator")
    ap.add_argument("--config-dir", type=Path, default=None, help="launch.py --config-dir")
    ap.add_argument("--json", type=Path, default=None, help="write every run's figures here")
    args = ap.parse_args(argv)
    for name, v, lo, hi in (("--stop-s", args.stop_s, 0.01, 600.0), ("--fault-at", args.fault_at, 0.0, 3600.0),
                            ("--t-end", args.t_end, 0.1, 3600.0), ("--runs", args.runs, 1, 1000)):
        if not lo <= v <= hi:
            ap.error(f"{name} {v}: must be within [{lo:g}, {hi:g}]")
    if args.fault_at >= args.t_end:
        ap.error(f"--fault-at {args.fault_at:g} must be before --t-end {args.t_end:g}")
    try:
        results = bench_faults(ROOT / "scripts" / "launch.py", args)
    except ValueError as exc:
        ap.error(str(exc))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
