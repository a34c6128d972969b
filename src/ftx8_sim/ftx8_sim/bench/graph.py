"""The node graph's benchmark runs (``scripts/bench/bench_graph.py``, whose docstring says what each
mode measures): lock-step runs per layout with the transport floor beside them, the free-running
runs per layout and scheduling variant, and how a free-running run compares with the lock-step one.
``base`` is the launch.py command line every run extends."""
from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest
from ftx8_sim.batch import run

from .floor import run_floor
from .machine import idle_state, load_average, tree_env

FREE_METRICS = ("MAE_a", "F_max", "F_MA", "xi_max")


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


#: the metrics of the free-running target: within 25 % of the lock-step run's
METRIC_KEYS, METRIC_TOL = ("MAE_a", "F_max", "F_MA", "xi_max"), 0.25


def clean(m: dict) -> bool:
    """The record test of one free-running run: no failsafe, no slip, no rejected input, status ok."""
    return (m.get("status") == "ok" and m.get("failsafe_s", 1.0) == 0 and m.get("slips", 1) == 0
            and not sum(m.get("rejected", {}).values()))


def close(m: dict, ref) -> bool:
    """The run's metrics within METRIC_TOL of the lock-step reference's (True without a reference:
    nothing to compare with). A run can be clean by its record and still fly differently."""
    if not ref:
        return True
    return all(k in m and m[k] == m[k] and abs(m[k] / ref[k] - 1.0) <= METRIC_TOL for k in METRIC_KEYS if ref[k])


def _launch_of(base: list, tree) -> list:
    """``base`` with the launcher of checkout ``tree`` (None: this one, as given): another
    checkout's packages run under that checkout's own scripts/launch.py."""
    if tree is None:
        return base
    return [base[0], str(Path(tree).resolve() / "scripts" / "launch.py"), *base[2:]]


def _print_free_run(name, r, m, wall, ref) -> None:
    print(f"\n[{name}] exit {r.returncode}, status {m.get('status', '?')}; rtf {m['rtf']:.3f}, "
          f"slips {m['slips']}, failsafe_s {m.get('failsafe_s', float('nan')):.3f}, rejected "
          f"{sum(m.get('rejected', {}).values())}; wall {wall:.1f} s")
    if ref:
        print("  metrics vs lock-step: " + "  ".join(
            f"{k} {m[k]:.4g} ({m[k] / ref[k] - 1:+.1%})" if ref[k] and m[k] == m[k] else f"{k} {m[k]:.4g}"
            for k in FREE_METRICS))
    print(f"  {'node':<11}{'steps':>7}  {'period ms: median p99 max':>26}  {'compute us: med p99':>19}  "
          f"{'latency ms: median p99 max':>27}  misses  failsafe  rejected")
    for node, lp in m.get("loops", {}).items():
        print(f"  {node:<11}{lp['steps']:>7}  {_fmt_ms(lp['period']):>26}  "
              f"{lp['compute']['median_us']:8.0f} {lp['compute']['p99_us']:8.0f}     "
              f"{_fmt_ms(lp['latency']):>27}  {lp['deadline_misses']:>6}  {lp['failsafe_steps']:>8}  "
              f"{sum(lp['rejected'].values()):>8}")


def _print_clean(results: dict, ref) -> None:
    print("\nclean runs (no failsafe, no slip, no rejected input), per layout, and of them those "
          f"whose metrics are within {METRIC_TOL:.0%} of the lock-step run's:")
    for key, ms in results.items():
        slips = [m.get("slips", "-") for m in ms]
        fails = sum(1 for m in ms if m.get("failsafe_s", 0) or "loops" not in m)
        ok = [m for m in ms if clean(m)]
        print(f"  {key:<24} {len(ok)} of {len(ms)}; slips per run {slips}; "
              f"runs with a failsafe or no record {fails}; clean and within {METRIC_TOL:.0%}: "
              f"{sum(close(m, ref) for m in ok)} of {len(ms)}")


