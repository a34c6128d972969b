"""Process layouts: ``launch.py --layout {per-node,controllers,single}`` in both modes.

What the code guarantees whatever the machine's load (the speed of each layout is printed by
``scripts/bench/bench_graph.py --mode free``, not asserted):
- the layout starts the processes it names: 5 (per-node), 2 (the simulator or bridge beside the
  four controller nodes), 1 (single); ``--single-process`` is ``--layout single``;
- lock-step: every layout gives the batch runner's samples bit for bit (per-node and single are in
  test_graph.py; the controllers layout here, with the simulator and with the stand-in bridge);
- free-running: the run ends by itself, complete (exit 0, or 3 when not clean: failsafe time,
  rejected samples or slips, named in the record's status) or in a named failsafe (exit 1, the
  simulator's exit code 4), never hanging; a complete run passes nothing non-finite, and every
  controller node and the simulator report their loop figures (``loops`` of the record: steps on
  the trigger, measured period and latency; the simulator's latency is the whole chain's).
"""
import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py import topics
from ftx8_sim.batch import run
from helpers.graph import LAUNCH, ROOT, cmdline, reap, run_launch, start_launch, wait_children

pytestmark = pytest.mark.graph

KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")
N_PROC = {"per-node": 5, "controllers": 2, "single": 1}


