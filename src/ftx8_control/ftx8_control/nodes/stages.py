"""The four controller nodes, each a thin shell over one block step function of ftx8_control.

Each node: raw CDR messages in (decoded by ``conversions.*_from_cdr``) -> ``InputGuard`` checks -> the SAME block call as ``chain.chain_step``
(same inputs, same order) -> messages out. In lock-step mode a node steps once per stamp, when
every required input of that stamp has arrived (``StampSync``); a repeated stamp republishes the
cached outputs without stepping again.

In free-running mode a node steps when its *trigger* input arrives and publishes on, as PX4's
controllers run on sensor updates (``stage_modes``; observer: rotor_speed, published after odom by the simulator;
admittance: wrench_estimate; position: setpoint/pose; attitude: accel_cmd), with the latest value
of its other inputs; every output is stamped with the trigger's stamp, so the measurement time
flows down the chain and each node can tell its latency. The admittance's reference r_q(t) runs on
the run's time, from the run start the simulator or bridge announces (``AdmittanceNode``). The node runs at its own ``rate_hz``
(its nominal period dt = 1 / rate_hz, the dt its blocks are initialised with) and measures the
time that passed from the trigger stamps (``timing.StepClock``): a sample less than 3/4 of a period
after the last step is decimated (a 1 kHz sensor into a 500 Hz controller); the observer and
attitude blocks, whose dt only scales Euler steps and first-order filters, step once with the
measured dt; the admittance and position blocks, whose ZOH reference models are discretised for
dt at init, step n times with dt (inputs held), n the whole periods that keep their internal time
on the stamps. One step integrates at most ``max_age_s`` (beyond that an input counts as missing);
a longer gap drops the rest, counted in the node's ``slips``. Inputs are judged fresh, held or in
failsafe at the trigger's stamp; a trigger already older than ``max_age_s`` when it arrives (a
backlog after a stall) updates the input but does not step the node (counted in ``late``). Timers are watchdogs only: a 10 ms wall-clock check; when the
trigger itself is in failsafe (upstream node dead) a fallback timer at ``rate_hz`` steps the node on
the clock with its documented failsafe reaction until the trigger returns. At exit a free-running
node prints one ``LOOP {json}`` line (``timing.LoopStats``: step period, compute time, latency
from the measurement stamp, deadline misses, slips) that ``launch.py`` and ``bench_graph.py`` read.

Failsafes (after an input has been invalid or missing for more than ``hold_s``; documented in
docs/topics.md):

=============  ==================  =====================================================
node           input in failsafe   reaction
=============  ==================  =====================================================
observer       odom / rotor_speed  publishes a zero wrench estimate (block not stepped)
admittance     wrench_estimate     steps with w_hat = 0 (setpoint relaxes to the reference)
position       odom                a_cmd = 0 (attitude stage then holds level hover thrust)
position       setpoint            keeps the last good setpoint
attitude       accel_cmd           a_cmd = 0 (hover)
attitude       odom / setpoint     level hover, then a 0.5 m/s open-loop descent (failsafe.py)
=============  ==================  =====================================================
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftx8_interfaces_py import cdr
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.config import default_config_dir
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.runtime.executor import run_nodes
from ftx8_interfaces_py.runtime.localbus import BUS
from ftx8_interfaces_py.runtime.node import RecordableNode, guarded, node_clock_ns, watch_inputs
from ftx8_interfaces_py.runtime.params import Flattener, declare_readonly, declare_run_params
from ftx8_interfaces_py.runtime.steppolicy import policy_for

from .. import admittance as adm_mod
from .. import attitude as att_mod
from .. import observer as obs_mod
from .. import position as pos_mod
from ..chain import Measurement, Reference, chain_init, chain_step, load_chain_params
from ..failsafe import failsafe_rotor_speeds
from ..reference import ReferenceParams, load_trajectory, reference_arrays, trajectory_section
from ..rotor_model import controller_lambda
from ..vehicle import hover_rotor_speeds
from .stage_modes import STAGE_MODES

__all__ = ["ObserverNode", "AdmittanceNode", "PositionNode", "AttitudeNode", "NODE_CLASSES", "main"]

P_MAX, V_MAX, W_MAX_B = 1e3, 100.0, 100.0
ODOM_LO = np.r_[[-P_MAX] * 3, [-1.01] * 4, [-V_MAX] * 3, [-W_MAX_B] * 3]
ODOM_HI = -ODOM_LO


def warm_core(cp, Lam, dt: float = 1e-3) -> None:
    """One chain step on a hover measurement, discarded: loads every block's compiled kernels (numba's
    disk cache, ftx8_control.jit) before the graph starts, so the first lock-step step does not pay
    for it (under load that took seconds, past a short step timeout)."""
    z3, z4 = np.zeros(3), np.zeros(4)
    m = Measurement(0.0, z3, z3, z3, np.array([1.0, 0.0, 0.0, 0.0]), hover_rotor_speeds(cp.vehicle, Lam))
    ref = Reference(z4, z4, z4)
    cs = chain_init(cp, m, ref, dt)                         # also memoises the blocks' init matrices for dt
    chain_step(cs, m, ref, cp, dt)
    # the block step functions a node calls (their kernels are entry points of their own, not
    # chain_step's one compiled call)
    _, o = obs_mod.observer_step(cs.observer, obs_mod.ObserverInputs(0.0, z3, z3, m.q, m.w), cp.observer, dt)
    step, par = (adm_mod.aa_step, cp.aa) if cp.controller == "aa" else (adm_mod.fa_step, cp.fa)
    _, a = step(cs.admittance, adm_mod.AdmittanceInputs(z4, z4, z4, o.w_hat), par, dt)
    _, p = pos_mod.position_step(cs.position, pos_mod.PositionInputs(a.q_sp[:3], z3, z3, m.q, m.w), cp.position, dt)
    att_mod.attitude_step(cs.attitude, att_mod.AttitudeInputs(p.a_cmd, 0.0, m.q, z3), cp.attitude, dt)
    reference_arrays(0.0, ReferenceParams((0.0,) * 3, (1.0,) * 3, 1.0, 0.0))   # the admittance node's own call


class StageNode(RecordableNode, Node):
    """Common shell: raw-CDR inputs with guards, one step per ``run``, cached republish.

    How the node steps is its mode's (``self.mode``, ``stage_modes``: lock-step or free-running),
    the stamp rules its step policy's (``self.policy``, ``runtime.steppolicy``), both chosen once
    from the run parameter ``mode``. Per-step topics are subscribed raw and decoded by
    ``conversions.*_from_cdr`` (no Python message objects), outputs are published as CDR bytes;
    telemetry (internal state, reference, setpoint twist/accel) goes out every ``telemetry_every``
    steps.
    """

    INPUTS: dict = {}          # topic -> (msg type, raw decoder, size, lo, hi)
    TRIGGER = ""               # free-running: the input whose arrival steps the node
    OUTPUTS: tuple = ()        # per-step topics it publishes that a controller node reads (localbus)
    EXTRA: dict = {}           # run parameters of this node besides runtime.RUN_PARAMS
    WATCHED: tuple = ()        # topics besides INPUTS whose publishers are watched (integrity)
    FOLLOWS_RUN_START = False  # free-running: a reference that runs from /ftx8/run/start
    NAME = ""

    @classmethod
    def extra_run_params(cls) -> dict:
        """Run parameters of this node besides ``RUN_PARAMS`` (read by ``declare_run_params``)."""
        return cls.EXTRA

    def __init__(self, name=None, **kw):
        super().__init__(name or self.NAME, **kw)
        self.stop_code = None
        self.rp = rp = declare_run_params(self)
        self.policy = policy_for(rp)   # lock-step: the simulator's step; free: the node's own period
        self.dt = self.policy.dt
        self._load_model()
        self.now_ns = node_clock_ns(self)
        self._subscribe_inputs()
        self.state, self.cached, self.t0_ns = None, [], None
        self.failsafe_count = self.n_steps = 0
        self.tele_every, self.telemetry = rp["telemetry_every"], False
        self._flat, self._cdr, self._topic_of = {}, {}, {}
        watch_inputs(self, (*self.INPUTS, *self.WATCHED))  # a second publisher on an input stops the run, named
        self.mode = STAGE_MODES[self.policy.mode](self)
        # the process's first log call costs 9-40 ms (rcutils/rclpy logging set-up): spend it here,
        # not in the loop (the admittance's first one, at the run start, stalled the chain 35-43 ms)
        self.get_logger().info(self.mode.describe())

    def _load_model(self):
        """vehicle.yaml and control.yaml of ``config_dir``; the compiled kernels loaded for dt."""
        self.config_dir = Path(self.rp["config_dir"]) if self.rp["config_dir"] else default_config_dir("ftx8_control")
        self.cp = load_chain_params(self.config_dir / "vehicle.yaml", self.config_dir / "control.yaml",
                                    self.rp["controller"])
        self.Lam = controller_lambda(self.cp.vehicle, self.cp.rotor_model)   # as chain.chain_init
        warm_core(self.cp, self.Lam, self.dt)

    def _subscribe_inputs(self):
        """One guard per input (the policy's failsafe timing); in-process when a node of this process
        publishes it (localbus), else over DDS."""
        log, reader = self.get_logger(), qos.control_reader(self.policy.lossless)
        self.in_guards, self.local_inputs = {}, []
        for tp, (mt, decode, size, lo, hi) in self.INPUTS.items():
            self.in_guards[tp] = self.policy.guard(tp, size, lo, hi, log.warn)
            cb = guarded(self, self._on_input(tp, decode))
            if BUS.delivers(tp):
                BUS.subscribe(tp, cb)
                self.local_inputs.append(tp)
            else:
                BUS.subscribe_dds(self, mt, tp, cb, reader)

    def _on_input(self, topic, decode):
        """Raw callback of one input: decoded (undecodable: rejected, its stamp still offered to the
        mode), then the mode's (``on_sample``)."""
        guard = self.in_guards[topic]

        def cb(data):
            try:
                t_ns, vals = decode(data)
            except cdr.CdrError as exc:
                guard.reject(str(exc))
                try:
                    t_ns, vals = cdr.stamp_from_cdr(data), None
                except cdr.CdrError:
                    return  # not even a stamp: nothing to synchronise on
            if self.t0_ns is None:
                self.t0_ns = t_ns
            self.mode.on_sample(topic, guard, t_ns, vals)
        return cb

    def run(self, t_ns):
        """One node step stamped ``t_ns``: inputs judged at the stamp, then the block (``step``)."""
        vals, status, failed = {}, {}, []
        for tp, g in self.in_guards.items():
            vals[tp], status[tp] = g.get(t_ns)
            if status[tp] == timing.FAILSAFE:
                failed.append(tp)
        if failed:
            self.failsafe_count += 1
            if not self.mode.over:
                self.get_logger().error(f"failsafe: {failed}", throttle_duration_sec=1.0)
        k, t = self.mode.step_time(t_ns)
        self.cached = []
        self.telemetry = self.policy.telemetry_index(k, self.n_steps) % self.tele_every == 0
        self.n_steps += 1
        self.step(t_ns, t, vals, status)

    def substeps(self, t):
        return self.mode.substeps(t)

    @property
    def dt_euler(self) -> float:
        """dt for a block whose dt only scales Euler steps / first-order filters (the mode's)."""
        return self.mode.dt_euler

    def run_stats(self) -> dict:
        """Rejected samples per input topic, the time spent with an input in failsafe, steps (and the
        mode's figures)."""
        return self.mode.run_stats(dict(rejected={tp: g.rejected for tp, g in self.in_guards.items()},
                                        failsafe_s=self.failsafe_count * self.dt, steps=self.n_steps))

    def loop_summary(self):
        return self.mode.loop_summary()

    def destroy_node(self):
        self.mode.close()
        return super().destroy_node()

    def publish(self, pub, data: bytes):
        pub.publish(data)
        BUS.post(self._canonical(pub), data)
        self.cached.append((pub, data))

    def republish(self):
        for pub, data in self.cached:
            pub.publish(data)
            BUS.post(self._canonical(pub), data)

    def _canonical(self, pub) -> str:
        name = self._topic_of.get(pub)
        if name is None:
            name = self._topic_of[pub] = topics.canonical(pub.topic_name, self.get_namespace())
        return name

    def publish_state(self, pub, t, out):
        """Labelled state message (telemetry steps only): t, failsafe count, every numeric field of ``out``."""
        fl = self._flat.get(pub)
        if fl is None:
            fl = self._flat[pub] = Flattener()
            values = fl(out)
            self._cdr[pub] = cdr.LabelledCdr(("t", "failsafe") + fl.labels)
        else:
            values = fl(out)
        self.publish(pub, self._cdr[pub]((t, float(self.failsafe_count), *values.tolist())))

    def step(self, t_ns, t, vals, status):  # pragma: no cover - abstract
        raise NotImplementedError


def _meas(v):
    """(p_n, q, v_b, omega_b) of the 13-vector read from odometry."""
    return v[0:3], v[3:7], v[7:10], v[10:13]


class ObserverNode(StageNode):
    """Momentum wrench observer [16] (``observer.observer_step``): odom + rotor speeds -> w_hat."""

    NAME = topics.NODE_OBSERVER
    TRIGGER = topics.ROTOR_SPEED
    OUTPUTS = (topics.WRENCH_ESTIMATE,)

    def __init__(self, **kw):
        self.INPUTS = {topics.ODOM: (Odometry, cdr.odom_from_cdr, 13, ODOM_LO, ODOM_HI),
                       topics.ROTOR_SPEED: (JointState, cdr.rotor_from_cdr, 8, 0.0, 1e4)}
        super().__init__(**kw)
        declare_readonly(self, "observer", self.cp.observer)
        declare_readonly(self, "rotor_model", self.cp.rotor_model)
        self.pub = self.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)
        self.pub_state = self.create_publisher(Float64MultiArray, topics.OBSERVER_STATE, qos.TELEMETRY)

    def step(self, t_ns, t, vals, status):
        if status[topics.ODOM] == timing.FAILSAFE or status[topics.ROTOR_SPEED] == timing.FAILSAFE:
            self.publish(self.pub, cdr.wrench_cdr(t_ns, topics.FRAME_NED, (0.0,) * 3, (0.0,) * 3))
            return
        p, q, v, w_b = _meas(vals[topics.ODOM])
        inp = obs_mod.ObserverInputs(t, v, w_b, q, vals[topics.ROTOR_SPEED])
        if self.state is None:
            self.state = obs_mod.observer_init(self.cp.observer, self.cp.vehicle, inp, Lam=self.Lam)
        self.state, o = obs_mod.observer_step(self.state, inp, self.cp.observer, self.dt_euler)
        w = o.w_hat.tolist()
        self.publish(self.pub, cdr.wrench_cdr(t_ns, topics.FRAME_NED, w, (0.0, 0.0, w[3])))
        if self.telemetry:
            self.publish_state(self.pub_state, t, o)


