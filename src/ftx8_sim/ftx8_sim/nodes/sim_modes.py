"""How the simulator steps in each execution mode: given to ``sim_node.SimNode`` at start-up.

The stamp rules are the node's step policy (``ftx8_interfaces_py.runtime.steppolicy``); these two
classes are what the plant does with them (``sim_node`` module doc):

* :class:`LockstepSim`: step k+1 is computed only when the chain has answered step k (the
  conductor, ``lockstep.LockstepConductor``), /clock every ``clock_every`` steps, a recorder that
  falls behind holds the next step (``recorder_flow.RecorderFlow``, recorders that join later too).
* :class:`FreeSim`: a wall timer advances the plant to the wall clock with the latest good command
  (zero-order hold); the run starts when the chain first answers; the ``LOOP`` line at exit. After
  ``max_age_s + hold_s + command_grace_s`` without a good command the vehicle flies its own reaction
  (``ftx8_sim.command_loss``: hold, land or disarm, sim.yaml ``command_loss``) instead of the last
  command, and the controllers take it back by its ``retake`` rule (a new ``bridge/arm`` request,
  or at once).

Both offer the same face to the node: ``start``, ``before_measurement``, ``on_setpoint``,
``on_command``, ``watchdog``, ``slips``, ``start_wait_s``, ``close``.
"""
from __future__ import annotations

import json
import math
import time
from collections import deque

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.runtime import steppolicy, timing
from ftx8_interfaces_py.runtime.exits import EXIT_FAILSAFE, GraphStop
from ftx8_interfaces_py.runtime.node import wall_clock
from ftx8_sim.nodes.lockstep import LockstepConductor
from ftx8_sim.nodes.recorder_flow import RecorderFlow

__all__ = ["LockstepSim", "FreeSim", "SIM_MODES", "MAX_CATCHUP"]

#: free-running: most plant steps one timer tick may take to catch up with the wall clock
MAX_CATCHUP = 50
#: s: the longest span of unanswered measurements the free-running simulator keeps (the command's age)
PUB_SPAN_S = 600.0
_PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


