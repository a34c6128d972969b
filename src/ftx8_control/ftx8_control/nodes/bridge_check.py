"""Conformance check of a running hardware bridge (or simulator) against the contract of
docs/hardware_bridge.md: the library of ``scripts/check_bridge.py`` (its docstring lists every check
and what violates it). Needs rclpy and the controllers' configuration, not the simulator.

:func:`run_check` joins the graph, listens, optionally injects bad and lost rotor commands, and
prints one line per check (``ok`` or ``VIOLATION <check>: ...``); it returns 1 naming each
violation, 0 when there is none, 2 for an unreadable configuration.
"""
from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from ftx8_interfaces_py import cdr, conversions as cv, qos, topics
from ftx8_interfaces_py.config import ConfigError, default_config_dir

from ..bridge import LOST, STATES
from ..chain import load_chain_params
from ..rotation import R9_from_quat
from ..rotor_model import controller_lambda
from ..vehicle import hover_rotor_speeds

MIN_RATE_FRAC, PERIOD_TOL, JITTER_PERIODS = 0.6, 0.10, 5.0
AGE_MEDIAN_S, AGE_P99_S, CLOCK_S = 0.005, 0.020, 1.0
V_TOL_ABS, V_TOL_REL, V_WINDOW_S = 0.1, 0.2, 0.1
FULL_EVERY = 25
W_MEAS_MARGIN = 1.05
CHECKS = ("types", "qos", "rate", "jitter", "monotonic", "clock", "latency", "frames", "units", "limits",
          "finite", "start", "reaction")
START_FUTURE_S = 0.002
NODE_NAME = "check_bridge"
#: bridge/status ``state`` (the index in bridge.STATES) of a bridge that has lost its commands
STATE_LOST = float(STATES.index(LOST))


class Checker:
    """The checker's subscriptions (raw CDR, decoded by the graph's own codecs; every FULL_EVERY-th
    message also deserialised in full for its frame ids and names: the checker must not load the
    machine it measures) and what it has seen of the graph (the union over the window)."""

    def __init__(self, node, ex, ns: str, w_max: float):
        self.node, self.ex, self.ns, self.w_max = node, ex, ns, w_max
        self.odom, self.rot = [], []      # (arrival ns, stamp ns, msg fields)
        self.clock_msgs = 0
        self.undecodable = 0
        self.status = []
        self.recording = True
        t = lambda name: f"/{ns}/{name}"  # noqa: E731
        self.topics = dict(odom=t("odom"), rotor_speed=t("rotor_speed"), rotor_cmd=t("rotor_cmd"),
                           status=t("bridge/status"), start=t("run/start"))
        node.create_subscription(Odometry, self.topics["odom"], self._on_odom, qos.CONTROL, raw=True)
        node.create_subscription(JointState, self.topics["rotor_speed"], self._on_rot, qos.CONTROL, raw=True)
        self.n_odom = self.n_rot = 0
        node.create_subscription(Clock, "/clock", self._on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(Float64MultiArray, self.topics["status"], self._on_status, qos.TELEMETRY)
        self.starts = []   # (arrival ns, stamp ns, announcing node) of every run/start received
        node.create_subscription(Header, self.topics["start"], self._on_start, qos.LATCHED)
        self.pub_cmd = None
        self.graph = {"types": {}, "cmd_pubs": 0, "cmd_subs": 0, "t": 0.0}

    def _on_start(self, msg):
        self.starts.append((time.time_ns(), *cv.run_start_of(msg)))

    def _on_odom(self, data):
        if not self.recording:
            return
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
        now = time.time_ns()
        self.n_rot += 1
        m = deserialize_message(data, JointState) if self.n_rot % FULL_EVERY == 1 else None
        names = tuple(m.name) if m is not None else None
        if m is not None:
            vel = tuple(m.velocity)
            t_ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        else:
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

    def look(self):
        """The graph as discovered so far (discovery is incremental: the union over the window)."""
        g, node = self.graph, self.node
        g["t"] = time.monotonic()
        for name, ts in node.get_topic_names_and_types():
            g["types"].setdefault(name, set()).update(ts)
        if self.pub_cmd is None:  # before the checker itself publishes on rotor_cmd
            g["cmd_pubs"] = max(g["cmd_pubs"], node.count_publishers(self.topics["rotor_cmd"]))
        g["cmd_subs"] = max(g["cmd_subs"], node.count_subscribers(self.topics["rotor_cmd"]))

    def spin(self, seconds):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.005)
            if time.monotonic() - self.graph["t"] > 0.25:
                self.look()

    def record(self, seconds):
        """Clear the measurement lists, record for ``seconds``; (odom, rotor rows)."""
        self.odom.clear()
        self.rot.clear()
        self.recording = True
        self.spin(seconds)
        self.recording = False
        return list(self.odom), list(self.rot)


