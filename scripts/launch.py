#!/usr/bin/env python3
"""Start the ftx8 node graph for one Section 4 scenario, show progress, print the metrics beside the paper's.

    scripts/launch.py --scenario {yb,zb} --controller {fa,aa} --alpha A [--single-process] [--json PATH]
                      [--mode {lockstep,free}] [--t-end S] [--domain-id N] [--record BAG_DIR]
                      [--telemetry-every N] [--clock-every N] [--hold-s S] [--bridge] [--log NPZ]
                      [--foxglove [PORT]] [--scene]

One process per node by default (ftx8_sim, observer, admittance, position, attitude), or all five in
one process (--single-process). Every run gets its own ROS_DOMAIN_ID (unless --domain-id or
ROS_DOMAIN_ID is given) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The run ends when the simulator
finishes the scenario. Ctrl-C or SIGTERM stops every node cleanly (SIGINT, then SIGTERM, then
SIGKILL after a grace period); a node that dies is named with its exit code, the rest are stopped
and the launcher exits non-zero. Children also get SIGTERM if the launcher itself is killed
(PR_SET_PDEATHSIG), so no process is left behind. --json writes the same record as
scripts/simulate.py.

Rates: the per-step topics (measurement, estimate, setpoint pose, accel and rotor commands) go at
1 kHz, and so does /clock (--clock-every N to thin it); telemetry (internal states, reference,
setpoint twist/accel, ground truth) at 100 Hz unless --record (then every step, so a bag holds the
whole story) or --telemetry-every N.

Live view: --foxglove [PORT] serves the running graph on ws://127.0.0.1:PORT to Foxglove (every
topic, the 3D scene, the internal states' named fields; layout config/foxglove_layout.json);
--record BAG --scene also writes the scene into the bag, so a replay in Foxglove shows it.

Run integrity (ftx8_interfaces_py.runtime.integrity): before starting, the launcher joins the domain for a
moment and refuses (exit 2) where an ftx8 graph already runs in the namespace; during the run every
node stops the run (exit 5, named) when one of its inputs gets a second publisher. Each run has a
run id (in the record and the nodes' logs).

The record (--json, and the summary printed) says how clean the run was: ``failsafe_s``,
``rejected`` (per topic), ``slips`` (every node's, summed; ``sim_slips`` the simulator's own) and
``status`` (``ok`` or what went wrong, ftx8_sim.run_status).

Exit codes: 0 done and clean; 1 a node failed (named, with its exit code's meaning); 2 bad arguments
or configuration (a node's configuration error is printed once), or --record/--json cannot be
written (disk full, unwritable directory: one line naming the path; the bag keeps what was
flushed, for scripts/bag.py recover); 3 the run completed but was not
clean (the summary and the record's status say why); 130/143 interrupted.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ftx8_sim.launcher.args import parse

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    args = parse(argv, description=__doc__.split("\n\n")[0])
    # the run's modules load the compiled core (numba, seconds): imported once the arguments are
    # good, so --help and a bad argument answer at once
    from ftx8_sim.launcher.supervise import run
    return run(args, ROOT)


if __name__ == "__main__":
    sys.exit(main())
