#!/usr/bin/env python3
"""Identify the vehicle model from a flight log: mass, lower-rotor effectiveness, motor time constant,
inertia (and k_m, drag) by least squares over the plant's eqs. (1)-(4) (docs/sysid.md).

    scripts/identify.py BAG [--out DIR] [--json FILE] [--config-dir DIR] [--mass KG] [--t0 S] [--t1 S]
                        [--f-cut HZ] [--namespace NS]

BAG holds what a bridge publishes: /ftx8/odom, /ftx8/rotor_speed, /ftx8/rotor_cmd (a free flight,
no contact; e.g. the identification flight: launch.py --scenario sysid --record BAG, or
scripts/sysid_flight.py). The geometry and the scale come
from --config-dir's vehicle.yaml (default: the repository's config/): k_f is taken as known unless
--mass gives the weighed mass, then k_f is identified instead (only k_f/m is observable). Prints the
estimates beside vehicle.yaml. --out DIR writes a copy of the config directory whose vehicle.yaml
has the identified mass, J, tau_motor and rotor_model.effectiveness (every other key as it was), for
the controllers' --config-dir; --json FILE writes {"estimates", "uncertainty", "fit"} (SI units).

Exit codes: 0 done; 2 bad arguments, a bad or incomplete bag (the message names the missing topic)
or a configuration error.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", type=Path, help="bag directory or .mcap file")
    ap.add_argument("--out", type=Path, help="write the identified config directory here (must not exist)")
    ap.add_argument("--json", type=Path, help="write the estimates, uncertainties and fit record here")
    ap.add_argument("--config-dir", type=Path, help="the current model (default: the repo's config/)")
    ap.add_argument("--mass", type=float, help="known (weighed) mass, kg: identify k_f instead of the mass")
    ap.add_argument("--t0", type=float, help="start of the window used, s (log time)")
    ap.add_argument("--t1", type=float, help="end of the window used, s (log time)")
    ap.add_argument("--f-cut", type=float, default=8.0, help="low-pass of the regressions, Hz (default 8)")
    ap.add_argument("--namespace", default="/ftx8", help="the graph's namespace in the bag (default /ftx8)")
    args = ap.parse_args(argv)

    from ftx8_interfaces_py.config import ConfigError, default_config_dir, load_section
    from ftx8_control.vehicle import VehicleParams
    from ftx8_sim.sysid import data, estimate, report

    def fail(msg: str) -> int:
        print(f"identify.py: {msg}", file=sys.stderr)
        return 2

    for path in (args.json, args.out):
        if path is not None and not path.parent.is_dir():
            return fail(f"output directory {path.parent} does not exist")
    if args.out is not None and args.out.exists():
        return fail(f"--out {args.out}: already exists (choose a new directory)")
    cdir = args.config_dir if args.config_dir is not None else Path(default_config_dir("ftx8_sim"))
    try:
        vp = load_section(cdir / "vehicle.yaml", VehicleParams, "vehicle")
        current = report.current_model(cdir)
    except ConfigError as exc:
        return fail(f"configuration error: {exc}")
    try:
        flight = data.read_bag(args.bag, args.namespace)
        if args.t0 is not None or args.t1 is not None:
            flight = flight.window(args.t0, args.t1)
        opt = estimate.SysidOptions(f_cut=args.f_cut, known_mass=args.mass)
        result = estimate.identify(flight, vp, opt)
    except data.SysidError as exc:
        return fail(str(exc))
    result["fit"]["bag"] = str(args.bag)
    result["fit"]["config_dir"] = str(cdir)
    print(f"identification of {args.bag} ({result['fit']['duration_s']:.1f} s used; "
          f"{result['fit']['scale']})")
    print(report.table(result, current))
    fit = result["fit"]
    print(f"k_m: {fit['k_m']}")
    if fit["not_determined"]:
        print(f"not determined by this flight (1 sd > half the value): {', '.join(fit['not_determined'])}")
    print(f"motor: delay {fit['motor']['delay_samples']} samples, speed scale {fit['motor']['speed_scale']:.4f}, "
          f"rms residual {fit['motor']['rms_residual_rad_s']:.2f} rad/s")
    print("R^2 translation x y z: " + " ".join(f"{v:.4f}" for v in fit["translation"]["R2_xyz"])
          + "; rotation x y z: " + " ".join(f"{v:.4f}" for v in fit["rotation"]["R2_xyz"]))
    if args.out is not None:
        try:
            path = report.write_config(result, cdir, args.out)
        except ConfigError as exc:
            return fail(f"the identified model does not load: {exc}")
        result["fit"]["vehicle_yaml"] = str(path)
        print(f"wrote {path} (the controllers' model: --config-dir {args.out})")
    if args.json is not None:
        report.write_json(result, args.json)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
