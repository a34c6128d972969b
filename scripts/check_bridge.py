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
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

MIN_RATE_FRAC, PERIOD_TOL, JITTER_PERIODS = 0.6, 0.10, 5.0
AGE_MEDIAN_S, AGE_P99_S, CLOCK_S = 0.005, 0.020, 1.0
V_TOL_ABS, V_TOL_REL, V_WINDOW_S = 0.1, 0.2, 0.1
FULL_EVERY = 25
W_MEAS_MARGIN = 1.05
CHECKS = ("types", "qos", "rate", "jitter", "monotonic", "clock", "latency", "frames", "units", "limits",
          "finite", "start", "reaction")
START_FUTURE_S = 0.002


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


class Checker:
    def __init__(self, node, ns: str, w_max: float):
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from ftx8_interfaces_py import qos
        self.node, self.ns, self.w_max = node, ns, w_max
        self.odom, self.rot = [], []      # (arrival ns, stamp ns, msg fields)
        self.clock_msgs = 0
        self.undecodable = 0
        self.status = []
        self.recording = True
        t = lambda name: f"/{ns}/{name}"  # noqa: E731
        self.topics = dict(odom=t("odom"), rotor_speed=t("rotor_speed"), rotor_cmd=t("rotor_cmd"),
                           status=t("bridge/status"), start=t("run/start"))
        # raw CDR, decoded by the graph's own codecs; every FULL_EVERY-th message also deserialised in
        # full for its frame ids and names (the checker must not load the machine it measures)
        node.create_subscription(Odometry, self.topics["odom"], self._on_odom, qos.CONTROL, raw=True)
        node.create_subscription(JointState, self.topics["rotor_speed"], self._on_rot, qos.CONTROL, raw=True)
        self.n_odom = self.n_rot = 0
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        node.create_subscription(Clock, "/clock", self._on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(Float64MultiArray, self.topics["status"], self._on_status, qos.TELEMETRY)
        from std_msgs.msg import Header
        self.starts = []   # (arrival ns, stamp ns, announcing node) of every run/start received
        node.create_subscription(Header, self.topics["start"], self._on_start, qos.LATCHED)
        self.pub_cmd = None

    def _on_start(self, msg):
        from ftx8_interfaces_py import conversions as cv
        self.starts.append((time.time_ns(), *cv.run_start_of(msg)))

    @staticmethod
    def _ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def _on_odom(self, data):
        if not self.recording:
            return
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message

        from ftx8_interfaces_py import conversions as cv

        from ftx8_interfaces_py import cdr
        now = time.time_ns()
        self.n_odom += 1
        if self.n_odom % FULL_EVERY == 1:
            m = deserialize_message(data, Odometry)
            frames = (m.header.frame_id, m.child_frame_id)
        else:
            frames = None
        try:
            t_ns, v = cdr.odom_from_cdr(data)
        except cdr.CdrError:
            self.undecodable += 1
            return
        self.odom.append((now, t_ns, frames, v[0:3], v[3:7], v[7:10], v[10:13]))

    def _on_rot(self, data):
        if not self.recording:
            return
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        now = time.time_ns()
        self.n_rot += 1
        m = deserialize_message(data, JointState) if self.n_rot % FULL_EVERY == 1 else None
        names = tuple(m.name) if m is not None else None
        if m is not None:
            vel = tuple(m.velocity)
            t_ns = self._ns(m.header.stamp)
        else:
            from ftx8_interfaces_py import conversions as cv
            from ftx8_interfaces_py import cdr
            try:
                t_ns, vel = cdr.rotor_from_cdr(data)
            except cdr.CdrError:
                self.undecodable += 1
                return
        self.rot.append((now, t_ns, names, tuple(vel)))

    def _on_clock(self, _m):
        self.clock_msgs += 1

    def _on_status(self, m):
        labels = m.layout.dim[0].label.split(",") if m.layout.dim else []
        self.status.append(dict(zip(labels, m.data)))


def _start_report(node, topic, types, starts, out):
    """The ``start`` check (module doc): the run/start publisher, and what it sent."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        out["start"].append(f"{topic}: no publisher (the bridge never announces the run start; the "
                            "controllers' reference would hold r_q(0))")
        return
    if types != ["std_msgs/msg/Header"]:
        out["start"].append(f"{topic}: type {types}, expected std_msgs/msg/Header")
    if len(infos) > 1:
        out["start"].append(f"{topic}: {len(infos)} publishers ({', '.join(i.node_name for i in infos)}), "
                            "expected one")
    for info in infos:
        q = info.qos_profile
        if q.reliability != ReliabilityPolicy.RELIABLE or q.durability != DurabilityPolicy.TRANSIENT_LOCAL:
            out["start"].append(f"{topic} from {info.node_name}: {q.reliability.name}/{q.durability.name}, "
                                "expected RELIABLE/TRANSIENT_LOCAL (LATCHED: a late reader must get it)")
    if not starts:
        out["_notes"].append(f"{topic}: no run start sent during the check (the bridge has not armed)")
        return
    arrival, t_ns, by = starts[0]
    if t_ns - arrival > START_FUTURE_S * 1e9:
        out["start"].append(f"{topic} from {by!r}: stamped {(t_ns - arrival) * 1e-9:.3f} s ahead of this "
                            "machine's clock")
    if len({s[1] for s in starts}) > 1:
        out["start"].append(f"{topic}: {len({s[1] for s in starts})} different run starts in one run")
    out["_figures"].append(f"run start from {by!r}, {(arrival - t_ns) * 1e-6:.1f} ms before it arrived here")


def _stamps_report(name, rows, rate, out):
    """rate, jitter, monotonic, clock, latency of one measurement topic (rows: arrival, stamp, ...)."""
    if len(rows) < 3:
        out["rate"].append(f"{name}: {len(rows)} messages received")
        return
    arr = np.array([r[0] for r in rows], dtype=np.int64)
    st = np.array([r[1] for r in rows], dtype=np.int64)
    d = np.diff(st) * 1e-9
    bad = int(np.sum(d <= 0))
    if bad:
        out["monotonic"].append(f"{name}: {bad} stamps not later than the previous one")
    span = (st.max() - st.min()) * 1e-9
    got = (len(st) - 1) / span if span > 0 else float("inf")
    period = 1.0 / rate
    pos = d[d > 0]
    med = float(np.median(pos)) if pos.size else float("nan")
    if got < MIN_RATE_FRAC * rate:
        out["rate"].append(f"{name}: {got:.0f} samples/s by the stamps, below {MIN_RATE_FRAC:.0%} of {rate:.0f} Hz")
    elif not abs(med - period) <= PERIOD_TOL * period:
        out["rate"].append(f"{name}: median stamp interval {med * 1e3:.3f} ms, not {period * 1e3:.3f} ms "
                           f"+- {PERIOD_TOL:.0%}")
    if pos.size and np.percentile(pos, 99) > JITTER_PERIODS * period:
        out["jitter"].append(f"{name}: p99 stamp interval {np.percentile(pos, 99) * 1e3:.2f} ms above "
                             f"{JITTER_PERIODS:g} periods")
    age = (arr - st) * 1e-9
    if np.median(np.abs(age)) > CLOCK_S:
        out["clock"].append(f"{name}: stamps {np.median(age):+.3f} s from this machine's clock (not the system "
                            "clock, or clocks not synchronised)")
    elif np.median(age) > AGE_MEDIAN_S or np.percentile(age, 99) > AGE_P99_S:
        out["latency"].append(f"{name}: age on arrival median {np.median(age) * 1e3:.2f} ms, p99 "
                              f"{np.percentile(age, 99) * 1e3:.2f} ms (at most {AGE_MEDIAN_S * 1e3:g} / "
                              f"{AGE_P99_S * 1e3:g} ms)")
    out["_figures"].append(f"{name}: {len(rows)} msgs, {got:.0f}/s, interval median {med * 1e3:.3f} ms p99 "
                           f"{np.percentile(pos, 99) * 1e3:.3f} ms, age median {np.median(age) * 1e3:.3f} ms "
                           f"p99 {np.percentile(age, 99) * 1e3:.3f} ms")


def _odom_report(rows, out):
    from ftx8_interfaces_py import topics
    from ftx8_control.rotation import R9_from_quat
    frames = {r[2] for r in rows if r[2] is not None}
    for f, c in frames:
        if (f, c) != (topics.FRAME_NED, topics.FRAME_BODY):
            out["frames"].append(f"odom: header.frame_id {f!r} / child_frame_id {c!r}, expected "
                                 f"{topics.FRAME_NED!r} / {topics.FRAME_BODY!r}")
    vals = np.array([(*r[3], *r[4], *r[5], *r[6]) for r in rows], dtype=float)
    fin = np.all(np.isfinite(vals), axis=1)
    if not np.all(fin):
        out["finite"].append(f"odom: {int(np.sum(~fin))} of {len(rows)} messages with non-finite values")
    good = [r for r, ok in zip(rows, fin) if ok]
    if not good:
        return
    qn = np.array([np.linalg.norm(r[4]) for r in good])
    if np.any(np.abs(qn - 1.0) > 1e-3):
        out["units"].append(f"odom: quaternion norm {qn.min():.4f}..{qn.max():.4f}, not 1")
        return
    # velocity frame: the displacement of p_n over a window of at least V_WINDOW_S against the time
    # integral of R(q) v_b over the same samples (trapezoids): equal for the body-frame velocity of
    # the pose whatever the sampling and the motion, up to the sensor noise
    st = np.array([r[1] for r in good], dtype=np.int64) * 1e-9
    p = np.array([r[3] for r in good])
    v_n = np.array([np.array(R9_from_quat(*r[4])).reshape(3, 3) @ np.array(r[5]) for r in good])
    errs, speeds = [], []
    i = 0
    for j in range(1, len(good)):
        if st[j] - st[i] >= V_WINDOW_S:
            T = st[j] - st[i]
            seg = np.diff(st[i:j + 1])[:, None]
            v_avg = np.sum(0.5 * (v_n[i:j] + v_n[i + 1:j + 1]) * seg, axis=0) / T
            errs.append(np.linalg.norm((p[j] - p[i]) / T - v_avg))
            speeds.append(np.linalg.norm(v_avg))
            i = j
    if errs:
        e, s = float(np.sqrt(np.mean(np.square(errs)))), float(np.sqrt(np.mean(np.square(speeds))))
        if e > V_TOL_ABS + V_TOL_REL * s:
            out["units"].append(f"odom: twist.linear is not the body-frame velocity of the pose: |d p_n/dt - "
                                f"R(q) v_b| RMS {e:.3f} m/s at {s:.3f} m/s")


def _rotor_report(rows, w_max, out, where="rotor_speed"):
    from ftx8_interfaces_py import topics
    names = {r[2] for r in rows if r[2] is not None}
    for n in names:
        if n != topics.ROTOR_NAMES:
            out["frames"].append(f"{where}: names {list(n)}, expected {list(topics.ROTOR_NAMES)}")
    lens = {len(r[3]) for r in rows}
    if lens != {8}:
        out["limits"].append(f"{where}: {sorted(lens)} velocities per message, expected 8")
        return
    w = np.array([r[3] for r in rows], dtype=float)
    fin = np.all(np.isfinite(w), axis=1)
    if not np.all(fin):
        out["finite"].append(f"{where}: {int(np.sum(~fin))} of {len(rows)} messages with non-finite speeds")
    wf = w[fin]
    hi = W_MEAS_MARGIN * w_max
    if wf.size and (wf.min() < 0 or wf.max() > hi):
        out["limits"].append(f"{where}: rotor speeds {wf.min():.1f}..{wf.max():.1f} rad/s outside [0, {hi:g}]")


def main(argv=None) -> int:
    args = parse(argv)
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from ftx8_control.chain import load_chain_params
    from ftx8_control.rotor_model import controller_lambda
    from ftx8_control.vehicle import hover_rotor_speeds
    from ftx8_interfaces_py import qos
    from ftx8_interfaces_py.config import ConfigError, default_config_dir
    cfg = args.config_dir or default_config_dir("ftx8_control")
    try:
        cp = load_chain_params(cfg / "vehicle.yaml", cfg / "control.yaml", "aa")
    except (ConfigError, OSError) as exc:
        print(f"check_bridge.py: error: {exc}", file=sys.stderr)
        return 2
    w_max = cp.vehicle.w_max
    w_hover = hover_rotor_speeds(cp.vehicle, controller_lambda(cp.vehicle, cp.rotor_model))
    ns = args.namespace.strip("/")
    rclpy.init()
    node = rclpy.create_node("check_bridge")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    out = {c: [] for c in CHECKS}
    out["_figures"], out["_notes"] = [], []

    graph = {"types": {}, "cmd_pubs": 0, "cmd_subs": 0, "t": 0.0}

    def look():
        """The graph as discovered so far (discovery is incremental: the union over the window)."""
        graph["t"] = time.monotonic()
        for name, ts in node.get_topic_names_and_types():
            graph["types"].setdefault(name, set()).update(ts)
        if ck.pub_cmd is None:  # before the checker itself publishes on rotor_cmd
            graph["cmd_pubs"] = max(graph["cmd_pubs"], node.count_publishers(ck.topics["rotor_cmd"]))
        graph["cmd_subs"] = max(graph["cmd_subs"], node.count_subscribers(ck.topics["rotor_cmd"]))

    def spin(seconds):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            ex.spin_once(timeout_sec=0.005)
            if time.monotonic() - graph["t"] > 0.25:
                look()

    try:
        ck = Checker(node, ns, w_max)
        T = ck.topics
        t0 = time.monotonic()  # discovery: wait (at most 10 s) for the measurement to flow
        while (len(ck.odom) < 5 or len(ck.rot) < 5) and time.monotonic() - t0 < 10.0:
            ex.spin_once(timeout_sec=0.01)
        ck.odom.clear()
        ck.rot.clear()
        spin(args.duration)
        ck.recording = False
        odom, rot = list(ck.odom), list(ck.rot)
        # -- types and QoS
        look()
        types = {k: sorted(v) for k, v in graph["types"].items()}
        for key, want in (("odom", "nav_msgs/msg/Odometry"), ("rotor_speed", "sensor_msgs/msg/JointState"),
                          ("rotor_cmd", "sensor_msgs/msg/JointState")):
            got = types.get(T[key])
            if got is None:
                out["types"].append(f"{T[key]}: not in the graph")
            elif got != [want]:
                out["types"].append(f"{T[key]}: type {got}, expected {want}")
        if graph["cmd_subs"] < 1:
            out["types"].append(f"{T['rotor_cmd']}: no subscriber (no bridge takes the commands)")
        for key in ("odom", "rotor_speed"):
            for info in node.get_publishers_info_by_topic(T[key]):
                q = info.qos_profile
                if q.reliability != ReliabilityPolicy.RELIABLE or q.durability != DurabilityPolicy.VOLATILE:
                    out["qos"].append(f"{T[key]} from {info.node_name}: {q.reliability.name}/{q.durability.name}, "
                                      "expected RELIABLE/VOLATILE (CONTROL)")
        if ck.clock_msgs:
            out["clock"].append(f"/clock published ({ck.clock_msgs} messages): a free-running bridge must not "
                                "(lock-step is the simulator's)")
        if ck.undecodable:
            out["types"].append(f"{ck.undecodable} measurement messages could not be decoded")
        _stamps_report("odom", odom, args.rate, out)
        _stamps_report("rotor_speed", rot, args.rate, out)
        if odom:
            _odom_report(odom, out)
        if rot:
            _rotor_report(rot, w_max, out)
        # -- reaction to bad and lost commands
        others = graph["cmd_pubs"]
        if others:
            # a second publisher on a bridge input is a contract violation the graph stops on
            # (ftx8_interfaces_py.runtime.integrity): the reaction is checked only with no controllers running
            out["_notes"].append(f"command reactions not checked: {others} rotor_cmd publisher(s) in the graph "
                                 "(a second one stops the run by design); run against a bridge without controllers")
        if not args.no_inject and odom and not others:
            pub = ck.pub_cmd = node.create_publisher(JointState, T["rotor_cmd"], qos.CONTROL)
            t0 = time.monotonic()
            while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 5.0:
                ex.spin_once(timeout_sec=0.01)
            rej0 = ck.status[-1].get("cmd_rejected") if ck.status else None
            ck.odom.clear()
            ck.rot.clear()
            ck.recording = True
            last = lambda: ck.rot[-1][1] if ck.rot else odom[-1][1]  # noqa: E731
            for w in (math.nan, math.inf, -100.0, 2.5 * w_max):
                for _ in range(5):
                    pub.publish(_rotor_msg(last(), [w] * 8))
                    spin(0.002)
            spin(0.5)
            ck.recording = False
            if len(ck.odom) < 0.1 * 0.5 * args.rate:
                out["reaction"].append(f"after NaN / out-of-range rotor commands the bridge published "
                                       f"{len(ck.odom)} odometry messages in 0.5 s")
            if ck.rot:
                sub = {k: [] for k in CHECKS}
                _rotor_report(list(ck.rot), w_max, sub)
                for k in ("finite", "limits"):
                    out["reaction"] += [f"after NaN / out-of-range commands: {m}" for m in sub[k]]
            if rej0 is not None and ck.status and ck.status[-1].get("cmd_rejected", 0) - rej0 < 20:
                out["reaction"].append(f"bridge/status counts {ck.status[-1].get('cmd_rejected', 0) - rej0:.0f} "
                                       "rejected commands of the 20 bad ones sent")
            # the checker is the only commander: hover for 1 s, then silence; the bridge must react
            t1 = time.monotonic()
            while time.monotonic() - t1 < 1.0:
                pub.publish(_rotor_msg(time.time_ns(), w_hover.tolist()))  # the commander's clock
                spin(0.005)
            ck.odom.clear()
            ck.recording = True
            spin(1.0)
            ck.recording = False
            lost = bool(ck.status) and ck.status[-1].get("state") == 3.0
            tail = [r for r in ck.odom if r[0] > ck.odom[0][0] + 0.5e9] if ck.odom else []
            if not lost and len(tail) > 0:
                out["reaction"].append("commands lost for 1 s: the bridge neither reported the loss "
                                       "(bridge/status state lost) nor stopped")
        # after the reaction phase: a bridge that starts its run on the first commands (the simulator,
        # the stand-in bridge) has sent its start by now
        spin(0.1)
        _start_report(node, T["start"], types.get(T["start"]), ck.starts, out)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    for line in out["_figures"] + out["_notes"]:
        print(f"  {line}")
    bad = 0
    for c in CHECKS:
        if out[c]:
            for m in out[c]:
                print(f"VIOLATION {c}: {m}")
                bad += 1
        else:
            print(f"ok {c}")
    if bad:
        print(f"check_bridge: {bad} violation(s): {', '.join(c for c in CHECKS if out[c])}", file=sys.stderr)
        return 1
    print("check_bridge: the bridge conforms")
    return 0


def _rotor_msg(t_ns: int, w):
    from ftx8_interfaces_py import conversions as cv
    from ftx8_interfaces_py import cdr
    return cdr.rotor_cdr(int(t_ns), [float(x) for x in w])


if __name__ == "__main__":
    sys.exit(main())
