#!/usr/bin/env python3
"""Monte Carlo throughput: runs per second through the Dask engine, against a plain process pool.

    scripts/bench/bench_montecarlo.py [--runs 8] [--t-end 40] [--workers 2] [--repeat 1]

Builds one random study of --runs runs (--runs / 2 points x FA and AA, case y_b, alpha 0.5-2 and
plant mass 0.85-1.1 kg, --t-end s each: 40 s is the full Section 4 scenario) and runs the same runs
with ftx8_sim.study's worker function through (a) a fork-based multiprocessing pool of --workers
processes and (b) a Dask LocalCluster of --workers single-threaded worker processes, one after the
other (--repeat alternates them). Prints for each: wall time including the engine's start, the
start alone, runs/s, the mean time a run took inside its worker, and the engine's overhead against
the pool ((wall_dask - wall_pool) / wall_pool, with and without the start-up). Checks that both
gave the same records. Figures depend on the machine and its load: this prints them, no test
asserts them.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time


def _one(backend, tasks, ctx, workers):
    from ftx8_sim.study import driver
    from ftx8_sim.study.engine import Engine
    from ftx8_sim.study.runner import warm

    got = {}
    t0 = time.perf_counter()
    with Engine(workers=workers, backend=backend, warm=warm) as eng:
        t1 = time.perf_counter()
        driver.execute(tasks, ctx, eng, lambda t, e: got.__setitem__(t["run"], e))
        t2 = time.perf_counter()
    wall = t2 - t0
    inner = statistics.fmean(e["wall_s"] for e in got.values())
    return dict(backend=backend, wall=wall, start=t1 - t0, run=t2 - t1, inner=inner,
                records={k: e["record"] for k, e in got.items()})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=8, help="runs per backend (even; default 8)")
    ap.add_argument("--t-end", type=float, default=40.0, help="simulated s per run (default 40)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--repeat", type=int, default=1, help="alternate pool / dask this many times")
    args = ap.parse_args(argv)
    if args.runs < 2 or args.runs % 2 or args.workers < 1 or args.repeat < 1 or not args.t_end > 0:
        print("bench_montecarlo.py: error: --runs must be even >= 2, --workers and --repeat >= 1, --t-end > 0",
              file=sys.stderr)
        return 2

    from ftx8_sim.study import driver, sampling, spec

    study = spec.study_from_dict(dict(samples=args.runs // 2, sampling="random", seed=1, cases=["yb"],
                                      controllers=["fa", "aa"], t_end=args.t_end,
                                      parameters={"alpha": {"min": 0.5, "max": 2.0},
                                                  "vehicle.yaml:/**.vehicle.mass": {"min": 0.85, "max": 1.1,
                                                                                    "plant_only": True}}),
                                 "bench")
    tasks = sampling.runs(study)
    ctx = driver.context(study)
    print(f"{len(tasks)} runs of {args.t_end:g} s (y_b, FA and AA), {args.workers} workers", flush=True)
    res = {"pool": [], "dask": []}
    for _ in range(args.repeat):
        for b in ("pool", "dask"):
            r = _one(b, tasks, ctx, args.workers)
            res[b].append(r)
            print(f"  {b:5s}: {r['wall']:7.2f} s wall ({r['start']:.2f} s engine start + {r['run']:.2f} s runs), "
                  f"{len(tasks) / r['wall']:.3f} runs/s ({len(tasks) / r['run']:.3f} without the start), "
                  f"a run takes {r['inner']:.2f} s in its worker", flush=True)
    same = _same(res)
    p = min(r["wall"] for r in res["pool"])
    d = min(r["wall"] for r in res["dask"])
    p_run = min(r["run"] for r in res["pool"])
    d_run = min(r["run"] for r in res["dask"])
    print(f"samples/s (best of {args.repeat}): pool {len(tasks) / p:.3f}, dask {len(tasks) / d:.3f} "
          f"({args.t_end:g}-s runs, {args.workers} workers)")
    print(f"dask overhead vs pool: {100 * (d - p) / p:+.1f} % of the wall time with the engine start, "
          f"{100 * (d_run - p_run) / p_run:+.1f} % without it (start: pool "
          f"{min(r['start'] for r in res['pool']):.2f} s, dask {min(r['start'] for r in res['dask']):.2f} s)")
    print(f"same records from both: {'yes' if same else 'NO'}")
    return 0 if same else 1


def _same(res) -> bool:
    """Every repeat of both backends gave the same records (NaN equal to NaN, wall times excluded)."""
    import json
    ref = json.dumps(res["pool"][0]["records"], sort_keys=True)
    return all(json.dumps(r["records"], sort_keys=True) == ref for b in res for r in res[b])


if __name__ == "__main__":
    sys.exit(main())
