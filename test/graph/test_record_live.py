"""record.py on a live graph: publishers in another process, real DDS, own ROS_DOMAIN_ID per test.

Checks against what was published (sequence numbers and values in the messages), read back with the
independent ``rosbags`` reader: no loss, order, log/publish times, a topic that appears later, QoS and
type hash in the channel metadata, clean close on SIGINT and SIGTERM, and recovery after SIGKILL.

No loss is a guarantee here, not a capacity: the publisher waits for the recorder to match, its
writers keep every message of the test (1000, reliable) and the recorder's readers keep 1000 too, so
however slowly the recorder takes them, nothing can be dropped. How fast it records without loss
is ``scripts/bench/bench_bag.py``'s figure.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py.bag import BagError, open_bag, recover, type_hash
from ftx8_sim.bench.bag import wait_for_line

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
pytestmark = pytest.mark.graph


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _start_recorder(bag, domain, *extra):
    rec = subprocess.Popen([PY, str(ROOT / "scripts/record.py"), *extra, "-o", str(bag)],
                           env=_env(domain), stderr=subprocess.PIPE)
    assert wait_for_line(rec, "[record] writing", 60), "recorder did not start"
    return rec


def _stop(proc, sig=signal.SIGINT, timeout=20):
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def _publish(domain, rate, topics, count, *extra, wait=False):
    cmd = [PY, str(ROOT / "scripts/bench/bench_bag.py"), "publish", "--rate", str(rate), "--topics",
           str(topics), "--count", str(count), *extra]
    p = subprocess.Popen(cmd, env=_env(domain))
    if wait:
        assert p.wait(timeout=240) == 0
    return p


def _read_rosbags(bag):
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([bag]) as r:
        meta = {c.topic: c for c in r.connections}
        conns = [c for c in r.connections if c.msgtype == "std_msgs/msg/Float64MultiArray"]
        for c, t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            out.setdefault(c.topic, []).append((t, m.data[0], m.data[1]))
    return meta, out


@pytest.mark.timeout(300)
def test_record_all_no_loss_late_topic_sigint(tmp_path, ros_domain):
    domain, bag = ros_domain, tmp_path / "rec"
    rec = _start_recorder(bag, domain, "--all")
    try:
        t_start = time.time()
        # returns once the recorder acknowledged every message (reliable, matched)
        _publish(domain, 500, 3, 1000, "--late-topic", "/late", "--late-after", "0.8", "--wait", "60", wait=True)
        assert _stop(rec) == 0
        t_closed = time.time()
    finally:
        if rec.poll() is None:
            rec.kill()
    meta, msgs = _read_rosbags(bag)
    for i in range(3):
        topic = f"/bench/t{i}"
        seq = [s for _t, s, _ts in msgs[topic]]
        assert seq == [float(k) for k in range(1000)], f"{topic}: lost or reordered messages"
        log_t = np.array([t for t, _s, _ts in msgs[topic]])
        assert np.all(np.diff(log_t) >= 0)
        assert t_start * 1e9 <= log_t[0] and log_t[-1] <= t_closed * 1e9
        # the publisher wrote its send time into data[1]: received after it was sent
        sent = np.array([ts for _t, _s, ts in msgs[topic]])
        assert np.all(log_t * 1e-9 >= sent - 1e-3)
        assert meta[topic].msgtype == "std_msgs/msg/Float64MultiArray"
        assert meta[topic].ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        # discovery does not carry history/depth: like rosbag2, they are stored as unknown / 0
        assert meta[topic].ext.offered_qos_profiles[0].durability.name == "VOLATILE"
    # picked up after it appeared: every message from the first the recorder matched in time for
    # (how many depends on how fast discovery is; at least the last one, which the publisher holds
    # back until the recorder has matched), none lost after that
    late = [s for _t, s, _ts in msgs["/late"]]
    assert late and late[-1] == 999.0 and late == [float(k) for k in range(int(late[0]), 1000)]
    from mcap.reader import make_reader
    with open(bag / "rec_0.mcap", "rb") as fh:
        chans = make_reader(fh).get_summary().channels.values()
        assert {c.metadata["topic_type_hash"] for c in chans if c.topic.startswith("/bench")} == \
            {type_hash("std_msgs/msg/Float64MultiArray")}


@pytest.mark.timeout(300)
def test_named_topic_sigterm_closes_bag(tmp_path, ros_domain):
    domain, bag = ros_domain, tmp_path / "rec"
    rec = _start_recorder(bag, domain, "/bench/t1", "--source-timestamps")
    try:
        # nobody subscribes to /bench/t0: the publisher needs only one topic matched
        _publish(domain, 200, 2, 300, "--wait", "60", "--need", "1", wait=True)
        assert _stop(rec, signal.SIGTERM) == 0
    finally:
        if rec.poll() is None:
            rec.kill()
    b = open_bag(bag)  # complete: summary and metadata.yaml
    assert set(b.topics) == {"/bench/t1"} and b.topics["/bench/t1"].count == 300
    assert (bag / "metadata.yaml").is_file()
    # --source-timestamps: publish time = source timestamp, not after the receive (log) time
    n = 0
    for _topic, t_log, t_pub, _d in b.messages(["/bench/t1"]):
        assert 0 < t_pub <= t_log and t_log - t_pub < 1e9
        n += t_pub < t_log
    assert n > 0, "publish time is the source timestamp, which precedes receipt"


@pytest.mark.timeout(300)
def test_sigkill_keeps_everything_flushed_before_the_kill(tmp_path, ros_domain):
    """SIGKILL mid-recording: ``bag.py recover`` keeps every message that was on disk at the kill, as a
    gapless prefix of what was published. The test waits until a snapshot of the file already holds
    messages (the recorder flushes once a second), kills, and compares with that snapshot: whatever
    the speed, the recovered bag holds at least the snapshot's messages. (How much a kill loses, about
    the last second, is the flush period: a figure, not asserted.)"""
    import shutil
    domain, bag = ros_domain, tmp_path / "rec"
    rec = _start_recorder(bag, domain, "/bench/t0")
    pub = _publish(domain, 200, 1, 1000, "--wait", "60")  # 5 s, all of it in the writer's history
    snap = tmp_path / "snap"
    snap.mkdir()
    n_snap = 0
    try:
        assert wait_for_line(rec, "recording /bench/t0", 60)
        t0 = time.monotonic()
        while n_snap == 0 and time.monotonic() - t0 < 120:
            time.sleep(0.1)
            for old in snap.iterdir():
                shutil.rmtree(old) if old.is_dir() else old.unlink()
            shutil.copy(bag / "rec_0.mcap", snap / "snap_0.mcap")
            try:
                _, n_snap, _ = recover(snap, out=tmp_path / f"snap_rec{int(time.monotonic() * 1e3)}")
            except BagError:
                n_snap = 0
        assert n_snap > 0, "no chunk flushed in 120 s"
        rec.kill()
        rec.wait()
    finally:
        pub.kill()
        pub.wait()
        if rec.poll() is None:
            rec.kill()
    with pytest.raises(BagError, match="recover"):
        open_bag(bag)
    r = subprocess.run([PY, str(ROOT / "scripts/bag.py"), "recover", str(bag)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    meta, msgs = _read_rosbags(bag)
    seq = [s for _t, s, _ts in msgs["/bench/t0"]]
    assert seq == [float(k) for k in range(len(seq))]  # gapless, from the first message
    assert len(seq) >= n_snap


@pytest.mark.timeout(120)
def test_progress_is_the_oldest_newest_stamp_over_the_recorded_stamped_topics(tmp_path, ros_domain):
    """record.py --progress publishes /ftx8/record/progress = min over the stamped topics of the newest
    stamp written on each: odometry up to 5 s and rotor speeds up to 3 s give 3 s; nothing is published
    before every stamped topic has a message; the progress topic is not recorded itself."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from ftx8_interfaces_py import cdr, conversions as cv
    from ftx8_interfaces_py import qos, topics as tp
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    domain = ros_domain
    bag = tmp_path / "p"
    rec = _start_recorder(bag, domain, tp.ODOM, tp.ROTOR_SPEED, "--progress")
    seen = []
    node = None
    try:
        rclpy.init(domain_id=domain)
        node = rclpy.create_node("progress_probe")
        node.create_subscription(Clock, tp.RECORD_PROGRESS, lambda m: seen.append(
            m.clock.sec * cv.NS + m.clock.nanosec), 10)
        po = node.create_publisher(Odometry, tp.ODOM, qos.CONTROL)
        pw = node.create_publisher(JointState, tp.ROTOR_SPEED, qos.CONTROL)
        t0 = time.monotonic()
        while (po.get_subscription_count() < 1 or pw.get_subscription_count() < 1) and time.monotonic() - t0 < 20:
            rclpy.spin_once(node, timeout_sec=0.05)
        for k in range(1, 6):
            po.publish(cdr.odom_cdr(k * cv.NS, (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3))
        t1 = time.monotonic()
        while time.monotonic() - t1 < 0.5:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert seen == [], "progress before every stamped topic had a message"
        for k in range(1, 4):
            pw.publish(cdr.rotor_cdr(k * cv.NS, [100.0] * 8))
        t1 = time.monotonic()
        while (not seen or seen[-1] != 3 * cv.NS) and time.monotonic() - t1 < 10:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert seen and seen[-1] == 3 * cv.NS and max(seen) == 3 * cv.NS, seen[-5:]
    finally:
        rc = _stop(rec)  # first: the recorder never outlives the test
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    assert rc == 0
    b = open_bag(bag)
    assert tp.RECORD_PROGRESS not in b.topics
    assert sum(1 for _ in b.decoded(topics=[tp.ODOM])) == 5
