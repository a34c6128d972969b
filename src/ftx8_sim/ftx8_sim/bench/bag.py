"""The recorder's benchmark (``scripts/bench/bench_bag.py``, whose docstring says what it measures):
a publisher of N topics at R Hz, a recording of it, the losses counted from the bag, and the replay
lateness of a bag at 1x (``scripts/play.py --stats``)."""
from __future__ import annotations

import json
import os
import selectors
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from ftx8_interfaces_py.bag import open_bag

PY = sys.executable


def publish(rate: float, n_topics: int, count: int, prefix: str, wait_s: float, late_topic=None,
            late_after=0.0, need: int | None = None) -> int:
    """Publish ``count`` messages on each of ``n_topics`` topics at ``rate`` Hz (busy-wait pacing).

    Waits (at most ``wait_s``) until ``need`` topics (default: all) have a matched subscriber; the
    writers keep 1000 samples (reliable), so a matched reader gets every message published after the
    match. ``late_topic`` is created after ``late_after`` s and carries the messages from the one its
    subscriber has matched by; if none has matched by the end, the last message goes out on it once
    one has (at most ``wait_s``), so a recorder that picks the topic up late still has a message."""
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


def run_once(rate: float, n_topics: int, seconds: float, domain: int, workdir: Path, root: Path,
             events: bool = False) -> dict:
    """One recording: the publisher (``scripts/bench/bench_bag.py publish``) and ``scripts/record.py``
    of ``root`` on ``domain``; the bag read back and the sequence numbers missing from it counted."""
    bag = workdir / f"bench_{int(rate)}_{'ev' if events else 'st'}"
    if bag.exists():
        shutil.rmtree(bag)
    env = _env(domain)
    count = int(rate * seconds)
    rec_cmd = [PY, str(root / "scripts/record.py"), "--all", "-o", str(bag), "--exclude", "^/(rosout|parameter_events)$"]
    if not events:
        rec_cmd.append("--source-timestamps")
    rec = subprocess.Popen(rec_cmd, env=env, stderr=subprocess.PIPE)
    try:
        pub = subprocess.run([PY, str(root / "scripts/bench/bench_bag.py"), "publish", "--rate", str(rate), "--topics", str(n_topics),
                              "--count", str(count)], env=env, timeout=seconds * 3 + 60)
        time.sleep(0.5)
    finally:
        rec.send_signal(signal.SIGINT)
        try:
            rec.wait(timeout=30)
        except subprocess.TimeoutExpired:
            rec.kill()
            rec.wait()
    b = open_bag(bag)
    got = {t: info.count for t, info in b.topics.items()}
    lost = sum(count - got.get(f"/bench/t{i}", 0) for i in range(n_topics))
    return dict(rate=rate, topics=n_topics, per_topic=count, lost=lost, recorder_rc=rec.returncode,
                publisher_rc=pub.returncode, bag=str(bag), executor="events" if events else "single")


def replay_lateness(bag: str, rate: float, domain: int, priority: int, root: Path) -> dict:
    """Replay ``bag`` at 1x with ``scripts/play.py --stats`` of ``root``, at normal priority and under
    SCHED_FIFO ``priority``; the lateness figures of each (a failed one printed and left out)."""
    replays = {}
    for label, extra in (("normal priority", []), (f"SCHED_FIFO {priority}", ["--priority", str(priority)])):
        play = subprocess.run([PY, str(root / "scripts/play.py"), bag, "--stats"] + extra,
                              env=_env(domain), capture_output=True, text=True, timeout=120)
        stats = {}
        for line in play.stdout.splitlines():
            if line.startswith("{"):
                stats = json.loads(line)
        if stats:
            replays[label] = stats
            print(f"replay 1x of the {rate:.0f} Hz bag, {label}: lateness p50 "
                  f"{stats['late_p50_ms']:.3f} ms, p99 {stats['late_p99_ms']:.3f} ms, max "
                  f"{stats['late_max_ms']:.3f} ms over {stats['published']} messages (target p99 < 2 ms)")
        else:
            print(f"replay, {label}, failed: {play.stderr.strip()[-500:]}")
    return replays
