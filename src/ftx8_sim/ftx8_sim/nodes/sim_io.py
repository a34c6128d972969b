"""The simulator node's publishers and its in-process inbox (``sim_node.SimNode``).

* :class:`SimPublishers`: measurement first (the chain starts on it), then the ground truth
  (contact force and wrench, contact state, beam tip), the status and the run start.
* :class:`SensorSamples`: the sensor model's one sample per step (``ftx8_sim.sensor``, the batch
  runner's).
* :class:`GraphStart`: the start-up wait for this run's graph (every controller topic with its
  publisher and subscribers, every output matched, no second graph in the namespace).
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
from ftx8_interfaces_py.runtime.exits import EXIT_INTEGRITY, EXIT_TIMEOUT, GraphStop
from ftx8_interfaces_py.runtime.integrity import EXPECTED_PUBLISHER, PublisherWatch, graph_nodes
from ftx8_interfaces_py.runtime.localbus import BUS
from ftx8_interfaces_py.runtime.node import MATCH_WAIT_S, guarded, unmatched_outputs, wall_clock
from ftx8_sim import sensor

__all__ = ["SimPublishers", "SensorSamples", "GraphStart", "Inbox", "INLINE_S", "CONTACT_STATE_LABELS",
           "STATUS_LABELS"]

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


class SensorSamples:
    """The sensor model's output, one sample per step k (a resend of step 0 must not draw again)."""

    def __init__(self, params, x0):
        self.params = params
        sensor.sensor_step(sensor.sensor_init(params), x0, params)  # discarded: loads its compiled code
        self.state = sensor.sensor_init(params)
        self.y, self.k = None, -1

    def sample(self, k: int, x):
        """The measurement of plant state ``x`` at step k (drawn once per k)."""
        if self.k != k:
            self.state, self.y = sensor.sensor_step(self.state, x, self.params)
            self.k = k
        return self.y


class GraphStart:
    """Before the run: is this run's graph up? (``ready``: raises GraphStop on an integrity problem,
    exit 5, or after ``startup_timeout_s``, exit 3)."""

    def __init__(self, node):
        self.node = node
        self.t_boot = time.monotonic()
        self.t_ready = None   # wall time the graph was first complete
        self.watch = None

    def missing(self) -> str:
        """'' when every controller topic has its publisher and subscribers, else what is missing.

        Counts only this run's graph: a node name that appears twice in the namespace, or a second
        publisher on a control topic, is another graph or a stray node (integrity stop, exit 5)."""
        node = self.node
        names = graph_nodes(node, node.get_namespace())
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise GraphStop(EXIT_INTEGRITY, f"integrity: another ftx8 graph shares this domain and namespace "
                                            f"(nodes {dup} appear twice); not starting")
        if self.watch is None:
            self.watch = PublisherWatch(node, EXPECTED_PUBLISHER, period_s=0.0)
        problem = self.watch.check()
        if problem:
            raise GraphStop(EXIT_INTEGRITY, f"integrity: {problem}; not starting")
        extra = node.rp["extra_subscribers"]
        for tp, subs in topics.graph_subscribers(node.rp["layout"]).items():
            pubs = 0 if tp in (topics.ODOM, topics.ROTOR_SPEED) else 1
            subs += extra
            if node.count_subscribers(topics.relative(tp)) < subs:
                return f"{tp} has {node.count_subscribers(topics.relative(tp))} of {subs} subscribers"
            if node.count_publishers(topics.relative(tp)) < pubs:
                return f"{tp} has no publisher"
        return ""

    def ready(self, now: float) -> bool:
        rp = self.node.rp
        missing = self.missing()
        if missing:
            if now - self.t_boot > rp["startup_timeout_s"]:
                raise GraphStop(EXIT_TIMEOUT, f"start-up timeout after {rp['startup_timeout_s']} s: {missing}")
            return False
        # a subscriber discovered but not yet matched (e.g. a recorder started before the graph)
        # would miss the first steps: wait up to MATCH_WAIT_S for every one to match
        unmatched = unmatched_outputs(self.node, rp["extra_subscribers"])
        if self.t_ready is None:
            self.t_ready = now
        return not (unmatched and now - self.t_ready < MATCH_WAIT_S)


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