@pytest.mark.parallel
def test_controllers_layout_lockstep_equals_batch_in_two_processes(tmp_path, ros_domain):
    t_end = 0.3
    p = start_launch(ros_domain, "--layout", "controllers", "--t-end", str(t_end), "--log", str(tmp_path / "g.npz"),
                     "--quiet")
    try:
        kids = wait_children(p, 2)
        names = " ".join(cmdline(k) for k in kids)
        rc, out, err = reap(p, 120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert rc == 0, err[-3000:]
    assert len(kids) == 2 and "ftx8_control.nodes.stages controllers" in names and "ftx8_sim.nodes.sim_node" in names
    assert "layout controllers (2 processes)" in err
    g = np.load(tmp_path / "g.npz")
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end)
    for k in KEYS:
        np.testing.assert_allclose(g[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)


@pytest.mark.parallel
def test_controllers_layout_runs_against_the_stand_in_bridge(tmp_path, ros_domain):
    rc, out, err = run_launch(ros_domain, "--layout", "controllers", "--bridge", "--t-end", "0.3", "--quiet",
                              "--json", str(tmp_path / "r.json"), timeout=120)
    assert rc == 0, err[-3000:]
    assert "layout controllers (2 processes)" in err
    assert json.loads((tmp_path / "r.json").read_text())["mode"] == "lockstep"


@pytest.mark.parametrize("layout", ["per-node", "controllers", "single"])
def test_free_running_layout_ends_by_itself_and_reports_every_controller_loop(tmp_path, layout, ros_domain):
    t_end = 2.0
    # --hold-s 2: on a loaded machine a stall of a few hundred ms is likely in per-node; what is
    # tested is the layout's plumbing, not whether this machine holds 1 kHz (bench_graph.py)
    p = start_launch(ros_domain, "--layout", layout, "--mode", "free", "--t-end", str(t_end), "--hold-s", "2.0",
                     "--quiet", "--json", str(tmp_path / "f.json"), "--log", str(tmp_path / "f.npz"))
    try:
        kids = wait_children(p, N_PROC[layout])
        rc, out, err = reap(p, 180)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert len(kids) == N_PROC[layout], [cmdline(k) for k in kids]
    if rc not in (0, 3):  # a machine too starved even for a 2 s hold: the failsafe is named
        assert rc == 1 and "failsafe" in err and "died (exit code 4" in err, err[-3000:]
        return
    rec = json.loads((tmp_path / "f.json").read_text())
    assert rec["mode"] == "free"
    # exit 3: complete but not clean (failsafe time, rejected samples or slips under load), said so
    assert (rc == 0) == (rec["status"] == "ok"), (rc, rec["status"])
    if rc == 3:
        assert "RUN NOT CLEAN" in out
    loops = rec["loops"]
    assert set(loops) == {"ftx8_sim", "observer", "admittance", "position", "attitude"}, loops.keys()
    # without --rt-priority every thread of every process stays with the fair scheduler
    assert set(rec["sched"]) == set(loops) and all(s["realtime"] == [] for s in rec["sched"].values()), rec["sched"]
    assert set(loops["ftx8_sim"]["latency"]) == {"n", "median_us", "p99_us", "max_us"}  # the chain's latency
    for name, lp in loops.items():
        if name == "ftx8_sim":
            continue
        assert lp["steps"] > 0 and lp["rate_hz"] == 1000.0, lp
        # stamps flow down the chain: a node's latency is measured from the measurement's stamp
        assert lp["latency"]["n"] == lp["steps"]
        assert lp["period"]["median_us"] > 0
        # warm_core loaded every kernel the node's steps call before it started: none was loaded
        # (a 0.1-0.2 s stall each) while it ran
        assert lp["kernels_loaded"] == [], lp["kernels_loaded"]
        # the chain's inner topics go in-process when the controllers share a process (localbus)
        # (and with the simulator in the process too, its measurement: every input of every node)
        inner = {"observer": [], "admittance": [topics.WRENCH_ESTIMATE], "position": [topics.SETPOINT_POSE],
                 "attitude": [topics.ACCEL_CMD, topics.SETPOINT_POSE]}[name]
        if layout == "single":
            inner += {"observer": [topics.ODOM, topics.ROTOR_SPEED], "admittance": [],
                      "position": [topics.ODOM, topics.ROTOR_SPEED], "attitude": [topics.ODOM]}[name]
        assert sorted(lp["in_process"]) == (sorted(inner) if layout != "per-node" else []), (layout, lp)
        assert f"loop {name}" in out
    g = np.load(tmp_path / "f.npz")
    for k in ("p_n", "f_T_n", "xi", "a_n"):
        assert np.all(np.isfinite(g[k])), k
    first = int(np.argmax(np.all(np.isfinite(g["q_sp"]), axis=1)))
    assert np.all(np.isfinite(g["q_sp"][first:]))


@pytest.mark.parametrize("layout", ["controllers", "single"])
def test_rt_priority_puts_only_each_process_executor_thread_under_sched_fifo(tmp_path, layout, ros_domain):
    """--rt-priority P: in every node process exactly one thread, the one spinning the executor, is
    SCHED_FIFO at P (the record's ``sched``, read from /proc at the end of the run); the DDS threads
    and the executor's helper threads stay fair, so no real-time thread waits on a starved one."""
    from ftx8_sim.launcher.args import rt_problem
    if rt_problem(5):
        pytest.skip(f"SCHED_FIFO 5 not permitted here: {rt_problem(5)}")
    rc, out, err = run_launch(ros_domain, "--layout", layout, "--mode", "free", "--t-end", "1.0", "--hold-s", "2.0",
                              "--rt-priority", "5", "--quiet", "--json", str(tmp_path / "f.json"), timeout=180)
    if rc not in (0, 3):
        assert rc == 1 and "failsafe" in err and "died (exit code 4" in err, err[-3000:]
        return
    sched = json.loads((tmp_path / "f.json").read_text())["sched"]
    assert set(sched) == {"ftx8_sim", "observer", "admittance", "position", "attitude"}, sched
    for node, s in sched.items():
        assert len(s["realtime"]) == 1 and s["realtime"][0][1] == 5, (node, s)
        assert s["threads"] > 8, (node, s)   # the DDS threads exist, and are not the real-time one


def test_rt_priority_and_recorder_timeout_out_of_range_are_refused():
    import subprocess
    import sys
    for flag, v in (("--rt-priority", "100"), ("--rt-priority", "-1"), ("--recorder-timeout", "0.01")):
        r = subprocess.run([sys.executable, str(LAUNCH), flag, v], capture_output=True, text=True, cwd=str(ROOT))
        assert r.returncode == 2 and f"{flag} " in r.stderr and "must be in" in r.stderr, (flag, r.stderr[-500:])


def test_single_process_is_the_single_layout_and_contradictions_are_refused():
    import subprocess
    import sys
    r = subprocess.run([sys.executable, str(LAUNCH), "--single-process", "--layout", "controllers"],
                       capture_output=True, text=True, cwd=str(ROOT))
    assert r.returncode == 2 and "--single-process is --layout single" in r.stderr
    r = subprocess.run([sys.executable, str(LAUNCH), "--layout", "bogus"], capture_output=True, text=True)
    assert r.returncode == 2 and "--layout" in r.stderr


def test_nice_is_applied_to_every_node_thread_and_bad_values_are_refused(ros_domain):
    import subprocess
    import sys
    r = subprocess.run([sys.executable, str(LAUNCH), "--nice", "30"], capture_output=True, text=True, cwd=str(ROOT))
    assert r.returncode == 2 and "--nice 30: must be in -20..19" in r.stderr, r.stderr
    # a positive nice needs no privilege: each node process and every thread it started (DDS too)
    p = start_launch(ros_domain, "--layout", "controllers", "--nice", "7", "--t-end", "1.0", "--quiet")
    try:
        kids = wait_children(p, 2)
        time.sleep(1.0)   # the executor and DDS threads exist once the nodes are up
        nices = {}
        for k in kids:
            for task in Path(f"/proc/{k}/task").glob("*"):
                try:
                    nices[(k, task.name)] = int((task / "stat").read_text().rsplit(")", 1)[1].split()[16])
                except (OSError, IndexError):
                    pass
        rc, out, err = reap(p, 120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert rc == 0, err[-2000:]
    assert len({k for k, _ in nices}) == 2 and len(nices) > 4, nices
    assert set(nices.values()) == {7}, nices


def test_the_one_process_subscriber_counts_cover_every_control_topic():
    # the simulator waits for these DDS subscriber counts before step 0 (topics.graph_subscribers)
    assert set(topics.IN_ONE_PROCESS) == set(topics.GRAPH_SUBSCRIBERS) == set(topics.IN_SINGLE_PROCESS)
    for tp, n in topics.IN_ONE_PROCESS.items():
        assert 0 <= topics.IN_SINGLE_PROCESS[tp] <= n <= topics.GRAPH_SUBSCRIBERS[tp], tp
    with pytest.raises(ValueError, match="layout"):
        topics.graph_subscribers("bogus")


def test_cpu_latency_request_is_held_while_the_graph_runs_and_released_after(tmp_path, ros_domain):
    """--cpu-latency-us 0: the kernel honours a CPU latency of 0 us (the PM QoS aggregate, the
    smallest request held, read back from /dev/cpu_dma_latency) from before the graph steps until
    the launcher exits, the record says which request was held, and the request ends with the run.
    Lock-step, so the run's samples are the batch runner's whatever the request does to the speed."""
    from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError, cpu_latency_us
    try:
        CpuLatencyRequest(0).release()
    except RealtimeError as exc:
        pytest.skip(str(exc))
    before = cpu_latency_us()
    p = start_launch(ros_domain, "--t-end", "2.0", "--cpu-latency-us", "0", "--json", str(tmp_path / "r.json"),
                     "--log", str(tmp_path / "r.npz"))
    from helpers.graph import wait_progress
    seen = wait_progress(p, 0.5)
    during = cpu_latency_us()   # the launcher still runs: its request is held
    rc, out, err = reap(p, 180)
    assert rc == 0, "".join(seen)[-2000:] + err[-2000:]
    assert during == 0, during
    assert "cpu-latency 0 us" in "".join(seen)
    rec = json.loads((tmp_path / "r.json").read_text())
    assert rec["cpu_latency_us"] == 0
    if before != 0:   # nobody else held 0 before: the launcher's request is gone with it
        assert cpu_latency_us() != 0
    g, (_, b) = np.load(tmp_path / "r.npz"), run("yb", "aa", 1.0, log=True, t_end=2.0)
    for k in KEYS:
        assert np.array_equal(g[k], b[k]), k


def test_cpu_latency_out_of_range_is_refused():
    import subprocess
    import sys
    for v in ("-1", "100001"):
        r = subprocess.run([sys.executable, str(LAUNCH), "--cpu-latency-us", v], capture_output=True, text=True,
                           cwd=str(ROOT))
        assert r.returncode == 2 and f"--cpu-latency-us {v}: " in r.stderr and "must be an integer in [0, 100000]" \
            in r.stderr, r.stderr[-500:]
