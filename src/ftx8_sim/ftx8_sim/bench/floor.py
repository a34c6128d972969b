"""Transport floor of the per-node lock-step graph (``scripts/bench/bench_floor.py``, whose docstring
says what it measures): five bare rclpy processes with the graph's topics, types, message sizes, QoS,
fan-out, executor and step protocol, and no work in any callback. The wiring is :data:`FLOOR_GRAPH`.

A replica process is ``python -m ftx8_sim.bench.floor STEPS CLOCK_EVERY TELEMETRY_EVERY ROLE``.
"""
from __future__ import annotations

import importlib
import json
import os
import signal
import statistics
import subprocess
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from ftx8_interfaces_py import cdr, qos, topics as tp
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.runtime.domains import claim_domain

#: labelled state lengths of the stages' telemetry (about the real nodes' field counts)
STATE_LEN = {tp.NODE_OBSERVER: 24, tp.NODE_ADMITTANCE: 60, tp.NODE_POSITION: 40, tp.NODE_ATTITUDE: 40}

#: role -> (inputs, trigger, output, telemetry topics): the lock-step graph of docs/topics.md.
#: The simulator's "trigger" is the rotor command (with the setpoint, both needed to step).
FLOOR_GRAPH = {
    tp.NODE_SIM: ((tp.ROTOR_CMD, tp.SETPOINT_POSE), tp.ROTOR_CMD, (tp.ODOM, tp.ROTOR_SPEED),
                  (tp.CONTACT_FORCE, tp.CONTACT_WRENCH_BODY, tp.CONTACT_STATE, tp.BEAM_TIP)),
    tp.NODE_OBSERVER: ((tp.ODOM, tp.ROTOR_SPEED), tp.ROTOR_SPEED, (tp.WRENCH_ESTIMATE,), (tp.OBSERVER_STATE,)),
    tp.NODE_ADMITTANCE: ((tp.WRENCH_ESTIMATE,), tp.WRENCH_ESTIMATE, (tp.SETPOINT_POSE,),
                         (tp.SETPOINT_TWIST, tp.SETPOINT_ACCEL, tp.REFERENCE_POSE, tp.REFERENCE_TWIST,
                          tp.REFERENCE_ACCEL, tp.ADMITTANCE_STATE)),
    tp.NODE_POSITION: ((tp.SETPOINT_POSE, tp.ODOM, tp.ROTOR_SPEED), tp.SETPOINT_POSE, (tp.ACCEL_CMD,),
                       (tp.POSITION_STATE,)),
    tp.NODE_ATTITUDE: ((tp.ACCEL_CMD, tp.SETPOINT_POSE, tp.ODOM), tp.ACCEL_CMD, (tp.ROTOR_CMD,),
                       (tp.ATTITUDE_STATE,)),
}


def floor_subscribers() -> dict:
    """Subscribers of each control topic in :data:`FLOOR_GRAPH` (= topics.GRAPH_SUBSCRIBERS)."""
    out: dict = {}
    for inputs, _trig, _outs, _tele in FLOOR_GRAPH.values():
        for t in inputs:
            out[t] = out.get(t, 0) + 1
    return out


def encoders(role: str):
    """topic -> function(t_ns) -> CDR bytes of a message of the real size on that topic."""
    z3, z4, z8 = (0.0,) * 3, [0.0, 0.0, 0.0, 0.0], [0.0] * 8
    enc = {
        tp.ODOM: lambda t: cdr.odom_cdr(t, z3, (1.0, 0.0, 0.0, 0.0), z3, z3),
        tp.ROTOR_SPEED: lambda t: cdr.rotor_cdr(t, z8),
        tp.ROTOR_CMD: lambda t: cdr.rotor_cdr(t, z8),
        tp.WRENCH_ESTIMATE: lambda t: cdr.wrench_cdr(t, tp.FRAME_NED, z3, z3),
        tp.SETPOINT_POSE: lambda t: cdr.pose4_cdr(t, z4),
        tp.ACCEL_CMD: lambda t: cdr.accel3_cdr(t, z3),
        tp.CONTACT_FORCE: lambda t: cdr.wrench_cdr(t, tp.FRAME_NED, z3, z3),
        tp.CONTACT_WRENCH_BODY: lambda t: cdr.wrench_cdr(t, tp.FRAME_BODY, z3, z3),
        tp.BEAM_TIP: lambda t: cdr.odom_cdr(t, z3, (1.0, 0.0, 0.0, 0.0), z3, z3),
        tp.SETPOINT_TWIST: lambda t: cdr.accel3_cdr(t, z3),   # TwistStamped: the same layout as AccelStamped
        tp.SETPOINT_ACCEL: lambda t: cdr.accel3_cdr(t, z3),
        tp.REFERENCE_POSE: lambda t: cdr.pose4_cdr(t, z4),
        tp.REFERENCE_TWIST: lambda t: cdr.accel3_cdr(t, z3),
        tp.REFERENCE_ACCEL: lambda t: cdr.accel3_cdr(t, z3),
    }
    n = STATE_LEN.get(role, 7)
    for t in (tp.OBSERVER_STATE, tp.ADMITTANCE_STATE, tp.POSITION_STATE, tp.ATTITUDE_STATE, tp.CONTACT_STATE):
        lab = cdr.LabelledCdr(tuple(f"v{i}" for i in range(n)))
        enc[t] = lambda _t, lab=lab, n=n: lab((0.0,) * n)
    return enc


