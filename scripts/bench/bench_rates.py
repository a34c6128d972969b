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
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SETTLE_S = 1.0  # s (wall) after every link of the chain is matched, before step 0


def fly(scenario: str, controller: str, t_end: float, rate_hz: float, odom_hz: float, ref_file: Path,
        timeout_s: float = 30.0) -> dict:
    """One flight of the four free-running controller nodes against the plant (module doc)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from ftx8_control.nodes.stages import NODE_CLASSES
    from ftx8_interfaces_py import conversions as cv
    from ftx8_interfaces_py import cdr
    from ftx8_interfaces_py import qos, topics
    from ftx8_interfaces_py.runtime import timing
    from ftx8_sim import plant
    from ftx8_sim.batch import setup
    from ftx8_sim.metrics import compute_metrics

    sc, pp, _ = setup(scenario, controller, None, None, t_end=t_end)
    dt = sc.dt
    ctrl_every = int(round(1.0 / (rate_hz * dt)))
    odom_every = int(round(1.0 / (odom_hz * dt)))
    if abs(ctrl_every * rate_hz * dt - 1) > 1e-9 or abs(odom_every * odom_hz * dt - 1) > 1e-9:
        raise SystemExit(f"bench_rates.py: rate {rate_hz} Hz and odometry {odom_hz} Hz must divide "
                         f"the plant rate {1 / dt:.0f} Hz")
    n = int(round(sc.t_end / dt)) + 1
    rclpy.init()
    nodes = []
    try:
        params = [Parameter("mode", value="free"), Parameter("rate_hz", value=float(rate_hz)),
                  Parameter("use_sim_time", value=True), Parameter("controller", value=controller),
                  Parameter("telemetry_every", value=100000)]
        for cls in NODE_CLASSES.values():
            extra = [Parameter("reference_file", value=str(ref_file))] if "reference_file" in cls.EXTRA else []
            nodes.append(cls(namespace="ftx8", parameter_overrides=params + extra))
        drv = Node("rates_driver", namespace="ftx8")
        pub_clock = drv.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        pub_odom = drv.create_publisher(Odometry, topics.relative(topics.ODOM), qos.CONTROL)
        pub_w = drv.create_publisher(JointState, topics.relative(topics.ROTOR_SPEED), qos.CONTROL)
        from std_msgs.msg import Header
        pub_start = drv.create_publisher(Header, topics.relative(topics.RUN_START), qos.LATCHED)
        got = {}
        sp = {"q": np.full(4, np.nan)}

        def on_cmd(data):
            t_ns, w = cdr.rotor_from_cdr(data)
            got[t_ns] = w

        def on_sp(data):
            sp["q"] = np.array(cdr.pose4_from_cdr(data)[1])
        drv.create_subscription(JointState, topics.relative(topics.ROTOR_CMD), on_cmd, qos.CONTROL, raw=True)
        drv.create_subscription(PoseStamped, topics.relative(topics.SETPOINT_POSE), on_sp, qos.CONTROL, raw=True)
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()  # as run_nodes: about 3x less overhead per callback than the SingleThreaded one
        for nd in nodes + [drv]:
            ex.add_node(nd)
        obs, adm, pos, att = nodes
        # every link of the chain matched before step 0 (a sample sent before would be lost)
        links = [(pub_odom, 3), (pub_w, 2), (obs.pub, 1), (adm.pubs["sp"], 3), (pos.pub, 1), (att.pub, 1)]
        t0 = time.monotonic()
        while any(p.get_subscription_count() < k for p, k in links):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - t0 > timeout_s:
                raise RuntimeError(f"graph not connected after {timeout_s} s")
        # a writer can count a reader matched before the reader has matched the writer (it would drop
        # step 0, and a free-running node does not take a repeated stamp): let discovery settle
        t0 = time.monotonic()
        while time.monotonic() - t0 < SETTLE_S:
            ex.spin_once(timeout_sec=0.01)
        # the run starts at plant time 0, announced as any plant side does (docs/hardware_bridge.md,
        # "Run start"); the admittance's reference waits for it, so step 0 waits until it is in
        pub_start.publish(cv.run_start_msg(timing.t_ns_of(0, dt), drv.get_name()))
        t0 = time.monotonic()
        while adm.run_start_ns is None:
            ex.spin_once(timeout_sec=0.01)
            if time.monotonic() - t0 > timeout_s:
                raise RuntimeError(f"the admittance did not get the run start within {timeout_s} s")
        x = plant.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
        w_cmd = np.array(x.w, float)
        rows = {k: [] for k in ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")}
        wall0 = time.monotonic()
        for k in range(n):
            t_ns = timing.t_ns_of(k, dt)
            pub_clock.publish(cdr.clock_cdr(t_ns))
            if k % odom_every == 0:
                pub_odom.publish(cdr.odom_cdr(t_ns, x.p_n.tolist(), x.q.tolist(), x.v_b.tolist(),
                                             x.omega_b.tolist()))
            pub_w.publish(cdr.rotor_cdr(t_ns, np.asarray(x.w, float).tolist()))
            if k % ctrl_every == 0:
                tw = time.monotonic()
                while t_ns not in got:
                    ex.spin_once(timeout_sec=0.01)
                    if time.monotonic() - tw > timeout_s:
                        raise RuntimeError(f"no rotor command for t = {k * dt:.3f} s after {timeout_s} s")
                w_cmd = np.asarray(got.pop(t_ns), float)
            else:
                ex.spin_once(timeout_sec=0.0)
            f_T_n, a_n = plant.contact_truth(x, pp)
            for key, v in (("t", k * dt), ("p_n", x.p_n), ("q_sp", sp["q"]), ("f_T_n", f_T_n),
                           ("xi", x.xi), ("a_n", a_n)):
                rows[key].append(np.array(v, float))
            if k < n - 1:
                x = plant.step(x, w_cmd, pp, dt)
        wall = time.monotonic() - wall0
        A = {k: np.array(v) for k, v in rows.items()}
        m = compute_metrics(A["t"], A["a_n"], A["p_n"], A["q_sp"], A["f_T_n"], A["xi"], pp.arm)
        summ = {nd.get_name(): nd.loop_summary() for nd in nodes}
        return dict(rate_hz=rate_hz, odom_hz=odom_hz, wall_s=wall, metrics=m, log=A,
                    steps={k: v["steps"] for k, v in summ.items()},
                    slips={k: v["slips"] for k, v in summ.items()},
                    failsafe_steps={k: v["failsafe_steps"] for k, v in summ.items()})
    finally:
        for nd in nodes:
            try:
                nd.lockstep = True  # no LOOP line: these figures are the plant's time, not the wall's
                nd.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        rclpy.try_shutdown()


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
        from ftx8_interfaces_py.runtime.domains import claim_domain
        claim = claim_domain()  # noqa: F841 - held until exit
        os.environ["ROS_DOMAIN_ID"] = str(claim.id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import yaml

    from ftx8_interfaces_py.config import to_dict
    from ftx8_sim.batch import run
    from ftx8_sim.scenario import load_scenario
    sc = load_scenario(args.scenario)
    _, b = run(args.scenario, args.controller, None, log=True, t_end=args.t_end)
    from ftx8_sim.metrics import compute_metrics, METRIC_KEYS
    from ftx8_sim.batch import setup
    _, pp, _ = setup(args.scenario, args.controller, None, None, t_end=args.t_end)
    mb = compute_metrics(b["t"], b["a_n"], b["p_n"], b["q_sp"], b["f_T_n"], b["xi"], pp.arm)
    out = dict(batch=mb, runs=[])
    with tempfile.TemporaryDirectory(prefix="ftx8_rates_") as tmp:
        ref = Path(tmp) / "reference.yaml"
        ref.write_text(yaml.safe_dump({"admittance": {"ros__parameters": {"reference": to_dict(sc.reference)}}}))
        print(f"batch (all 1 kHz): " + "  ".join(f"{k} {mb[k]:.4g}" for k in METRIC_KEYS))
        for rate in rates:
            r = fly(args.scenario, args.controller, args.t_end, rate, args.odom_hz, ref)
            A = r.pop("log")
            dp = float(np.max(np.abs(A["p_n"] - b["p_n"])))
            ok = np.all(np.isfinite(A["q_sp"]), axis=1)
            dq = float(np.max(np.abs(A["q_sp"][ok, :3] - b["q_sp"][ok, :3])))
            m = r["metrics"]
            rel = {k: (m[k] / mb[k] - 1.0) if mb[k] else float("nan") for k in METRIC_KEYS}
            r.update(max_dp_m=dp, max_dq_sp_m=dq, rel=rel, first_setpoint_s=float(A["t"][np.argmax(ok)]))
            out["runs"].append(r)
            print(f"control {rate:g} Hz, odometry {args.odom_hz:g} Hz: "
                  + "  ".join(f"{k} {m[k]:.4g} ({rel[k]:+.1%})" for k in METRIC_KEYS)
                  + f"; max |p_n - batch| {dp * 1e3:.2f} mm, max |q_sp - batch| {dq * 1e3:.2f} mm; "
                  f"steps {r['steps']}, slips {sum(r['slips'].values())}, wall {r['wall_s']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