class AdmittanceNode(StageNode):
    """Reference r_q(t) and the admittance, FA (eq. 5) or AA (Sec. 3.2) by parameter ``controller``.

    The reference's time is the run's: lock-step t_k; free-running the trigger's stamp less the run
    start (``/ftx8/run/start``, latched, from the simulator or bridge: the chain's first answer),
    ``timing.run_times``, ``stage_modes.RunStart``. Until the run start is known the reference waits at r_q(0), at rest, so a
    stage downstream that comes up late cannot find its setpoint already on its way (a per-node run
    whose position node matched its setpoint 3 s late flew F_max 9.6 N against 0.21 N: its MRAC
    met a setpoint step of about 0.5 m per axis). ``start_lag_s`` in the run record: how long after
    the run start this node stepped with it known; beyond ``max_age_s + hold_s`` (how long any input
    may be missing and held before its failsafe) the run is not clean."""

    NAME = topics.NODE_ADMITTANCE
    TRIGGER = topics.WRENCH_ESTIMATE
    OUTPUTS = (topics.SETPOINT_POSE,)
    WATCHED = (topics.RUN_START,)
    FOLLOWS_RUN_START = True
    EXTRA = {"reference_file": ("", "file of the reference r_q(t) (section reference, "
                                    "ftx8_control.reference.ReferenceParams, or section excitation, "
                                    "ftx8_control.excitation.ExcitationParams: the sysid scenario's); "
                                    "empty = config_dir/reference.yaml", None)}

    def __init__(self, **kw):
        self.INPUTS = {topics.WRENCH_ESTIMATE: (WrenchStamped, cdr.wrench4_from_cdr, 4, -1e3, 1e3)}
        super().__init__(**kw)
        self.ref = load_trajectory(self.rp["reference_file"] or self.config_dir / "reference.yaml")
        declare_readonly(self, trajectory_section(self.ref), self.ref)
        reference_arrays(0.0, self.ref)     # loads its kernel (the sysid excitation's is not in warm_core)
        self.aa = self.rp["controller"] == "aa"
        declare_readonly(self, "aa" if self.aa else "fa", self.cp.aa if self.aa else self.cp.fa)  # as in control.yaml
        mk = self.create_publisher
        self.pubs = dict(rp=mk(PoseStamped, topics.REFERENCE_POSE, qos.TELEMETRY),
                         rt=mk(TwistStamped, topics.REFERENCE_TWIST, qos.TELEMETRY),
                         ra=mk(AccelStamped, topics.REFERENCE_ACCEL, qos.TELEMETRY),
                         sp=mk(PoseStamped, topics.SETPOINT_POSE, qos.CONTROL),
                         st=mk(TwistStamped, topics.SETPOINT_TWIST, qos.CONTROL),
                         sa=mk(AccelStamped, topics.SETPOINT_ACCEL, qos.CONTROL),
                         state=mk(Float64MultiArray, topics.ADMITTANCE_STATE, qos.TELEMETRY))

    @property
    def run_start_ns(self):
        """Free-running: the run's t = 0 (ns) once ``/ftx8/run/start`` arrived, else None."""
        rs = getattr(self.mode, "run_start", None)
        return None if rs is None else rs.t_ns

    def _obj(self, key, encode, t_ns, values):
        """Telemetry as raw CDR (``cdr``'s codecs, no message object to serialise: a recorded run
        publishes it every step); published every telemetry_every steps."""
        self.publish(self.pubs[key], encode(t_ns, values.tolist()))

    def step(self, t_ns, t, vals, status):
        w_hat = vals[topics.WRENCH_ESTIMATE]
        if status[topics.WRENCH_ESTIMATE] == timing.FAILSAFE or w_hat is None:
            w_hat = np.zeros(4)
        if self.state is None:
            r0, rd0, _ = reference_arrays(0.0, self.ref)
            self.state = (adm_mod.aa_init(self.cp.aa, self.cp.fa, r0, rd0, self.dt) if self.aa
                          else adm_mod.fa_init(self.cp.fa, self.dt))
        step, par = (adm_mod.aa_step, self.cp.aa) if self.aa else (adm_mod.fa_step, self.cp.fa)
        times = self.mode.run_times(t_ns, t)   # the run's time (class doc), whole periods of its dt
        for ti in times:  # ZOH discretised for dt at init: whole periods (module doc)
            r, r_dot, r_ddot = reference_arrays(ti, self.ref)
            inp = adm_mod.AdmittanceInputs(r, r_dot, r_ddot, w_hat)
            self.state, a = step(self.state, inp, par, self.dt)
        self.publish(self.pubs["sp"], cdr.pose4_cdr(t_ns, a.q_sp.tolist()))
        if self.telemetry:
            self._obj("st", cdr.twist4_cdr, t_ns, a.q_sp_dot)
            self._obj("sa", cdr.accel4_cdr, t_ns, a.q_sp_ddot)
            self._obj("rp", cdr.pose4_cdr, t_ns, r)
            self._obj("rt", cdr.twist4_cdr, t_ns, r_dot)
            self._obj("ra", cdr.accel4_cdr, t_ns, r_ddot)
            self.publish_state(self.pubs["state"], t, a)