class LockstepSim:
    """Lock-step stepping of the simulator (module doc)."""

    slips = 0            # no real time to lose: the plant waits for the chain
    start_wait_s = 0.0   # the run starts at stamp 0, when the graph is connected
    command_lost_s = 0.0  # the plant waits for every command (a bad one stops the run)

    def __init__(self, node):
        self.node = node
        rp = node.rp
        self.conductor = LockstepConductor(node, rp["step_timeout_s"], rp["probe_s"])
        # recorder flow control: hold the next step ("step") or the end ("finish"). Every stamped
        # topic carries the steps that are multiples of rec_every (telemetry and /clock decimation),
        # so the recorder's progress may trail by that much more than the allowed lag
        self.flow = RecorderFlow(node.dt, math.lcm(rp["telemetry_every"], rp["clock_every"]),
                                 rp["recorder_max_lag"], rp["recorder_timeout_s"], node.get_logger())
        if self.flow.active:
            node.create_subscription(Clock, topics.RECORD_PROGRESS, node.callback(self._on_rec_progress),
                                     _PROGRESS_QOS, raw=True)
        self.joined_subs: dict = {}   # recorders that join the running graph (record.py attached later)
        node.create_timer(0.2, node.callback(self._join_recorders), clock=wall_clock())

    def start(self, now: float) -> None:
        self.node.announce_start(self.node.policy.stamp(0, None))

    def before_measurement(self, t_ns: int) -> None:
        node = self.node
        if node.k % node.rp["clock_every"] == 0:
            node.post(node.pubs.clock, topics.CLOCK, cdr.clock_cdr(t_ns))

    # -- answers of the chain ----------------------------------------------------------------------
    def on_setpoint(self, t_ns: int, q4) -> None:
        self.conductor.setpoint(t_ns, q4)
        if self.node.started:
            self._try_advance()

    def on_command(self, t_ns: int, w) -> None:
        node = self.node
        current = node.t_ns if node.started else None
        reason = node.policy.ahead_of(t_ns, current)   # stamp rules: not published yet, so not genuine
        if reason:
            node.guard.reject(reason)
            return
        if not self.conductor.command(t_ns, current):
            return  # a duplicate or an old step: the guard never sees it twice
        node.guard.offer(t_ns, w)
        self._try_advance()

    def _try_advance(self):
        node = self.node
        if not self.conductor.complete(node.t_ns):
            return
        w_cmd, st = node.guard.get(node.t_ns)
        if st == timing.FAILSAFE:
            raise GraphStop(EXIT_FAILSAFE, f"failsafe: {topics.ROTOR_CMD} invalid for more than "
                                           f"{node.rp['hold_s']} s (last: {node.guard.last_reason}); "
                                           f"stopping the simulation at t = {node.k * node.dt:.3f} s")
        self._advance(w_cmd)

    def _advance(self, w_cmd):
        """Record step k, step the plant with w_cmd, publish step k+1 (or finish)."""
        node = self.node
        if node.t_pub is not None:
            node.latency.add(time.monotonic() - node.t_pub)
        node.record_step(self.conductor.take_setpoint(node.t_ns, node.q_sp_last))
        if node.k >= node.n - 1:
            if self.flow.behind("finish", node.k):
                self.flow.hold("finish")
                return
            node.finish()
            return
        node.step_plant(w_cmd)
        self.conductor.stepped()
        node.report_progress()
        if self.flow.behind("step", node.k):
            self.flow.hold("step")
            return
        node.publish_step()

    # -- watchdog and recorders --------------------------------------------------------------------
    def watchdog(self, now: float) -> None:
        node = self.node
        if self.flow.held is not None:  # waiting for the recorder, not for the chain
            if self.flow.watchdog(now, node.k):
                node.finish()
            return
        self.conductor.watchdog(now, node.k, node.t_ns, node.t_pub, node.dt, node.publish_step, node.resend)

    def _join_recorders(self):
        """Subscribe to each joined recorder's progress topic (``<ns>/record/progress/<id>``,
        recorder_flow doc); a recorder whose topic has lost its publisher leaves the flow control."""
        node = self.node
        prefix = node.resolve_topic_name(topics.relative(topics.RECORD_PROGRESS)) + "/"
        for name, _types in node.get_topic_names_and_types():
            if name.startswith(prefix) and name not in self.joined_subs and node.count_publishers(name):
                def cb(data, source=name):
                    self._released(self.flow.progress(data, node.k, source))
                self.joined_subs[name] = node.create_subscription(Clock, name, node.callback(cb), _PROGRESS_QOS,
                                                                  raw=True)
                self.flow.join(name, timing.t_ns_of(node.k, node.dt))
        for name in [n for n in self.joined_subs if not node.count_publishers(n)]:
            node.destroy_subscription(self.joined_subs.pop(name))
            self._released(self.flow.leave(name, node.k))

    def _released(self, released):
        if released == "finish":
            self.node.finish()
        elif released == "step":
            self.node.publish_step()

    def _on_rec_progress(self, data):
        self._released(self.flow.progress(data, self.node.k))

    def close(self) -> None:
        pass