def new_report() -> dict:
    out = {c: [] for c in CHECKS}
    out["_figures"], out["_notes"] = [], []
    return out


def _start_report(node, topic, types, starts, out):
    """The ``start`` check (scripts/check_bridge.py): the run/start publisher, and what it sent."""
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


def _age_report(name, age, out):
    """clock and latency: the age on arrival (arrival - stamp, s) of a topic's messages."""
    if np.median(np.abs(age)) > CLOCK_S:
        out["clock"].append(f"{name}: stamps {np.median(age):+.3f} s from this machine's clock (not the system "
                            "clock, or clocks not synchronised)")
    elif np.median(age) > AGE_MEDIAN_S or np.percentile(age, 99) > AGE_P99_S:
        out["latency"].append(f"{name}: age on arrival median {np.median(age) * 1e3:.2f} ms, p99 "
                              f"{np.percentile(age, 99) * 1e3:.2f} ms (at most {AGE_MEDIAN_S * 1e3:g} / "
                              f"{AGE_P99_S * 1e3:g} ms)")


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
    _age_report(name, age, out)
    out["_figures"].append(f"{name}: {len(rows)} msgs, {got:.0f}/s, interval median {med * 1e3:.3f} ms p99 "
                           f"{np.percentile(pos, 99) * 1e3:.3f} ms, age median {np.median(age) * 1e3:.3f} ms "
                           f"p99 {np.percentile(age, 99) * 1e3:.3f} ms")


def _velocity_frame_error(good) -> tuple[float, float] | None:
    """RMS of |d p_n/dt - R(q) v_b| and of the speed over windows of at least V_WINDOW_S: the
    displacement of p_n against the time integral of R(q) v_b over the same samples (trapezoids),
    equal for the body-frame velocity of the pose whatever the sampling and the motion, up to the
    sensor noise. None without a whole window."""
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
    if not errs:
        return None
    return float(np.sqrt(np.mean(np.square(errs)))), float(np.sqrt(np.mean(np.square(speeds))))


def _odom_report(rows, out):
    """frames, finite and units of the odometry."""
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
    es = _velocity_frame_error(good)
    if es is not None and es[0] > V_TOL_ABS + V_TOL_REL * es[1]:
        out["units"].append(f"odom: twist.linear is not the body-frame velocity of the pose: |d p_n/dt - "
                            f"R(q) v_b| RMS {es[0]:.3f} m/s at {es[1]:.3f} m/s")


def _rotor_report(rows, w_max, out, where="rotor_speed"):
    """frames (joint names), limits and finite of the measured rotor speeds."""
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


def _graph_report(ck, types, out):
    """types, qos and clock from the discovered graph."""
    T = ck.topics
    for key, want in (("odom", "nav_msgs/msg/Odometry"), ("rotor_speed", "sensor_msgs/msg/JointState"),
                      ("rotor_cmd", "sensor_msgs/msg/JointState")):
        got = types.get(T[key])
        if got is None:
            out["types"].append(f"{T[key]}: not in the graph")
        elif got != [want]:
            out["types"].append(f"{T[key]}: type {got}, expected {want}")
    if ck.graph["cmd_subs"] < 1:
        out["types"].append(f"{T['rotor_cmd']}: no subscriber (no bridge takes the commands)")
    for key in ("odom", "rotor_speed"):
        for info in ck.node.get_publishers_info_by_topic(T[key]):
            q = info.qos_profile
            if q.reliability != ReliabilityPolicy.RELIABLE or q.durability != DurabilityPolicy.VOLATILE:
                out["qos"].append(f"{T[key]} from {info.node_name}: {q.reliability.name}/{q.durability.name}, "
                                  "expected RELIABLE/VOLATILE (CONTROL)")
    if ck.clock_msgs:
        out["clock"].append(f"/clock published ({ck.clock_msgs} messages): a free-running bridge must not "
                            "(lock-step is the simulator's)")
    if ck.undecodable:
        out["types"].append(f"{ck.undecodable} measurement messages could not be decoded")


def _rotor_msg(t_ns: int, w):
    return cdr.rotor_cdr(int(t_ns), [float(x) for x in w])


