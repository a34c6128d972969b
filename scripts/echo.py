#!/usr/bin/env python3
"""Print messages of a topic as YAML (like ``ros2 topic echo``), live or from a bag.

    scripts/echo.py /ftx8/wrench_estimate                      # live graph ($ROS_DOMAIN_ID)
    scripts/echo.py odom --run latest --rate 10                # the newest launch.py run, 10 msg/s
    scripts/echo.py admittance/state --run latest --field K_q1 # an internal state's element by name
    scripts/echo.py /ftx8/odom --once --field pose.pose.position
    scripts/echo.py /ftx8/odom --bag runs/bag1 --field pose.pose.position.z
    scripts/echo.py /topic --bag test/fixtures/rosbag2/talker.mcap

Messages are separated by ``---``. Live, messages are decoded only when printed, so a 1 kHz topic
keeps up; ``--rate HZ`` decimates (and says so); when the publisher goes, echo says so and exits 0.
On the internal states (labelled arrays) ``--field`` names elements (``K_q1``, ``e_m[0]``). From a bag, the bag's own definitions are used, so types that are
not installed still decode.
"""
import argparse
import os
import sys


def _emit(msg, field, flow):
    from ftx8_interfaces_py.bag.fmt import get_field, to_yaml
    value = get_field(msg, field) if field else msg
    sys.stdout.write(to_yaml(value, flow_style=flow))
    sys.stdout.write("---\n")
    sys.stdout.flush()


def echo_bag(args) -> int:
    from ftx8_interfaces_py.bag import open_bag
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


def echo_live(args) -> int:
    """Echo a live topic. Messages arrive raw (CDR bytes) on the EventsExecutor and are decoded only
    when printed, so a 1 kHz topic keeps up; ``--rate HZ`` prints at most HZ a second and says so;
    the end says how many arrived and were printed, and when the publisher has gone."""
    import signal
    import threading
    import time
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import deserialize_message
    from rclpy.signals import SignalHandlerOptions
    from ftx8_interfaces_py.bag import msgdefs, qos as qosmod
    from ftx8_interfaces_py.bag.reader import BagError
    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    node = rclpy.create_node("ftx8_echo", enable_rosout=False, start_parameter_services=False)
    note = (lambda text: print(f"[echo] {text}", file=sys.stderr, flush=True))
    try:
        t_end = time.monotonic() + args.timeout
        types = {}
        while not stop.is_set() and time.monotonic() < t_end:
            types = dict(node.get_topic_names_and_types())
            if args.topic in types and node.get_publishers_info_by_topic(args.topic):
                break
            time.sleep(0.05)
        if stop.is_set():
            return 0
        if args.topic not in types:
            raise BagError(f"topic {args.topic} not found on the graph within {args.timeout} s "
                           f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')!r}; --run latest joins the newest "
                           f"launch.py run); topics: {sorted(types)}")
        cls = msgdefs.message_class(types[args.topic][0])
        offered = [qosmod.from_rclpy(i.qos_profile) for i in node.get_publishers_info_by_topic(args.topic)]
        qos = qosmod.to_rclpy(qosmod.recording_profile(offered, depth=1000))
        failed = []
        n = {"in": 0, "out": 0, "lost": 0}
        period = 1.0 / args.rate if args.rate else 0.0
        next_t = [0.0]
        if args.rate:
            note(f"printing at most {args.rate:g} messages per second of {args.topic} (decimated; "
                 "the count of those received is given at the end)")

        def callback(data):
            n["in"] += 1
            if stop.is_set():
                return
            if period:
                now = time.monotonic()
                if now < next_t[0]:
                    return
                next_t[0] = max(next_t[0] + period, now)
            try:
                _emit(deserialize_message(data, cls), args.field, args.flow_style)
                n["out"] += 1
            except Exception as exc:  # a bad --field: report once and stop
                failed.append(exc)
                stop.set()
            if args.once:
                stop.set()

        from rclpy.event_handler import SubscriptionEventCallbacks

        def lost(info):  # the reader's history overflowed: we did not keep up
            n["lost"] += info.total_count_change
        try:
            node.create_subscription(cls, args.topic, callback, qos, raw=True,
                                     event_callbacks=SubscriptionEventCallbacks(message_lost=lost))
        except Exception:  # noqa: BLE001 - an rmw without the message-lost event
            node.create_subscription(cls, args.topic, callback, qos, raw=True)
        ex = EventsExecutor()
        ex.add_node(node)
        had_pub, t_check, t_gone = True, time.monotonic(), None
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)
            if time.monotonic() - t_check > 0.5:
                t_check = time.monotonic()
                pubs = node.count_publishers(args.topic)
                if pubs == 0 and had_pub:
                    t_gone = t_gone or time.monotonic()
                    if time.monotonic() - t_gone > 1.0:  # its last messages have been taken by then
                        ex.spin_once(timeout_sec=0.2)
                        note(f"the publisher of {args.topic} has gone")
                        break
                else:
                    t_gone = None
        if failed:
            raise failed[0]
        if not args.once:
            extra = f", {n['lost']} lost (printing fell behind: use --rate HZ)" if n["lost"] else ""
            note(f"{n['in']} messages received, {n['out']} printed{extra}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topic", help="topic name, e.g. /ftx8/odom, or relative (odom: resolved in --namespace)")
    ap.add_argument("--namespace", default=None, metavar="NS",
                    help="namespace a relative topic name is resolved in (default: the --run's, else ftx8)")
    ap.add_argument("--run", metavar="RUN", help="join a launch.py run: latest, or its run id (sets ROS_DOMAIN_ID)")
    ap.add_argument("--rate", type=float, metavar="HZ",
                    help="live: print at most HZ messages per second (decimates, and says so)")
    ap.add_argument("--bag", metavar="BAG", help="read from this bag instead of the live graph")
    ap.add_argument("--once", action="store_true", help="print one message and exit")
    ap.add_argument("--field", metavar="a.b.c", help="print only this field (e.g. pose.position.x, velocity[0])")
    ap.add_argument("--flow-style", action="store_true", help="print arrays and mappings inline")
    ap.add_argument("--timeout", type=float, default=10.0, metavar="S",
                    help="live: seconds to wait for the topic to appear (default 10)")
    args = ap.parse_args(argv)
    if args.rate is not None and not args.rate > 0:
        ap.error(f"--rate {args.rate}: must be > 0 (Hz)")
    from ftx8_interfaces_py.bag import BagError, FieldError, MsgDefError
    from ftx8_interfaces_py.runtime.runs import RunError, join_run
    from ftx8_interfaces_py.topics import in_namespace
    if args.run:
        try:
            _rec, args.namespace = join_run(args.run, args.namespace)
        except RunError as exc:
            print(f"echo.py: error: {exc}", file=sys.stderr)
            return 2
    args.namespace = args.namespace or "ftx8"
    if not args.topic.startswith("/"):
        args.topic = in_namespace(args.topic, args.namespace)
    try:
        return echo_bag(args) if args.bag else echo_live(args)
    except (BagError, FieldError, MsgDefError) as exc:
        print(f"echo.py: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
