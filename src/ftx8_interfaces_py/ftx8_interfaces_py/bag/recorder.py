"""Record live topics into a bag, storing the serialized bytes as received (no deserialisation).

:class:`Recorder` owns an rclpy node with ``raw=True`` subscriptions: the middleware hands over the
CDR bytes (encapsulation header included), which go straight into :class:`writer.BagWriter`. Topics
are discovered on a timer, so topics that appear later are picked up; each is subscribed with a QoS
that matches every offered profile (:func:`qos.recording_profile`) and the offered profiles are stored
in the channel metadata, as ``ros2 bag record`` does. The file is flushed about once a second, so a
killed recorder loses at most about a second (``bag.py recover`` rewrites the rest).

Times: with ``events=True`` (the default: rclpy's EventsExecutor, which keeps up with about 15k
msg/s here but cannot pass ``MessageInfo`` in rclpy 7.1.6) log and publish time are both the
callback time, ``time.time_ns()``. With ``events=False`` (SingleThreadedExecutor, about 5k msg/s
without loss here) the log time is the DDS receive time and the publish time the source timestamp.
"""
from __future__ import annotations

import re
import signal
import sys
import threading
import time

from . import msgdefs, qos as qosmod
from .writer import BagWriter

__all__ = ["Recorder", "run_recorder"]


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class Recorder:
    """Subscribe to ``topics`` (or every topic with ``all_topics``) and write them to ``writer``."""

    def __init__(self, node, writer: BagWriter, topics=(), all_topics=False, exclude=None,
                 events=True, depth=1000, log=None):
        self.node, self.writer = node, writer
        self.wanted = set(topics)
        self.all_topics = all_topics
        self.exclude = re.compile(exclude) if exclude else None
        self.events, self.depth = events, depth
        self.subs: dict[str, object] = {}
        self.skipped: dict[str, str] = {}
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.dirty = False
        node.create_timer(0.1, self.discover)
        node.create_timer(1.0, self.flush)

    def _want(self, topic: str) -> bool:
        if topic in self.wanted:
            return True
        if not self.all_topics or _hidden(topic):
            return False
        return not (self.exclude and self.exclude.search(topic))

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not yet recorded."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped or not self._want(topic):
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            msg_type = types[0]
            try:
                cls = msgdefs.message_class(msg_type)
                msgdefs.schema_text(msg_type)
            except msgdefs.MsgDefError as exc:
                self.skipped[topic] = str(exc)
                self.log(f"[record] not recording {topic}: {exc}")
                continue
            offered = [qosmod.from_rclpy(i.qos_profile) for i in infos]
            sub_qos = qosmod.to_rclpy(qosmod.recording_profile(offered, self.depth))
            self.writer.add_topic(topic, msg_type, offered)
            write = self.writer.write
            if self.events:
                def callback(data, _t=topic):
                    now = time.time_ns()
                    write(_t, data, now, now)
            else:
                def callback(data, info, _t=topic):
                    write(_t, data, info["received_timestamp"], info["source_timestamp"])
            self.subs[topic] = self.node.create_subscription(cls, topic, callback, sub_qos, raw=True)
            self.log(f"[record] recording {topic} ({msg_type})")

    def flush(self) -> None:
        self.writer.flush()


def run_recorder(bag_dir, topics=(), all_topics=False, exclude=None, events=True,
                 max_duration=None, node_name="ftx8_recorder") -> int:
    """Record until SIGINT/SIGTERM (or ``max_duration`` s), close the bag properly; returns 0."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    writer = BagWriter(bag_dir)
    node = None
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        node = rclpy.create_node(node_name, enable_rosout=False, start_parameter_services=False)
        if events:
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            from rclpy.executors import SingleThreadedExecutor
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        rec = Recorder(node, writer, topics, all_topics, exclude, events)
        rec.discover()
        print(f"[record] writing {writer.path}", file=sys.stderr, flush=True)
        t_end = None if max_duration is None else time.monotonic() + max_duration
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)
    finally:
        writer.close()
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    n = sum(writer.counts.values())
    print(f"[record] closed {writer.bag_dir}: {n} messages on {len(writer.counts)} topics",
          file=sys.stderr, flush=True)
    return 0
