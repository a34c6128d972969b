"""echo.py joins the latest run on the domain, keeps up with it and says when its publisher goes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.graph
def test_echo_joins_the_latest_run_keeps_up_and_says_when_the_publisher_goes(ros_domain, tmp_path):
    """A lock-step run in its own domain; echo.py --run latest (no domain given) prints its odometry,
    every message of the 1 kHz topic, and ends by itself once the simulator has gone."""
    env = dict(os.environ, FTX8_RUN_DIR=str(tmp_path), PYTHONUNBUFFERED="1")
    env.pop("ROS_DOMAIN_ID", None)
    # 15 s of sim time, one process per node (below real time): echo must join before the run is
    # over. The single-process graph (2-2.5x real time) was over before echo had joined beside
    # another graph test (echo: "topic /ftx8/odom not found on the graph within 60.0 s")
    launch = subprocess.Popen([sys.executable, str(ROOT / "scripts/launch.py"), "--t-end", "15",
                               "--domain-id", str(ros_domain)], env=env, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        t0 = time.monotonic()
        hint = ""
        while "--run latest" not in hint and time.monotonic() - t0 < 60:
            hint = launch.stderr.readline()
        assert "--run latest" in hint and f"ROS_DOMAIN_ID={ros_domain}" in hint, hint
        run = json.loads(next(tmp_path.glob("*.json")).read_text())
        assert run["domain"] == ros_domain and run["namespace"] == "/ftx8"
        echo = subprocess.run([sys.executable, str(ROOT / "scripts/echo.py"), "odom", "--run", "latest",
                               "--field", "header.stamp", "--flow-style", "--timeout", "60"],
                              env=env, capture_output=True, text=True, timeout=300)
    finally:
        out, err = launch.communicate(timeout=300)
    assert launch.returncode == 0, err[-2000:]
    assert echo.returncode == 0, echo.stderr
    assert "the publisher of /ftx8/odom has gone" in echo.stderr
    stamps = [ln for ln in echo.stdout.splitlines() if ln.startswith("{")]
    assert len(stamps) > 100
    n_in = int(echo.stderr.split(" messages received")[0].split()[-1])
    assert n_in == len(stamps)  # printed every one it received (no --rate)
    # in order; whether it got every step depends on the machine's load (the lock-step graph does
    # not wait for echo), so that is measured, not asserted here. The last step: the simulator waits
    # at exit (1 s at most) until its readers have acknowledged it, and says so when echo had not
    ks = [round((int(s.split("sec: ")[1].split(",")[0]) * 1e9 + int(s.split("nanosec: ")[1].rstrip("}"))) / 1e6)
          for s in stamps]
    assert ks == sorted(set(ks)) and ks[-1] <= 15000
    assert ks[-1] == 15000 or "/ftx8/odom: a reader had not acknowledged the last samples" in err, (ks[-1], err[-2000:])
    assert not list(tmp_path.glob("*.json"))  # the launcher removed its run file
