#!/usr/bin/env python3
"""Conformance check of a running hardware bridge (or simulator) against the contract of docs/hardware_bridge.md.

    scripts/check_bridge.py --domain-id N [--duration S] [--namespace ftx8] [--rate HZ] [--config-dir DIR]
                            [--no-inject]

Joins the running graph in domain N, listens for ``--duration`` seconds (default 3) and checks:

==========  ===========================================================================================
check       what is a violation
==========  ===========================================================================================
types       odom not nav_msgs/msg/Odometry, rotor_speed / rotor_cmd not sensor_msgs/msg/JointState, no
            bridge subscribed to rotor_cmd
qos         a measurement publisher not reliable / volatile (the CONTROL profile, ftx8_interfaces_py.qos)
rate        fewer than 60 % of ``--rate`` samples per second (from the stamps), or the stamp intervals'
            median more than 10 % off 1 / rate
jitter      p99 of the stamp intervals above 5 periods
monotonic   a stamp not later than the previous one on its topic
clock       /clock published (a free-running bridge runs on its clock; lock-step is for simulation), or
            stamps more than 1 s from this machine's clock (not the system clock / not synchronised)
latency     age on arrival (arrival - stamp) with a median above 5 ms or a p99 above 20 ms (max_age_s,
            beyond which the controllers treat an input as missing)
frames      odom header.frame_id != ned or child_frame_id != base_link_frd; rotor_speed names not
            rotor_1..rotor_8 in order
units       quaternion norm not 1; velocity not the body-frame (FRD) velocity of the pose (the
            displacement of p_n over 100 ms against the integral of R(q) v_b, beyond 0.1 m/s + 20 %)
limits      a measured rotor speed outside [0, 1.05 w_max] (vehicle.yaml's w_max; 5 % for the speed
            sensor's noise at saturation), not 8 of them
finite      a non-finite value in any measurement
start       no ``run/start`` publisher, or one that is not std_msgs/msg/Header, reliable and transient
            local (``LATCHED``), or more than one; a run start stamped ahead of this machine's clock (by
            more than 2 ms) or a second, different one. The run start is the run's t = 0 (the first
            arming of a bridge), from which the controllers' reference runs; a bridge that never
            announces it leaves the vehicle holding r_q(0). Its stamp is checked when one was sent
            (the checker's reader is transient local, so a start before it joined counts)
reaction    only when nothing else commands the bridge (a second rotor_cmd publisher stops a run by
            design, ftx8_interfaces_py.runtime.integrity): after NaN and out-of-range rotor commands the
            bridge stops publishing, publishes non-finite or out-of-range rotor speeds, or (a bridge
            with bridge/status) does not count them rejected; then the checker commands hover for 1 s
            and falls silent: the bridge must react (bridge/status state ``lost``, or stop publishing)
==========  ===========================================================================================

Prints one line per check (``ok`` or ``VIOLATION <check>: ...``); exits 1 naming each violation,
0 when there is none, 2 for bad arguments.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domain-id", type=int, required=True, help="ROS_DOMAIN_ID of the running graph")
    ap.add_argument("--duration", type=float, default=3.0, help="seconds of listening (default 3)")
    ap.add_argument("--namespace", default="ftx8", help="namespace of the graph (default ftx8)")
    ap.add_argument("--rate", type=float, default=1000.0, help="nominal sensor rate, Hz (default 1000)")
    ap.add_argument("--config-dir", type=Path, help="config directory with vehicle.yaml (w_max); default the installed one")
    ap.add_argument("--no-inject", action="store_true", help="passive only: no rotor commands sent (no reaction check)")
    args = ap.parse_args(argv)
    if not 0 <= args.domain_id <= 232:
        ap.error(f"--domain-id {args.domain_id}: must be in 0..232")
    if not 0.5 <= args.duration <= 3600:
        ap.error(f"--duration {args.duration}: must be in [0.5, 3600] s")
    if not args.rate > 0:
        ap.error(f"--rate {args.rate}: must be > 0")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    # rclpy and the compiled core load in seconds: imported once the arguments are good
    from ftx8_control.nodes.bridge_check import run_check
    return run_check(args)


if __name__ == "__main__":
    sys.exit(main())
