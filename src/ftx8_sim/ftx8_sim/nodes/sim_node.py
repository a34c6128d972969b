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
``sim_modes.FreeSim``). The run starts when the chain first answers: until the first valid rotor command the
plant waits at t = 0, its measurement republished, and ``/ftx8/run/start`` (latched
``std_msgs/Header``, stamp = the wall time of t = 0) then tells the admittance where its reference
r_q(t) begins (lock-step: stamp 0, published at the start). The record's ``start_wait_s`` is how
long the chain took to answer.

Input checks: a rotor command with NaN/Inf, the wrong length or outside [0, 2 w_max] is rejected
(throttled log) and the last good command is held for ``hold_s``. Beyond that, lock-step, the run
stops with exit code 4 (failsafe: a plant cannot invent motor commands); free-running (plus
``command_grace_s``) the vehicle flies its own reaction, as an autopilot does when its offboard
computer falls silent (``ftx8_sim.command_loss``, sim.yaml ``command_loss``), and the record says so
(``command_lost_s``, ``command_loss_reaction``, the status).

At the end the metrics (``ftx8_sim.metrics.compute_metrics``, same samples as the batch runner) are
written to ``metrics_json`` if set.

The node is the plant and its publication; the pieces do the rest: how it steps in each mode
(``sim_modes``: ``LockstepSim`` with the lock-step conductor, ``lockstep.LockstepConductor``: when a
step is complete, start-up resends, the timeout probe, and the recorder flow control,
``recorder_flow.RecorderFlow``; ``FreeSim``: the wall-clock tick), its publishers and in-process
inbox (``sim_io``) and the metric samples and run record (``run_record.RunRecord``).
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_interfaces_py.runtime.exits import EXIT_OK
from ftx8_interfaces_py.runtime.localbus import BUS, then_flush
from ftx8_interfaces_py.runtime.node import RecordableNode, guarded, node_clock_ns, wall_clock, watch_inputs
from ftx8_interfaces_py.runtime.params import declare_readonly, declare_run_params
from ftx8_interfaces_py.runtime.steppolicy import policy_for
from ftx8_sim import plant as plant_module
from ftx8_sim import sensor
from ftx8_sim.command_loss import CommandLoss, load_command_loss_params
from ftx8_sim.batch import setup
from ftx8_sim.nodes.run_record import RunRecord
from ftx8_sim.nodes.sim_io import GraphStart, Inbox, SensorSamples, SimPublishers
from ftx8_sim.nodes.sim_modes import SIM_MODES

__all__ = ["SimNode", "SIM_EXTRA", "main"]

