"""Record live topics into a bag, storing the serialized bytes as received (no deserialisation).

:class:`Recorder` owns an rclpy node with ``raw=True`` subscriptions: the middleware hands over the
CDR bytes (encapsulation header included), which go straight into :class:`writer.BagWriter`. Topics
are discovered on a timer, so topics that appear later are picked up; each is subscribed with a QoS
that matches every offered profile (:func:`qos.recording_profile`) and the offered profiles are stored
in the channel metadata, as ``ros2 bag record`` does. The file is flushed about once a second, so a
killed recorder loses at most about a second (``bag.py recover`` rewrites the rest).

Times (wall, the default; ``use_sim_time`` for sim time, see :class:`Recorder`): with ``events=True`` (the default: rclpy's EventsExecutor, which keeps up with about 15k
msg/s here but cannot pass ``MessageInfo`` in rclpy 7.1.6) log and publish time are both the
callback time, ``time.time_ns()``. With ``events=False`` (SingleThreadedExecutor, about 5k msg/s
without loss here) the log time is the DDS receive time and the publish time the source timestamp.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time

from .. import cdr
from . import msgdefs, qos as qosmod
from .writer import BagWriteError, BagWriter

__all__ = ["Recorder", "run_recorder"]


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class Recorder:
    """Subscribe to ``topics`` (or every topic with ``all_topics``) and write them to ``writer``.

    ``expected`` (topic -> type) are subscribed at once, before any publisher exists, so the first
    messages of a graph started after the recorder are not lost (e.g. the ftx8 topic map, which
    ``launch.py --record`` relies on); their channel is written when the first message arrives,
    with the offered QoS known by then. A publisher that turns out best-effort, or of another type,
    gets a matching subscription instead.
    """

    def __init__(self, node, writer: BagWriter, topics=(), all_topics=False, exclude=None,
                 events=True, depth=1000, log=None, expected=None, progress=None, tap=None,
                 use_sim_time=False, progress_prefix=None, stamped_all=()):
        self.node, self.writer = node, writer
        # use_sim_time: log and publish time in sim time: a message with a header stamp gets its
        # stamp (a recorder behind the graph sees /clock run ahead of the other topics), any other
        # the newest /clock time, as ``ros2 bag record --use-sim-time`` does
        self.use_sim_time = use_sim_time
        self.sim_ns = 0
        self.progress_prefix = progress_prefix  # every recorder's progress topic: never recorded
        # tap(topic, data, log_ns): sees every recorded message after it is written (record.py
        # --scene: the Foxglove scene and named states into the same bag)
        self.tap = tap
        # progress = (topic, stamped topics): publish, at 50 Hz, the oldest of the newest stamps
        # written on each stamped topic (rosgraph_msgs/Clock) once every one has been seen
        self.progress_topic, self.stamped = (progress[0], frozenset(progress[1])) if progress else (None, frozenset())
        self.stamped_all = frozenset(stamped_all)  # topics with a header stamp (use_sim_time)
        self.newest: dict[str, int] = {}
        self.wanted = set(topics)
        self.all_topics = all_topics
        self.exclude = re.compile(exclude) if exclude else None
        self.events, self.depth = events, depth
        self.subs: dict[str, tuple] = {}       # topic -> (subscription, type, reliability asked)
        self.skipped: dict[str, str] = {}
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.error: BagWriteError | None = None  # the first storage error: recording stops there
        for topic, msg_type in (expected or {}).items():
            if self._want(topic):
                self._subscribe(topic, msg_type, None)
        if use_sim_time:
            from rosgraph_msgs.msg import Clock
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            node.create_subscription(Clock, "/clock", self._on_clock, QoSProfile(
                depth=1000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        node.create_timer(0.1, self.discover)
        node.create_timer(1.0, self.flush)
        if self.progress_topic:
            from rosgraph_msgs.msg import Clock
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            self._progress_pub = node.create_publisher(
                Clock, self.progress_topic, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
            node.create_timer(0.02, self.publish_progress)

    def _on_clock(self, data):
        ns = cdr.stamp_from_cdr(data)
        if ns > self.sim_ns:
            self.sim_ns = ns

    def progress_ns(self):
        """The oldest of the newest stamps (ns) written on the stamped topics; None until each has one."""
        if not self.stamped or len(self.newest) < len(self.stamped):
            return None
        return min(self.newest.values())

    def publish_progress(self) -> None:
        ns = self.progress_ns()
        if ns is None:
            return
        self._progress_pub.publish(cdr.clock_cdr(ns))

    def _want(self, topic: str) -> bool:
        if topic == self.progress_topic or (self.progress_prefix and topic.startswith(self.progress_prefix)):
            return False  # our own and the other recorders' flow-control signals
        if topic in self.wanted:
            return True
        if not self.all_topics or _hidden(topic):
            return False
        return not (self.exclude and self.exclude.search(topic))

    def _offered(self, topic):
        return [qosmod.from_rclpy(i.qos_profile) for i in self.node.get_publishers_info_by_topic(topic)]

    def _subscribe(self, topic, msg_type, offered) -> None:
        try:
            cls = msgdefs.message_class(msg_type)
            msgdefs.schema_text(msg_type)
        except msgdefs.MsgDefError as exc:
            self.skipped[topic] = str(exc)
            self.log(f"[record] not recording {topic}: {exc}")
            return
        profile = qosmod.recording_profile(offered, self.depth) if offered else qosmod.normalize_profile(
            {"history": "keep_last", "depth": self.depth, "reliability": "reliable", "durability": "volatile"})
        writer, channels = self.writer, self.writer._channels

        def register():
            writer.add_topic(topic, msg_type, self._offered(topic) if offered is None else offered)

        rec = self

        if offered is not None:
            try:
                register()
            except BagWriteError as exc:
                self.error = self.error or exc
        newest, stamped = self.newest, topic in self.stamped

        def note_stamp(data):  # for progress: the newest stamp written on this topic
            ns = cdr.stamp_from_cdr(data)
            if ns > newest.get(topic, -1):
                newest[topic] = ns

        tap = self.tap
        if self.use_sim_time:
            rec = self
            stamp_of = cdr.stamp_from_cdr if topic in self.stamped_all else None

            def callback(data):
                if topic not in channels:
                    register()
                now = rec.sim_ns
                if stamp_of is not None:
                    try:
                        now = stamp_of(data)
                    except cdr.CdrError:
                        pass
                elif topic == "/clock":
                    rec._on_clock(data)
                    now = rec.sim_ns
                writer.write(topic, data, now, now)
                if stamped:
                    note_stamp(data)
                if tap is not None:
                    tap(topic, data, now)
        elif self.events:
            def callback(data):
                if rec.error is not None:
                    return  # the disk is full (or the like): nothing more is written
                try:
                    if topic not in channels:
                        register()
                    now = time.time_ns()
                    writer.write(topic, data, now, now)
                except BagWriteError as exc:
                    rec.error = exc
                    return
                if stamped:
                    note_stamp(data)
                if tap is not None:
                    tap(topic, data, now)
        else:
            def callback(data, info):
                if rec.error is not None:
                    return
                try:
                    if topic not in channels:
                        register()
                    writer.write(topic, data, info["received_timestamp"], info["source_timestamp"])
                except BagWriteError as exc:
                    rec.error = exc
                    return
                if stamped:
                    note_stamp(data)
                if tap is not None:
                    tap(topic, data, info["received_timestamp"])
        sub = self.node.create_subscription(cls, topic, callback, qosmod.to_rclpy(profile), raw=True)
        self.subs[topic] = (sub, msgdefs.normalize_type(msg_type), profile["reliability"])
        self.log(f"[record] recording {topic} ({msg_type})")

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not yet recorded; fix a
        pre-made subscription whose publisher is best-effort or of another type (nothing recorded yet)."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.skipped or not self._want(topic):
                continue
            have = self.subs.get(topic)
            if have is not None and topic in self.writer._channels:
                continue
            offered = self._offered(topic)
            if not offered:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            if have is not None:
                _sub, typ, rel = have
                if typ == msgdefs.normalize_type(types[0]) and not (
                        rel == "reliable" and any(p["reliability"] == "best_effort" for p in offered)):
                    continue
                self.node.destroy_subscription(_sub)
                del self.subs[topic]
            self._subscribe(topic, types[0], offered)

    def flush(self) -> None:
        if self.error is None:
            try:
                self.writer.flush()
            except BagWriteError as exc:
                self.error = exc


def run_recorder(bag_dir, topics=(), all_topics=False, exclude=None, events=True,
                 max_duration=None, node_name="ftx8_recorder", progress=False, namespace=None,
                 tap_factory=None, use_sim_time=False, join_flow=True) -> int:
    """Record until SIGINT/SIGTERM (or ``max_duration`` s), close the bag properly; returns 0.

    A storage error (full disk, file-size limit, unwritable file) stops the recording at once and
    raises :class:`BagWriteError` (one line naming the path; what was flushed stays recoverable with
    ``bag.py recover``).

    On the stop signal the messages already queued are still written (until 0.5 s pass without
    one, at most 30 s: a starved recorder with a backlog drains it instead of dropping its tail). ``progress``: publish ``topics.RECORD_PROGRESS`` (see there).
    ``namespace``: the graph's (default ``topics.NAMESPACE``): the ftx8 topics expected, and the
    progress topic, are resolved in it (``topics.in_namespace``); relative ``topics`` too.
    ``tap_factory(writer)``: a :class:`Recorder` tap writing more channels into the bag (``record.py --scene``).
    ``join_flow`` (without ``progress``): publish the progress on this recorder's own
    ``RECORD_PROGRESS/r<pid>``, so a lock-step simulator holds for it too (ftx8_sim recorder_flow).
    ``use_sim_time``: log/publish times from /clock (see :class:`Recorder`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    stop = threading.Event()
    writer = BagWriter(bag_dir)  # first: a bad output directory is an error before ROS starts
    try:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's error (e.g. a bad ROS_DOMAIN_ID), named
        writer.close()
        import shutil
        shutil.rmtree(writer.bag_dir, ignore_errors=True)  # nothing recorded: leave no empty bag
        raise BagWriteError(f"cannot start ROS 2 (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')!r}): "
                            f"{str(exc).splitlines()[0]}") from None
    node = rec = err = None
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
        from .. import topics as ftx8_topics
        ns = ftx8_topics.NAMESPACE if namespace is None else namespace
        topics = [ftx8_topics.in_namespace(t, ns) for t in topics]
        in_ns = {ftx8_topics.in_namespace(t, ns): ty for t, ty in ftx8_topics.TOPIC_TYPES.items()}
        expected = {t: ty for t, ty in in_ns.items() if all_topics or t in set(topics)}
        stamped = {ftx8_topics.in_namespace(t, ns) for t in ftx8_topics.STAMPED_TOPICS}
        once = {ftx8_topics.in_namespace(t, ns) for t in ftx8_topics.ONCE_TOPICS}
        tap = tap_factory(writer) if tap_factory is not None else None
        prog = ftx8_topics.in_namespace(ftx8_topics.RECORD_PROGRESS, ns)
        prog_topic = prog if progress else (f"{prog}/r{os.getpid()}" if join_flow else None)
        rec = Recorder(node, writer, topics, all_topics, exclude, events, expected=expected, tap=tap,
                       progress=(prog_topic, [t for t in in_ns if t in stamped and t in expected
                                              and t not in once])
                       if prog_topic else None, use_sim_time=use_sim_time, progress_prefix=prog + "/",
                       stamped_all=stamped)
        rec.discover()
        print(f"[record] writing {writer.path}", file=sys.stderr, flush=True)
        t_end = None if max_duration is None else time.monotonic() + max_duration
        while not stop.is_set() and rec.error is None and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)
        # drain: what the middleware has already delivered to our readers still goes into the bag
        t_quit = time.monotonic() + 30.0
        last, quiet = sum(writer.counts.values()), time.monotonic()
        while time.monotonic() < t_quit and rec.error is None:
            executor.spin_once(timeout_sec=0.02)
            n = sum(writer.counts.values())
            if n != last:
                last, quiet = n, time.monotonic()
            elif time.monotonic() - quiet > 0.5:
                break
    finally:
        try:
            writer.close()  # after a storage error: only releases the file (what was flushed stays)
        except BagWriteError as exc:  # the summary or metadata.yaml could not be written
            if rec is None or rec.error is None:
                err = exc
        else:
            err = None
        if rec is not None and rec.error is not None:
            err = rec.error
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if err is not None:
        raise err
    n = sum(writer.counts.values())
    print(f"[record] closed {writer.bag_dir}: {n} messages on {len(writer.counts)} topics",
          file=sys.stderr, flush=True)
    return 0
