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
import sys

from ftx8_interfaces_py.bag import BagError, FieldError, MsgDefError
from ftx8_interfaces_py.bag.echo import echo_bag, echo_live
from ftx8_interfaces_py.runtime.runs import RunError, join_run
from ftx8_interfaces_py.topics import in_namespace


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
