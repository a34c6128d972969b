"""Live view: a Foxglove WebSocket server (Foxglove SDK) of a running ftx8 graph.

    python -m ftx8_sim.nodes.foxglove_node [--port 8765] [--namespace ftx8] [--run latest]   (scripts/foxglove.py)

Joins the graph of ``ROS_DOMAIN_ID`` as an rclpy node with raw subscriptions to every topic (found
by discovery, as ``record.py --all``), and serves on ``ws://127.0.0.1:PORT`` (localhost only):

- every graph topic as a channel with its ``ros2msg`` schema (the installed definition,
  ``bag.msgdefs``, as rosbag2 stores it) and the CDR bytes as received (no deserialisation);
- ``/NS/tf`` (foxglove.FrameTransforms) and ``/NS/scene`` (foxglove.SceneUpdate): the 3D scene of
  ``ftx8_sim.scene`` (vehicle, eight tilted rotors, contact arm, beam and its deformation, contact
  force arrow, setpoint, reference), about 30 Hz;
- ``/NS/<stage>/state/named`` (JSON): each internal state's named fields (``K_q1``, ``e_m``, ...),
  at most 100 Hz each.

Message log times are the messages' stamps (sim time in a lock-step run; the element ``t`` of the
labelled states), so Foxglove's timeline is the run's own. ``config/foxglove_layout.json`` opens on
the paper's views. Prints ``[foxglove] serving ws://127.0.0.1:PORT`` once listening; Ctrl-C or
SIGTERM stops it (exit 0).
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

from ftx8_interfaces_py import cdr, topics

READY_MARK = "[foxglove] serving"
DEFAULT_PORT = 8765


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class LiveView:
    """Foxglove server + the channels of one graph (no rclpy here: :meth:`on_message` gets bytes)."""

    def __init__(self, namespace: str = topics.NAMESPACE, host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 scene_hz: float = 30.0, named_hz: float = 100.0, model=None, log=None):
        import foxglove
        from ..scene import SceneStream
        self._fg = foxglove
        self.ctx = foxglove.Context()
        self.server = foxglove.start_server(name="ftx8", host=host, port=port, context=self.ctx)
        self.port = self.server.port
        self.stream = SceneStream(namespace, model, int(1e9 / scene_hz), int(1e9 / named_hz))
        self.channels: dict[str, object] = {}
        self.log = log or (lambda text: None)  # one "[foxglove] channel TOPIC (SCHEMA)" line per new channel
        self.stamped = {topics.in_namespace(t, namespace) for t in topics.STAMPED_TOPICS} | {topics.CLOCK}
        self.lock = threading.Lock()
        self.last_ns = 0
        for name, sname, senc, sdata, menc in self.stream.channels():
            self.channels[name] = foxglove.Channel(name, message_encoding=menc, context=self.ctx,
                                                   schema=foxglove.Schema(name=sname, encoding=senc, data=sdata))

    def add_ros_topic(self, topic: str, msg_type: str) -> None:
        from ftx8_interfaces_py.bag import msgdefs
        full = msgdefs.normalize_type(msg_type)
        schema = self._fg.Schema(name=full, encoding="ros2msg", data=msgdefs.schema_text(full).encode())
        self.channels[topic] = self._fg.Channel(topic, message_encoding="cdr", schema=schema, context=self.ctx)
        self.log(f"[foxglove] channel {topic} ({full})")

    def stamp_of(self, topic: str, data: bytes) -> int:
        """Log time of a message: its stamp (header, /clock) if it has one, else the newest seen."""
        if topic in self.stamped:
            try:
                self.last_ns = max(self.last_ns, cdr.stamp_from_cdr(data)) if topic != topics.CLOCK else \
                    max(self.last_ns, _clock_ns(data))
            except cdr.CdrError:
                pass
        return self.last_ns or time.time_ns()

    def on_message(self, topic: str, data: bytes) -> None:
        with self.lock:
            t = self.stamp_of(topic, data)
            self.channels[topic].log(data, log_time=t)
            for channel, payload, t_out in self.stream.feed(topic, data, t):
                ch = self.channels.get(channel)
                if ch is None:  # a named-state channel: its JSON schema from the first payload
                    ch = self.channels[channel] = self._fg.Channel(
                        channel, message_encoding="json", context=self.ctx,
                        schema=self._fg.Schema(name=channel, encoding="jsonschema",
                                               data=json.dumps(self.stream.named_schemas[channel]).encode()))
                    self.log(f"[foxglove] channel {channel} (named fields, JSON)")
                ch.log(json.dumps(payload).encode() if isinstance(payload, dict) else payload, log_time=t_out)

    def stop(self) -> None:
        self.server.stop()


def _clock_ns(data: bytes) -> int:
    import struct
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec


def attach(node, view: LiveView, log) -> None:
    """Subscribe ``node`` (raw) to every topic with a publisher, now and as they appear."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from ftx8_interfaces_py.bag import msgdefs
    subs = {}
    own = set(view.channels)

    def discover():
        for topic, types in node.get_topic_names_and_types():
            if topic in subs or topic in own or _hidden(topic):
                continue
            if not node.get_publishers_info_by_topic(topic):
                continue
            try:
                cls = msgdefs.message_class(types[0])
                view.add_ros_topic(topic, types[0])
            except msgdefs.MsgDefError as exc:
                subs[topic] = None
                log(f"[foxglove] not serving {topic}: {exc}")
                continue
            # best effort, volatile: matches every writer whatever QoS discovery reports for it (a
            # publisher seen before its QoS is known once gave an incompatible reader: a topic dead
            # for the whole session); a live view may drop a sample under load, a recorder may not
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
            subs[topic] = node.create_subscription(cls, topic, lambda data, t=topic: view.on_message(t, data),
                                                   qos, raw=True)
    discover()
    node.create_timer(0.2, discover)


