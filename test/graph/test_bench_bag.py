"""scripts/bench/bench_bag.py's main path on real DDS: it prints its figures (not asserted)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


@pytest.mark.graph
def test_bench_bag_main_path_prints_its_figures(tmp_path, ros_domain):
    """bench_bag.py's main path on a short sweep (200 Hz x 2 topics, 1 s): it runs, prints the loss of
    each rate and the replays' lateness (normal priority and SCHED_FIFO) and a JSON line that agrees
    with them. The figures themselves (how much is lost, how late) are the machine's capacity and
    are not asserted; that every replay publishes every message is the player's guarantee."""
    import re
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run([PY, str(ROOT / "scripts/bench/bench_bag.py"), "--rates", "200", "--topics", "2",
                        "--seconds", "1", "--domain", str(ros_domain), "--json"], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"2 topics x 200 Hz.*lost (\d+) of 400", r.stdout)
    assert m, r.stdout
    res = json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("{")][-1])
    lost = int(m.group(1))
    assert res["best_msgs_per_s"] == (400 if lost == 0 else None)
    assert "highest sustained rate without loss:" in r.stdout
    labels = ["normal priority"] + (["SCHED_FIFO 50"] if os.geteuid() == 0 else [])
    for label in labels:
        st = res["replays"][label]
        assert st["published"] == 400 - lost and 0.0 <= st["late_p50_ms"] <= st["late_p99_ms"] <= st["late_max_ms"]
        assert f"replay 1x of the 200 Hz bag, {label}: lateness p50" in r.stdout
