#!/usr/bin/env python3
"""Run one Section 4 scenario in one process (batch runner) and print its metrics beside the paper's.

    scripts/simulate.py --scenario {yb,zb,sysid} --controller {fa,aa} --alpha A [--json PATH] [--log PATH.npz]
        [--plant ftx8|mujoco [--beam tip|elastic] [--mjcf-out FILE]] [--plant-config-dir DIR]

--plant mujoco flies the same controllers' step functions against the MuJoCo FT-X8
(ftx8_sim.mujoco, docs/mujoco.md); --plant-config-dir gives our plant (only the plant: the
controllers keep --config-dir) its own vehicle.yaml and sim.yaml, a vehicle that differs from the
controllers' model (docs/sysid.md). --scenario sysid flies the identification flight (no contact, so
the metrics are NaN; its reference is the excitation of config/scenarios/sysid.yaml) through the
same fused loop; scripts/sysid_flight.py flies it and writes the bag.

--json writes {"case", "controller", "alpha", "MAE_a", "F_max", "F_MA", "xi_max", "t_c", "wall_s",
"sim_s"} (SI units) and the integrity fields of every record (ftx8_sim.run_status): "failsafe_s",
"rejected", "slips" and "command_lost_s" are 0 and "command_loss_reaction" "none" here (the batch
runner has no transport, so nothing to reject or lose) and "status" is "ok" unless the state diverged; --log writes the time series (keys in README, "Batch log").

Exit codes: 0 done and clean; 2 bad arguments or configuration; 3 the run completed but was not clean.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", choices=("yb", "zb", "sysid"), default="yb",
                    help="contact case (default yb), or sysid (the identification flight, docs/sysid.md)")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa", help="admittance (default aa)")
    ap.add_argument("--alpha", type=float, default=1.0, help="beam scaling alpha (default 1.0)")
    ap.add_argument("--json", type=Path, help="write the metrics record here")
    ap.add_argument("--log", type=Path, help="write the time series here (.npz)")
    ap.add_argument("--t-end", type=float, help="override the scenario duration (s)")
    ap.add_argument("--config-dir", type=Path, help="config directory (default: the repo's config/)")
    ap.add_argument("--plant-config-dir", type=Path, help="the plant's own vehicle.yaml and sim.yaml (default: "
                    "--config-dir's); the controllers keep --config-dir")
    ap.add_argument("--plant", choices=("ftx8", "mujoco"), default="ftx8",
                    help="the world: ftx8 (our plant, default) or mujoco (the MuJoCo FT-X8)")
    ap.add_argument("--beam", choices=("tip", "elastic"), default="tip", help="--plant mujoco: the beam model")
    ap.add_argument("--mjcf-out", type=Path, help="--plant mujoco: write the generated MJCF model here")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    args = ap.parse_args(argv)
    if args.t_end is not None and not args.t_end > 0:
        ap.error(f"--t-end {args.t_end:g}: must be > 0 s (leave it out for the scenario file's duration)")
    if args.plant != "mujoco" and (args.mjcf_out is not None or args.beam != "tip"):
        ap.error("--beam and --mjcf-out are options of --plant mujoco")
    if args.plant == "mujoco" and args.scenario == "sysid":
        ap.error("--scenario sysid flies our plant only (the MuJoCo run takes the approach reference)")
    if args.plant == "mujoco" and args.plant_config_dir is not None:
        ap.error("--plant-config-dir is our plant's; the MuJoCo model is generated from --config-dir")
    if args.plant_config_dir is not None and not args.plant_config_dir.is_dir():
        ap.error(f"--plant-config-dir {args.plant_config_dir}: not a directory")

    from ftx8_sim.batch import run
    from ftx8_interfaces_py.config import ConfigError
    from ftx8_sim.metrics import format_comparison, write_json_atomic

    for path in (args.json, args.log, args.mjcf_out):
        if path is not None and not path.parent.exists():
            print(f"simulate.py: output directory {path.parent} does not exist", file=sys.stderr)
            return 2
    overrides = {} if args.t_end is None else {"t_end": args.t_end}

    def progress(t, t_end):
        if not args.quiet:
            print(f"\r  t = {t:6.1f} / {t_end:.1f} s", end="", file=sys.stderr, flush=True)

    try:
        if args.plant == "mujoco":
            from ftx8_sim.mujoco.run import run_mujoco
            record, log = run_mujoco(args.scenario, args.controller, args.alpha, beam=args.beam,
                                     log=args.log is not None, config_dir=args.config_dir, progress=progress,
                                     mjcf_out=args.mjcf_out, **overrides)
        else:
            record, log = run(args.scenario, args.controller, args.alpha, log=args.log is not None,
                              config_dir=args.config_dir, plant_config_dir=args.plant_config_dir,
                              progress=progress, **overrides)
    except ConfigError as exc:
        print(f"\nsimulate.py: configuration error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(file=sys.stderr)
    from ftx8_sim import run_status
    from ftx8_sim.batch import setup
    from ftx8_sim.metrics import contact_window
    import math
    record.update(failsafe_s=0.0, rejected={}, slips=0, command_lost_s=0.0, command_loss_reaction="none")
    if log is not None and not all(math.isfinite(float(v)) for v in log["p_n"].ravel()):
        record["diverged"] = True
    record["status"] = run_status.status_of(record)
    _sc, pp, _cp = setup(args.scenario, args.controller, args.alpha, args.config_dir, **overrides)
    for line in run_status.notes(record, contact_window(pp.arm)):
        print(line)
    print(format_comparison(record))
    print(f"wall {record['wall_s']:.2f} s for {record['sim_s']:.1f} s simulated "
          f"({record['sim_s'] / record['wall_s']:.1f}x real time)")
    out = None
    try:
        if args.json is not None:
            out = args.json
            write_json_atomic(args.json, record)
        if args.log is not None:
            import numpy as np
            target = args.log if args.log.suffix == ".npz" else args.log.with_suffix(".npz")
            tmp = out = target.with_name(target.stem + ".tmp.npz")
            try:
                np.savez_compressed(tmp, **log)
            except BaseException:
                tmp.unlink(missing_ok=True)  # no half-written file left behind
                raise
            tmp.replace(target)
    except OSError as exc:  # disk full, file-size limit, unwritable: one line, nothing half-written
        print(f"simulate.py: error: {out}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    return 0 if record["status"] == "ok" else run_status.EXIT_UNCLEAN


if __name__ == "__main__":
    sys.exit(main())
