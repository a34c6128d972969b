#!/usr/bin/env python3
"""Fly the identification scenario (config/scenarios/sysid.yaml) on a plant of its own and record a bag.

    scripts/sysid_flight.py --out BAG [--plant-config-dir DIR] [--config-dir DIR] [--t-end S]

The controllers read --config-dir (default: the repository's config/), the plant and its sensor model
its own vehicle and sim files from --plant-config-dir (default: the same), so the flight can be of a
plant that differs from the controllers' model. BAG gets what a bridge publishes (/ftx8/odom,
/ftx8/rotor_speed, /ftx8/rotor_cmd; ftx8_sim.sysid.flight), the input of scripts/identify.py. Prints
the rotor command range against the limits, the allocation's saturated share and the largest
excursion from the hover point. This is the batch flight (no DDS); the node graph flies the same
scenario and records the same topics: launch.py --scenario sysid --plant-config-dir DIR --record BAG.

Exit codes: 0 done; 2 bad arguments or configuration.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="bag directory to create")
    ap.add_argument("--config-dir", type=Path, help="the controllers' config directory (default: config/)")
    ap.add_argument("--plant-config-dir", type=Path, help="the plant's vehicle and sim files (default: --config-dir)")
    ap.add_argument("--scenario", type=Path, help="identification scenario file (default: --config-dir's scenarios/sysid.yaml)")
    ap.add_argument("--t-end", type=float, help="stop earlier, s")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    args = ap.parse_args(argv)
    if args.t_end is not None and not args.t_end > 0:
        ap.error(f"--t-end {args.t_end:g}: must be > 0 s")
    if args.out.exists():
        print(f"sysid_flight.py: --out {args.out}: already exists (choose a new bag directory)", file=sys.stderr)
        return 2

    from ftx8_interfaces_py.config import ConfigError
    from ftx8_sim.sysid import flight

    def progress(t, t_end):
        if not args.quiet:
            print(f"\r  t = {t:6.1f} / {t_end:.1f} s", end="", file=sys.stderr, flush=True)

    try:
        s = flight.fly(args.out, scenario=args.scenario, config_dir=args.config_dir,
                       plant_config_dir=args.plant_config_dir, t_end=args.t_end, progress=progress)
    except ConfigError as exc:
        print(f"\nsysid_flight.py: configuration error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(file=sys.stderr)
    d = s["max_dev_xyz_psi"]
    print(f"wrote {s['bag']}: {s['samples']} samples, {s['t_end']:.1f} s (wall {s['wall_s']:.1f} s)")
    print(f"rotor command {s['w_cmd_min']:.0f} .. {s['w_cmd_max']:.0f} rad/s (limits {s['w_min']:.0f} .. "
          f"{s['w_max']:.0f}); allocation saturated {100 * s['saturated_share']:.2f} % of the steps")
    print(f"largest excursion from the hover point after the climb: x {d[0]:.3f} m, y {d[1]:.3f} m, "
          f"z {d[2]:.3f} m, yaw {d[3]:.3f} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
