#!/usr/bin/env python3
"""The free-running controllers at other rates: odometry at 250 Hz, control at 500 Hz and 1 kHz.

    scripts/bench/bench_rates.py [--scenario yb] [--controller aa] [--t-end S (14)] [--rates 1000,500]
                           [--odom-hz 250] [--json PATH]

The four controller nodes run unchanged in free-running mode (``mode:=free``, ``rate_hz``: they
step when their trigger input arrives, measure dt from the stamps and decimate a faster source,
``ftx8_control/nodes/stages.py``), in one process with a driver node that owns the plant
(``ftx8_sim.plant``, stepped at the scenario's 1 ms): it publishes the rotor speeds every plant
step (1 kHz, the observer's trigger), odometry every ``1000 / odom_hz`` steps (held in between by
the controllers' input guards), and on the steps a controller at ``rate`` takes (every
``1000 / rate`` steps) waits for the rotor command stamped with that step and holds it until the
next one (zero-order hold). Time is the plant's: the driver publishes /clock and the nodes run with
``use_sim_time``, so the run repeats whatever the machine's load (the free-running logic is the
same one that runs on the wall clock; only its clock source differs). Like any plant side it
announces the run start (``/ftx8/run/start``, stamp 0) and waits for the admittance to have it
before step 0.

Prints, per rate, the paper's metrics beside the batch runner's (everything at 1 kHz), the largest
position and setpoint differences to the batch run, and the steps each node took (a 500 Hz node
takes half the plant steps). ``--json`` writes these figures. Exit 0 when every run completed.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ftx8_interfaces_py.runtime.domains import claim_domain
from ftx8_sim.bench.rates import compare_rates


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--t-end", type=float, default=14.0,
                    help="simulated seconds (default 14: into the contact, T1 = 10 s; 40 = the whole scenario)")
    ap.add_argument("--rates", default="1000,500", help="controller rates in Hz, comma-separated (default 1000,500)")
    ap.add_argument("--odom-hz", type=float, default=250.0, help="odometry rate in Hz (default 250)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    try:
        rates = [float(r) for r in args.rates.split(",")]
    except ValueError:
        ap.error(f"--rates {args.rates!r}: expected numbers separated by commas")
    if not args.t_end > 0:
        ap.error(f"--t-end {args.t_end}: must be > 0")
    if "ROS_DOMAIN_ID" not in os.environ:
        claim = claim_domain()  # noqa: F841 - held until exit
        os.environ["ROS_DOMAIN_ID"] = str(claim.id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = compare_rates(args.scenario, args.controller, args.t_end, rates, args.odom_hz)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
