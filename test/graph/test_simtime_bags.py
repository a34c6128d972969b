"""Bags that keep sim time, and lossless external recording.

A lock-step run's bag logs sim time (launch.py --record: record.py --use-sim-time), so its rates
and duration are the run's own; a record.py attached to a running lock-step graph joins the
simulator's recorder flow control and loses nothing, here with both cores kept busy."""
from __future__ import annotations

import os
import subprocess
import signal
import sys
import time
from pathlib import Path

import pytest

from helpers.graph import children_of, cmdline

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.graph
PER_STEP = ("/ftx8/odom", "/ftx8/rotor_speed", "/ftx8/wrench_estimate", "/ftx8/setpoint/pose",
            "/ftx8/accel_cmd", "/ftx8/rotor_cmd")


def _env(**kw):
    env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.update({k: str(v) for k, v in kw.items()})
    return env


def _stamps(bag, topic):
    from ftx8_interfaces_py.bag import open_bag
    from ftx8_interfaces_py.cdr import stamp_from_cdr
    b = open_bag(bag)
    return [(t_log, t_pub, stamp_from_cdr(data)) for _t, t_log, t_pub, data in b.messages([topic])]


@pytest.mark.parallel
def test_lockstep_bag_logs_sim_time(ros_domain, tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([sys.executable, str(ROOT / "scripts/launch.py"), "--t-end", "2", "--single-process",
                        "--record", str(bag), "--domain-id", str(ros_domain), "--quiet"],
                       env=_env(FTX8_RUN_DIR=tmp_path), capture_output=True, text=True, timeout=600)
    assert r.returncode in (0, 3), r.stderr[-3000:]  # 3: completed, not clean (a 2-s run has no contact window)
    from ftx8_interfaces_py.bag import info_text, open_bag
    b = open_bag(bag)
    assert b.topics["/ftx8/odom"].count == 2001
    text = info_text(b)
    assert "Duration:          2.000000000s" in text, text[:600]
    odom_line = next(ln for ln in text.splitlines() if "Topic: /ftx8/odom |" in ln)
    assert "Rate: 1000.00 Hz" in odom_line, odom_line
    for topic in PER_STEP:
        rows = _stamps(bag, topic)
        for t_log, t_pub, stamp in rows:
            # log = publish time = sim time: a stamped message's own stamp
            assert t_log == t_pub == stamp, (topic, t_log, stamp)
        assert [s for *_x, s in rows] == [k * 1_000_000 for k in range(2001)], topic


def test_play_clock_publishes_the_stamps_time(ros_domain, tmp_path, ros_domains):
    """play.py --clock on a sim-time bag: the /clock it publishes is the time of the stamps."""
    from ftx8_interfaces_py.bag import BagWriter
    from ftx8_interfaces_py import cdr
    bag = tmp_path / "b"
    qos = {"history": "keep_last", "depth": 50, "reliability": "reliable", "durability": "volatile"}
    with BagWriter(bag) as w:
        w.add_topic("/ftx8/odom", "nav_msgs/msg/Odometry", [qos])
        for k in range(1, 3001):  # 3 s of sim time, as record.py --use-sim-time writes it
            t = 17_000_000_000 + k * 1_000_000
            w.write("/ftx8/odom", cdr.odom_cdr(t, [0.0] * 3, [1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3), t, t)
    listener = r"""
import sys, time, rclpy
from rosgraph_msgs.msg import Clock
rclpy.init(); n = rclpy.create_node("clock_listener"); got = []
n.create_subscription(Clock, "/clock", lambda m: got.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
print("READY", flush=True); t0 = time.monotonic()
while time.monotonic() - t0 < 60 and len(got) < 20:
    rclpy.spin_once(n, timeout_sec=0.05)
print(min(got or [0]), max(got or [0]), len(got), flush=True)
"""
    env = _env(ROS_DOMAIN_ID=ros_domain)
    lis = subprocess.Popen([sys.executable, "-c", listener], env=env, stdout=subprocess.PIPE, text=True)
    assert lis.stdout.readline().strip() == "READY"
    time.sleep(1.0)
    p = subprocess.run([sys.executable, str(ROOT / "scripts/play.py"), str(bag), "--clock", "100"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lo, hi, n = map(int, lis.communicate(timeout=60)[0].split())
    assert n >= 20 and 17_000_000_000 <= lo and hi <= 20_000_000_000 + 10_000_000, (lo, hi, n)


@pytest.mark.parallel
def test_external_recorder_joins_the_flow_control_and_loses_nothing_under_load(ros_domain, tmp_path):
    bag = tmp_path / "ext"
    env = _env(ROS_DOMAIN_ID=ros_domain, FTX8_RUN_DIR=tmp_path)
    launch = rec = None
    busy = []
    t_end = 4
    try:
        launch = subprocess.Popen([sys.executable, str(ROOT / "scripts/launch.py"), "--t-end", str(t_end),
                                   "--single-process", "--domain-id", str(ros_domain), "--telemetry-every", "1",
                                   # the recorder shares two cores with three busy loops here: it may
                                   # stall for seconds (10 s did happen), and "nothing lost" must hold whatever the load
                                   "--recorder-timeout", "120"],
                                  env=env, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        t0 = time.monotonic()
        line = ""
        while "t =    0.00" not in line and time.monotonic() - t0 < 120:  # the run has started
            line = launch.stderr.readline()
            assert line or launch.poll() is None
        # attached to the running graph; the graph is paused (SIGSTOP) while the recorder starts, so
        # that its start-up time on a loaded machine cannot outlast the short run
        graph = [k for k in children_of(launch.pid) if ".nodes." in cmdline(k)]
        assert len(graph) == 1, graph
        os.kill(graph[0], signal.SIGSTOP)
        try:
            rec = subprocess.Popen([sys.executable, str(ROOT / "scripts/record.py"), "--all",
                                    "--run", "latest", "--use-sim-time", "-o", str(bag)],
                                   env=env, stderr=subprocess.PIPE, text=True, cwd=ROOT)
            line = ""
            while "[record] writing" not in line and time.monotonic() - t0 < 180:
                line = rec.stderr.readline()
                assert line or rec.poll() is None
        finally:
            os.kill(graph[0], signal.SIGCONT)
        # ... beside two busy loops (both cores) from then on
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
        launch_err = launch.communicate(timeout=900)[1]
        time.sleep(1.0)
        rec.terminate()
        rec_err = rec.communicate(timeout=120)[1]
    finally:
        for p in busy:
            p.kill()
            p.wait()
        for p in (launch, rec):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert launch.returncode in (0, 3), launch_err[-3000:]
    assert rec.returncode == 0, rec_err[-3000:]
    last = t_end * 1000
    for topic in PER_STEP + ("/ftx8/contact/force", "/ftx8/beam/tip", "/clock"):
        ks = [s // 1_000_000 for *_x, s in _stamps(bag, topic)]
        assert ks and ks[0] < last - 1000, (topic, ks[:1])  # it joined at least a second before the end
        # from the step it joined at, every step to the last one, none missing, none twice
        missing = sorted(set(range(ks[0], last + 1)) - set(ks))
        assert ks == list(range(ks[0], last + 1)), (topic, ks[0], len(ks), missing[:10])
