"""Join a run by name: launch.py records the running graph (ftx8_interfaces_py.runtime.runs); the tools'
--run latest / --run ID find its domain and namespace."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_register_find_latest_and_forget_dead_launchers(tmp_path, monkeypatch):
    from ftx8_interfaces_py.runtime import runs
    monkeypatch.setenv(runs.RUN_DIR_ENV, str(tmp_path))
    with pytest.raises(runs.RunError, match="no ftx8 run is going on"):
        runs.find_run("latest")
    a = runs.register("20260101-000000-1", 17, "ftx8", None, scenario="yb")
    time.sleep(0.01)
    b = runs.register("20260101-000001-2", 23, "/uav1", "bags/x")
    assert runs.find_run("latest")["run_id"] == "20260101-000001-2"
    assert runs.find_run("20260101-000000")["domain"] == 17  # a unique prefix
    rec = json.loads(b.read_text())
    assert rec["namespace"] == "/uav1" and rec["bag"] == "bags/x" and rec["pid"] == os.getpid()
    assert rec["start"].endswith("Z")
    with pytest.raises(runs.RunError, match="ambiguous"):
        runs.find_run("20260101")
    # a launcher that died (SIGKILL: no unregister) leaves a file that no longer counts
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = json.loads(a.read_text()) | {"pid": int(dead), "run_id": "stale", "start_ns": time.time_ns() + 10**12}
    (tmp_path / "stale.json").write_text(json.dumps(stale))
    assert runs.find_run("latest")["run_id"] == "20260101-000001-2"
    assert not (tmp_path / "stale.json").exists()
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    rec, ns = runs.join_run("latest", None)
    assert os.environ["ROS_DOMAIN_ID"] == "23" and ns == "/uav1"
    assert runs.join_run("latest", "other")[1] == "other"
    runs.unregister(b)
    runs.unregister(a)
    assert runs.live_runs() == []


def test_tools_name_a_missing_run_and_exit_2(tmp_path):
    env = dict(os.environ, FTX8_RUN_DIR=str(tmp_path))
    for script, extra in (("echo.py", ["odom"]), ("record.py", ["--all", "-o", str(tmp_path / "b")]),
                          ("foxglove.py", [])):
        r = subprocess.run([sys.executable, str(ROOT / "scripts" / script), *extra, "--run", "latest"],
                           capture_output=True, text=True, env=env, timeout=60)
        assert r.returncode == 2 and "no ftx8 run is going on" in r.stderr, (script, r.stderr)
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "b").exists()


@pytest.mark.graph
def test_echo_joins_the_latest_run_keeps_up_and_says_when_the_publisher_goes(ros_domain, tmp_path):
    """A lock-step run in its own domain; echo.py --run latest (no domain given) prints its odometry,
    every message of the 1 kHz topic, and ends by itself once the simulator has gone."""
    env = dict(os.environ, FTX8_RUN_DIR=str(tmp_path), PYTHONUNBUFFERED="1")
    env.pop("ROS_DOMAIN_ID", None)
    # 15 s of sim time: the single-process graph runs at 2-2.5x on a quiet machine (in-process
    # delivery), and echo must join before the run is over (3 s were over before echo subscribed)
    launch = subprocess.Popen([sys.executable, str(ROOT / "scripts/launch.py"), "--t-end", "15", "--single-process",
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
    # in order, to the last step; whether it got every step depends on the machine's load (the
    # lock-step graph does not wait for echo), so that is measured, not asserted here
    ks = [round((int(s.split("sec: ")[1].split(",")[0]) * 1e9 + int(s.split("nanosec: ")[1].rstrip("}"))) / 1e6)
          for s in stamps]
    assert ks == sorted(set(ks)) and ks[-1] == 15000
    assert not list(tmp_path.glob("*.json"))  # the launcher removed its run file
