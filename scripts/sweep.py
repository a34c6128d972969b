#!/usr/bin/env python3
"""Sweep one parameter over the Section 4 scenarios and compare FA with AA on the paper's metrics.

    scripts/sweep.py --param control.yaml:observer.observer.K_F --values 0.5 1 2 5 20 \\
        --cases yb zb --controllers fa aa --alphas 1.0 --out DIR [--t-end T] [--jobs 2] [--plant-only]
    scripts/sweep.py --alphas 0.25 0.5 1 2 4 --cases yb --out DIR          (beam scaling only)

A key is <file>:<node>.<section>[.<sub>].<name>[<i>] with the file relative to the config directory
and ros__parameters implied (vehicle.yaml:/**.vehicle.mass, sim.yaml:ftx8_sim.contact.k_c,
vehicle.yaml:/**.vehicle.J[2]). Values are read as YAML (0.5, 2.6e6, [1, 2, 3]). --plant-only
gives the value to the plant alone (plant-model error: the controllers keep the nominal files).

Writes DIR/sweep.json (one record per run: batch metrics plus param, value, value_plant,
value_chain, plant_only), DIR/sweep.md (per case: value x alpha rows, FA, AA and AA/FA per metric),
DIR/sweep_<metric>.png and DIR/configs/value_<i>/ (the overridden config copies that ran).
Exit 0 when every run finished, 1 when a run failed, 2 on a bad key, value or argument.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ftx8_sim.progress import RunProgress


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--param", metavar="KEY", help="parameter key <file>:<node>.<section>.<name> "
                    "(omit to sweep only --alphas)")
    ap.add_argument("--values", nargs="+", metavar="V", help="values of --param (YAML: 0.5, 2.6e6, [1, 2])")
    ap.add_argument("--cases", nargs="+", default=["yb", "zb"], choices=("yb", "zb"), help="default: yb zb")
    ap.add_argument("--controllers", nargs="+", default=["fa", "aa"], choices=("fa", "aa"),
                    help="default: fa aa")
    ap.add_argument("--alphas", nargs="+", type=float, default=[1.0], help="beam scalings (default 1.0)")
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--t-end", type=float, help="override the scenario duration (s)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2 = both cores)")
    ap.add_argument("--plant-only", action="store_true",
                    help="only the plant reads the new value (vehicle.yaml / sim.yaml keys)")
    ap.add_argument("--config-dir", type=Path, help="nominal config directory (default: the repo's config/)")
    args = ap.parse_args(argv)

    from ftx8_sim.sweep import SweepSpec, plot_sweep, run_sweep, sweep_markdown
    from ftx8_interfaces_py.config import ConfigError
    from ftx8_interfaces_py.config.edit import parse_value
    from ftx8_sim.scenario import CONFIG_DIR

    def fail(msg):
        print(f"sweep.py: error: {msg}", file=sys.stderr)
        return 2

    if (args.param is None) != (args.values is None):
        return fail("--param and --values go together")
    try:
        values = tuple(parse_value(v) for v in (args.values or ()))
        spec = SweepSpec(key=args.param, values=values, cases=tuple(args.cases),
                         controllers=tuple(args.controllers), alphas=tuple(args.alphas),
                         plant_only=args.plant_only, t_end=args.t_end, jobs=args.jobs,
                         config_dir=args.config_dir or CONFIG_DIR, work_dir=args.out / "configs")
        spec.validate()
        if (args.out / "configs").exists() and any((args.out / "configs").iterdir()):
            return fail(f"{args.out}/configs exists and is not empty: choose a fresh --out")
        args.out.mkdir(parents=True, exist_ok=True)
    except ConfigError as exc:
        return fail(exc)
    except OSError as exc:
        return fail(f"cannot create {args.out}: {exc}")

    name = args.param.split(":")[-1].split(".")[-1] if args.param else "alpha"
    t0 = time.perf_counter()

    def line(i, n, r):
        v = "" if r["param"] is None else f"{name} = {r['value']}  "
        tag = f"[{i:2d}/{n}] {v}{r['case']} {r['controller'].upper()} alpha {r['alpha']:g}"
        if "error" in r:
            return f"{tag}: FAILED {r['error']}"
        return (f"{tag}: MAE_a {r['MAE_a']:.3e} m  F_max {r['F_max']:.3f} N  F_MA {r['F_MA']:.3f} N  "
                f"xi_max {r['xi_max']:.3e} m  ({r['wall_s']:.1f} s wall)")

    try:
        with RunProgress(line, "sweep") as progress:
            records = run_sweep(spec, progress=progress)
    except ConfigError as exc:
        return fail(exc)
    wall = time.perf_counter() - t0
    (args.out / "sweep.json").write_text(json.dumps(records, indent=2) + "\n")
    title = (f"Sweep of {args.param}" + (" (plant only)" if args.plant_only else "")) if args.param \
        else "Sweep of the beam scaling alpha"
    cmd = "scripts/sweep.py " + " ".join(sys.argv[1:] if argv is None else argv)
    (args.out / "sweep.md").write_text(sweep_markdown(records, title) + f"\nCommand: `{cmd}`\n")
    ok = [r for r in records if "error" not in r]
    figs = plot_sweep(records, args.out) if ok else []
    n_bad = len(records) - len(ok)
    print(f"wrote {args.out}/sweep.json, sweep.md, {len(figs)} figures; {len(records)} runs "
          f"({n_bad} failed) in {wall:.1f} s wall")
    return 1 if n_bad else 0


if __name__ == "__main__":
    sys.exit(main())