def _free_runs(args, base, layouts, tmp: Path, ref, results: dict) -> None:
    """Every (repeat, layout, checkout, variant), alternated: the same machine state for each."""
    trees = [("", None)] if args.before is None else [("before ", args.before), ("after ", None)]
    runs = [(layout, i, tag, tree, vtag, extra) for i in range(args.repeat) for layout in layouts
            for tag, tree in trees for vtag, extra in _variants(args)]
    for layout, i, tag, tree, vtag, extra in runs:
        key = f"{tag}{vtag}{layout}"
        name = key + (f" #{i + 1}" if args.repeat > 1 else "")
        if tree is not None and layout == "controllers":
            print(f"\n[{name}] not in the before tree (no controllers process)")
            continue
        rec = tmp / f"{key.replace(' ', '_')}{i}.json"
        t0 = time.perf_counter()
        logs = ([] if args.logs is None else
                ["--log", str(args.logs / f"{key.replace(' ', '_')}{i}.npz")])   # to look at a run later
        r = subprocess.run(_launch_of(base, tree) + ["--mode", "free", "--layout", layout, "--json", str(rec)]
                           + extra + logs,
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
        _print_free_run(name, r, m, wall, ref)


def bench_free(args, base, layouts) -> int:
    """--mode free (scripts/bench/bench_graph.py)."""
    busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.busy)]
    results: dict[str, list] = {}
    try:
        print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores; {idle_state()}; "
              f"{args.busy} busy process(es) beside; node processes at nice {args.nice}"
              + (f", executor threads SCHED_FIFO {args.rt_priority}" if args.rt_priority else "")
              + (f"; fair scheduler and SCHED_FIFO {args.ab_rt} alternating" if args.ab_rt else ""))
        with tempfile.TemporaryDirectory(prefix="ftx8_bench_free_") as tmp:
            lock = Path(tmp) / "lock.json"
            r = subprocess.run(base + ["--layout", "single", "--json", str(lock)], capture_output=True, text=True)
            ref = json.loads(lock.read_text()) if r.returncode == 0 else None
            if ref:
                print("lock-step reference: " + "  ".join(f"{k} {ref[k]:.4g}" for k in FREE_METRICS))
            _free_runs(args, base, layouts, Path(tmp), ref, results)
            _print_clean(results, ref)
    finally:
        for b in busy:
            b.kill()
            b.wait()
    print(f"\nload average after: {load_average()}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


def _lockstep_run(base, extra, lat, tree, tag, label):
    """One lock-step launch.py run, its line printed: its real-time factor, None when it failed."""
    lat_arg = [] if lat is None else ["--cpu-latency-us", str(lat)]
    r = subprocess.run(_launch_of(base, tree) + extra + lat_arg, capture_output=True, text=True,
                       env=tree_env(tree))  # the launcher claims a domain
    m = re.search(r"real-time factor ([\d.]+); step latency median (\d+) us, p99 (\d+) us", r.stdout)
    if r.returncode != 0 or not m:
        print(f"{tag}{label}: FAILED (exit {r.returncode})\n{r.stderr[-2000:]}")
        return None
    rtf = float(m.group(1))
    print(f"{tag}{label:<20} real-time factor {rtf:.3f}x; step latency median "
          f"{m.group(2)} us, p99 {m.group(3)} us")
    return rtf


def _floor_beside(tag, lat, n_steps, rtf):
    """The transport floor of the same steps, right after a per-node run: its real-time factor,
    its line (with the split of a step) printed; None when it failed."""
    held = None if lat is None else CpuLatencyRequest(lat)   # as the launcher held it
    try:
        f = run_floor(n_steps, clock_every=1, telemetry_every=10)
    except RuntimeError as exc:
        print(f"transport floor: FAILED: {exc}")
        return None
    finally:
        if held is not None:
            held.release()
    own = 1e3 / rtf - 1e3 / f["rtf"]
    print(f"{tag + 'transport floor':<{len(tag) + 20}} real-time factor {f['rtf']:.3f}x; step latency "
          f"median {f['latency_median_us']:.0f} us, p99 {f['latency_p99_us']:.0f} us; per step "
          f"{1e3 / f['rtf']:.0f} us floor + {own:.0f} us the graph's own")
    return f["rtf"]


def _print_medians(args, combos, label, rtfs, floors) -> None:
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


def bench_lockstep(args, base, simulate: Path) -> int:
    """The lock-step runs (scripts/bench/bench_graph.py): the batch runner (``simulate``), then
    every layout's runs, alternating checkouts and CPU latency requests; 1 when a run failed."""
    print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores; {idle_state()}")
    t_end = [] if args.full else ["--t-end", str(args.t_end)]
    r = subprocess.run([sys.executable, str(simulate), "--scenario", args.scenario,
                        "--controller", args.controller, "--quiet", *t_end], capture_output=True, text=True)
    print(f"batch runner:        {r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]}")
    trees = [("", None)] if args.before is None else [("before ", args.before), ("after  ", None)]
    # (tag, checkout, CPU latency request): every combination alternates run for run (same machine state)
    combos = [(ttag + ltag, tree, lat) for ttag, tree in trees for ltag, lat in _latencies(args)]
    n_steps = int(round((40.0 if args.full else args.t_end) * 1000))   # dt = 1 ms (control.yaml)
    for label, extra in (("one process per node", []), ("single process", ["--single-process"])):
        rtfs = {tag: [] for tag, _, _ in combos}
        floors: dict = {tag: [] for tag, _, _ in combos}
        for _i in range(args.repeat):
            for tag, tree, lat in combos:
                rtf = _lockstep_run(base, extra, lat, tree, tag, label)
                if rtf is None:
                    return 1
                rtfs[tag].append(rtf)
                if args.floor and not extra and tree is None:
                    f_rtf = _floor_beside(tag, lat, n_steps, rtf)
                    if f_rtf is None:
                        return 1
                    floors[tag].append((f_rtf, rtf))
        _print_medians(args, combos, label, rtfs, floors)
    return 0


def free_vs_batch(args, base) -> None:
    """One free-running single-process run against the batch run: how closely the flight follows it."""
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