def _msg_class(topic: str):
    pkg, _msg, name = tp.TOPIC_TYPES[topic].split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


#: the simulator's replica resends step 0 after this long without its answers (s)
RESEND_S = 1.0


class _Replica:
    """One process of the replica: its node, publishers, input counts and (the simulator's) figures."""

    def __init__(self, role: str, steps: int, clock_every: int, telemetry_every: int):
        self.role, self.steps, self.clock_every, self.telemetry_every = role, steps, clock_every, telemetry_every
        self.inputs, self.trigger, self.outputs, tele = FLOOR_GRAPH[role]
        self.enc = encoders(role)
        self.node = node = rclpy.create_node(f"floor_{role}")
        self.pubs = {t: node.create_publisher(_msg_class(t), tp.relative(t), qos.CONTROL) for t in self.outputs}
        self.tpubs = {t: node.create_publisher(_msg_class(t), tp.relative(t), qos.TELEMETRY) for t in tele}
        # the steps each input was seen at (a step the simulator's replica resends counts once)
        self.seen = {t: set() for t in self.inputs}
        self.dt = 1e-3
        self.out = {"role": role}
        self.done = Future()

    def telemetry(self, t_ns):
        if timing.step_index(t_ns, self.dt) % self.telemetry_every == 0:
            for t, p in self.tpubs.items():
                p.publish(self.enc[t](t_ns))

    def _subscribe(self, topic, cb):
        self.node.create_subscription(_msg_class(topic), tp.relative(topic), cb, qos.CONTROL, raw=True)

    # -- the simulator's replica: step k+1 once step k's rotor command and setpoint are back
    def wire_sim(self):
        self.clock_pub = self.node.create_publisher(_msg_class(tp.CLOCK), tp.CLOCK, qos.CLOCK)
        self.st = {"k": 0, "back": {tp.ROTOR_CMD: -1, tp.SETPOINT_POSE: -1}, "t_pub": 0.0, "t_sent": 0.0, "t0": None}
        self.lat = []
        for t in self.inputs:
            self._subscribe(t, self._back(t))
        self.started = []
        self.node.create_timer(0.05, self._kick)

    def _publish_step(self):
        st = self.st
        k = st["k"]
        t_ns = timing.t_ns_of(k, self.dt)
        if k % self.clock_every == 0:
            self.clock_pub.publish(cdr.clock_cdr(t_ns))
        for t, p in self.pubs.items():
            p.publish(self.enc[t](t_ns))
        self.telemetry(t_ns)
        st["t_pub"] = st["t_sent"] = time.perf_counter()
        if k == 0:   # the wall time runs from the (last) send of step 0
            st["t0"] = st["t_pub"]

    def _back(self, topic):
        st = self.st

        def cb(data):
            k_back = timing.step_index(cdr.stamp_from_cdr(data), self.dt)
            self.seen[topic].add(k_back)
            st["back"][topic] = k_back
            if min(st["back"].values()) < st["k"]:
                return
            now = time.perf_counter()
            self.lat.append(now - st["t_pub"])
            st["k"] += 1
            if st["k"] >= self.steps:
                self._finish(now)
                return
            self._publish_step()
        return cb

    def _finish(self, now):
        lat, wall = self.lat, now - self.st["t0"]
        self.out.update(rtf=self.steps * self.dt / wall, wall_s=wall,
                        latency_median_us=statistics.median(lat) * 1e6,
                        latency_p99_us=sorted(lat)[int(0.99 * (len(lat) - 1))] * 1e6)
        self.done.set_result(True)

    def _ready(self) -> bool:
        node, pubs, want = self.node, self.pubs, tp.GRAPH_SUBSCRIBERS
        return (all(node.count_subscribers(t) >= n for t, n in want.items() if t in pubs)
                and all(node.count_publishers(t) >= 1 for t in self.inputs)
                and all(node.count_subscribers(t) >= n for t, n in want.items() if t not in pubs))

    def _kick(self):
        started = self.started
        if not started and self._ready():
            started.append(time.monotonic())
        elif started and len(started) == 1 and time.monotonic() - started[0] > 0.5:
            started.append(True)   # every reader matched on every writer: discovery settles first
            self._publish_step()
        elif len(started) == 2 and self.st["k"] == 0 and time.perf_counter() - self.st["t_sent"] > RESEND_S:
            # as the simulator does while the chain starts: a stage whose writer had not yet matched
            # this process's reader when step 0 came sent its answer to nobody (volatile), and the
            # replica waited for it for ever (seen on a loaded machine); step 0 again, same stamp
            self._publish_step()

    # -- a stage's replica: its output the moment its trigger arrives, stamped with the trigger's stamp
    def wire_stage(self):
        (p_out,) = self.pubs.values()
        out_enc = self.enc[self.outputs[0]]

        def on_trigger(data):
            t_ns = cdr.stamp_from_cdr(data)
            self.seen[self.trigger].add(timing.step_index(t_ns, self.dt))
            p_out.publish(out_enc(t_ns))
            self.telemetry(t_ns)

        def other(topic):
            def cb(data):
                self.seen[topic].add(timing.step_index(cdr.stamp_from_cdr(data), self.dt))
            return cb
        for t in self.inputs:
            self._subscribe(t, on_trigger if t == self.trigger else other(t))
        # rclpy's TimeSource reads /clock best effort, keep-last 1 (the real nodes: runtime.raw_sim_clock)
        self.node.create_subscription(_msg_class(tp.CLOCK), tp.CLOCK, lambda _d: None,
                                      QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)

    def spin(self):
        ex = EventsExecutor()
        ex.add_node(self.node)
        stop = []
        signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
        try:
            while not stop and not self.done.done() and rclpy.ok():
                ex.spin_until_future_complete(self.done, timeout_sec=0.1)
        except (ExternalShutdownException, KeyboardInterrupt):
            pass


