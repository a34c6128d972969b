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