def _bad_commands(ck, pub, last_odom_stamp, rate, out):
    """NaN and out-of-range rotor commands: the bridge must keep publishing finite speeds in range
    and (with bridge/status) count them rejected."""
    rej0 = ck.status[-1].get("cmd_rejected") if ck.status else None
    ck.odom.clear()
    ck.rot.clear()
    ck.recording = True
    last = lambda: ck.rot[-1][1] if ck.rot else last_odom_stamp  # noqa: E731
    for w in (math.nan, math.inf, -100.0, 2.5 * ck.w_max):
        for _ in range(5):
            pub.publish(_rotor_msg(last(), [w] * 8))
            ck.spin(0.002)
    ck.spin(0.5)
    ck.recording = False
    if len(ck.odom) < 0.1 * 0.5 * rate:
        out["reaction"].append(f"after NaN / out-of-range rotor commands the bridge published "
                               f"{len(ck.odom)} odometry messages in 0.5 s")
    if ck.rot:
        sub = new_report()
        _rotor_report(list(ck.rot), ck.w_max, sub)
        for k in ("finite", "limits"):
            out["reaction"] += [f"after NaN / out-of-range commands: {m}" for m in sub[k]]
    if rej0 is not None and ck.status and ck.status[-1].get("cmd_rejected", 0) - rej0 < 20:
        out["reaction"].append(f"bridge/status counts {ck.status[-1].get('cmd_rejected', 0) - rej0:.0f} "
                               "rejected commands of the 20 bad ones sent")


def _lost_commands(ck, pub, w_hover, out):
    """The checker is the only commander: hover for 1 s, then silence; the bridge must react."""
    t1 = time.monotonic()
    while time.monotonic() - t1 < 1.0:
        pub.publish(_rotor_msg(time.time_ns(), w_hover.tolist()))  # the commander's clock
        ck.spin(0.005)
    ck.odom.clear()
    ck.recording = True
    ck.spin(1.0)
    ck.recording = False
    lost = bool(ck.status) and ck.status[-1].get("state") == STATE_LOST
    tail = [r for r in ck.odom if r[0] > ck.odom[0][0] + 0.5e9] if ck.odom else []
    if not lost and len(tail) > 0:
        out["reaction"].append("commands lost for 1 s: the bridge neither reported the loss "
                               "(bridge/status state lost) nor stopped")


def _reaction(ck, odom, rate, w_hover, out):
    """The ``reaction`` check, only when nothing else commands the bridge."""
    pub = ck.pub_cmd = ck.node.create_publisher(JointState, ck.topics["rotor_cmd"], qos.CONTROL)
    t0 = time.monotonic()
    while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 5.0:
        ck.ex.spin_once(timeout_sec=0.01)
    _bad_commands(ck, pub, odom[-1][1], rate, out)
    _lost_commands(ck, pub, w_hover, out)


def _check(ck, args, w_hover, out):
    t0 = time.monotonic()  # discovery: wait (at most 10 s) for the measurement to flow
    while (len(ck.odom) < 5 or len(ck.rot) < 5) and time.monotonic() - t0 < 10.0:
        ck.ex.spin_once(timeout_sec=0.01)
    odom, rot = ck.record(args.duration)
    ck.look()
    types = {k: sorted(v) for k, v in ck.graph["types"].items()}
    _graph_report(ck, types, out)
    _stamps_report("odom", odom, args.rate, out)
    _stamps_report("rotor_speed", rot, args.rate, out)
    if odom:
        _odom_report(odom, out)
    if rot:
        _rotor_report(rot, ck.w_max, out)
    others = ck.graph["cmd_pubs"]
    if others:
        # a second publisher on a bridge input is a contract violation the graph stops on
        # (ftx8_interfaces_py.runtime.integrity): the reaction is checked only with no controllers running
        out["_notes"].append(f"command reactions not checked: {others} rotor_cmd publisher(s) in the graph "
                             "(a second one stops the run by design); run against a bridge without controllers")
    if not args.no_inject and odom and not others:
        _reaction(ck, odom, args.rate, w_hover, out)
    # after the reaction phase: a bridge that starts its run on the first commands (the simulator,
    # the stand-in bridge) has sent its start by now
    ck.spin(0.1)
    _start_report(ck.node, ck.topics["start"], types.get(ck.topics["start"]), ck.starts, out)


def print_report(out) -> int:
    """The figures and notes, one line per check; 1 naming the violations, else 0."""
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


def run_check(args) -> int:
    """The check for ``args`` (domain_id, duration, namespace, rate, config_dir, no_inject)."""
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cfg = args.config_dir or default_config_dir("ftx8_control")
    try:
        cp = load_chain_params(cfg / "vehicle.yaml", cfg / "control.yaml", "aa")
    except (ConfigError, OSError) as exc:
        print(f"check_bridge.py: error: {exc}", file=sys.stderr)
        return 2
    w_hover = hover_rotor_speeds(cp.vehicle, controller_lambda(cp.vehicle, cp.rotor_model))
    rclpy.init()
    node = rclpy.create_node(NODE_NAME)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    out = new_report()
    try:
        _check(Checker(node, ex, args.namespace.strip("/"), cp.vehicle.w_max), args, w_hover, out)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return print_report(out)