def role_main(role: str, steps: int, clock_every: int, telemetry_every: int) -> int:
    """One process of the replica; prints one JSON line (counts, and the simulator's figures)."""
    rclpy.init(args=["--ros-args", "-r", f"__ns:={tp.NAMESPACE}"])
    rep = _Replica(role, steps, clock_every, telemetry_every)
    if role == tp.NODE_SIM:
        rep.wire_sim()
    else:
        rep.wire_stage()
    rep.spin()
    rep.out["counts"] = {t: len(ks) for t, ks in rep.seen.items()}
    print("FLOOR " + json.dumps(rep.out), flush=True)
    return 0


def run_floor(steps: int, clock_every: int, telemetry_every: int, domain_id: int | None = None,
              timeout_s: float = 120.0) -> dict:
    """Start the five processes, wait for the simulator's replica to finish, stop the others;
    returns the simulator's figures and every role's input counts ({'roles': {role: counts}})."""
    claim = None
    if domain_id is None and os.environ.get("ROS_DOMAIN_ID", "").isdigit():
        domain_id = int(os.environ["ROS_DOMAIN_ID"])   # as launch.py: the caller's domain
    if domain_id is None:
        claim = claim_domain()
        domain_id = claim.id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
    argv = [sys.executable, "-m", __name__, str(steps), str(clock_every), str(telemetry_every)]
    procs = {r: subprocess.Popen(argv + [r], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for r in FLOOR_GRAPH if r != tp.NODE_SIM}
    procs[tp.NODE_SIM] = subprocess.Popen(argv + [tp.NODE_SIM], env=env, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True)
    try:
        try:
            procs[tp.NODE_SIM].wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pass
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        res: dict = {"roles": {}}
        for r, p in procs.items():
            try:
                so, se = p.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                so, se = p.communicate()
            line = next((ln for ln in so.splitlines() if ln.startswith("FLOOR ")), None)
            if line is None:
                raise RuntimeError(f"floor replica {r}: no result (exit {p.returncode}): {se.strip()[-500:]}")
            d = json.loads(line[6:])
            res["roles"][r] = d["counts"]
            if r == tp.NODE_SIM:
                if "rtf" not in d:
                    raise RuntimeError(f"floor replica did not finish {steps} steps within {timeout_s:.0f} s "
                                       f"(counts {d['counts']})")
                res.update({k: v for k, v in d.items() if k not in ("role", "counts")})
        return res
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
        if claim is not None:
            claim.release()


if __name__ == "__main__":
    steps_, clock_every_, telemetry_every_, role_ = sys.argv[1:5]
    sys.exit(role_main(role_, int(steps_), int(clock_every_), int(telemetry_every_)))