def run(port: int = DEFAULT_PORT, namespace: str = "ftx8", host: str = "127.0.0.1",
        max_duration: float | None = None) -> int:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    stop = threading.Event()
    log = (lambda text: print(text, file=sys.stderr, flush=True))
    try:
        view = LiveView(topics.NAMESPACE if not namespace else "/" + namespace.strip("/"), host, port, log=log)
    except Exception as exc:  # noqa: BLE001 - the SDK's error, e.g. the port in use
        log(f"foxglove: error: cannot serve on {host}:{port}: {exc}")
        return 2
    try:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's error (a bad ROS_DOMAIN_ID), named
        view.stop()
        log(f"foxglove: error: cannot start ROS 2: {str(exc).splitlines()[0]}")
        return 2
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    node = rclpy.create_node("ftx8_foxglove", enable_rosout=False, start_parameter_services=False)
    try:
        ex = EventsExecutor()
        ex.add_node(node)
        attach(node, view, log)
        print(f"{READY_MARK} ws://{host}:{view.port} (open it in Foxglove: Open connection -> Foxglove "
              f"WebSocket; layout config/foxglove_layout.json)", file=sys.stderr, flush=True)
        t_end = None if max_duration is None else time.monotonic() + max_duration
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            ex.spin_once(timeout_sec=0.1)
    finally:
        view.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--port", type=int, default=DEFAULT_PORT,
                    help=f"WebSocket port on 127.0.0.1 (default {DEFAULT_PORT}; 0 = any free port)")
    ap.add_argument("--namespace", default=None, metavar="NS",
                    help="the graph's namespace (default: the --run's, else ftx8)")
    ap.add_argument("--run", metavar="RUN", help="join a launch.py run: latest, or its run id (sets ROS_DOMAIN_ID)")
    ap.add_argument("--max-duration", type=float, metavar="S", help="stop after S seconds")
    args = ap.parse_args(argv)
    if not 0 <= args.port <= 65535:
        ap.error(f"--port {args.port}: must be in 0..65535")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    if args.run:
        from ftx8_interfaces_py.runtime.runs import RunError, join_run
        try:
            _rec, args.namespace = join_run(args.run, args.namespace)
        except RunError as exc:
            print(f"foxglove: error: {exc}", file=sys.stderr)
            return 2
    return run(args.port, args.namespace or "ftx8", max_duration=args.max_duration)


if __name__ == "__main__":
    sys.exit(main())
