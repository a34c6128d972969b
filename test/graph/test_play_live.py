"""play.py and echo.py on a live graph: what was recorded arrives, in order, on the recorded schedule
(scaled by --rate) and never early, with the recorded QoS, and /clock carries the bag time. Own
ROS_DOMAIN_ID each (the ros_domain fixture).

How late a loaded machine publishes is a capacity figure: ``scripts/bench/bench_bag.py`` prints the lateness
percentiles; here only what holds at any load is asserted (schedule, order, values, never early)."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftx8_interfaces_py.bag import BagWriter

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
T0 = 1_700_000_000_000_000_000
pytestmark = pytest.mark.graph
RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
LATCHED = {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


@pytest.fixture()
def bag(tmp_path):
    """200 Float64MultiArray at 200 Hz on /a (1 s) and 10 String at 10 Hz on /s (transient local)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, String
    path = tmp_path / "b"
    with BagWriter(path) as w:
        w.add_topic("/a", "std_msgs/msg/Float64MultiArray", [RELIABLE])
        w.add_topic("/s", "std_msgs/msg/String", [LATCHED])
        for k in range(200):
            m = Float64MultiArray()
            m.data = [float(k), 0.5 * k]
            w.write("/a", serialize_message(m), T0 + 5_000_000 * k)
            if k % 20 == 0:
                w.write("/s", serialize_message(String(data=f"s{k // 20}")), T0 + 5_000_000 * k + 1)
    return path


class _Listener:
    """Subscriptions in this process on its own rclpy context and domain, spun in a thread."""

    def __init__(self, domain, topics):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("listener", context=self.ctx)
        self.got = {t: [] for t in topics}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, cls in topics.items():
            self.node.create_subscription(cls, topic, lambda m, t=topic: self.got[t].append(
                (time.perf_counter(), m)), qos)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.stop = False
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _spin(self):
        while not self.stop:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop = True
        self.th.join(5)
        self.node.destroy_node()
        self.ex.shutdown()
        self.ctx.try_shutdown()


