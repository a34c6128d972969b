"""Run a Monte Carlo (or grid, or Latin-hypercube) study of the Section 4 scenarios on Dask.

    scripts/montecarlo.py STUDY.yaml --out DIR [--scheduler ADDRESS] [--workers N]

STUDY.yaml (the full form: ftx8_sim/study/spec.py's docstring):

    samples: 16
    sampling: random          # grid | random | lhs
    seed: 7
    cases: [yb]
    controllers: [fa, aa]
    t_end: 12.0
    parameters:
      alpha: {min: 0.5, max: 2.0}                       # a scenario key
      "vehicle.yaml:/**.vehicle.mass": {min: 0.8, max: 1.2, plant_only: true}   # sweep.py's key form

Every run (point x seed x case x controller) goes through the batch runner on a Dask LocalCluster of
--workers single-threaded processes (default 2, the whole 2-core machine), or on the workers of a
running cluster (--scheduler tcp://HOST:PORT, or a `dask scheduler --scheduler-file` JSON path).
Writes DIR/samples.parquet (one row per run: inputs, the batch record's metrics, the flags diverged,
force_limit, rotor_sat_s, failsafe, and error), DIR/ratio_<metric>_<case>.png and
DIR/stable_<case>.png (heat maps, the paper's operating point marked), DIR/summary.md, and the run
log DIR/runs.jsonl. Rerunning the same command after an interruption continues where it stopped: no
run is made twice. Exit 0 when every run finished without error, 1 when a run recorded an error (the
others still ran), 2 on a bad study file or argument, 130 when interrupted (the table of what
finished is written).
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

from ftx8_interfaces_py.config import ConfigError
from ftx8_sim.study import driver, spec


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("study", type=Path, help="study file (YAML)")
    ap.add_argument("--out", type=Path, required=True, help="results directory (created; rerun to resume)")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://HOST:PORT or a scheduler-file JSON); default: a LocalCluster")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    ap.add_argument("--config-dir", type=Path, help="nominal config directory (default: the study's config_dir "
                    "or the repo's config/)")
    ap.add_argument("--no-maps", action="store_true", help="write the table only")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: write the table, maps and summary of the runs already in --out "
                         "(e.g. of a study stopped before its end)")
    return ap


def fail(msg) -> int:
    print(f"montecarlo.py: error: {msg}", file=sys.stderr)
    return 2


def _progress(n_runs: int):
    """The study's ``progress(i, n, task, entry)``: a line per error and per 1 % of the runs."""
    t0 = time.perf_counter()
    every = max(1, n_runs // 100)

    def progress(i, n, task, entry):
        r = entry["record"]
        if r.get("error") or i % every == 0 or i == n:
            ins = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in task["inputs"].items())
            state = f"ERROR {r['error']}" if r.get("error") else \
                (f"MAE_a {r['MAE_a']:.3e} m" if math.isfinite(r["MAE_a"]) else "no contact") + \
                (" DIVERGED" if r.get("diverged") else "")
            el = time.perf_counter() - t0
            print(f"[{i}/{n}] run {task['run']} {task['case']} {task['controller'].upper()} {ins}: {state}  "
                  f"({i / el:.2f} runs/s)", flush=True)
    return progress


def _summary(args, summ: dict) -> int:
    """The study's last lines; 1 when a run recorded an error."""
    rate = summ["new"] / summ["wall_s"] if summ["new"] and summ["wall_s"] > 0 else float("nan")
    print(f"{summ['engine'] or 'nothing to run'}: {summ['new']} runs in {summ['wall_s']:.1f} s wall "
          f"({rate:.2f} runs/s)" + (f", {summ['skipped']} already done (resumed)" if summ["skipped"] else ""))
    print(f"wrote {args.out}/samples.parquet ({summ['done']} of {summ['runs']} runs, {summ['failed']} with an "
          f"error), {len(summ['figures'])} figures, summary.md")
    return 1 if summ["failed"] else 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.workers < 1:
        return fail(f"--workers = {args.workers}: must be >= 1")
    try:
        study = spec.load_study(args.study, config_dir=args.config_dir)
    except ConfigError as exc:
        return fail(exc)
    n_runs = study.samples * len(study.seeds or (None,)) * len(study.cases) * len(study.controllers)
    print(f"study {args.study}: {study.samples} points x {len(study.seeds or (None,))} seeds x "
          f"{len(study.cases)} cases x {len(study.controllers)} controllers = {n_runs} runs", flush=True)

    def on_term(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, on_term)
    progress = _progress(n_runs)

    try:
        if args.report_only:
            summ = driver.report_only(study, args.out)
        else:
            summ = driver.run_study(study, args.out, workers=args.workers, scheduler=args.scheduler,
                                    progress=progress, maps=not args.no_maps)
    except ConfigError as exc:
        return fail(exc)
    except OSError as exc:
        return fail(f"{exc}")
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.out}/runs.jsonl and samples.parquet; "
              f"rerun the same command to continue", file=sys.stderr)
        return 130
    return _summary(args, summ)
