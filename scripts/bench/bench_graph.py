#!/usr/bin/env python3
"""Real-time factor and per-step latency of the lock-step node graph, one process per node and one process.

    scripts/bench/bench_graph.py [--scenario yb] [--controller aa] [--t-end S | --full] [--repeat N] [--no-free]
        [--before DIR] [--floor] [--cpu-latency-us US | --ab-cpu-latency US]
    scripts/bench/bench_graph.py --mode free [--layouts per-node,controllers,single] [--busy N] [--t-end S | --full]
        [--repeat N] [--rt-priority P | --ab-rt P] [--cpu-latency-us US | --ab-cpu-latency US] [--nice N]
        [--json FILE] [--logs DIR]

``--mode free``: one free-running run (wall clock, ``launch.py --mode free``) per process layout,
optionally with N CPU-bound processes beside it (``python -c 'while 1: pass'``, stopped at the end),
printing for each node its loop period (median, p99, max), compute time per step, latency from
the measurement's stamp (the simulator's: the whole chain, measurement to command back) and
deadline misses (periods over 1.5 nominal ones, ``timing.LoopStats``), the simulator's slips and
real-time factor, the nodes' failsafe steps and rejected inputs, and the metrics beside the
lock-step run's (``--full``: within 25 % is the target). ``--repeat N`` runs each layout N
times (layouts interleaved), ``--ab-rt P`` alternates every run between the fair scheduler and
``launch.py --rt-priority P``; the end prints per layout how many runs were clean (no failsafe, no
slip, no rejected input: the record's test).

Per-step latency = wall time from the simulator publishing step k's measurement to the rotor
command of step k arriving (the whole controller chain plus transport), median and p99. Targets:
  >= 0.5x real time multi-process, >= 2x single-process. The batch runner
(scripts/simulate.py, the same step functions without ROS) is measured in the same run as the
numerical core's own ceiling, and the load average is printed before and after: on a shared
2-core machine every figure moves with the load, so compare within one run.

``--floor``: after every lock-step run with one process per node, the same number of steps through
its transport floor (``scripts/bench/bench_floor.py``: the same processes, topics, message sizes, QoS and
step protocol with no work in any callback), and the split of the graph's wall time per step into
the floor's (rclpy and DDS on this machine) and the graph's own (everything its nodes do beyond
receiving and publishing), each pair measured seconds apart.

``--ab-cpu-latency US`` (both modes): every run alternates without and with ``launch.py
--cpu-latency-us US`` (a PM QoS CPU latency request, ``ftx8_interfaces_py.runtime.rt.CpuLatencyRequest``;
0 keeps idle CPUs polling instead of halting, which on a virtual machine is a VM exit and an
interrupt per wake-up); ``--cpu-latency-us US`` requests it in every run. Printed per variant.

Free-running (one process, wall clock; skip with --no-free): how closely the flight follows the
batch run (max |p_n - p_n,batch|; about 2 cm on a quiet machine, from the controllers starting a
few ms late on the moving reference), the simulator's real-time factor and its slips. These are
the machine's capacity, which is why they are printed here and not asserted in a test.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError
from ftx8_sim.bench.graph import bench_free, bench_lockstep, free_vs_batch
from ftx8_sim.bench.machine import load_average

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--t-end", type=float, default=5.0, help="simulated seconds (default 5)")
    ap.add_argument("--full", action="store_true", help="the full scenario (40 s)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per mode; the median is printed too")
    ap.add_argument("--no-free", action="store_true", help="skip the free-running run")
    ap.add_argument("--before", type=Path, help="also run the lock-step graph on this checkout (e.g. a worktree "
                                                "of main), alternating with this one (scripts/bench/benchlib.py)")
    ap.add_argument("--floor", action="store_true", help="lock-step: run the transport floor (scripts/bench/bench_floor.py) "
                                                      "after every per-node run and split each step's wall time")
    ap.add_argument("--mode", choices=("lockstep", "free"), default="lockstep",
                    help="lockstep: real-time factor and latency per layout (default); free: loop figures per layout")
    ap.add_argument("--layouts", default="per-node,controllers,single", help="--mode free: layouts to run")
    ap.add_argument("--busy", type=int, default=0, metavar="N", help="--mode free: N CPU-bound processes beside")
    ap.add_argument("--nice", type=int, default=0, metavar="N",
                    help="--mode free: launch.py --nice N (the node processes' nice value)")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="P",
                    help="--mode free: launch.py --rt-priority P (each node process's executor thread under SCHED_FIFO P)")
    ap.add_argument("--ab-rt", type=int, default=0, metavar="P",
                    help="--mode free: alternate every run with the fair scheduler and with --rt-priority P")
    ap.add_argument("--cpu-latency-us", type=int, metavar="US",
                    help="every run: launch.py --cpu-latency-us US (a PM QoS CPU latency request; 0 = idle CPUs poll)")
    ap.add_argument("--ab-cpu-latency", type=int, metavar="US",
                    help="alternate every run without and with launch.py --cpu-latency-us US (the floor of --floor too)")
    ap.add_argument("--json", type=Path, help="--mode free: write every run's record here ({layout: [record per run]})")
    ap.add_argument("--logs", type=Path, metavar="DIR",
                    help="--mode free: keep every run's metric time series (launch.py --log) in DIR as "
                         "<variant>_<layout><i>.npz, e.g. to compare a run that flew differently with the batch run")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    for flag, v in (("--rt-priority", args.rt_priority), ("--ab-rt", args.ab_rt)):
        if v and not 1 <= v <= 99:
            ap.error(f"{flag} {v}: must be in 1..99")
    if args.cpu_latency_us is not None and args.ab_cpu_latency is not None:
        ap.error("--ab-cpu-latency US already runs with --cpu-latency-us US every other run: give one of them")
    for flag, v in (("--cpu-latency-us", args.cpu_latency_us), ("--ab-cpu-latency", args.ab_cpu_latency)):
        if v is not None:
            try:
                CpuLatencyRequest(v).release()
            except RealtimeError as exc:
                ap.error(f"{flag} {v}: {exc}")
    if args.rt_priority and args.ab_rt:
        ap.error("--ab-rt P already runs with --rt-priority P every other run: give one of them")
    t_end = [] if args.full else ["--t-end", str(args.t_end)]
    base = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--scenario", args.scenario,
            "--controller", args.controller, "--quiet", *t_end]
    if args.mode == "free":
        if args.logs is not None:
            try:
                args.logs.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                ap.error(f"--logs {args.logs}: cannot create ({exc.strerror})")
        layouts = args.layouts.split(",")
        bad = [x for x in layouts if x not in ("per-node", "controllers", "single")]
        if bad:
            ap.error(f"--layouts: unknown {bad}; expected per-node, controllers, single")
        return bench_free(args, base, layouts)
    t0 = time.perf_counter()
    rc = bench_lockstep(args, base, ROOT / "scripts" / "simulate.py")
    if rc:
        return rc
    if not args.no_free:
        free_vs_batch(args, base)
    print(f"load average after: {load_average()}  (total wall {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
