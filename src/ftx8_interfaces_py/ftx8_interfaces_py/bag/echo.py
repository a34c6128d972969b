"""Messages of a topic as YAML (``scripts/echo.py``, like ``ros2 topic echo``), from a bag or live.

Messages are separated by ``---``. From a bag the bag's own definitions decode them (types that are
not installed still decode). Live, messages arrive raw (CDR bytes) on the EventsExecutor and are
decoded only when printed, so a 1 kHz topic keeps up; ``rate`` decimates (and says so); when the
publisher goes, echo says so and returns 0. rclpy is imported inside the live functions only, as
everywhere in this package (``ftx8_interfaces_py.bag``).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time

from . import msgdefs, qos as qosmod
from .fmt import get_field, to_yaml
from .reader import BagError, open_bag


def _emit(msg, field, flow):
    value = get_field(msg, field) if field else msg
    sys.stdout.write(to_yaml(value, flow_style=flow))
    sys.stdout.write("---\n")
    sys.stdout.flush()


def _note(text):
    print(f"[echo] {text}", file=sys.stderr, flush=True)


def echo_bag(args) -> int:
    """Every message of ``args.topic`` in ``args.bag`` (``args.field`` of it; one with ``args.once``)."""
    bag = open_bag(args.bag)
    bag.check_topics([args.topic])
    decode = bag.decoder(args.topic)
    n = 0
    for _t, _ts, _pt, data in bag.messages([args.topic]):
        _emit(decode(data), args.field, args.flow_style)
        n += 1
        if args.once:
            break
    if n == 0:
        print(f"echo.py: {args.topic} has no messages in {bag.path}", file=sys.stderr)
    return 0


def _wait_for_topic(node, topic, timeout, stop) -> dict | None:
    """The graph's topic types once ``topic`` has a publisher (None when stopped first); a BagError
    naming the domain and the topics seen after ``timeout`` s."""
    t_end = time.monotonic() + timeout
    types = {}
    while not stop.is_set() and time.monotonic() < t_end:
        types = dict(node.get_topic_names_and_types())
        if topic in types and node.get_publishers_info_by_topic(topic):
            break
        time.sleep(0.05)
    if stop.is_set():
        return None
    if topic not in types:
        raise BagError(f"topic {topic} not found on the graph within {timeout} s "
                       f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')!r}; --run latest joins the newest "
                       f"launch.py run); topics: {sorted(types)}")
    return types


class _Printer:
    """The raw subscription's callback: decimated to ``rate`` Hz, decoded only when printed."""

    def __init__(self, cls, args, stop):
        self.cls, self.args, self.stop = cls, args, stop
        self.n = {"in": 0, "out": 0, "lost": 0}
        self.failed = []
        self.period = 1.0 / args.rate if args.rate else 0.0
        self.next_t = 0.0

    def __call__(self, data):
        from rclpy.serialization import deserialize_message  # rclpy only live (module doc)
        self.n["in"] += 1
        if self.stop.is_set():
            return
        if self.period:
            now = time.monotonic()
            if now < self.next_t:
                return
            self.next_t = max(self.next_t + self.period, now)
        try:
            _emit(deserialize_message(data, self.cls), self.args.field, self.args.flow_style)
            self.n["out"] += 1
        except Exception as exc:  # a bad --field: report once and stop
            self.failed.append(exc)
            self.stop.set()
        if self.args.once:
            self.stop.set()

    def lost(self, info):  # the reader's history overflowed: we did not keep up
        self.n["lost"] += info.total_count_change


def _subscribe(node, cls, topic, printer) -> None:
    from rclpy.event_handler import SubscriptionEventCallbacks  # rclpy only live (module doc)
    offered = [qosmod.from_rclpy(i.qos_profile) for i in node.get_publishers_info_by_topic(topic)]
    qos = qosmod.to_rclpy(qosmod.recording_profile(offered, depth=1000))
    try:
        node.create_subscription(cls, topic, printer, qos, raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(message_lost=printer.lost))
    except Exception:  # noqa: BLE001 - an rmw without the message-lost event
        node.create_subscription(cls, topic, printer, qos, raw=True)


def _spin_until_gone(node, topic, stop) -> None:
    """Spin until stopped, or until the publisher of ``topic`` has been gone for 1 s (said so)."""
    from rclpy.experimental import EventsExecutor  # rclpy only live (module doc)
    ex = EventsExecutor()
    ex.add_node(node)
    had_pub, t_check, t_gone = True, time.monotonic(), None
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.1)
        if time.monotonic() - t_check > 0.5:
            t_check = time.monotonic()
            pubs = node.count_publishers(topic)
            if pubs == 0 and had_pub:
                t_gone = t_gone or time.monotonic()
                if time.monotonic() - t_gone > 1.0:  # its last messages have been taken by then
                    ex.spin_once(timeout_sec=0.2)
                    _note(f"the publisher of {topic} has gone")
                    break
            else:
                t_gone = None


def echo_live(args) -> int:
    """Echo a live topic (module doc); the end says how many arrived and were printed, and when
    the publisher has gone."""
    import rclpy  # rclpy only live (module doc)
    from rclpy.signals import SignalHandlerOptions
    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    node = rclpy.create_node("ftx8_echo", enable_rosout=False, start_parameter_services=False)
    try:
        types = _wait_for_topic(node, args.topic, args.timeout, stop)
        if types is None:
            return 0
        cls = msgdefs.message_class(types[args.topic][0])
        printer = _Printer(cls, args, stop)
        if args.rate:
            _note(f"printing at most {args.rate:g} messages per second of {args.topic} (decimated; "
                  "the count of those received is given at the end)")
        _subscribe(node, cls, args.topic, printer)
        _spin_until_gone(node, args.topic, stop)
        if printer.failed:
            raise printer.failed[0]
        if not args.once:
            n = printer.n
            extra = f", {n['lost']} lost (printing fell behind: use --rate HZ)" if n["lost"] else ""
            _note(f"{n['in']} messages received, {n['out']} printed{extra}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
