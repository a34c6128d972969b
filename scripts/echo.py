#!/usr/bin/env python3
"""Print messages of a topic as YAML (like ``ros2 topic echo``), live or from a bag.

    scripts/echo.py /ftx8/wrench_estimate                      # live graph
    scripts/echo.py /ftx8/odom --once --field pose.pose.position
    scripts/echo.py /ftx8/odom --bag runs/bag1 --field pose.pose.position.z
    scripts/echo.py /topic --bag test/fixtures/rosbag2/talker.mcap

Messages are separated by ``---``. From a bag, the bag's own definitions are used, so types that are
not installed still decode.
"""
import argparse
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
    import signal
    import threading
    import time
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from ftx8_interfaces_py.bag import msgdefs, qos as qosmod
    from ftx8_interfaces_py.bag.reader import BagError
    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    node = rclpy.create_node("ftx8_echo", enable_rosout=False, start_parameter_services=False)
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
                           f"(ROS_DOMAIN_ID matters); topics: {sorted(types)}")
        cls = msgdefs.message_class(types[args.topic][0])
        offered = [qosmod.from_rclpy(i.qos_profile) for i in node.get_publishers_info_by_topic(args.topic)]
        qos = qosmod.to_rclpy(qosmod.recording_profile(offered, depth=100))
        failed = []

        def callback(msg):
            if stop.is_set():
                return
            try:
                _emit(msg, args.field, args.flow_style)
            except Exception as exc:  # a bad --field: report once and stop
                failed.append(exc)
                stop.set()
            if args.once:
                stop.set()
        node.create_subscription(cls, args.topic, callback, qos)
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)
        if failed:
            raise failed[0]
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("topic", help="topic name, e.g. /ftx8/odom, or relative (odom: resolved in --namespace)")
    ap.add_argument("--namespace", default="ftx8", metavar="NS",
                    help="namespace a relative topic name is resolved in (default ftx8, as launch.py)")
    ap.add_argument("--bag", metavar="BAG", help="read from this bag instead of the live graph")
    ap.add_argument("--once", action="store_true", help="print one message and exit")
    ap.add_argument("--field", metavar="a.b.c", help="print only this field (e.g. pose.position.x, velocity[0])")
    ap.add_argument("--flow-style", action="store_true", help="print arrays and mappings inline")
    ap.add_argument("--timeout", type=float, default=10.0, metavar="S",
                    help="live: seconds to wait for the topic to appear (default 10)")
    args = ap.parse_args(argv)
    from ftx8_interfaces_py.bag import BagError, FieldError, MsgDefError
    from ftx8_interfaces_py.topics import in_namespace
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
