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
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


def publish(rate: float, n_topics: int, count: int, prefix: str, wait_s: float, late_topic=None,
            late_after=0.0, need: int | None = None) -> int:
    """Publish ``count`` messages on each of ``n_topics`` topics at ``rate`` Hz (busy-wait pacing).

    Waits (at most ``wait_s``) until ``need`` topics (default: all) have a matched subscriber; the
    writers keep 1000 samples (reliable), so a matched reader gets every message published after the
    match. ``late_topic`` is created after ``late_after`` s and carries the messages from the one its
    subscriber has matched by; if none has matched by the end, the last message goes out on it once
    one has (at most ``wait_s``), so a recorder that picks the topic up late still has a message."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(Float64MultiArray, f"{prefix}{i}", qos) for i in range(n_topics)]
    need = n_topics if need is None else need
    t_wait = time.monotonic() + wait_s
    while time.monotonic() < t_wait and sum(p.get_subscription_count() > 0 for p in pubs) < need:
        time.sleep(0.02)
    if sum(p.get_subscription_count() > 0 for p in pubs) < need:
        print(f"publish: fewer than {need} topics have a subscriber", file=sys.stderr)
    late, late_sent = None, False
    msg = Float64MultiArray()
    period = 1.0 / rate
    t0 = time.perf_counter()
    for k in range(count):
        target = t0 + k * period
        while True:
            dt = target - time.perf_counter()
            if dt <= 0:
                break
            if dt > 0.0005:
                time.sleep(dt - 0.0004)
        msg.data = [float(k), time.time()]
        for p in pubs:
            p.publish(msg)
        if late_topic and late is None and k * period >= late_after:
            late = node.create_publisher(Float64MultiArray, late_topic, qos)
        if late is not None and late.get_subscription_count() > 0:
            late.publish(msg)
            late_sent = True
    if late_topic and not late_sent:
        if late is None:
            late = node.create_publisher(Float64MultiArray, late_topic, qos)
        t_wait = time.monotonic() + wait_s
        while late.get_subscription_count() == 0 and time.monotonic() < t_wait:
            time.sleep(0.02)
        late.publish(msg)
    # reliable delivery to every matched reader before the writers go away (not a guessed pause)
    from rclpy.duration import Duration
    for p in pubs + ([late] if late is not None else []):
        if not p.wait_for_all_acked(Duration(seconds=30)):
            print(f"publish: {p.topic_name}: not acknowledged within 30 s", file=sys.stderr)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _env(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env


def wait_for_line(proc, text, timeout: float) -> bool:
    """Read ``proc.stderr`` until it has contained ``text`` (or every text of a list): True, or
    False after ``timeout`` s or at end of stream."""
    texts = [text] if isinstance(text, str) else list(text)
    import selectors
    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    t_end = time.monotonic() + timeout
    buf = b""
    while time.monotonic() < t_end:
        if not sel.select(timeout=0.1):
            continue
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:
            return False
        buf += chunk
        if all(t.encode() in buf for t in texts):
            return True
    return False


def run_once(rate: float, n_topics: int, seconds: float, domain: int, workdir: Path,
             events: bool = False) -> dict:
    bag = workdir / f"bench_{int(rate)}_{'ev' if events else 'st'}"
    if bag.exists():
        shutil.rmtree(bag)
    env = _env(domain)
    count = int(rate * seconds)
    rec_cmd = [PY, str(ROOT / "scripts/record.py"), "--all", "-o", str(bag), "--exclude", "^/(rosout|parameter_events)$"]
    if not events:
        rec_cmd.append("--source-timestamps")
    rec = subprocess.Popen(rec_cmd, env=env, stderr=subprocess.PIPE)
    try:
        pub = subprocess.run([PY, __file__, "publish", "--rate", str(rate), "--topics", str(n_topics),
                              "--count", str(count)], env=env, timeout=seconds * 3 + 60)
        time.sleep(0.5)
    finally:
        rec.send_signal(signal.SIGINT)
        try:
            rec.wait(timeout=30)
        except subprocess.TimeoutExpired:
            rec.kill()
            rec.wait()
    sys.path.insert(0, str(ROOT / "src/ftx8_interfaces_py"))
    from ftx8_interfaces_py.bag import open_bag
    b = open_bag(bag)
    got = {t: info.count for t, info in b.topics.items()}
    lost = sum(count - got.get(f"/bench/t{i}", 0) for i in range(n_topics))
    return dict(rate=rate, topics=n_topics, per_topic=count, lost=lost, recorder_rc=rec.returncode,
                publisher_rc=pub.returncode, bag=str(bag), executor="events" if events else "single")


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["publish"]:
        ap = argparse.ArgumentParser(prog="bench_bag.py publish")
        ap.add_argument("--rate", type=float, default=1000.0)
        ap.add_argument("--topics", type=int, default=5)
        ap.add_argument("--count", type=int, default=1000)
        ap.add_argument("--prefix", default="/bench/t")
        ap.add_argument("--wait", type=float, default=15.0, help="s to wait for subscribers")
        ap.add_argument("--late-topic", help="also publish on this topic, created later")
        ap.add_argument("--need", type=int, help="topics that must have a subscriber (default: all)")
        ap.add_argument("--late-after", type=float, default=1.0, help="s after start to create it")
        a = ap.parse_args(argv[1:])
        return publish(a.rate, a.topics, a.count, a.prefix, a.wait, a.late_topic, a.late_after, a.need)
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
        from ftx8_interfaces_py.runtime.domains import claim_domain
        claim = claim_domain()  # held until this process exits
        args.domain = claim.id
    workdir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="ftx8_bench_bag_"))
    workdir.mkdir(parents=True, exist_ok=True)
    results, best = [], None
    try:
        for rate in args.rates:
            r = run_once(rate, args.topics, args.seconds, args.domain, workdir, not args.source_timestamps)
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
        replays = {}
        for label, extra in (("normal priority", []), (f"SCHED_FIFO {args.priority}", ["--priority", str(args.priority)])):
            play = subprocess.run([PY, str(ROOT / "scripts/play.py"), first["bag"], "--stats"] + extra,
                                  env=_env(args.domain), capture_output=True, text=True, timeout=120)
            stats = {}
            for line in play.stdout.splitlines():
                if line.startswith("{"):
                    stats = json.loads(line)
            if stats:
                replays[label] = stats
                print(f"replay 1x of the {first['rate']:.0f} Hz bag, {label}: lateness p50 "
                      f"{stats['late_p50_ms']:.3f} ms, p99 {stats['late_p99_ms']:.3f} ms, max "
                      f"{stats['late_max_ms']:.3f} ms over {stats['published']} messages (target p99 < 2 ms)")
            else:
                print(f"replay, {label}, failed: {play.stderr.strip()[-500:]}")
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
