"""scripts/bench/bench_floor.py: the per-node lock-step graph's transport floor (its zero-work replica).

The replica is only a floor of the graph if it carries what the graph carries: the wiring test holds
it to the graph's own tables (topics.GRAPH_SUBSCRIBERS, topics.LOCKSTEP_CHAIN); the run test
starts it for real (five processes, real DDS) and checks that every step's every message arrived
at every reader, in lock-step. Its speed is the machine's and is printed, not asserted.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftx8_interfaces_py import topics as tp
from ftx8_sim.bench import floor as bench_floor

ROOT = Path(__file__).resolve().parents[2]


def test_replica_wiring_is_the_graphs():
    assert bench_floor.floor_subscribers() == tp.GRAPH_SUBSCRIBERS
    assert set(bench_floor.FLOOR_GRAPH) == {tp.NODE_SIM, *tp.CONTROL_NODES}
    # the chain: each stage is triggered by the output of the one before it, the simulator by the last
    trigger_of = {node: g[1] for node, g in bench_floor.FLOOR_GRAPH.items()}
    chain = list(tp.LOCKSTEP_CHAIN)
    assert trigger_of[tp.NODE_OBSERVER] in bench_floor.FLOOR_GRAPH[tp.NODE_SIM][2]
    for (topic, node), (nxt_topic, nxt_node) in zip(chain, chain[1:]):
        assert topic in bench_floor.FLOOR_GRAPH[node][2]
        assert trigger_of[nxt_node] == topic
    assert trigger_of[tp.NODE_SIM] == chain[-1][0]
    for node, (inputs, trigger, outputs, tele) in bench_floor.FLOOR_GRAPH.items():
        assert trigger in inputs
        assert all(tp.TOPIC_TYPES[t] for t in (*inputs, *outputs, *tele))   # every topic is the graph's
    # every message the replica sends has the size of the graph's encoders' output
    enc = bench_floor.encoders(tp.NODE_SIM)
    from ftx8_interfaces_py import cdr
    assert len(enc[tp.ODOM](0)) == len(cdr.odom_cdr(0, [1.0] * 3, [1.0] * 4, [1.0] * 3, [1.0] * 3))
    assert len(enc[tp.ROTOR_CMD](0)) == len(cdr.rotor_cdr(0, [1.0] * 8))


def test_bad_arguments_exit_2():
    r = subprocess.run([sys.executable, str(ROOT / "scripts/bench/bench_floor.py"), "--steps", "3"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--steps 3: must be >= 10" in r.stderr, r.stderr


@pytest.mark.graph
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


def test_bench_graph_counts_a_clean_run_with_far_off_metrics_apart():
    """bench_graph --mode free: a run whose record is clean but whose metrics are far from the
    lock-step run's (a per-node run flew F_max 3.10 N against 0.212 N, its record 'ok') is not
    counted as meeting the issue-13 target."""
    from ftx8_sim.bench import graph as bench_graph
    ref = dict(MAE_a=0.000434, F_max=0.2121, F_MA=0.1887, xi_max=0.01967)
    ok = dict(status="ok", failsafe_s=0.0, slips=0, rejected={}, MAE_a=0.000435, F_max=0.2121, F_MA=0.1888,
              xi_max=0.01967)
    far = dict(ok, MAE_a=0.009013, F_max=3.096, F_MA=0.2644, xi_max=0.2334)
    assert bench_graph.clean(ok) and bench_graph.clean(far)
    assert bench_graph.close(ok, ref) and not bench_graph.close(far, ref)
    assert not bench_graph.close(dict(ok, F_max=float("nan")), ref)
    assert bench_graph.close(far, None)   # no lock-step reference: nothing to compare with
