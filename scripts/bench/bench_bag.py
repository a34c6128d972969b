#!/usr/bin/env python3
"""Bag benchmark: record N topics at R Hz from another process, count losses; replay lateness at 1x.

    scripts/bench/bench_bag.py                      # sweep 1, 2, 3, 4 kHz x 5 topics, then replay p99
    scripts/bench/bench_bag.py --rates 1000 --seconds 3
    scripts/bench/bench_bag.py publish --rate 1000 --topics 5 --count 3000   # the publisher it spawns
    scripts/bench/bench_bag.py [--read BAG...] [--record-cost] [--replay BAG] [--before DIR]

Each run starts a publisher process (std_msgs/Float64MultiArray, data = [sequence, send time]) and
``scripts/record.py`` in another, on a private ROS_DOMAIN_ID, stops the recorder with SIGINT and
reads the bag back: a rate passes when every sequence number of every topic is in the bag. Reports
the highest rate without loss and, replaying the 1 kHz bag at 1x with ``play.py --stats``, the p99
lateness of publications against the recorded schedule, at normal priority and under SCHED_FIFO
(``play.py --priority``; where that is refused, the line says why).

``--read``: per bag its topic and message counts and the time to read every message (beside the
``mcap`` package's reader on the same file), to turn it into ``run_log``'s arrays, and
``plot.py --paper`` end to end. ``--record-cost``: lock-step ``launch.py`` runs without and with
``--record``, alternated, per process layout; the ratio of real-time factors (target >= 0.85).
``--replay``: the whole bag through ``play.py --stats`` at each rate, alone and with ``echo.py
--rate 1`` on one topic (target p99 <= 5 ms at 4x). ``--before DIR``: the same on another checkout.
"""
import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from ftx8_interfaces_py.runtime.domains import claim_domain
from ftx8_sim.bench import bagspeed
from ftx8_sim.bench.bag import publish, replay_lateness, run_once
from ftx8_sim.bench.machine import load_average, tree_env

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
    ap.add_argument("--read", nargs="+", metavar="BAG", help="read time of these bags (no recording sweep)")
    ap.add_argument("--record-cost", action="store_true", help="RTF with/without --record (no sweep)")
    ap.add_argument("--layouts", nargs="+", default=["per-node", "single"], help="--record-cost layouts")
    ap.add_argument("--t-end", type=float, default=15.0, help="--record-cost: s per run (default 15)")
    ap.add_argument("--repeat", type=int, default=2, help="--record-cost: rounds per layout (default 2)")
    ap.add_argument("--replay", metavar="BAG", help="replay lateness of this bag (no sweep)")
    ap.add_argument("--replay-rates", type=float, nargs="+", default=[1, 4, 8], help="--replay rates")
    ap.add_argument("--replay-priority", type=int, help="--replay under play.py --priority P (SCHED_FIFO)")
    ap.add_argument("--before", metavar="DIR", help="--read/--record-cost/--replay: also this checkout, alternated")
    ap.add_argument("--listen", default="/ftx8/odom", metavar="TOPIC", help="--replay: echo.py's topic ('': none)")
    args = ap.parse_args(argv)
    if args.read or args.record_cost or args.replay:
        return speed_main(args)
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


def speed_main(args) -> int:
    """--read / --record-cost / --replay (ftx8_sim/bench/bagspeed.py), with --before: both checkouts."""
    claim = None if args.domain is not None else claim_domain()
    domain = {"ROS_DOMAIN_ID": str(args.domain if claim is None else claim.id),
              "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    trees = [("after" if args.before else "this", ROOT, dict(tree_env(None), **domain))]
    if args.before:
        trees.append(("before", Path(args.before).resolve(), dict(tree_env(Path(args.before)), **domain)))
    print(f"load average {load_average()}", flush=True)
    res = {}
    for bag in args.read or []:
        for label, root, env in trees:
            r = bagspeed.read_in(env, bag, root)
            res.setdefault("read", []).append(dict(r, tree=label))
            print(f"{label:<6} {bag}: {r['topics']} topics, {r['messages']} messages: all read in {r['all_s']:.2f} s "
                  f"(the mcap reader {r['mcap_all_s']:.2f} s); run_log {r['run_log_s']:.2f} s ({r['run_log_cpu_s']:.2f} "
                  f"s CPU); plot.py --paper {r['plot_paper_s']:.2f} s (exit {r['plot_paper_rc']})", flush=True)
    if args.record_cost:
        print(f"recording cost: {args.repeat} rounds of {args.t_end:g}-s lock-step runs per layout, alternated")
        res["record_cost"] = rc = bagspeed.record_cost(trees, args.layouts, args.t_end, args.repeat)
        for label, per in rc.items():
            for layout, rows in per.items():
                ratios = [r["ratio"] for r in rows]
                print(f"{label:<6} {layout}: recorded/plain real-time factor {', '.join(f'{x:.3f}' for x in ratios)} "
                      f"(mean {sum(ratios) / len(ratios):.3f}; target >= 0.85)", flush=True)
    if args.replay:
        res["replay"] = bagspeed.replay(trees, args.replay, args.replay_rates, args.listen or None,
                                        args.replay_priority)
    print(f"load average {load_average()}")
    if args.json:
        print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