SIM_EXTRA = {
    "scenario": ("yb", "Section 4 case yb or zb, or sysid (config/scenarios/<name>.yaml)", ("yb", "zb", "sysid")),
    "alpha": (0.0, "beam scaling alpha (Tables 3, 4); 0 = the scenario file's value", (0.0, 10.0)),
    "t_end": (0.0, "s, simulated duration; 0 = the scenario file's value", (0.0, 3600.0)),
    "step_timeout_s": (5.0, "s (wall), lock-step: stop and name the silent topic after this wait",
                       (0.01, 600.0)),
    "command_grace_s": (0.25, "s, free-running: how long beyond max_age_s + hold_s (where the controllers "
                              "declare their own inputs lost) the plant flies on its last good rotor command "
                              "before its own loss-of-command reaction (sim.yaml command_loss), so that the controllers' failsafe "
                              "reactions (stepping on the clock once their trigger is lost, seen by a 10 ms "
                              "watchdog) reach it first: with no grace the plant reacted first whenever one "
                              "stage stalled the chain. A flight controller's offboard-loss timeout is "
                              "likewise longer than the offboard computer's own (PX4: COM_OF_LOSS_T; "
                              "setpoints at > 2 Hz)", (0.02, 60.0)),
    "startup_timeout_s": (30.0, "s (wall), wait for the controller nodes to appear, and free-running then for "
                                "their first valid rotor command", (0.1, 600.0)),
    "metrics_json": ("", "file to write the run's metrics to at the end; empty = none", None),
    "plant": ("ftx8", "the simulated world: ftx8 (ftx8_sim.plant, eqs. (1)-(4), (9)) or mujoco (ftx8_sim.mujoco: "
                      "MuJoCo integrates body, rotors, arm and beam, its contact solver gives the force; "
                      "config mujoco.yaml beside sim.yaml)", ("ftx8", "mujoco")),
    "beam": ("tip", "plant mujoco: the beam, tip (the paper's lumped tip, Sec. 4) or elastic (a segmented "
                    "cantilever with the same static tip stiffness)", ("tip", "elastic")),
    "plant_config_dir": ("", "directory of the plant's own vehicle.yaml and sim.yaml (a vehicle that differs "
                             "from the controllers' model, which keep config_dir); empty = config_dir's", None),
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


class SimNode(RecordableNode, Node):
    """The plant and its publication; how it steps is its mode's (``self.mode``, ``sim_modes``), the
    stamp rules its step policy's (``self.policy``, ``runtime.steppolicy``), both chosen once from the
    run parameter ``mode``."""

    #: the per-step topics it publishes that controller nodes read: in-process when they share its
    #: process (layout ``single``, ftx8_interfaces_py.runtime.localbus)
    OUTPUTS = (topics.CLOCK, topics.ODOM, topics.ROTOR_SPEED)

    @classmethod
    def extra_run_params(cls) -> dict:
        """Run parameters of this node besides ``RUN_PARAMS`` (read by ``declare_run_params``)."""
        return SIM_EXTRA

    def __init__(self, name: str = topics.NODE_SIM, **kw):
        super().__init__(name, **kw)
        self.stop_code = None
        self.rp = rp = declare_run_params(self)
        self._load_scenario()
        self.policy = policy_for(rp, self.dt)
        self.now_ns = node_clock_ns(self)
        self._init_plant()
        self.pubs = SimPublishers(self)
        self._subscribe_answers()
        self.record = RunRecord(self.pp.arm, self.dt, log_npz=rp["log_npz"], metrics_json=rp["metrics_json"])
        self.latency = timing.RateMeter()
        self.start_gate, self.started, self.t_pub, self.t_wall_start = GraphStart(self), False, None, None
        # the run's t = 0 on the node's clock (ns): lock-step stamp 0; free-running when the chain
        # first answers (sim_modes.FreeSim); until then the plant waits at t = 0
        self.run_start_ns = None
        self.next_progress = 0.0
        watch_inputs(self, (topics.ROTOR_CMD, topics.SETPOINT_POSE))
        self.create_timer(0.02, self.callback(self._watchdog), clock=wall_clock())
        self.mode = SIM_MODES[self.policy.mode](self)
        self.get_logger().info(f"{self.sc.name} {rp['controller']} alpha={self.sc.alpha} t_end={self.sc.t_end} s "
                               f"dt={self.dt} s mode={rp['mode']}")

    # -- set-up ------------------------------------------------------------------------------------
    def _load_scenario(self):
        """The scenario and the files it names, through the batch runner's loader; dt must be the one
        every node steps with (the run parameter ``dt``)."""
        rp = self.rp
        over = {"t_end": rp["t_end"]} if rp["t_end"] > 0 else {}
        self.sc, self.pp, _cp = setup(rp["scenario"], rp["controller"], rp["alpha"] or None,
                                      rp["config_dir"] or None, plant_config_dir=rp["plant_config_dir"] or None,
                                      **over)
        declare_readonly(self, "scenario_params", self.sc)
        self.dt = self.sc.dt
        if rp["dt"] != self.dt:
            raise ConfigError(f"node {self.get_name()}: run parameter dt = {rp['dt']} differs from the "
                              f"scenario's dt = {self.dt}: give every node the scenario's dt")
        self.n = int(round(self.sc.t_end / self.dt)) + 1

    def _init_plant(self):
        """Initial state, sensor model and rotor-command guard; the compiled plant and sensor loaded
        by discarded calls before the start."""
        self.plant = self._make_plant()
        self.x = self.plant.initial_state(self.pp, p_n0=self.sc.p_start, psi0=self.sc.psi0)
        if self.plant is plant_module:   # MuJoCo's world is stateful: no discarded step there
            plant_module.step(self.x, self.x.w, self.pp, self.dt)  # discarded: loads the compiled plant
            plant_module.outputs(self.x, self.pp)
        self.sensor = SensorSamples(self.make_sensor_params(), self.x)
        declare_readonly(self, "sensor", self.sensor.params)
        # the vehicle's own reaction to a loss of command (free-running; ftx8_sim.command_loss)
        self.command_loss = CommandLoss(load_command_loss_params(self.sim_file()), self.pp)
        declare_readonly(self, "command_loss", self.command_loss.params)
        self.k, self.t_ns = 0, None
        self.meas_bytes, self.q_sp_last, self.n_pub, self.truth_k = (), np.full(4, np.nan), 0, None
        vp = self.pp.vehicle if hasattr(self.pp, "vehicle") else None
        self.guard = self.policy.guard(topics.ROTOR_CMD, 8, 0.0, 2.0 * (vp.w_max if vp is not None else 1e4),
                                       self.get_logger().warn, initial=np.array(self.x.w, dtype=float),
                                       grace_s=self.rp["command_grace_s"])
        self.plant.outputs(self.x, self.pp)  # discarded, as plant.step above: loads their compiled code
        self.plant.contact_truth(self.x, self.pp)

    def _make_plant(self):
        """The world this node flies (run parameter ``plant``): the plant module ``ftx8_sim.plant``,
        or a :class:`ftx8_sim.mujoco.io.MujocoPlant` with the same functions over MuJoCo (imported
        only then: mujoco is loaded by the runs that use it)."""
        if self.rp["plant"] == "ftx8":
            return plant_module
        from ftx8_sim.mujoco.io import MujocoPlant
        return MujocoPlant(self.sc, self.pp, self.rp["beam"], config_dir=self.rp["config_dir"] or None)

    def _subscribe_answers(self):
        """The chain's answers: in-process when the controllers share the process (``sim_io.Inbox``),
        else over DDS."""
        self.inbox = Inbox(self, self.callback)
        reader = qos.control_reader(self.policy.lossless)
        for mt, tp, fn in ((JointState, topics.ROTOR_CMD, self._on_cmd), (PoseStamped, topics.SETPOINT_POSE, self._on_sp)):
            if BUS.delivers(tp):
                self.inbox.subscribe(tp, fn)
            else:
                self.create_subscription(mt, tp, self.callback(fn), reader, raw=True)

    def sim_file(self):
        """The plant's sim.yaml (``plant_config_dir``'s, else ``config_dir``'s)."""
        return self.sc.path("sim_file", self.rp["plant_config_dir"] or self.rp["config_dir"] or None)

    def make_sensor_params(self):
        """The sensor model of sim.yaml in ``config_dir`` (the batch runner's; a bridge overrides it)."""
        return sensor.load_sensor_params(self.sim_file())

    def callback(self, fn):
        """A callback of this node: errors stop the run (``guarded``), then what it published goes to
        the in-process readers (``then_flush``; nothing to do without the bus)."""
        return then_flush(guarded(self, fn))

    # -- publishing --------------------------------------------------------------------------------
    def post(self, pub, topic: str, data: bytes) -> None:
        pub.publish(data)
        BUS.post(topic, data)

    def publish_step(self):
        """Measurement (raw CDR) every step; ground truth every ``telemetry_every`` steps."""
        x, t = self.x, self.k * self.dt
        if x.t != t:  # the plant's clock is the run's clock (as in the batch runner)
            if self.plant is plant_module:
                self.x = x = dataclasses.replace(x, t=t)
            else:         # MuJoCo's snapshot: the same object (its world's own clock is untouched)
                x.t = t
        self.t_ns = t_ns = self.policy.stamp(self.k, self.now_ns)
        self.mode.before_measurement(t_ns)
        y = self.sensor.sample(self.k, x)
        self.meas_bytes = (self.odom_bytes(t_ns, y), self.rotor_bytes(t_ns, y))
        self.resend()
        self.t_pub = time.monotonic()
        self.truth(x, t, t_ns)

    def resend(self):
        """Publish step k's measurement (a resend: same stamp; nodes that computed it republish)."""
        if self.meas_bytes:
            self.post(self.pubs.odom, topics.ODOM, self.meas_bytes[0])
            self.post(self.pubs.w, topics.ROTOR_SPEED, self.meas_bytes[1])

    def odom_bytes(self, t_ns, x) -> bytes:
        """The odometry this node publishes of measurement ``x`` (sensor model output)."""
        return cdr.odom_cdr(t_ns, x.p_n.tolist(), x.q.tolist(), x.v_b.tolist(), x.omega_b.tolist())

    def rotor_bytes(self, t_ns, x) -> bytes:
        return cdr.rotor_cdr(t_ns, x.w.tolist())

    def truth(self, x, t, t_ns):
        """Metric samples of step k (f_T_n, a_n as the batch runner reads them) and, on the policy's
        telemetry steps (lock-step: k; free-running: publications), the truth topics."""
        tele = self.policy.telemetry_index(self.k, self.n_pub) % self.rp["telemetry_every"] == 0
        self.n_pub += 1
        if not tele:
            self.truth_k = (x.p_n, x.xi, *self.plant.contact_truth(x, self.pp))
            return
        o = self.plant.outputs(x, self.pp)
        self.truth_k = (x.p_n, x.xi, o.f_T_n, o.a_n)
        self.pubs.truth(t_ns, t, o)

    def announce_start(self, t_ns: int):
        self.run_start_ns = int(t_ns)
        self.pubs.start.publish(cv.run_start_msg(t_ns, self.get_name()))

    # -- stepping (called by the mode) -------------------------------------------------------------
    def record_step(self, q_sp):
        p_n, xi, f_T_n, a_n = self.truth_k
        self.record.add(self.k * self.dt, p_n, q_sp, f_T_n, xi, a_n)

    def step_plant(self, w_cmd):
        self.x = self.plant.step(self.x, w_cmd, self.pp, self.dt)
        self.k += 1

    def report_progress(self):
        t = self.k * self.dt
        if t >= self.next_progress:
            self._progress(t, done=False)
            self.next_progress += self.rp["progress_s"]

    def _progress(self, t, done):
        wall = time.monotonic() - (self.t_wall_start or time.monotonic())
        rtf = t / wall if wall > 0 else float("nan")
        self.pubs.sim_status(t, self.k, rtf, done)
        print(f"PROGRESS t={t:.3f} t_end={self.sc.t_end:.3f} rtf={rtf:.3f}", flush=True)

    def finish(self):
        wall = time.monotonic() - self.t_wall_start  # real wall time, dropped time included
        # the end first: the controllers freeze their figures on it. Computing the metrics and writing
        # the log of a 40-s run took the simulator 120-140 ms, with no measurement published, and the
        # free-running controllers in other processes fell into their failsafe before they heard
        self._progress(self.k * self.dt, done=True)
        sc, rp = self.sc, self.rp
        rec = self.record.finish(run_id=rp["run_id"], case=sc.name, controller=rp["controller"], alpha=float(sc.alpha),
                                 wall_s=float(wall), sim_s=float(sc.t_end), latency=self.latency.summary(),
                                 rtf=sc.t_end / wall if wall > 0 else float("nan"), mode=rp["mode"],
                                 slips=self.mode.slips, start_wait_s=float(self.mode.start_wait_s))
        self.get_logger().info(f"done: {self.k + 1} steps in {wall:.2f} s wall (rtf {rec['rtf']:.3f}); "
                               f"step latency median {rec['latency']['median_us']:.0f} us, "
                               f"p99 {rec['latency']['p99_us']:.0f} us")
        self.stop_code = EXIT_OK

    def run_stats(self) -> dict:
        return dict(rejected={topics.ROTOR_CMD: self.guard.rejected}, failsafe_s=0.0, slips=self.mode.slips,
                    steps=self.k + 1, command_lost_s=float(self.mode.command_lost_s),
                    command_loss_reaction=self.command_loss.reaction)

    # -- the chain's answers -----------------------------------------------------------------------
    def _on_sp(self, data):
        try:
            t_ns, q4 = cdr.pose4_from_cdr(data)
        except cdr.CdrError:
            return  # the position and attitude nodes reject and log it; the metrics keep the last
        if all(map(math.isfinite, q4)):
            self.q_sp_last = q4
        self.mode.on_setpoint(t_ns, q4)

    def _on_cmd(self, data):
        try:
            t_ns, w = cdr.rotor_from_cdr(data)
        except cdr.CdrError as exc:
            self.guard.reject(str(exc))
            return
        self.mode.on_command(t_ns, w)

    # -- start-up ----------------------------------------------------------------------------------
    def _watchdog(self):
        """Every 20 ms of wall time: before the start, wait for the graph (``sim_io.GraphStart``),
        then start the run; after it, the mode's watchdog."""
        now = time.monotonic()
        if self.started:
            self.mode.watchdog(now)
            return
        if not self.start_gate.ready(now):
            return
        self.started = True
        self.t_wall_start = t0 = time.monotonic()
        self.get_logger().info("controller graph connected; starting")
        self.mode.start(t0)
        self.publish_step()

    def destroy_node(self):
        self.mode.close()
        return super().destroy_node()


def main(args=None) -> None:
    sys.exit(run_nodes([SimNode], args=args))


if __name__ == "__main__":
    main()
