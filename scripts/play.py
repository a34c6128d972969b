#!/usr/bin/env python3
"""Replay a bag into a live ROS 2 graph (like ``ros2 bag play``): recorded bytes, timing and QoS.

    scripts/play.py runs/bag1
    scripts/play.py runs/bag1 --rate 2 --topics /ftx8/odom /ftx8/rotor_speed --clock 1000
    scripts/play.py runs/bag1 --fast --loop

``--clock HZ`` publishes /clock (bag time) for nodes with use_sim_time, instead of a recorded /clock.
``--step-on TOPIC`` replays step-locked instead of with the recorded timing: each stamp's messages go
out once TOPIC (e.g. the nodes' output, or /ftx8/record/progress of ``record.py --progress``) has
carried the previous stamp, so a replay into lock-step nodes gives the same bag on any machine.
``--stats`` prints one JSON line with the publication count and lateness percentiles (ms).
``--priority N`` runs the player under SCHED_FIFO (root or CAP_SYS_NICE): on a loaded machine the
p99 lateness at 1 kHz fell from 5.5 ms to 0.02 ms here (``scripts/bench/bench_bag.py``).
"""
import argparse
import json
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory or .mcap file")
    ap.add_argument("--rate", type=float, default=1.0, help="time scale (default 1: recorded timing)")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    ap.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    ap.add_argument("--clock", type=float, metavar="HZ", help="publish /clock at HZ (bag time)")
    ap.add_argument("--fast", action="store_true", help="publish as fast as possible")
    ap.add_argument("--delay", type=float, default=1.0, metavar="S",
                    help="pause after creating publishers, for discovery (default 1 s)")
    ap.add_argument("--wait-subscribers", type=float, default=0.0, metavar="S",
                    help="wait up to S s until every played topic has a subscriber")
    ap.add_argument("--stats", action="store_true", help="print a JSON line with lateness stats")
    ap.add_argument("--step-on", metavar="TOPIC",
                    help="step-locked replay: publish the next stamp only once TOPIC carried the last one")
    ap.add_argument("--step-timeout", type=float, default=30.0, metavar="S",
                    help="with --step-on: error after S s without the acknowledgement (default 30)")
    ap.add_argument("--priority", type=int, metavar="N",
                    help="run under SCHED_FIFO at priority N (1-99; root or CAP_SYS_NICE) and sleep "
                         "without spinning: keeps the timing on a loaded machine")
    args = ap.parse_args(argv)
    if args.priority is not None:
        from ftx8_interfaces_py.runtime.rt import RealtimeError, set_fifo_priority
        try:
            set_fifo_priority(args.priority)
        except RealtimeError as exc:
            print(f"play.py: error: {exc}", file=sys.stderr)
            return 2
    from ftx8_interfaces_py.bag.player import StepTimeout, play
    from ftx8_interfaces_py.bag.reader import BagError
    try:
        stats = play(args.bag, args.rate, args.topics, args.loop, args.clock, args.fast, args.delay,
                     args.wait_subscribers, step_on=args.step_on, step_timeout=args.step_timeout,
                     **({"spin_s": 0.0} if args.priority is not None else {}))
    except StepTimeout as exc:
        print(f"play.py: {exc}", file=sys.stderr)
        return 1
    except BagError as exc:
        print(f"play.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"[play] published {stats['published']} messages on {len(stats['topics'])} topics; "
          f"lateness p99 {stats['late_p99_ms']:.3f} ms", file=sys.stderr)
    if args.stats:
        print(json.dumps(stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
