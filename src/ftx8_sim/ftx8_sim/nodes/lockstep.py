"""The lock-step conductor of the simulator node: step k+1 is computed only when the chain has
answered step k.

The simulator publishes step k's measurement stamped t_k; the conductor collects the answers
stamped t_k (the rotor command, and the setpoint that the metrics need) and says when the step is
complete. Its watchdog resends step 0 while discovery between controller nodes may still lag, and
when a step does not complete within ``step_timeout_s`` wall seconds it probes the chain (monitors
its intermediate topics and resends step k's measurement for ``probe_s``; a node that computed t_k
republishes its cached outputs), then names the first topic of ``topics.LOCKSTEP_CHAIN`` without a
message for t_k and stops the run (exit 3).
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import AccelStamped, WrenchStamped

from ftx8_interfaces_py import cdr, qos, topics
from ftx8_interfaces_py.runtime.exits import EXIT_TIMEOUT, GraphStop
from ftx8_interfaces_py.runtime.node import guarded

__all__ = ["LockstepConductor", "START_RESENDS"]

#: resends of step 0 (every 0.5 s more) while a controller node may not yet see another
START_RESENDS = 10


class LockstepConductor:
    def __init__(self, node, step_timeout_s: float, probe_s: float):
        self.node = node
        self.step_timeout_s = step_timeout_s
        self.probe_s = probe_s
        self.q_sp: dict[int, np.ndarray] = {}   # t_ns -> q_sp (4) of the steps not yet taken
        self.cmd_at = None                      # stamp of the command received for the current step
        # last stamp seen per chain topic; the intermediate ones (wrench estimate, accel_cmd) are only
        # monitored after a timeout, by the probe: no per-step cost
        self.last = {tp: -1 for tp, _ in topics.LOCKSTEP_CHAIN}
        self.monitors = None
        self.probe_t0 = self.probe_sent = None
        self.resends = 0

    # -- answers of the chain ----------------------------------------------------------------------
    def setpoint(self, t_ns: int, q4) -> None:
        self.last[topics.SETPOINT_POSE] = t_ns
        if all(map(math.isfinite, q4)):
            self.q_sp[t_ns] = q4

    def command(self, t_ns: int, current_ns: int) -> bool:
        """A rotor command stamped ``t_ns``; True when it is the first answer to the current step
        (others are repeats, e.g. after a resend, or old steps: the input guard never sees them)."""
        self.last[topics.ROTOR_CMD] = t_ns
        if t_ns != current_ns or self.cmd_at == t_ns:
            return False
        self.cmd_at = t_ns
        return True

    def complete(self, t_ns: int) -> bool:
        """Has step ``t_ns`` its command and its setpoint?"""
        return self.cmd_at == t_ns and (t_ns in self.q_sp or self.last[topics.SETPOINT_POSE] == t_ns)

    def take_setpoint(self, t_ns: int, default):
        """The setpoint of step ``t_ns`` (``default`` if it had none that was finite); forgets it and
        every older one."""
        self.cmd_at = None
        q = self.q_sp.pop(t_ns, default)
        for old in [s for s in self.q_sp if s < t_ns]:
            del self.q_sp[old]
        return q

    def stepped(self) -> None:
        self.probe_t0 = None

    # -- watchdog ----------------------------------------------------------------------------------
    def _monitor(self, topic):
        def cb(data):
            self.last[topic] = cdr.stamp_from_cdr(data)
        return cb

    def _start_monitors(self):
        if self.monitors is not None:
            return
        node = self.node
        self.monitors = [
            node.create_subscription(WrenchStamped, topics.WRENCH_ESTIMATE,
                                     guarded(node, self._monitor(topics.WRENCH_ESTIMATE)), qos.CONTROL, raw=True),
            node.create_subscription(AccelStamped, topics.ACCEL_CMD,
                                     guarded(node, self._monitor(topics.ACCEL_CMD)), qos.CONTROL, raw=True)]

    def watchdog(self, now: float, k: int, t_ns: int, t_pub: float, dt: float, publish_step, resend) -> None:
        """Called periodically while step k (stamp ``t_ns``, published at wall ``t_pub``) waits.
        ``publish_step()`` republishes step 0 (a new sensor draw is not made), ``resend()`` resends
        step k's measurement bytes."""
        waited = now - t_pub
        if k == 0 and waited > 0.5 * (self.resends + 1) and self.resends < START_RESENDS:
            # discovery between two controller nodes may lag the simulator's view: resend step 0
            self.resends += 1
            publish_step()
            return
        if waited <= self.step_timeout_s:
            return
        if self.probe_t0 is None:
            self.probe_t0 = self.probe_sent = now
            self._start_monitors()
            resend()
            return
        if now - self.probe_t0 < self.probe_s:
            if now - self.probe_sent > 0.2:
                self.probe_sent = now
                resend()
            return
        silent = [(tp, node) for tp, node in topics.LOCKSTEP_CHAIN if self.last[tp] != t_ns]
        tp, name = silent[0] if silent else (topics.ROTOR_CMD, topics.NODE_ATTITUDE)
        raise GraphStop(EXIT_TIMEOUT,
                        f"lock-step timeout at t = {k * dt:.3f} s (step {k}): no message on {tp} (from "
                        f"node '{name}') for {waited:.1f} s; publishers on it: "
                        f"{self.node.count_publishers(topics.relative(tp))}; stopping")