class PositionNode(StageNode):
    """MRAC position control (Sec. 3.3, ``position.position_step``): setpoint + odom -> a_cmd."""

    NAME = topics.NODE_POSITION
    TRIGGER = topics.SETPOINT_POSE
    OUTPUTS = (topics.ACCEL_CMD,)

    def __init__(self, **kw):
        self.INPUTS = {topics.SETPOINT_POSE: (PoseStamped, cdr.pose4_from_cdr, 4, -P_MAX, P_MAX),
                       topics.ODOM: (Odometry, cdr.odom_from_cdr, 13, ODOM_LO, ODOM_HI),
                       topics.ROTOR_SPEED: (JointState, cdr.rotor_from_cdr, 8, 0.0, 1e4)}
        super().__init__(**kw)
        declare_readonly(self, "position", self.cp.position)
        declare_readonly(self, "rotor_model", self.cp.rotor_model)
        self.pub = self.create_publisher(AccelStamped, topics.ACCEL_CMD, qos.CONTROL)
        self.pub_state = self.create_publisher(Float64MultiArray, topics.POSITION_STATE, qos.TELEMETRY)

    def step(self, t_ns, t, vals, status):
        if (status[topics.ODOM] == timing.FAILSAFE or vals[topics.SETPOINT_POSE] is None
                or vals[topics.ROTOR_SPEED] is None):
            self.publish(self.pub, cdr.accel3_cdr(t_ns, (0.0, 0.0, 0.0)))
            return
        p, q, v, _w = _meas(vals[topics.ODOM])
        if self.state is None:
            self.state = pos_mod.position_init(self.cp.position, self.cp.vehicle, p, v, q, self.dt,
                                                Lam=self.Lam)
        inp = pos_mod.PositionInputs(vals[topics.SETPOINT_POSE][:3], p, v, q, vals[topics.ROTOR_SPEED])
        for _ in self.substeps(t):  # ZOH reference model discretised for dt at init (module doc)
            self.state, o = pos_mod.position_step(self.state, inp, self.cp.position, self.dt)
        self.publish(self.pub, cdr.accel3_cdr(t_ns, o.a_cmd.tolist()))
        if self.telemetry:
            self.publish_state(self.pub_state, t, o)


