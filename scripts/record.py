#!/usr/bin/env python3
"""Record topics of a live ROS 2 graph into a rosbag2-layout MCAP bag (like ``ros2 bag record -s mcap``).

    scripts/record.py /ftx8/odom /ftx8/setpoint/pose -o runs/bag1
    scripts/record.py --all -o runs/bag1
    scripts/record.py --all --run latest -o runs/bag1          # the newest launch.py run

Stores the serialized messages as received; with ``--use-sim-time`` the log/publish times are the
graph's /clock (sim) time. Attached to a running lock-step ftx8 graph it joins the simulator's
recorder flow control (its progress on /NS/record/progress/r<pid>), so the simulator holds for it
and it loses nothing (``--no-flow`` to opt out).
 topics that appear later are picked up; flushes about
once a second; Ctrl-C or SIGTERM closes the bag properly (exit 0). The bag is BAG_DIR/BAG_DIR_0.mcap
plus BAG_DIR/metadata.yaml; ros2 bag, Foxglove, rosbags and scripts/bag.py read it.
"""
import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    ap.add_argument("-a", "--all", action="store_true", help="record every topic (except hidden ones)")
    ap.add_argument("-o", "--output", required=True, metavar="BAG_DIR",
                    help="bag directory to create (must not exist)")
    ap.add_argument("--exclude", metavar="REGEX", help="with --all: skip topics matching REGEX")
    ap.add_argument("--source-timestamps", action="store_true",
                    help="store the DDS receive and source timestamps as log and publish time "
                         "(SingleThreadedExecutor: about 5k msg/s without loss here, against 15k "
                         "with the default EventsExecutor, whose log = publish time = callback time)")
    ap.add_argument("--use-sim-time", action="store_true",
                    help="log and publish times from /clock (as ros2 bag record --use-sim-time): a lock-step "
                         "run's bag then shows its own rates and duration and replays in sim time; default: "
                         "wall time")
    ap.add_argument("--no-flow", action="store_true",
                    help="do not take part in a lock-step simulator's recorder flow control (by default the "
                         "simulator holds for this recorder too, so it loses nothing)")
    ap.add_argument("--max-duration", type=float, metavar="S", help="stop after S seconds")
    ap.add_argument("--progress", action="store_true",
                    help="publish /ftx8/record/progress (the oldest of the newest stamps written per "
                         "ftx8 topic), which the lock-step simulator waits on (launch.py --record)")
    ap.add_argument("--run", metavar="RUN", help="join a launch.py run: latest, or its run id (sets ROS_DOMAIN_ID "
                    "and the namespace)")
    ap.add_argument("--namespace", default=None, metavar="NS",
                    help="the graph's namespace (launch.py --namespace, default ftx8): relative TOPIC names, "
                         "the ftx8 topics --all waits for and the --progress topic are resolved in it (default: the --run's, else ftx8)")
    ap.add_argument("--scene", action="store_true",
                    help="also write the Foxglove 3D scene (/NS/tf, /NS/scene) and the internal states' named "
                         "fields (/NS/<stage>/state/named, JSON) into the bag, so a replay in Foxglove shows them")
    args = ap.parse_args(argv)
    if not args.topics and not args.all:
        ap.error("name at least one TOPIC or use --all")
    if args.run:
        from ftx8_interfaces_py.runtime.runs import RunError, join_run
        try:
            _rec, args.namespace = join_run(args.run, args.namespace)
        except RunError as exc:
            print(f"record.py: error: {exc}", file=sys.stderr)
            return 2
    args.namespace = args.namespace or "ftx8"
    from ftx8_interfaces_py.bag.recorder import run_recorder
    from ftx8_interfaces_py.bag.writer import BagWriteError
    tap_factory = None
    if args.scene:
        from ftx8_sim.scene import SceneStream, SceneTap

        def tap_factory(writer):
            # scene ~30 Hz, named states 100 Hz each (the labelled arrays keep every step)
            return SceneTap(writer, SceneStream(args.namespace, named_period_ns=10_000_000))
    try:
        return run_recorder(args.output, args.topics, args.all, args.exclude, not args.source_timestamps,
                            args.max_duration, progress=args.progress, namespace=args.namespace,
                            tap_factory=tap_factory, use_sim_time=args.use_sim_time,
                            join_flow=not args.no_flow)
    except BagWriteError as exc:
        print(f"record.py: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
