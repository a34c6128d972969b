"""Simulator node ``ftx8_sim``: the FT-X8 plant with arm, contact and beam (paper Secs. 2 and 4).

Publishes per step k, stamped t_k: /clock (lock-step, every ``clock_every`` steps), /ftx8/odom and
/ftx8/rotor_speed (the measurement the controllers use, raw CDR), then every ``telemetry_every``
steps the ground truth (contact force and wrench, contact state, beam tip); /ftx8/sim/status once
per ``progress_s``. Consumes /ftx8/rotor_cmd (and /ftx8/setpoint/pose for the metrics).

Lock-step (default): step k+1 is computed only when the rotor command stamped t_k has arrived
(and the setpoint of step k, which the metrics need). If the step does not complete within
``step_timeout_s`` wall seconds, the node probes the chain (monitors its topics and resends step
k's measurement for ``probe_s``), names the first topic of ``topics.LOCKSTEP_CHAIN`` without a
message for t_k and exits with code 3. Free-running: a wall
timer advances the plant to the wall clock with the latest good command (zero-order hold; see
``_free_tick``). The run starts when the chain first answers: until the first valid rotor command the
plant waits at t = 0, its measurement republished, and ``/ftx8/run/start`` (latched
``std_msgs/Header``, stamp = the wall time of t = 0) then tells the admittance where its reference
r_q(t) begins (lock-step: stamp 0, published at the start). The record's ``start_wait_s`` is how
long the chain took to answer.

Input checks: a rotor command with NaN/Inf, the wrong length or outside [0, 2 w_max] is rejected
(throttled log) and the last good command is held for ``hold_s``; beyond that the run stops with
exit code 4 (failsafe: a plant cannot invent motor commands).

At the end the metrics (``ftx8_sim.metrics.compute_metrics``, same samples as the batch runner) are
written to ``metrics_json`` if set.

The node is the plant and its publication; three pieces do the rest: the lock-step conductor
(``lockstep.LockstepConductor``: when a step is complete, start-up resends, the timeout probe), the
recorder flow control (``recorder_flow.RecorderFlow``) and the metric samples and run record
(``run_record.RunRecord``).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.runtime.localbus import BUS, then_flush
from ftx8_interfaces_py.runtime.exits import EXIT_FAILSAFE, EXIT_INTEGRITY, EXIT_OK, EXIT_TIMEOUT, GraphStop
from ftx8_interfaces_py.runtime.node import MATCH_WAIT_S, RecordableNode, guarded, unmatched_outputs, watch_inputs
from ftx8_interfaces_py.runtime.params import declare_readonly, declare_run_params
from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_sim.nodes.lockstep import LockstepConductor
from ftx8_sim.nodes.recorder_flow import RecorderFlow
from ftx8_sim.nodes.run_record import RunRecord

__all__ = ["SimNode", "main"]

#: free-running: most plant steps one timer tick may take to catch up with the wall clock
MAX_CATCHUP = 50
CONTACT_STATE_LABELS = ("t", "s", "s_dot", "delta", "delta_dot", "a_n[0]", "a_n[1]", "a_n[2]")
STATUS_LABELS = ("t", "k", "rtf", "done")
SIM_EXTRA = {
    "scenario": ("yb", "Section 4 case: yb or zb (config/scenarios/<case>.yaml)", ("yb", "zb")),
    "alpha": (0.0, "beam scaling alpha (Tables 3, 4); 0 = the scenario file's value", (0.0, 10.0)),
    "t_end": (0.0, "s, simulated duration; 0 = the scenario file's value", (0.0, 3600.0)),
    "step_timeout_s": (5.0, "s (wall), lock-step: stop and name the silent topic after this wait",
                       (0.01, 600.0)),
    "command_grace_s": (0.25, "s, free-running: how long beyond max_age_s + hold_s (where the controllers "
                              "declare their own inputs lost) the plant flies on its last good rotor command "
                              "before its loss-of-command stop (exit 4), so that the controllers' failsafe "
                              "reactions (stepping on the clock once their trigger is lost, seen by a 10 ms "
                              "watchdog) reach it first: with no grace the plant stopped first whenever one "
                              "stage stalled the chain. A flight controller's offboard-loss timeout is "
                              "likewise longer than the offboard computer's own (PX4: COM_OF_LOSS_T; "
                              "setpoints at > 2 Hz)", (0.02, 60.0)),
    "startup_timeout_s": (30.0, "s (wall), wait for the controller nodes to appear, and free-running then for "
                                "their first valid rotor command", (0.1, 600.0)),
    "metrics_json": ("", "file to write the run's metrics to at the end; empty = none", None),
    "log_npz": ("", "file to write the metric time series to (t, p_n, q_sp, f_T_n, xi, a_n); empty = none",
                None),
    "progress_s": (1.0, "s (sim), period of the progress log line", (0.01, 3600.0)),
    "clock_every": (1, "lock-step: steps between two /clock messages (1 = every step). The nodes "
                       "compute with the message stamps; /clock only drives their ROS time (log "
                       "throttling), and each /clock message costs every node a callback (~10% "
                       "of the graph's speed at 1 kHz)", (1, 1000)),
    "probe_s": (1.0, "s (wall), after a lock-step timeout: how long the measurement is resent to find "
                     "the first silent topic of the chain", (0.1, 60.0)),
    "recorder_max_lag": (0, "lock-step: steps a recorder (record.py --progress, on "
                            "/ftx8/record/progress) may fall behind before the next step is held, so a "
                            "recorder that cannot keep up slows the run instead of losing messages; "
                            "0 = no recorder to wait for (launch.py --record sets 250)", (0, 100000)),
    "recorder_timeout_s": (10.0, "s (wall): longest hold for a recorder whose progress has stopped; then "
                                 "the run stops (exit 3), or at the last step finishes with a warning",
                           (0.1, 600.0)),
}


#: s (wall): how long the simulator takes in-process answers inside the delivering flush before it
#: lets the executor run (layout single, _defer)
INLINE_S = 0.005


class SimNode(RecordableNode, Node):
    #: the per-step topics it publishes that controller nodes read: in-process when they share its
    #: process (layout ``single``, ftx8_interfaces_py.runtime.localbus)
    OUTPUTS = (topics.CLOCK, topics.ODOM, topics.ROTOR_SPEED)

    def __init__(self, name: str = topics.NODE_SIM, **kw):
        super().__init__(name, **kw)
        from ftx8_sim.batch import setup  # same loader as the batch runner
        from ftx8_sim import plant
        self.plant = plant
        self.stop_code = None
        rp = declare_run_params(self, SIM_EXTRA)
        self.rp = rp
        over = {"t_end": rp["t_end"]} if rp["t_end"] > 0 else {}
        self.sc, self.pp, _cp = setup(rp["scenario"], rp["controller"], rp["alpha"] or None,
                                      rp["config_dir"] or None, **over)
        declare_readonly(self, "scenario_params", self.sc)
        self.dt = self.sc.dt
        if rp["dt"] != self.dt:  # the controllers step with the run parameter dt
            raise ConfigError(f"node {self.get_name()}: run parameter dt = {rp['dt']} differs from the "
                              f"scenario's dt = {self.dt}: give every node the scenario's dt")
        self.n = int(round(self.sc.t_end / self.dt)) + 1
        self.lockstep = rp["mode"] == "lockstep"
        # the node's clock in ns: without use_sim_time ROS time is the system clock, read directly
        # (rclpy's Clock.now() builds a Time object: 49,854 calls cost 0.87 s in a 20-s free run)
        self.now_ns = (time.time_ns if not self.get_parameter("use_sim_time").value
                       else lambda: self.get_clock().now().nanoseconds)
        self.x = plant.initial_state(self.pp, p_n0=self.sc.p_start, psi0=self.sc.psi0)
        plant.step(self.x, self.x.w, self.pp, self.dt)  # discarded: loads the compiled plant before the start
        plant.outputs(self.x, self.pp)
        from ftx8_sim import sensor
        self.sensor = sensor   # the batch runner's sensor model (ftx8_sim.sensor), same call per step
        self.sensor_params = self.make_sensor_params()
        declare_readonly(self, "sensor", self.sensor_params)
        sensor.sensor_step(sensor.sensor_init(self.sensor_params), self.x, self.sensor_params)  # discarded: loads it
        self.sensor_state = sensor.sensor_init(self.sensor_params)
        self.y, self.y_k = None, -1
        self.k = 0
        vp = self.pp.vehicle if hasattr(self.pp, "vehicle") else None
        w_max = vp.w_max if vp is not None else 1e4
        log = self.get_logger()
        self.guard = timing.InputGuard(topics.ROTOR_CMD, 8, lo=0.0, hi=2.0 * w_max,
                                       hold_s=rp["hold_s"] + (rp["command_grace_s"] if not self.lockstep else 0.0),
                                       initial=np.array(self.x.w, dtype=float),
                                       max_age_s=rp["max_age_s"] if not self.lockstep else 0.0,
                                       future_tol_s=rp["future_tol_s"], log=log.warn)
        # publishers: measurement first (the chain starts on it), truth afterwards
        from rosgraph_msgs.msg import Clock
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        from nav_msgs.msg import Odometry
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        self.pub_w = self.create_publisher(JointState, topics.ROTOR_SPEED, qos.CONTROL)
        self.pub_f = self.create_publisher(WrenchStamped, topics.CONTACT_FORCE, qos.TELEMETRY)
        self.pub_web = self.create_publisher(WrenchStamped, topics.CONTACT_WRENCH_BODY, qos.TELEMETRY)
        from std_msgs.msg import Float64MultiArray
        self.pub_cs = self.create_publisher(Float64MultiArray, topics.CONTACT_STATE, qos.TELEMETRY)
        self.pub_tip = self.create_publisher(Odometry, topics.BEAM_TIP, qos.TELEMETRY)
        self.pub_status = self.create_publisher(Float64MultiArray, topics.SIM_STATUS, qos.TELEMETRY)
        self.pub_start = self.create_publisher(Header, topics.RUN_START, qos.LATCHED)
        self.m_tip = self.m_st = None
        self.cdr_cs = cdr.LabelledCdr(CONTACT_STATE_LABELS)
        self.n_pub = 0
        reader = qos.control_reader(self.lockstep)
        # the chain's answers: in-process when the controllers share the process (localbus), taken one
        # executor turn later (a cancelled zero-period timer, reset on delivery), else over DDS
        self._pending: deque = deque()
        self._hop = None
        self._inline_until = 0.0
        self._guarded_call = guarded(self, lambda fn, data: fn(data))
        for mt, tp, fn in ((JointState, topics.ROTOR_CMD, self._on_cmd), (PoseStamped, topics.SETPOINT_POSE, self._on_sp)):
            if BUS.delivers(tp):
                if self._hop is None:
                    self._hop = self.create_timer(0.0, self._cb(self._take_pending), clock=_wall_clock())
                    self._hop.cancel()
                BUS.subscribe(tp, lambda data, fn=fn: self._defer(fn, data))
            else:
                self.create_subscription(mt, tp, self._cb(fn), reader, raw=True)
        # recorder flow control (lock-step): hold the next step ("step") or the end ("finish").
        # Every stamped topic carries the steps that are multiples of rec_every (telemetry and /clock
        # decimation), so the recorder's progress may trail by that much more than the allowed lag
        self.flow = RecorderFlow(self.dt, math.lcm(rp["telemetry_every"], rp["clock_every"]),
                                 rp["recorder_max_lag"] if self.lockstep else 0, rp["recorder_timeout_s"], log)
        if self.flow.active:
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            self.create_subscription(Clock, topics.RECORD_PROGRESS, self._cb(self._on_rec_progress),
                                     QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        self.conductor = LockstepConductor(self, rp["step_timeout_s"], rp["probe_s"])
        self.record = RunRecord(self.pp.arm, self.dt, log_npz=rp["log_npz"], metrics_json=rp["metrics_json"])
        self.meas_bytes = ()
        self.q_sp_last = np.full(4, np.nan)
        self.latency = timing.RateMeter()
        self.started = False
        self.t_wall0 = None
        # the run's t = 0 on the node's clock (ns): lock-step stamp 0; free-running when the chain
        # first answers (``_start_run``); until then the plant waits at t = 0
        self.run_start_ns = None
        self.t_wait0 = None
        self.start_wait_s = 0.0
        self.t_pub = None
        self.slips = 0
        self.t_ready = None
        self.t_boot = time.monotonic()
        self.next_progress = 0.0
        watch_inputs(self, (topics.ROTOR_CMD, topics.SETPOINT_POSE))
        self.create_timer(0.02, self._cb(self._watchdog), clock=_wall_clock())
        if self.lockstep:  # recorders that join the running graph (record.py attached later)
            self.joined_subs: dict = {}
            self.create_timer(0.2, self._cb(self._join_recorders), clock=_wall_clock())
        if not self.lockstep:
            # free-running figures (LOOP line at exit): publication period, plant-step compute, and
            # the chain latency, from a measurement's stamp to the rotor command carrying it arriving
            self.loop = timing.LoopStats(self.dt)
            self.chain_latency = []
            # stamps of the recent measurements, for judging the command by what it could answer
            # (timing.answer_age_now_ns): 0.25 s of them at 1 kHz, beyond max_age_s + hold_s
            self.pub_ns: deque = deque(maxlen=256)
            self.t_tick_ns, self.dt_ns = None, timing.t_ns_of(1, self.dt)
            self.create_timer(self.dt, self._cb(self._free_tick), clock=_wall_clock())
        self.plant.outputs(self.x, self.pp)  # discarded, as plant.step above: loads their compiled code
        self.plant.contact_truth(self.x, self.pp)
        log.info(f"{self.sc.name} {rp['controller']} alpha={self.sc.alpha} t_end={self.sc.t_end} s "
                 f"dt={self.dt} s mode={rp['mode']}")

    # -- in-process delivery (localbus) ------------------------------------------------------------
    def _cb(self, fn):
        """A callback of this node: errors stop the run (``guarded``), then what it published goes to
        the in-process readers (``then_flush``; nothing to do without the bus)."""
        return then_flush(guarded(self, fn))

    def _defer(self, fn, data):
        """An in-process answer of the chain: taken at once, inside the flush that delivered it, for
        up to INLINE_S of wall time since the executor last ran this node; then at the next executor
        turn (else a lock-step run would be one callback, deaf to timers and signals)."""
        if not self._pending and time.monotonic() < self._inline_until:
            self._guarded_call(fn, data)
            return
        self._pending.append((fn, data))
        if len(self._pending) == 1:
            self._hop.reset()

    def _take_pending(self):
        self._hop.cancel()
        self._inline_until = time.monotonic() + INLINE_S
        q = self._pending
        while q and self.stop_code is None:
            fn, data = q.popleft()
            fn(data)

    def _publish(self, pub, topic: str, data: bytes) -> None:
        pub.publish(data)
        BUS.post(topic, data)

    # -- publishing ------------------------------------------------------------------------------
    def _publish_step(self):
        """Measurement (raw CDR) every step; ground truth every ``telemetry_every`` steps."""
        x = self.x
        t = self.k * self.dt
        if x.t != t:  # the plant's clock is the run's clock (as in the batch runner)
            self.x = x = dataclasses.replace(x, t=t)
        t_ns = timing.t_ns_of(self.k, self.dt) if self.lockstep else self.now_ns()
        self.t_ns = t_ns
        if not self.lockstep:
            self.pub_ns.append(t_ns)
        if self.lockstep and self.k % self.rp["clock_every"] == 0:
            self._publish(self.pub_clock, topics.CLOCK, cdr.clock_cdr(t_ns))
        if self.y_k != self.k:  # one sensor sample per step (a resend of step 0 must not draw again)
            self.sensor_state, self.y = self.sensor.sensor_step(self.sensor_state, x, self.sensor_params)
            self.y_k = self.k
        y = self.y
        self.meas_bytes = (self.odom_bytes(t_ns, y), self.rotor_bytes(t_ns, y))
        self._publish(self.pub_odom, topics.ODOM, self.meas_bytes[0])
        self._publish(self.pub_w, topics.ROTOR_SPEED, self.meas_bytes[1])
        self.t_pub = time.monotonic()
        self._truth(x, t, t_ns)

    def make_sensor_params(self):
        """The sensor model of sim.yaml in ``config_dir`` (the batch runner's; a bridge overrides it)."""
        return self.sensor.load_sensor_params(self.sc.path("sim_file", self.rp["config_dir"] or None))

    def odom_bytes(self, t_ns, x) -> bytes:
        """The odometry this node publishes of measurement ``x`` (sensor model output)."""
        return cdr.odom_cdr(t_ns, x.p_n.tolist(), x.q.tolist(), x.v_b.tolist(), x.omega_b.tolist())

    def rotor_bytes(self, t_ns, x) -> bytes:
        return cdr.rotor_cdr(t_ns, x.w.tolist())

    def _truth(self, x, t, t_ns):
        """Metric samples of step k (f_T_n, a_n as the batch runner reads them) and the truth topics."""
        # lock-step: the steps k that are multiples of telemetry_every (a resend of step 0 must not
        # shift them; the controllers use k too); free-running: every telemetry_every-th publication
        if (self.k if self.lockstep else self.n_pub) % self.rp["telemetry_every"]:
            self.n_pub += 1
            self.truth = (x.p_n, x.xi, *self.plant.contact_truth(x, self.pp))
            return
        self.n_pub += 1
        o = self.plant.outputs(x, self.pp)
        self.truth = (x.p_n, x.xi, o.f_T_n, o.a_n)
        self.pub_f.publish(cdr.wrench_cdr(t_ns, topics.FRAME_NED, o.f_T_n.tolist(), (0.0, 0.0, 0.0)))
        self.pub_web.publish(cdr.wrench_cdr(t_ns, topics.FRAME_BODY, o.w_e_b[:3].tolist(), o.w_e_b[3:].tolist()))
        self.pub_cs.publish(self.cdr_cs((t, o.s, o.s_dot, o.delta, o.delta_dot, *o.a_n.tolist())))
        self.m_tip = cv.tip_msg(t_ns, o.xi, o.xi_dot, self.m_tip)
        self.pub_tip.publish(self.m_tip)

    def _record(self, q_sp):
        p_n, xi, f_T_n, a_n = self.truth
        self.record.add(self.k * self.dt, p_n, q_sp, f_T_n, xi, a_n)

    def _advance(self, w_cmd):
        """Record step k, step the plant with w_cmd, publish step k+1 (or finish)."""
        now = time.monotonic()
        if self.t_pub is not None:
            self.latency.add(now - self.t_pub)
        self._record(self.conductor.take_setpoint(self.t_ns, self.q_sp_last))
        if self.k >= self.n - 1:
            if self.flow.behind("finish", self.k):
                self.flow.hold("finish")
                return
            self._finish()
            return
        self.x = self.plant.step(self.x, w_cmd, self.pp, self.dt)
        self.k += 1
        self.conductor.stepped()
        t = self.k * self.dt
        if t >= self.next_progress:
            self._progress(t, done=False)
            self.next_progress += self.rp["progress_s"]
        if self.flow.behind("step", self.k):
            self.flow.hold("step")
            return
        self._publish_step()

    def _join_recorders(self):
        """Subscribe to each joined recorder's progress topic (``<ns>/record/progress/<id>``,
        recorder_flow doc); a recorder whose topic has lost its publisher leaves the flow control."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        prefix = self.resolve_topic_name(topics.relative(topics.RECORD_PROGRESS)) + "/"
        for name, _types in self.get_topic_names_and_types():
            if name.startswith(prefix) and name not in self.joined_subs and self.count_publishers(name):
                def cb(data, source=name):
                    self._released(self.flow.progress(data, self.k, source))
                self.joined_subs[name] = self.create_subscription(
                    Clock, name, self._cb(cb), QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
                    raw=True)
                self.flow.join(name, timing.t_ns_of(self.k, self.dt))
        for name in [n for n in self.joined_subs if not self.count_publishers(n)]:
            self.destroy_subscription(self.joined_subs.pop(name))
            self._released(self.flow.leave(name, self.k))

    def _released(self, released):
        if released == "finish":
            self._finish()
        elif released == "step":
            self._publish_step()

    def _on_rec_progress(self, data):
        released = self.flow.progress(data, self.k)
        if released == "finish":
            self._finish()
        elif released == "step":
            self._publish_step()

    def _progress(self, t, done):
        wall = time.monotonic() - (getattr(self, "t_wall_start", None) or time.monotonic())
        rtf = t / wall if wall > 0 else float("nan")
        self.m_st = cv.labelled_msg(STATUS_LABELS, [t, self.k, rtf, float(done)], self.m_st)
        self.pub_status.publish(self.m_st)
        print(f"PROGRESS t={t:.3f} t_end={self.sc.t_end:.3f} rtf={rtf:.3f}", flush=True)

    def _finish(self):
        wall = time.monotonic() - self.t_wall_start  # real wall time, dropped time included
        # the end first: the controllers freeze their figures on it. Computing the metrics and writing
        # the log of a 40-s run took the simulator 120-140 ms, with no measurement published, and the
        # free-running controllers in other processes fell into their failsafe before they heard
        self._progress(self.k * self.dt, done=True)
        rec = self.record.finish(run_id=self.rp["run_id"], case=self.sc.name, controller=self.rp["controller"], alpha=float(self.sc.alpha),
                                 wall_s=float(wall), sim_s=float(self.sc.t_end), latency=self.latency.summary(),
                                 rtf=self.sc.t_end / wall if wall > 0 else float("nan"), mode=self.rp["mode"],
                                 slips=self.slips, start_wait_s=float(self.start_wait_s))
        self.get_logger().info(f"done: {self.k + 1} steps in {wall:.2f} s wall (rtf {rec['rtf']:.3f}); "
                               f"step latency median {rec['latency']['median_us']:.0f} us, "
                               f"p99 {rec['latency']['p99_us']:.0f} us")
        self.stop_code = EXIT_OK

    def run_stats(self) -> dict:
        return dict(rejected={topics.ROTOR_CMD: self.guard.rejected}, failsafe_s=0.0, slips=self.slips,
                    steps=self.k + 1)

    # -- callbacks ---------------------------------------------------------------------------------
    def _resend(self):
        """Republish step k's measurement (same stamp): nodes that computed it republish their outputs."""
        if self.meas_bytes:
            self._publish(self.pub_odom, topics.ODOM, self.meas_bytes[0])
            self._publish(self.pub_w, topics.ROTOR_SPEED, self.meas_bytes[1])

    def _on_sp(self, data):
        try:
            t_ns, q4 = cdr.pose4_from_cdr(data)
        except cdr.CdrError:
            return  # the position and attitude nodes reject and log it; the metrics keep the last
        if self.lockstep:
            self.conductor.setpoint(t_ns, q4)
        else:
            self.conductor.last[topics.SETPOINT_POSE] = t_ns
        if all(map(math.isfinite, q4)):
            self.q_sp_last = q4
        if self.lockstep and self.started:
            self._try_advance()

    def _on_cmd(self, data):
        try:
            t_ns, w = cdr.rotor_from_cdr(data)
        except cdr.CdrError as exc:
            self.guard.reject(str(exc))
            return
        if self.lockstep:
            if self.started and t_ns > self.t_ns:  # stamp rules: not published yet, so not genuine
                self.guard.reject(f"stamp {t_ns * 1e-9:.6f} s ahead of the current step "
                                  f"{self.t_ns * 1e-9:.6f} s (lock-step)")
                return
            if not self.conductor.command(t_ns, self.t_ns if self.started else None):
                return  # a duplicate or an old step: the guard never sees it twice
            self.guard.offer(t_ns, w)
            self._try_advance()
        else:
            self.conductor.last[topics.ROTOR_CMD] = t_ns
            if self.guard.offer(t_ns, w, now_ns=self.now_ns()) and self.started:
                self.chain_latency.append((self.now_ns() - t_ns) * 1e-9)

    def _try_advance(self):
        if not self.conductor.complete(self.t_ns):
            return
        w_cmd, st = self.guard.get(self.t_ns)
        if st == timing.FAILSAFE:
            raise GraphStop(EXIT_FAILSAFE, f"failsafe: {topics.ROTOR_CMD} invalid for more than "
                                           f"{self.rp['hold_s']} s (last: {self.guard.last_reason}); "
                                           f"stopping the simulation at t = {self.k * self.dt:.3f} s")
        self._advance(w_cmd)

    def _graph_ready(self) -> str:
        """'' when every controller topic has its publisher and subscribers, else what is missing.

        Counts only this run's graph: a node name that appears twice in the namespace, or a second
        publisher on a control topic, is another graph or a stray node (integrity stop, exit 5)."""
        from ftx8_interfaces_py.runtime.integrity import EXPECTED_PUBLISHER, PublisherWatch, graph_nodes
        names = graph_nodes(self, self.get_namespace())
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise GraphStop(EXIT_INTEGRITY, f"integrity: another ftx8 graph shares this domain and namespace "
                                            f"(nodes {dup} appear twice); not starting")
        if getattr(self, "_start_watch", None) is None:
            self._start_watch = PublisherWatch(self, EXPECTED_PUBLISHER, period_s=0.0)
        problem = self._start_watch.check()
        if problem:
            raise GraphStop(EXIT_INTEGRITY, f"integrity: {problem}; not starting")
        extra = self.rp["extra_subscribers"]
        for tp, subs in topics.graph_subscribers(self.rp["layout"]).items():
            pubs = 0 if tp in (topics.ODOM, topics.ROTOR_SPEED) else 1
            subs += extra
            if self.count_subscribers(topics.relative(tp)) < subs:
                return f"{tp} has {self.count_subscribers(topics.relative(tp))} of {subs} subscribers"
            if self.count_publishers(topics.relative(tp)) < pubs:
                return f"{tp} has no publisher"
        return ""

    def _watchdog(self):
        now = time.monotonic()
        if not self.started:
            missing = self._graph_ready()
            if missing:
                if now - self.t_boot > self.rp["startup_timeout_s"]:
                    raise GraphStop(EXIT_TIMEOUT, f"start-up timeout after {self.rp['startup_timeout_s']} s: "
                                                  f"{missing}")
                return
            # a subscriber discovered but not yet matched (e.g. a recorder started before the graph)
            # would miss the first steps: wait up to MATCH_WAIT_S for every one to match
            unmatched = unmatched_outputs(self, self.rp["extra_subscribers"])
            if self.t_ready is None:
                self.t_ready = now
            if unmatched and now - self.t_ready < MATCH_WAIT_S:
                return
            self.started = True
            self.t_wall0 = self.t_wall_start = self.t_wait0 = time.monotonic()  # t_wall0 moves on when slips drop time
            self.get_logger().info("controller graph connected; starting")
            if self.lockstep:
                self._announce_start(timing.t_ns_of(0, self.dt))
            self._publish_step()
            return
        if not self.lockstep:
            return
        if self.flow.held is not None:  # waiting for the recorder, not for the chain
            if self.flow.watchdog(now, self.k):
                self._finish()
            return
        self.conductor.watchdog(now, self.k, self.t_ns, self.t_pub, self.dt, self._publish_step, self._resend)

    def _free_tick(self):
        """Free-running: advance the plant to the wall clock (zero-order hold of the latest good
        command), then publish the measurement of the newest state once.

        A late tick is caught up with several plant steps (at most ``MAX_CATCHUP``); beyond that the
        simulator drops the backlog (real time is lost, counted in ``slips`` and logged): a plant
        does not wait for its controllers, and one that stalls must not then race ahead."""
        if not self.started:
            return
        t_tick = time.perf_counter()
        # how long this loop was not run before this tick (beyond one period): excused from the
        # command's age (timing.answer_age_now_ns), as the controllers may have answered meanwhile
        now_ns = self.now_ns()
        own_gap_ns = now_ns - self.t_tick_ns - self.dt_ns if self.t_tick_ns is not None else 0
        self.t_tick_ns = now_ns
        if self.run_start_ns is None:
            if self.guard.t_good_ns is None:
                self._wait_for_chain()
            else:
                self._start_run(now_ns)
            return
        due = int((time.monotonic() - self.t_wall0) / self.dt) - self.k
        if due <= 0:
            return
        if due > MAX_CATCHUP:
            self.t_wall0 += (due - MAX_CATCHUP) * self.dt
            self.slips += 1
            self.get_logger().warn(f"free-running: simulator {due * self.dt * 1e3:.0f} ms behind the wall "
                                   f"clock; dropping {(due - MAX_CATCHUP) * self.dt * 1e3:.0f} ms",
                                   throttle_duration_sec=1.0)
            due = MAX_CATCHUP
        # aged from the first measurement it has not answered: a stall of this process (no
        # measurement published meanwhile, counted in slips above) is not a lost command
        w_cmd, st = self.guard.get(timing.answer_age_now_ns(now_ns, self.guard.t_good_ns, self.pub_ns,
                                                            own_gap_ns=own_gap_ns))
        if st == timing.FAILSAFE:
            raise GraphStop(EXIT_FAILSAFE, f"failsafe: no valid {topics.ROTOR_CMD} for more than "
                                           f"{self.guard.max_age_s + self.guard.hold_s:.3f} s "
                                           f"(last: {self.guard.last_reason or 'none'})")
        for i in range(due):
            self._record(self.q_sp_last)
            if self.k >= self.n - 1:
                self._finish()
                return
            self.x = self.plant.step(self.x, w_cmd, self.pp, self.dt)
            self.k += 1
            if i < due - 1:  # metric samples of the intermediate steps; the last one is published
                self._truth(self.x, self.k * self.dt, self.now_ns())
        t = self.k * self.dt
        if t >= self.next_progress:
            self._progress(t, done=False)
            self.next_progress += self.rp["progress_s"]
        self._publish_step()
        self.loop.add(t_tick, time.perf_counter(), None)

    def _wait_for_chain(self):
        """Free-running, before the chain has answered: the world waits at t = 0. The plant is not
        stepped (it does not fly open loop on its initial rotor speeds while a stage is still coming
        up) and the initial state's measurement is republished, freshly stamped (the same sensor
        sample: step 0 is not drawn again). The stages start on it; the run starts with the first
        valid rotor command (``_start_run``), or stops in failsafe after ``startup_timeout_s``."""
        waited = time.monotonic() - self.t_wait0
        if waited > self.rp["startup_timeout_s"]:
            raise GraphStop(EXIT_FAILSAFE, f"failsafe: no valid {topics.ROTOR_CMD} {waited:.1f} s after the graph "
                                           f"connected (startup_timeout_s = {self.rp['startup_timeout_s']} s): the "
                                           f"chain never closed (last: {self.guard.last_reason or 'none'})")
        self._publish_step()

    def _start_run(self, now_ns: int):
        """The chain answered: plant time t = 0 is now. Published once on ``/ftx8/run/start``
        (latched): the admittance's reference r_q(t) runs from this stamp, so a stage that came up
        seconds late (a DDS link that matched late) delays the whole run instead of starting the
        approach without it."""
        self.t_wall0 = self.t_wall_start = time.monotonic()
        self.start_wait_s = self.t_wall0 - self.t_wait0
        self._announce_start(now_ns)
        self.get_logger().info(f"the chain answered {self.start_wait_s:.3f} s after the graph connected; "
                               "the run starts (t = 0)")

    def _announce_start(self, t_ns: int):
        self.run_start_ns = int(t_ns)
        self.pub_start.publish(cv.run_start_msg(t_ns, self.get_name()))

    def loop_summary(self) -> dict:
        """Free-running: the simulator's LOOP figures (its latency = the chain's, measurement stamp
        to the rotor command of that stamp arriving back)."""
        out = dict(node=self.get_name(), rate_hz=1.0 / self.dt, steps=self.k, **self.loop.summary(),
                   slips=self.slips, dropped_s=float("nan"), decimated=0, failsafe_steps=0,
                   rejected={topics.ROTOR_CMD: self.guard.rejected})
        out["latency"] = self.loop._stats(self.chain_latency)
        return out

    def destroy_node(self):
        if not self.lockstep and getattr(self, "loop", None) is not None and self.k:
            import json
            print("LOOP " + json.dumps(self.loop_summary()), flush=True)
        return super().destroy_node()


def _wall_clock():
    from rclpy.clock import Clock, ClockType
    return Clock(clock_type=ClockType.STEADY_TIME)


def main(args=None) -> None:
    sys.exit(run_nodes([SimNode], args=args))


if __name__ == "__main__":
    main()