class AttitudeNode(StageNode):
    """Attitude/rate control and allocation (``attitude.attitude_step``): a_cmd -> w_cmd (8)."""

    NAME = topics.NODE_ATTITUDE
    TRIGGER = topics.ACCEL_CMD

    def __init__(self, **kw):
        self.INPUTS = {topics.ACCEL_CMD: (AccelStamped, cdr.accel3_from_cdr, 3, -1e3, 1e3),
                       topics.SETPOINT_POSE: (PoseStamped, cdr.pose4_from_cdr, 4, -P_MAX, P_MAX),
                       topics.ODOM: (Odometry, cdr.odom_from_cdr, 13, ODOM_LO, ODOM_HI)}
        super().__init__(**kw)
        declare_readonly(self, "attitude", self.cp.attitude)
        declare_readonly(self, "rotor_model", self.cp.rotor_model)
        self.w_hover = hover_rotor_speeds(self.cp.vehicle, self.Lam)
        self.t_lost = None  # node time at which odometry or setpoint went into failsafe
        self.pub = self.create_publisher(JointState, topics.ROTOR_CMD, qos.CONTROL)
        self.pub_state = self.create_publisher(Float64MultiArray, topics.ATTITUDE_STATE, qos.TELEMETRY)

    def step(self, t_ns, t, vals, status):
        if (status[topics.ODOM] == timing.FAILSAFE or status[topics.SETPOINT_POSE] == timing.FAILSAFE
                or vals[topics.ODOM] is None):
            # no loop can be closed: level hover, then a slow open-loop descent (ftx8_control.failsafe)
            if self.t_lost is None:
                self.t_lost = t
            w = failsafe_rotor_speeds(self.w_hover, t - self.t_lost, self.cp.vehicle)
            self.publish(self.pub, cdr.rotor_cdr(t_ns, w.tolist()))
            return
        self.t_lost = None
        a_cmd = vals[topics.ACCEL_CMD]
        if status[topics.ACCEL_CMD] == timing.FAILSAFE or a_cmd is None:
            a_cmd = np.zeros(3)
        p, q, v, om = _meas(vals[topics.ODOM])
        if self.state is None:
            self.state = att_mod.attitude_init(self.cp.attitude, self.cp.vehicle, om, Lam=self.Lam)
        inp = att_mod.AttitudeInputs(a_cmd, float(vals[topics.SETPOINT_POSE][3]), q, om)
        self.state, o = att_mod.attitude_step(self.state, inp, self.cp.attitude, self.dt_euler)
        self.publish(self.pub, cdr.rotor_cdr(t_ns, o.alloc.w_cmd.tolist()))
        if self.telemetry:
            self.publish_state(self.pub_state, t, o)


NODE_CLASSES = {topics.NODE_OBSERVER: ObserverNode, topics.NODE_ADMITTANCE: AdmittanceNode,
                topics.NODE_POSITION: PositionNode, topics.NODE_ATTITUDE: AttitudeNode}


#: ``python -m ftx8_control.nodes.stages controllers``: the four nodes in one process, on one
#: executor (``launch.py --layout controllers``, as a ROS 2 component container on a vehicle)
CONTROLLERS = "controllers"


def main(which: str | None = None, args=None) -> None:
    which = which or sys.argv[1]
    classes = list(NODE_CLASSES.values()) if which == CONTROLLERS else [NODE_CLASSES[which]]
    sys.exit(run_nodes(classes, args=args))


def main_controllers():
    main(CONTROLLERS)


def main_observer():
    main(topics.NODE_OBSERVER)


def main_admittance():
    main(topics.NODE_ADMITTANCE)


def main_position():
    main(topics.NODE_POSITION)


def main_attitude():
    main(topics.NODE_ATTITUDE)


if __name__ == "__main__":
    main(sys.argv[1])
