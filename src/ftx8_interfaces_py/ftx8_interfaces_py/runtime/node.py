"""What every ftx8 node shares at the node level: recordable writers, relative topic names, the raw
/clock subscription, the input integrity watch, guarded callbacks, and the matching of outputs.
"""
from __future__ import annotations

import time
import traceback

from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg

from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.cdr import stamp_from_cdr
from ftx8_interfaces_py.runtime.exits import EXIT_ERROR, EXIT_INTEGRITY, GraphStop
from ftx8_interfaces_py.runtime.integrity import WATCH_PERIOD_S, PublisherWatch
from ftx8_interfaces_py.runtime.localbus import BUS


#: s (wall): longest a node waits, before its first step, for subscribers it expects to match. A
#: bound for a broken graph, not a tuning: discovery on a loaded machine can take seconds, and a
#: recorded run must not start without its recorder (a shorter wait lost the first steps under load)
MATCH_WAIT_S = 30.0


class RecordableNode:
    """Mixin for the graph's nodes (before ``rclpy.node.Node`` in the bases): with the run parameter
    ``extra_subscribers`` > 0 (a recorder listens) every publisher gets ``qos.recorded_writer`` of
    its profile, so a recorder that falls behind under load loses nothing (see ftx8_interfaces_py.qos).

    Namespaces: publishers and subscriptions are created with relative names (``topics.relative``:
    ``/ftx8/odom`` -> ``odom``), resolved in the node's namespace: ``--ros-args -r __ns:=/ftx8`` (what
    ``launch.py`` passes by default) gives the names of ``topics``, ``__ns:=/uav1`` moves every topic
    of the node but /clock."""

    @property
    def recorded(self) -> bool:
        """A recorder listens (run parameter ``extra_subscribers`` > 0; False before it is declared)."""
        rp = getattr(self, "rp", None)
        return bool(rp) and rp.get("extra_subscribers", 0) > 0

    @property
    def recordable(self) -> bool:
        """Writers keep ``qos.RECORDED_WRITER_DEPTH`` samples: with a recorder (``recorded``), and in
        every lock-step run, so a recorder that joins later (flow control, ftx8_sim recorder_flow)
        loses nothing either."""
        rp = getattr(self, "rp", None)
        return self.recorded or (bool(rp) and rp.get("mode") == "lockstep")

    def create_publisher(self, msg_type, topic, qos_profile, **kw):
        if self.recordable and not isinstance(qos_profile, int):
            qos_profile = qos.recorded_writer(qos_profile)
        return super().create_publisher(msg_type, topics.relative(topic), qos_profile, **kw)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kw):
        return super().create_subscription(msg_type, topics.relative(topic), callback, qos_profile, **kw)


def ftx8_publishers(node) -> list:
    """The node's publishers on the graph's topics (``topics.TOPIC_TYPES``; not /rosout etc.)."""
    ns = node.get_namespace()
    return [p for p in node.publishers if topics.canonical(p.topic_name, ns) in topics.TOPIC_TYPES]


def unmatched_outputs(node, extra: int) -> list[str]:
    """ftx8 topics that ``node`` publishes whose matched subscriptions are fewer than expected.

    Expected = every subscriber the node has discovered and, with ``extra`` > 0, at least the graph's
    own (``topics.GRAPH_SUBSCRIBERS``) plus ``extra``: a recorder that another node has discovered but
    this one has not yet would otherwise miss this node's first messages. A DDS writer delivers
    only to readers it has matched, so matching, not discovery, is what counts.
    """
    short = []
    for pub in ftx8_publishers(node):
        tp = pub.topic_name
        want = node.count_subscribers(tp)
        if extra > 0:
            layout = (getattr(node, "rp", None) or {}).get("layout", "per-node")
            want = max(want, topics.graph_subscribers(layout).get(topics.canonical(tp, node.get_namespace()), 0)
                       + extra)
        if pub.get_subscription_count() < want:
            short.append(tp)
    return short


