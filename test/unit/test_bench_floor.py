"""scripts/bench/bench_floor.py: the per-node lock-step graph's transport floor (its zero-work replica).

The replica is only a floor of the graph if it carries what the graph carries: the wiring test holds
it to the graph's own tables (topics.GRAPH_SUBSCRIBERS, topics.LOCKSTEP_CHAIN). The runs on real
DDS are in test/graph/test_bench_floor_run.py.
"""
import subprocess
import sys
from pathlib import Path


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