def _play(bag, domain, *extra, timeout=60):
    return subprocess.run([PY, str(ROOT / "scripts/play.py"), str(bag), "--wait-subscribers", "10",
                           "--delay", "0.5", "--stats", *extra], env=_env(domain), capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_values_order_schedule(bag, rate, ros_domain):
    import json
    from std_msgs.msg import Float64MultiArray, String
    lis = _Listener(ros_domain, {"/a": Float64MultiArray, "/s": String})
    try:
        r = _play(bag, ros_domain, "--rate", str(rate))
        # the player returns once every matched reader acknowledged the last message; wait for the
        # listener's executor to hand them over (an acknowledgement, not a pause)
        t0 = time.monotonic()
        while (len(lis.got["/a"]) < 200 or len(lis.got["/s"]) < 10) and time.monotonic() - t0 < 30:
            time.sleep(0.01)
    finally:
        lis.close()
    assert r.returncode == 0, r.stderr
    a = lis.got["/a"]
    assert [m.data[0] for _t, m in a] == [float(k) for k in range(200)]
    assert [m.data[1] for _t, m in a] == [0.5 * k for k in range(200)]
    assert [m.data for _t, m in lis.got["/s"]] == [f"s{k}" for k in range(10)]
    st = json.loads(r.stdout.strip().splitlines()[-1])
    assert st["published"] == 210
    # the schedule is the recorded timing scaled by --rate (last /s at +0.900 s + 1 ns, last /a at 0.995 s)
    assert st["scheduled_span_s"] == pytest.approx(0.995 / rate, abs=1e-6)
    assert st["late_min_ms"] >= 0.0  # never early, whatever the load (how late: bench_bag.py)


@pytest.mark.timeout(120)
def test_recorded_qos_and_clock(bag, ros_domain):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, String
    domain = ros_domain
    lis = _Listener(domain, {"/clock": Clock, "/a": Float64MultiArray, "/s": String})
    qos_seen = {}
    proc = subprocess.Popen([PY, str(ROOT / "scripts/play.py"), str(bag), "--clock", "100", "--delay", "1.0",
                             "--wait-subscribers", "10"], env=_env(domain), stderr=subprocess.PIPE)
    try:
        t_end = time.monotonic() + 20
        while time.monotonic() < t_end and proc.poll() is None:
            infos = lis.node.get_publishers_info_by_topic("/s")
            if infos:
                qos_seen["/s"] = infos[0].qos_profile.durability.name
                qos_seen["/a"] = lis.node.get_publishers_info_by_topic("/a")[0].qos_profile.durability.name
                break
            time.sleep(0.05)
        assert proc.wait(timeout=60) == 0
        t0 = time.monotonic()  # the player waited for the acknowledgements; let the executor deliver
        while len(lis.got["/a"]) < 200 and time.monotonic() - t0 < 30:
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()
    assert qos_seen == {"/s": "TRANSIENT_LOCAL", "/a": "VOLATILE"}
    clocks = np.array([m.clock.sec * 10**9 + m.clock.nanosec for _t, m in lis.got["/clock"]])
    # /clock is keep-last 1 (the newest time is what counts), so a slow reader may see fewer than the
    # 100 ticks of the 1-s bag at 100 Hz, never more, always increasing, always bag time (not wall
    # time), and the last tick (reliable) is the bag time of the last message's schedule
    assert 1 <= len(clocks) <= 100
    assert np.all(np.diff(clocks) > 0)
    assert clocks[0] >= T0 and clocks[-1] <= T0 + 995_000_000
    assert clocks[-1] >= T0 + 990_000_000, clocks[-1] - T0
    assert [m.data[0] for _t, m in lis.got["/a"]] == [float(k) for k in range(200)]


@pytest.mark.timeout(120)
def test_echo_live_once_and_field(ros_domain):
    env = _env(ros_domain)
    pub = subprocess.Popen([PY, str(ROOT / "scripts/bench/bench_bag.py"), "publish", "--rate", "50", "--topics", "1",
                            "--count", "1000", "--wait", "0"], env=env)
    try:
        r = subprocess.run([PY, str(ROOT / "scripts/echo.py"), "/bench/t0", "--once"], env=env,
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        doc = yaml.safe_load(r.stdout.split("---")[0])
        assert set(doc) == {"layout", "data"} and len(doc["data"]) == 2
        r = subprocess.run([PY, str(ROOT / "scripts/echo.py"), "/bench/t0", "--once", "--field", "layout.dim"],
                           env=env, capture_output=True, text=True, timeout=30)
        assert r.returncode == 0 and yaml.safe_load(r.stdout.split("---")[0]) == []
        # the error names the topics echo.py discovered meanwhile (a bound for discovery, generous)
        r = subprocess.run([PY, str(ROOT / "scripts/echo.py"), "/nope", "--timeout", "5"], env=env,
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and "/bench/t0" in r.stderr and "Traceback" not in r.stderr
    finally:
        pub.kill()
        pub.wait()


@pytest.mark.timeout(180)
def test_step_locked_replay_puts_steps_in_stamp_order_and_waits_for_each(tmp_path, ros_domain):
    """play.py --step-on: a bag whose recorder lagged (step k's /b logged after step k + 1's /a, as a
    loaded recorder writes) is replayed stamp by stamp: a node that acknowledges stamp k on /ack only
    once it has both /a and /b of stamp k receives every step complete and in order, and the player
    never runs ahead of the acknowledgements (before the stamp-order fix this waited forever)."""
    import threading

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    n = 40
    path = tmp_path / "lagged"
    with BagWriter(path) as w:
        w.add_topic("/a", "geometry_msgs/msg/WrenchStamped", [RELIABLE])
        w.add_topic("/b", "geometry_msgs/msg/WrenchStamped", [RELIABLE])
        for k in range(n):
            for topic, log_k in (("/a", k), ("/b", k + 1)):  # /b of step k logged with step k + 1
                m = WrenchStamped()
                m.header.stamp.sec, m.header.stamp.nanosec = 100, k * 1_000_000
                m.wrench.force.x = float(k)
                w.write(topic, serialize_message(m), T0 + log_k * 1_000_000 + (topic == "/b"))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = rclpy.create_node("stepper", context=ctx)
    got = {"/a": [], "/b": []}
    ahead = []
    ack = node.create_publisher(Clock, "/ack", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    acked = [-1]

    def on(topic):
        def cb(m):
            k = m.header.stamp.nanosec // 1_000_000
            if k > acked[0] + 1:
                ahead.append((topic, k))  # the player did not wait for the acknowledgement
            got[topic].append(k)
            if k in got["/a"] and k in got["/b"] and k > acked[0]:
                acked[0] = k
                c = Clock()
                c.clock.sec, c.clock.nanosec = 100, k * 1_000_000
                ack.publish(c)
        return cb
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(WrenchStamped, "/a", on("/a"), qos)
    node.create_subscription(WrenchStamped, "/b", on("/b"), qos)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)],
                          daemon=True)
    th.start()
    try:
        r = subprocess.run([PY, str(ROOT / "scripts/play.py"), str(path), "--step-on", "/ack", "--step-timeout", "60",
                            "--wait-subscribers", "60", "--delay", "0", "--stats"], env=_env(ros_domain),
                           capture_output=True, text=True, timeout=170)
    finally:
        stop.set()
        th.join(5)
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()
    assert r.returncode == 0, r.stderr
    assert got["/a"][:n] == list(range(n)) and sorted(set(got["/b"])) == list(range(n)), got
    assert acked[0] == n - 1 and not ahead, ahead
