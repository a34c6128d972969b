#!/usr/bin/env python3
"""Transport floor of the per-node lock-step graph: the same five processes, topics, types, message
sizes, QoS, fan-out, executor and step protocol as ``launch.py`` (one process per node), with no
work in any callback.

    scripts/bench/bench_floor.py [--steps N] [--clock-every N] [--telemetry-every N] [--domain-id N] [--json F]

Each process is a bare rclpy node (the EventsExecutor, raw one-argument callbacks, as
``runtime.run_nodes`` spins the real ones). The replica of the simulator publishes step k's /clock
(every ``--clock-every`` steps), odometry and rotor speeds stamped t_k, its four ground-truth topics
every ``--telemetry-every`` steps, and starts step k+1 when the rotor command and the setpoint of
step k are back. Each replica stage publishes its output the moment its trigger arrives, stamped
with the trigger's stamp, plus its telemetry on the same steps as the real node; its other inputs
and /clock are subscribed and ignored. Bytes are built by the graph's own encoders
(``ftx8_interfaces_py.cdr``), so every message has the real size. The wiring is :data:`FLOOR_GRAPH`;
its subscriber counts are those of ``topics.GRAPH_SUBSCRIBERS`` (``test/unit/test_bench_floor.py``).

What it prints: the replica's real-time factor and step latency (the same definitions as the
graph's: simulated time over wall time from the first step's publication to the last step's
answer; publication of step k's measurement to step k's rotor command back). Whatever the graph spends per step beyond this floor
is its own work (decoding, checks, the numerical core, encoding, its Python); whatever the floor
spends is rclpy and DDS on this machine, which no change inside the nodes can remove.
``scripts/bench/bench_graph.py --floor`` runs it beside every per-node lock-step run and prints the ratio.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ftx8_sim.bench.floor import FLOOR_GRAPH, role_main, run_floor


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="lock-step steps of 1 ms (default 5000 = 5 s)")
    ap.add_argument("--clock-every", type=int, default=1, help="steps between /clock messages (launch.py's default 1)")
    ap.add_argument("--telemetry-every", type=int, default=10, help="steps between telemetry messages (default 10)")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free id claimed "
                                                   "for this run, ftx8_interfaces_py.runtime.domains)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--role", choices=tuple(FLOOR_GRAPH), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    for flag, v, lo in (("--steps", args.steps, 10), ("--clock-every", args.clock_every, 1),
                        ("--telemetry-every", args.telemetry_every, 1)):
        if v < lo:
            ap.error(f"{flag} {v}: must be >= {lo}")
    if args.role:
        return role_main(args.role, args.steps, args.clock_every, args.telemetry_every)
    try:
        res = run_floor(args.steps, args.clock_every, args.telemetry_every, args.domain_id)
    except RuntimeError as exc:
        print(f"bench_floor: {exc}", file=sys.stderr)
        return 1
    print(f"transport floor, one process per node (zero-work replica, {args.steps} steps, /clock every "
          f"{args.clock_every}, telemetry every {args.telemetry_every}): real-time factor {res['rtf']:.3f}x; "
          f"step latency median {res['latency_median_us']:.0f} us, p99 {res['latency_p99_us']:.0f} us; "
          f"{1e3 / res['rtf']:.0f} us per step")
    for r, c in res["roles"].items():
        print(f"  {r:<11} received " + ", ".join(f"{t} {n}" for t, n in c.items()))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
