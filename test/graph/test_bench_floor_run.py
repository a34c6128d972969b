"""scripts/bench/bench_floor.py and bench_graph.py --floor run for real: the transport floor's replica (five
processes, real DDS) carries every step's every message to every reader in lock-step, and bench_graph's
main path splits a per-node step into the floor and the graph's own time (printed, not asserted)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftx8_sim.bench import floor as bench_floor

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.graph
@pytest.mark.parallel
def test_floor_runs_the_lockstep_protocol_and_loses_nothing(tmp_path, ros_domain):
    out = tmp_path / "floor.json"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run([sys.executable, str(ROOT / "scripts/bench/bench_floor.py"), "--steps", "300", "--domain-id",
                        str(ros_domain), "--json", str(out)], capture_output=True, text=True, timeout=180, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "transport floor, one process per node" in r.stdout
    res = json.loads(out.read_text())
    assert res["rtf"] > 0 and res["latency_median_us"] > 0
    for node, (inputs, *_rest) in bench_floor.FLOOR_GRAPH.items():
        # reliable, and the simulator steps only when step k is back: every reader got every step
        assert res["roles"][node] == {t: 300 for t in inputs}, (node, res["roles"][node])


@pytest.mark.graph
def test_bench_graph_floor_splits_each_per_node_step(ros_domain):
    """scripts/bench/bench_graph.py --floor, its main path: after the per-node lock-step run, the floor of
    the same number of steps and the split of a step's wall time (floor + the graph's own); with
    --ab-cpu-latency 0 (where the request may be made) every run and floor also with the request."""
    import re

    from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError
    try:
        CpuLatencyRequest(0).release()
        ab = ["--ab-cpu-latency", "0"]
    except RealtimeError:
        ab = []
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    r = subprocess.run([sys.executable, str(ROOT / "scripts/bench/bench_graph.py"), "--no-free", "--t-end", "0.3",
                        "--floor", *ab], capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "PM QoS CPU latency" in r.stdout.splitlines()[0]
    for tag in ([""] + (["lat0 "] if ab else [])):
        assert re.search(rf"^{tag}transport floor +real-time factor [\d.]+x; step latency median \d+ us, p99 \d+ us; "
                         r"per step \d+ us floor \+ -?\d+ us the graph's own$", r.stdout, re.M), r.stdout
        assert re.search(rf"^{tag}transport floor +median of 1: ", r.stdout, re.M), r.stdout
        assert re.search(rf"^{tag}single process +real-time factor", r.stdout, re.M), r.stdout
        assert re.search(rf"^{tag}one process per node real-time factor", r.stdout, re.M), r.stdout
