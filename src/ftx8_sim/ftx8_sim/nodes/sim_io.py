"""The simulator node's publishers and its in-process inbox (``sim_node.SimNode``).

* :class:`SimPublishers`: measurement first (the chain starts on it), then the ground truth
  (contact force and wrench, contact state, beam tip), the status and the run start.
* :class:`Inbox`: the chain's answers when the controllers share the simulator's process (layout
  ``single``, ``ftx8_interfaces_py.runtime.localbus``): taken at once for up to ``INLINE_S`` of wall
  time, then one executor turn later (a cancelled zero-period timer, reset on delivery), or a
  lock-step run would be one callback, deaf to timers and signals.
"""
from __future__ import annotations

import time
from collections import deque

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.runtime.localbus import BUS
from ftx8_interfaces_py.runtime.node import guarded, wall_clock

__all__ = ["SimPublishers", "Inbox", "INLINE_S", "CONTACT_STATE_LABELS", "STATUS_LABELS"]

#: s (wall): how long the simulator takes in-process answers inside the delivering flush before it
#: lets the executor run (layout single)
INLINE_S = 0.005
CONTACT_STATE_LABELS = ("t", "s", "s_dot", "delta", "delta_dot", "a_n[0]", "a_n[1]", "a_n[2]")
STATUS_LABELS = ("t", "k", "rtf", "done")


class SimPublishers:
    """Every publisher of the simulator, and the reusable messages and encoders they send."""

    def __init__(self, node):
        mk = node.create_publisher
        self.clock = mk(Clock, topics.CLOCK, qos.CLOCK)
        self.odom = mk(Odometry, topics.ODOM, qos.CONTROL)
        self.w = mk(JointState, topics.ROTOR_SPEED, qos.CONTROL)
        self.f = mk(WrenchStamped, topics.CONTACT_FORCE, qos.TELEMETRY)
        self.web = mk(WrenchStamped, topics.CONTACT_WRENCH_BODY, qos.TELEMETRY)
        self.cs = mk(Float64MultiArray, topics.CONTACT_STATE, qos.TELEMETRY)
        self.tip = mk(Odometry, topics.BEAM_TIP, qos.TELEMETRY)
        self.status = mk(Float64MultiArray, topics.SIM_STATUS, qos.TELEMETRY)
        self.start = mk(Header, topics.RUN_START, qos.LATCHED)
        self.m_tip = self.m_st = None
        self.cdr_cs = cdr.LabelledCdr(CONTACT_STATE_LABELS)

    def truth(self, t_ns: int, t: float, o) -> None:
        """The ground-truth topics of plant outputs ``o`` (``plant.outputs``) at t."""
        self.f.publish(cdr.wrench_cdr(t_ns, topics.FRAME_NED, o.f_T_n.tolist(), (0.0, 0.0, 0.0)))
        self.web.publish(cdr.wrench_cdr(t_ns, topics.FRAME_BODY, o.w_e_b[:3].tolist(), o.w_e_b[3:].tolist()))
        self.cs.publish(self.cdr_cs((t, o.s, o.s_dot, o.delta, o.delta_dot, *o.a_n.tolist())))
        self.m_tip = cv.tip_msg(t_ns, o.xi, o.xi_dot, self.m_tip)
        self.tip.publish(self.m_tip)

    def sim_status(self, t: float, k: int, rtf: float, done: bool) -> None:
        self.m_st = cv.labelled_msg(STATUS_LABELS, [t, k, rtf, float(done)], self.m_st)
        self.status.publish(self.m_st)


class Inbox:
    """In-process answers of the chain, handed to their handlers (module doc)."""

    def __init__(self, node, callback):
        self.node = node
        self.callback = callback          # wraps a callback of the node (guarded, then flushed)
        self.pending: deque = deque()
        self.hop = None
        self.inline_until = 0.0
        self.call = guarded(node, lambda fn, data: fn(data))

    def subscribe(self, topic: str, fn) -> None:
        if self.hop is None:
            self.hop = self.node.create_timer(0.0, self.callback(self._take), clock=wall_clock())
            self.hop.cancel()
        BUS.subscribe(topic, lambda data: self._defer(fn, data))

    def _defer(self, fn, data):
        """Taken at once, inside the flush that delivered it, for up to INLINE_S of wall time since
        the executor last ran this node; then at the next executor turn."""
        if not self.pending and time.monotonic() < self.inline_until:
            self.call(fn, data)
            return
        self.pending.append((fn, data))
        if len(self.pending) == 1:
            self.hop.reset()

    def _take(self):
        self.hop.cancel()
        self.inline_until = time.monotonic() + INLINE_S
        q = self.pending
        while q and self.node.stop_code is None:
            fn, data = q.popleft()
            fn(data)
