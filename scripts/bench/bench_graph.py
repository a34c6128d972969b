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
lock-step run's (``--full``: within 25 % is the issue-13 target). ``--repeat N`` runs each layout N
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
import json
import os
import tempfile
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def _fmt_ms(st: dict) -> str:
    return f"{st['median_us'] / 1e3:6.3f} {st['p99_us'] / 1e3:7.3f} {st['max_us'] / 1e3:7.1f}"


def _latencies(args) -> list:
    """(tag, CPU latency request in us or None) of each variant: ``--ab-cpu-latency US`` alternates
    no request and US run for run; ``--cpu-latency-us US`` requests US in every run."""
    if args.ab_cpu_latency is not None:
        return [("", None), (f"lat{args.ab_cpu_latency} ", args.ab_cpu_latency)]
    return [("", args.cpu_latency_us)]


def _variants(args) -> list[tuple[str, list[str]]]:
    """(tag, extra launch.py arguments) of each scheduling variant of --mode free; with --ab-rt the
    fair scheduler and --rt-priority P alternate, run for run (same machine state), and with
    --ab-cpu-latency each of them without and with the CPU latency request."""
    nice = ["--nice", str(args.nice)] if args.nice else []
    if args.ab_rt:
        sched = [("fair ", nice), (f"fifo{args.ab_rt} ", nice + ["--rt-priority", str(args.ab_rt)])]
    else:
        sched = [("", nice + (["--rt-priority", str(args.rt_priority)] if args.rt_priority else []))]
    return [(ltag + stag, extra + ([] if lat is None else ["--cpu-latency-us", str(lat)]))
            for ltag, lat in _latencies(args) for stag, extra in sched]


#: the metrics of the issue-13 target: within 25 % of the lock-step run's
METRIC_KEYS, METRIC_TOL = ("MAE_a", "F_max", "F_MA", "xi_max"), 0.25


def _clean(m: dict) -> bool:
    """The issue-13 record test of one run: no failsafe, no slip, no rejected input, status ok."""
    return (m.get("status") == "ok" and m.get("failsafe_s", 1.0) == 0 and m.get("slips", 1) == 0
            and not sum(m.get("rejected", {}).values()))


def _close(m: dict, ref) -> bool:
    """The run's metrics within METRIC_TOL of the lock-step reference's (True without a reference:
    nothing to compare with). A run can be clean by its record and still fly differently."""
    if not ref:
        return True
    return all(k in m and m[k] == m[k] and abs(m[k] / ref[k] - 1.0) <= METRIC_TOL for k in METRIC_KEYS if ref[k])