class FreeSim:
    """Free-running stepping of the simulator (module doc)."""

    def __init__(self, node):
        self.node = node
        dt = node.dt
        # figures of the LOOP line at exit: publication period, plant-step compute, and the chain
        # latency, from a measurement's stamp to the rotor command carrying it arriving
        self.loop = timing.LoopStats(dt)
        self.chain_latency = []
        # stamps of the measurements not answered yet (the answered ones are dropped at each tick),
        # for judging the command by what it could answer (timing.answer_age_now_ns). It must reach
        # back to the first unanswered one: the 256 stamps it used to keep capped a command's age
        # at 0.256 s, below max_age_s + hold_s + command_grace_s (0.37 s), and a stopped attitude
        # stage was never declared lost (the plant flew its last command for 4 s). Bounded at
        # PUB_SPAN_S of them (a run whose chain stays silent that long)
        self.pub_ns: deque = deque(maxlen=int(PUB_SPAN_S / dt))
        self.command_lost_s = 0.0   # the longest time without a fresh rotor command (the record's)
        self.t_tick_ns, self.dt_ns = None, timing.t_ns_of(1, dt)
        self.slips = 0
        self.t_wall0 = self.t_wait0 = None   # wall time of the plant's t = 0 (moves on when slips drop time)
        self.start_wait_s = 0.0              # how long the chain took to answer
        node.create_timer(dt, node.callback(self._tick), clock=wall_clock())
        # the retake rule's arm request (command_loss.retake = arm), as the bridge template takes it
        node.create_subscription(Bool, topics.BRIDGE_ARM, node.callback(self._on_arm),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))

    def start(self, now: float) -> None:
        self.t_wall0 = self.t_wait0 = now

    def _on_arm(self, msg) -> None:
        self.node.command_loss.request_arm(bool(msg.data))

    def before_measurement(self, t_ns: int) -> None:
        self.pub_ns.append(t_ns)

    def on_setpoint(self, t_ns: int, q4) -> None:
        pass   # the metrics take the latest (node.q_sp_last)

    def on_command(self, t_ns: int, w) -> None:
        node = self.node
        if node.guard.offer(t_ns, w, now_ns=node.policy.clock_for_offer(node.now_ns())) and node.started:
            self.chain_latency.append((node.now_ns() - t_ns) * 1e-9)

    def watchdog(self, now: float) -> None:
        pass   # the tick judges the command's age

    def _tick(self):
        """Advance the plant to the wall clock (zero-order hold of the latest good command), then
        publish the measurement of the newest state once.

        A late tick is caught up with several plant steps (at most ``MAX_CATCHUP``); beyond that the
        simulator drops the backlog (real time is lost, counted in ``slips`` and logged): a plant
        does not wait for its controllers, and one that stalls must not then race ahead."""
        node = self.node
        if not node.started:
            return
        t_tick = time.perf_counter()
        # how long this loop was not run before this tick (beyond one period): excused from the
        # command's age (timing.answer_age_now_ns), as the controllers may have answered meanwhile
        now_ns = node.now_ns()
        own_gap_ns = now_ns - self.t_tick_ns - self.dt_ns if self.t_tick_ns is not None else 0
        self.t_tick_ns = now_ns
        if node.run_start_ns is None:
            if node.guard.t_good_ns is None:
                self._wait_for_chain()
            else:
                self._start_run(now_ns)
            return
        dt = node.dt
        due = int((time.monotonic() - self.t_wall0) / dt) - node.k
        if due <= 0:
            return
        if due > MAX_CATCHUP:
            self.t_wall0 += (due - MAX_CATCHUP) * dt
            self.slips += 1
            node.get_logger().warn(f"free-running: simulator {due * dt * 1e3:.0f} ms behind the wall "
                                   f"clock; dropping {(due - MAX_CATCHUP) * dt * 1e3:.0f} ms",
                                   throttle_duration_sec=1.0)
            due = MAX_CATCHUP
        w_cmd, loss = self._judge_command(now_ns, own_gap_ns), node.command_loss
        for i in range(due):
            node.record_step(node.q_sp_last)
            if node.k >= node.n - 1:
                node.finish()
                return
            node.step_plant(loss.rotor_speeds(node.x, node.k * dt) if loss.active else w_cmd)
            if i < due - 1:  # metric samples of the intermediate steps; the last one is published
                node.truth(node.x, node.k * dt, node.now_ns())
        node.report_progress()
        node.publish_step()
        self.loop.add(t_tick, time.perf_counter(), None)

    def _judge_command(self, now_ns: int, own_gap_ns: int):
        """The rotor command of this tick, judged by its age from the first measurement it has not
        answered (a stall of this process, no measurement published meanwhile and counted in
        slips, is not a lost command); past ``max_age_s + hold_s`` (+ grace) the vehicle's own
        reaction starts (``command_loss``), and ends when the retake rule allows."""
        node, guard, pub = self.node, self.node.guard, self.pub_ns
        if guard.t_good_ns is not None:
            while pub and pub[0] <= guard.t_good_ns:
                pub.popleft()
        judged = timing.answer_age_now_ns(now_ns, guard.t_good_ns, pub, own_gap_ns=own_gap_ns)
        w_cmd, st = guard.get(judged)
        if st != timing.FRESH and guard.t_good_ns is not None:
            self.command_lost_s = max(self.command_lost_s, (judged - guard.t_good_ns) * 1e-9)
        loss, t = node.command_loss, node.k * node.dt
        if st == timing.FAILSAFE and not loss.active:
            node.get_logger().error(f"command lost: no valid {topics.ROTOR_CMD} for more than "
                                    f"{guard.max_age_s + guard.hold_s:.3f} s (last: {guard.last_reason or 'none'}); "
                                    + loss.start(node.x, guard.value, t))
        elif loss.active and st == timing.FRESH and loss.may_retake():
            node.get_logger().warn(loss.end(t))
        return w_cmd

    def _wait_for_chain(self):
        """Before the chain has answered: the world waits at t = 0. The plant is not stepped (it does
        not fly open loop on its initial rotor speeds while a stage is still coming up) and the
        initial state's measurement is republished, freshly stamped (the same sensor sample: step 0
        is not drawn again). The stages start on it; the run starts with the first valid rotor
        command (``_start_run``), or stops in failsafe after ``startup_timeout_s``."""
        node = self.node
        waited = time.monotonic() - self.t_wait0
        if waited > node.rp["startup_timeout_s"]:
            raise GraphStop(EXIT_FAILSAFE, f"failsafe: no valid {topics.ROTOR_CMD} {waited:.1f} s after the graph "
                                           f"connected (startup_timeout_s = {node.rp['startup_timeout_s']} s): the "
                                           f"chain never closed (last: {node.guard.last_reason or 'none'})")
        node.publish_step()

    def _start_run(self, now_ns: int):
        """The chain answered: plant time t = 0 is now. Published once on ``/ftx8/run/start``
        (latched): the admittance's reference r_q(t) runs from this stamp, so a stage that came up
        seconds late (a DDS link that matched late) delays the whole run instead of starting the
        approach without it."""
        node = self.node
        self.t_wall0 = node.t_wall_start = time.monotonic()
        self.start_wait_s = self.t_wall0 - self.t_wait0
        node.announce_start(now_ns)
        node.get_logger().info(f"the chain answered {self.start_wait_s:.3f} s after the graph connected; "
                               "the run starts (t = 0)")

    def loop_summary(self) -> dict:
        """The simulator's LOOP figures (its latency = the chain's, measurement stamp to the rotor
        command of that stamp arriving back)."""
        node = self.node
        out = dict(node=node.get_name(), rate_hz=1.0 / node.dt, steps=node.k, **self.loop.summary(),
                   slips=self.slips, dropped_s=float("nan"), decimated=0, failsafe_steps=0,
                   rejected={topics.ROTOR_CMD: node.guard.rejected})
        out["latency"] = self.loop._stats(self.chain_latency)
        return out

    def close(self) -> None:
        if self.node.k:
            print("LOOP " + json.dumps(self.loop_summary()), flush=True)


SIM_MODES = {steppolicy.LockstepPolicy.mode: LockstepSim, steppolicy.FreePolicy.mode: FreeSim}
