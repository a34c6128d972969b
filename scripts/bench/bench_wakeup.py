#!/usr/bin/env python3
"""The machine's own floor for a 1 kHz loop: how late a bare thread that does nothing but sleep 1 ms
wakes up, with the fair scheduler and under SCHED_FIFO, side by side (a cyclictest in Python).

    scripts/bench/bench_wakeup.py [--duration S] [--busy N] [--rt-priority P] [--json FILE]

Two threads run at once for ``--duration`` seconds (default 30), each sleeping 1 ms per turn and
timing the gap between its wake-ups: one with the fair scheduler, one under SCHED_FIFO at
``--rt-priority`` (default 10; skipped where not permitted), beside ``--busy`` CPU-bound processes
(default 1). Printed per thread: gaps median, p99, max, how many exceed 5 ms and ``max_age_s``
(20 ms, the gap a controller counts as a slip: ``ftx8_interfaces_py.runtime.timing.StepClock``), and the
VM's steal time over the run (``/proc/stat``; jiffies the hypervisor ran something else).

Why: a free-running graph can hold its deadline no better than the machine lets a thread that does
nothing wake up. On this repository's 2-core VM a SCHED_FIFO thread doing only this still saw
gaps of 19-20 ms (README, free-running figures), which is the floor under the graph's slips: no
scheduling in the guest removes a host that does not run the vCPU. Run it on a flight computer
before trusting its 1 kHz. Exit 0; 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

#: s, the gap over which a controller counts a slip (run parameter max_age_s, its default)
MAX_AGE_S = 0.02


def _steal() -> int:
    try:
        with open("/proc/stat") as fh:
            return int(fh.readline().split()[8])
    except (OSError, IndexError, ValueError):
        return -1


def _probe(duration: float, priority: int, out: dict, key: str, start: threading.Event) -> None:
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            out[key] = dict(error=f"SCHED_FIFO {priority} not permitted ({exc.strerror})")
            return
    start.wait()
    gaps = []
    last = time.monotonic()
    t_end = last + duration
    while last < t_end:
        time.sleep(0.001)
        now = time.monotonic()
        gaps.append(now - last)
        last = now
    gaps.sort()
    n = len(gaps)
    out[key] = dict(n=n, median_ms=gaps[n // 2] * 1e3, p99_ms=gaps[int(n * 0.99)] * 1e3, max_ms=gaps[-1] * 1e3,
                    over_5ms=sum(g > 0.005 for g in gaps), over_max_age=sum(g > MAX_AGE_S for g in gaps))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=30.0, help="seconds (default 30)")
    ap.add_argument("--busy", type=int, default=1, metavar="N", help="CPU-bound processes beside (default 1)")
    ap.add_argument("--rt-priority", type=int, default=10, metavar="P",
                    help="SCHED_FIFO priority of the second thread, 1..99 (default 10)")
    ap.add_argument("--json", type=str, help="write the figures here")
    args = ap.parse_args(argv)
    if not 0 < args.duration <= 3600:
        ap.error(f"--duration {args.duration:g}: must be in (0, 3600] s")
    if not 0 <= args.busy <= 64:
        ap.error(f"--busy {args.busy}: must be in 0..64")
    if not 1 <= args.rt_priority <= 99:
        ap.error(f"--rt-priority {args.rt_priority}: must be in 1..99")
    busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(args.busy)]
    res: dict = {}
    try:
        s0 = _steal()
        go = threading.Event()
        threads = [threading.Thread(target=_probe, args=(args.duration, p, res, k, go))
                   for k, p in (("fair", 0), (f"fifo{args.rt_priority}", args.rt_priority))]
        for t in threads:
            t.start()
        go.set()
        for t in threads:
            t.join()
        steal = _steal() - s0 if s0 >= 0 else None
    finally:
        for b in busy:
            b.kill()
            b.wait()
    print(f"1 ms sleep loop, {args.duration:g} s, {args.busy} busy process(es) beside, {os.cpu_count()} cores; "
          f"steal over the run: {steal} jiffies")
    for k, r in res.items():
        if "error" in r:
            print(f"  {k:<7} {r['error']}")
            continue
        print(f"  {k:<7} gaps median {r['median_ms']:.3f} p99 {r['p99_ms']:.3f} max {r['max_ms']:.1f} ms; "
              f"over 5 ms {r['over_5ms']}, over max_age_s ({MAX_AGE_S * 1e3:.0f} ms) {r['over_max_age']} of {r['n']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(duration_s=args.duration, busy=args.busy, steal_jiffies=steal, threads=res), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