def bench_free(args, base, layouts) -> int:
    """--mode free (module doc)."""
    busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.busy)]
    results: dict[str, list] = {}
    try:
        from benchlib import idle_state
        print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores; {idle_state()}; "
              f"{args.busy} busy process(es) beside; node processes at nice {args.nice}"
              + (f", executor threads SCHED_FIFO {args.rt_priority}" if args.rt_priority else "")
              + (f"; fair scheduler and SCHED_FIFO {args.ab_rt} alternating" if args.ab_rt else ""))
        with tempfile.TemporaryDirectory(prefix="ftx8_bench_free_") as tmp:
            lock = Path(tmp) / "lock.json"
            r = subprocess.run(base + ["--layout", "single", "--json", str(lock)], capture_output=True, text=True)
            ref = json.loads(lock.read_text()) if r.returncode == 0 else None
            if ref:
                print("lock-step reference: " + "  ".join(f"{k} {ref[k]:.4g}" for k in ("MAE_a", "F_max", "F_MA", "xi_max")))
            from benchlib import tree_env
            trees = [("", None)] if args.before is None else [("before ", args.before), ("after ", None)]
            runs = [(layout, i, tag, tree, vtag, extra) for i in range(args.repeat) for layout in layouts
                    for tag, tree in trees for vtag, extra in _variants(args)]  # alternated: same machine state
            for layout, i, tag, tree, vtag, extra in runs:
                key = f"{tag}{vtag}{layout}"
                name = key + (f" #{i + 1}" if args.repeat > 1 else "")
                if tree is not None and layout == "controllers":
                    print(f"\n[{name}] not in the before tree (no controllers process)")
                    continue
                rec = Path(tmp) / f"{key.replace(' ', '_')}{i}.json"
                t0 = time.perf_counter()
                logs = ([] if args.logs is None else
                        ["--log", str(args.logs / f"{key.replace(' ', '_')}{i}.npz")])   # to look at a run later
                r = subprocess.run(base + ["--mode", "free", "--layout", layout, "--json", str(rec)] + extra + logs,
                                   capture_output=True, text=True, env=tree_env(tree))
                wall = time.perf_counter() - t0
                if not rec.exists():
                    fs = "failsafe" if "failsafe" in r.stderr else "error"
                    print(f"\n[{name}] ended with exit {r.returncode} ({fs}) after {wall:.1f} s: "
                          + " | ".join(ln for ln in r.stderr.strip().splitlines()[-3:]))
                    results.setdefault(key, []).append(dict(exit=r.returncode, stderr=r.stderr[-2000:]))
                    continue
                m = json.loads(rec.read_text())
                m["exit"] = r.returncode
                results.setdefault(key, []).append(m)
                print(f"\n[{name}] exit {r.returncode}, status {m.get('status', '?')}; rtf {m['rtf']:.3f}, "
                      f"slips {m['slips']}, failsafe_s {m.get('failsafe_s', float('nan')):.3f}, rejected "
                      f"{sum(m.get('rejected', {}).values())}; wall {wall:.1f} s")
                if ref:
                    print("  metrics vs lock-step: " + "  ".join(
                        f"{k} {m[k]:.4g} ({m[k] / ref[k] - 1:+.1%})" if ref[k] and m[k] == m[k] else f"{k} {m[k]:.4g}"
                        for k in ("MAE_a", "F_max", "F_MA", "xi_max")))
                print(f"  {'node':<11}{'steps':>7}  {'period ms: median p99 max':>26}  {'compute us: med p99':>19}  "
                      f"{'latency ms: median p99 max':>27}  misses  failsafe  rejected")
                for node, lp in m.get("loops", {}).items():
                    print(f"  {node:<11}{lp['steps']:>7}  {_fmt_ms(lp['period']):>26}  "
                          f"{lp['compute']['median_us']:8.0f} {lp['compute']['p99_us']:8.0f}     "
                          f"{_fmt_ms(lp['latency']):>27}  {lp['deadline_misses']:>6}  {lp['failsafe_steps']:>8}  "
                          f"{sum(lp['rejected'].values()):>8}")
            print("\nclean runs (no failsafe, no slip, no rejected input), per layout, and of them those "
                  f"whose metrics are within {METRIC_TOL:.0%} of the lock-step run's:")
            for key, ms in results.items():
                slips = [m.get("slips", "-") for m in ms]
                fails = sum(1 for m in ms if m.get("failsafe_s", 0) or "loops" not in m)
                clean = [m for m in ms if _clean(m)]
                print(f"  {key:<24} {len(clean)} of {len(ms)}; slips per run {slips}; "
                      f"runs with a failsafe or no record {fails}; clean and within {METRIC_TOL:.0%}: "
                      f"{sum(_close(m, ref) for m in clean)} of {len(ms)}")
    finally:
        for b in busy:
            b.kill()
            b.wait()
    print(f"\nload average after: {load_average()}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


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
            from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError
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
    sys.path.insert(0, str(Path(__file__).resolve().parent))   # scripts/bench/benchlib.py
    from benchlib import idle_state
    print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores; {idle_state()}")
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", args.scenario,
                        "--controller", args.controller, "--quiet", *t_end], capture_output=True, text=True)
    print(f"batch runner:        {r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]}")
    from benchlib import tree_env
    trees = [("", None)] if args.before is None else [("before ", args.before), ("after  ", None)]
    # (tag, checkout, CPU latency request): every combination alternates run for run (same machine state)
    combos = [(ttag + ltag, tree, lat) for ttag, tree in trees for ltag, lat in _latencies(args)]
    n_steps = int(round((40.0 if args.full else args.t_end) * 1000))   # dt = 1 ms (control.yaml)
    for label, extra in (("one process per node", []), ("single process", ["--single-process"])):
        rtfs = {tag: [] for tag, _, _ in combos}
        floors: dict = {tag: [] for tag, _, _ in combos}
        for i in range(args.repeat):
            for tag, tree, lat in combos:
                lat_arg = [] if lat is None else ["--cpu-latency-us", str(lat)]
                r = subprocess.run(base + extra + lat_arg, capture_output=True, text=True,
                                   env=tree_env(tree))  # the launcher claims a domain
                m = re.search(r"real-time factor ([\d.]+); step latency median (\d+) us, p99 (\d+) us", r.stdout)
                if r.returncode != 0 or not m:
                    print(f"{tag}{label}: FAILED (exit {r.returncode})\n{r.stderr[-2000:]}")
                    return 1
                rtfs[tag].append(float(m.group(1)))
                print(f"{tag}{label:<20} real-time factor {rtfs[tag][-1]:.3f}x; step latency median "
                      f"{m.group(2)} us, p99 {m.group(3)} us")
                if args.floor and not extra and tree is None:
                    from bench_floor import run_floor

                    from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest
                    held = None if lat is None else CpuLatencyRequest(lat)   # as the launcher held it
                    try:
                        f = run_floor(n_steps, clock_every=1, telemetry_every=10)
                    except RuntimeError as exc:
                        print(f"transport floor: FAILED: {exc}")
                        return 1
                    finally:
                        if held is not None:
                            held.release()
                    floors[tag].append((f["rtf"], rtfs[tag][-1]))
                    own = 1e3 / rtfs[tag][-1] - 1e3 / f["rtf"]
                    print(f"{tag + 'transport floor':<{len(tag) + 20}} real-time factor {f['rtf']:.3f}x; step latency "
                          f"median {f['latency_median_us']:.0f} us, p99 {f['latency_p99_us']:.0f} us; per step "
                          f"{1e3 / f['rtf']:.0f} us floor + {own:.0f} us the graph's own")
        if args.repeat > 1:
            for tag, _, _ in combos:
                print(f"{tag}{label:<20} median of {args.repeat}: {statistics.median(rtfs[tag]):.3f}x, "
                      f"min {min(rtfs[tag]):.3f}x, max {max(rtfs[tag]):.3f}x")
        for tag, fs in floors.items():
            if not fs:
                continue
            fl = [1e3 / a for a, _ in fs]
            own = [1e3 / g - 1e3 / a for a, g in fs]
            print(f"{tag + 'transport floor':<20} median of {len(fs)}: {statistics.median(a for a, _ in fs):.3f}x; "
                  f"per step, median: {statistics.median(fl):.0f} us floor + {statistics.median(own):.0f} us the "
                  f"graph's own (0.8x = 1250 us per step)")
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
