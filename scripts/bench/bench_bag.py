#!/usr/bin/env python3
"""Bag benchmark: record N topics at R Hz from another process, count losses; replay lateness at 1x.

    scripts/bench/bench_bag.py                      # sweep 1, 2, 3, 4 kHz x 5 topics, then replay p99
    scripts/bench/bench_bag.py --rates 1000 --seconds 3
    scripts/bench/bench_bag.py publish --rate 1000 --topics 5 --count 3000   # the publisher it spawns

Each run starts a publisher process (std_msgs/Float64MultiArray, data = [sequence, send time]) and
``scripts/record.py`` in another, on a private ROS_DOMAIN_ID, stops the recorder with SIGINT and
reads the bag back: a rate passes when every sequence number of every topic is in the bag. Reports
the highest rate without loss and, replaying the 1 kHz bag at 1x with ``play.py --stats``, the p99
lateness of publications against the recorded schedule, at normal priority and under SCHED_FIFO
(``play.py --priority``; where that is refused, the line says why).
"""
import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from ftx8_interfaces_py.runtime.domains import claim_domain
from ftx8_sim.bench.bag import publish, replay_lateness, run_once

ROOT = Path(__file__).resolve().parents[2]


def publish_main(argv) -> int:
    """``bench_bag.py publish ...``: the publisher a run spawns."""
    ap = argparse.ArgumentParser(prog="bench_bag.py publish")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--topics", type=int, default=5)
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--prefix", default="/bench/t")
    ap.add_argument("--wait", type=float, default=15.0, help="s to wait for subscribers")
    ap.add_argument("--late-topic", help="also publish on this topic, created later")
    ap.add_argument("--need", type=int, help="topics that must have a subscriber (default: all)")
    ap.add_argument("--late-after", type=float, default=1.0, help="s after start to create it")
    a = ap.parse_args(argv)
    return publish(a.rate, a.topics, a.count, a.prefix, a.wait, a.late_topic, a.late_after, a.need)


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["publish"]:
        return publish_main(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", type=float, nargs="+", default=[1000, 2000, 3000, 4000],
                    help="per-topic rates to try, Hz (ascending)")
    ap.add_argument("--topics", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=3.0, help="duration of each run")
    ap.add_argument("--domain", type=int, help="ROS_DOMAIN_ID to use (default: a free one, claimed for the run)")
    ap.add_argument("--source-timestamps", action="store_true",
                    help="recorder uses --source-timestamps (SingleThreadedExecutor)")
    ap.add_argument("--keep", metavar="DIR", help="keep the bags in DIR")
    ap.add_argument("--priority", type=int, default=50,
                    help="SCHED_FIFO priority of the second replay (play.py --priority; default 50)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    claim = None
    if args.domain is None:
        claim = claim_domain()  # held until this process exits
        args.domain = claim.id
    workdir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="ftx8_bench_bag_"))
    workdir.mkdir(parents=True, exist_ok=True)
    results, best = [], None
    try:
        for rate in args.rates:
            r = run_once(rate, args.topics, args.seconds, args.domain, workdir, ROOT, not args.source_timestamps)
            results.append(r)
            print(f"{args.topics} topics x {rate:.0f} Hz ({r['executor']} executor): "
                  f"lost {r['lost']} of {r['per_topic'] * args.topics}", flush=True)
            if r["lost"] == 0:
                best = rate * args.topics
            else:
                break
        first = results[0]
        print(f"highest sustained rate without loss: {best or 0:.0f} msg/s "
              f"({(best or 0) / args.topics:.0f} Hz x {args.topics} topics)")
        replays = replay_lateness(first["bag"], first["rate"], args.domain, args.priority, ROOT)
        stats = replays.get("normal priority", {})
        if args.json:
            print(json.dumps({"runs": results, "best_msgs_per_s": best, "replay": stats,
                              "replays": replays}))
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