def raw_sim_clock(node) -> None:
    """Make the node's use_sim_time clock read /clock from raw CDR (same effect, ~3x cheaper).

    rclpy's TimeSource deserialises every /clock message into Python objects before setting the
    node's ROS time; at 1 kHz on five nodes that was the largest single cost of a lock-step step.
    This keeps rclpy's TimeSource (parameter handling, attached clocks, its best-effort depth-1
    subscription) and replaces only its subscription callback; when the clock's publisher is a node
    of the same process (layout ``single``), /clock is delivered in-process instead (localbus).
    Uses rclpy 7.1.6 internals
    (``Node._time_source``, ``TimeSource._clock_sub``), pinned in requirements.txt; if they are
    not there, the node keeps rclpy's own subscription.
    """

    ts = getattr(node, "_time_source", None)
    if ts is None or not hasattr(ts, "_clock_sub") or not hasattr(ts, "_associated_clocks"):
        return

    def on_clock(data: bytes) -> None:
        t = Time(nanoseconds=stamp_from_cdr(data), clock_type=ClockType.ROS_TIME)
        ts._last_time_set = t
        for clock in ts._associated_clocks:
            clock.set_ros_time_override(t)

    if BUS.delivers(topics.CLOCK):
        # the clock's publisher (the simulator) is in this process: take /clock in-process (localbus),
        # in order before the step's measurement, instead of rclpy's DDS subscription
        local = []

        def subscribe_local() -> None:
            if not local:
                local.append(True)
                BUS.subscribe(topics.CLOCK, on_clock)
        ts._subscribe_to_clock_topic = subscribe_local   # if use_sim_time is switched on later
        if ts._clock_sub is not None:
            node.destroy_subscription(ts._clock_sub)
            ts._clock_sub = None
            subscribe_local()
        return

    def subscribe() -> None:
        if ts._clock_sub is None:
            ts._clock_sub = node.create_subscription(
                ClockMsg, "/clock", on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                raw=True)

    ts._subscribe_to_clock_topic = subscribe  # also used if use_sim_time is switched on later
    if ts._clock_sub is not None:
        node.destroy_subscription(ts._clock_sub)
        ts._clock_sub = None
        subscribe()


def watch_inputs(node, inputs) -> None:
    """Stop the node (exit EXIT_INTEGRITY, naming it) when one of its ``inputs`` gets a second or an
    unexpected publisher (ftx8_interfaces_py.runtime.integrity; checked on a wall-clock timer)."""

    watch = PublisherWatch(node, inputs)

    def tick():
        problem = watch.check()
        if problem:
            raise GraphStop(EXIT_INTEGRITY, f"integrity: {problem}; stopping")
    node.create_timer(WATCH_PERIOD_S, guarded(node, tick), clock=Clock(clock_type=ClockType.STEADY_TIME))


def wall_clock() -> Clock:
    """The steady clock a node's watchdog timers run on (wall time, whatever use_sim_time says)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def node_clock_ns(node):
    """The node's clock in ns, as a function. Without use_sim_time ROS time is the system clock: read
    it directly (rclpy's ``Clock.now()`` builds a Time object, ~9 us; 49,854 calls cost 0.87 s in a
    20-s free run of the simulator)."""
    if not node.get_parameter("use_sim_time").value:
        return time.time_ns
    return lambda: node.get_clock().now().nanoseconds


def guarded(node, fn):
    """Wrap a callback: exceptions set ``node.stop_code`` instead of escaping into the executor."""
    def cb(*a):
        if getattr(node, "stop_code", None) is not None:
            return
        try:
            fn(*a)
        except GraphStop as s:
            if s.args and s.args[0]:
                node.get_logger().error(str(s.args[0]))
            node.stop_code = s.code
        except Exception:  # noqa: BLE001
            node.get_logger().error(f"callback failed:\n{traceback.format_exc()}")
            node.stop_code = EXIT_ERROR
        if getattr(node, "stop_code", None) is not None:
            fut = getattr(node, "stop_future", None)
            if fut is not None and not fut.done():
                fut.set_result(node.stop_code)
    return cb
