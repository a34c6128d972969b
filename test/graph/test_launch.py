"""Launcher process management with the real graph (its command line alone: test/unit/test_launch_args.py): SIGTERM stops everything, a dying node is
named with its exit code, a silent topic is named by the simulator, a bad parameter stops a node."""
import os
import signal
import subprocess
import sys
import time

import pytest

from helpers.bag_read import assert_reads_as_mcap
from helpers.graph import (LAUNCH, ROOT, alive, cmdline, env_for, reap, run_launch, start_launch, wait_children,
                           wait_progress)

pytestmark = pytest.mark.graph


def _stage_node(domain: int, stage: str, *ros_args: str) -> subprocess.CompletedProcess:
    """Start one controller node alone with ``--ros-args ros_args`` (it is expected to stop itself)."""
    return subprocess.run([sys.executable, "-m", "ftx8_control.nodes.stages", stage, "--ros-args", *ros_args],
                          capture_output=True, text=True, timeout=60, env=env_for(domain), cwd=str(ROOT))


@pytest.mark.parallel
def test_sigterm_stops_every_node_and_leaves_none(ros_domain):
    p = start_launch(ros_domain, "--t-end", "60")
    kids = wait_children(p, 5)
    seen = wait_progress(p, 0.2)  # every node is up and stepping
    p.send_signal(signal.SIGTERM)
    rc, out, err = reap(p, 60)
    err = "".join(seen) + err
    assert rc == 128 + signal.SIGTERM, err[-2000:]
    assert "SIGTERM, stopping all nodes" in err
    assert not [k for k in kids if alive(k)], [cmdline(k) for k in kids if alive(k)]


@pytest.mark.parallel
def test_dying_node_is_named_with_exit_code_and_the_rest_stopped(ros_domain):
    p = start_launch(ros_domain, "--t-end", "60")
    kids = wait_children(p, 5)
    victim = next(k for k in kids if "stages position" in cmdline(k))
    seen = wait_progress(p, 0.2)
    os.kill(victim, signal.SIGKILL)
    rc, out, err = reap(p, 60)
    err = "".join(seen) + err
    assert rc == 1
    assert "node 'position' died (signal SIGKILL)" in err, err[-2000:]
    assert not [k for k in kids if alive(k)]


def test_silent_topic_is_named_and_the_simulator_stops(ros_domain):
    p = start_launch(ros_domain, "--t-end", "60", "--step-timeout", "1.0")
    kids = wait_children(p, 5)
    victim = next(k for k in kids if "stages position" in cmdline(k))
    seen = wait_progress(p, 0.2)  # the lock-step run is going
    os.kill(victim, signal.SIGSTOP)  # alive but silent
    try:
        rc, out, err = reap(p, 60)
        err = "".join(seen) + err
    finally:
        if alive(victim):
            os.kill(victim, signal.SIGCONT)
    assert rc == 1
    assert "no message on /ftx8/accel_cmd (from node 'position')" in err, err[-2000:]
    assert "node 'ftx8_sim' died (exit code 3: lock-step timeout)" in err
    assert not [k for k in kids if alive(k)]


@pytest.mark.parallel
def test_invalid_parameter_stops_node_at_startup_with_clear_message(ros_domain):
    r = _stage_node(ros_domain, "observer", "-p", "hold_s:=-1.0")
    assert r.returncode == 2, r.stderr[-2000:]
    assert "hold_s" in r.stderr and "invalid parameter" in r.stderr


@pytest.mark.parallel
def test_invalid_telemetry_rate_stops_node_at_startup(ros_domain):
    r = _stage_node(ros_domain, "position", "-p", "telemetry_every:=0")
    assert r.returncode == 2, r.stderr[-2000:]
    assert "telemetry_every" in r.stderr and "invalid parameter" in r.stderr


@pytest.mark.parametrize("layout", ["per-node", "single-process"])
@pytest.mark.parallel
def test_record_holds_every_step_of_the_run(tmp_path, layout, ros_domain):
    """--record: the launcher starts the nodes only once the recorder subscribes, every node waits
    until its outputs have matched the recorder before its first step, and the publishers keep 1 s of
    history while recorded, so the bag holds every step from 0 to the end on every per-step topic
    (header stamp, or t = data[0] of the labelled arrays), in both process layouts. Each process
    layout lost steps before (the controllers' first steps; under load, samples a starved recorder
    had not yet acknowledged)."""
    from ftx8_interfaces_py import topics as tp
    from ftx8_interfaces_py.bag import open_bag

    bag = tmp_path / "run"
    cmd = [sys.executable, str(LAUNCH), "--domain-id", str(ros_domain), "--t-end", "0.5", "--record", str(bag),
           "--quiet"] + (["--single-process"] if layout == "single-process" else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env_for(ros_domain), cwd=str(ROOT))
    assert r.returncode == 0, r.stderr[-3000:]
    assert assert_reads_as_mcap(bag) == open_bag(bag).message_count  # the index reader = mcap's, every topic
    b = open_bag(bag)
    want = set(range(501))
    # status: once per progress period; the run start once per run (lock-step: stamp 0)
    per_step = [t for t in tp.ALL_TOPICS if t != tp.SIM_STATUS and t not in tp.ONCE_TOPICS]
    assert set(per_step) <= set(b.topics), sorted(set(per_step) - set(b.topics))
    starts = [m for _, _, m in b.decoded(topics=[tp.RUN_START])]
    assert [(m.stamp.sec, m.stamp.nanosec, m.frame_id) for m in starts] == [(0, 0, "ftx8_sim")]
    # the simulator may resend step 0 while the chain starts (a repeated stamp), so compare the steps
    # present, not the message count
    for topic in per_step:
        steps = set()
        for _, _, m in b.decoded(topics=[topic]):
            if topic == tp.CLOCK:
                ns = m.clock.sec * 10**9 + m.clock.nanosec
            elif hasattr(m, "header"):
                ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            else:
                ns = m.data[0] * 1e9
            steps.add(round(ns / 10**6))
        assert steps == want, f"{topic}: missing steps {sorted(want - steps)[:10]}, extra {sorted(steps - want)[:10]}"


@pytest.mark.parallel
def test_model_parameter_override_that_the_node_would_ignore_stops_it(ros_domain):
    """Model parameters come from the config files; a differing -p/--params-file value is an error, not
    a value silently shown but not used."""
    r = _stage_node(ros_domain, "observer", "-p", "observer.K_F:=5.0")
    assert r.returncode == 2, r.stderr[-2000:]
    assert "observer.K_F = 5.0 given to the node differs from 1.0 in the config files" in r.stderr


@pytest.mark.parallel
def test_edited_params_file_reaches_the_admittance_node_and_is_refused(tmp_path, ros_domain):
    src = (ROOT / "config" / "control.yaml").read_text()
    assert "Gamma_1: 50.0" in src
    edited = tmp_path / "control.yaml"
    edited.write_text(src.replace("Gamma_1: 50.0", "Gamma_1: 40.0"))
    r = _stage_node(ros_domain, "admittance", "--params-file", str(edited))
    assert r.returncode == 2, r.stderr[-2000:]
    assert "aa.Gamma_1 = 40.0 given to the node differs from 50.0" in r.stderr


@pytest.mark.parallel
def test_a_stalled_recorder_holds_the_lock_step_run_and_loses_nothing(tmp_path, ros_domain):
    """Recorder flow control: the recorder is frozen (SIGSTOP) in the middle of a recorded lock-step
    run and kept frozen until the simulator reports that it holds the run for it (more than 250 steps
    behind); then it resumes. The run ends normally, and the bag holds every step of every stamped
    topic. Without the hold the graph ran on and the recorder's readers dropped what did not fit (and
    this test now waits for a hold that never comes: it times out)."""
    from ftx8_interfaces_py import topics as tp
    from ftx8_interfaces_py.bag import open_bag

    bag, t_end = tmp_path / "stall", 2
    p = start_launch(ros_domain, "--t-end", str(t_end), "--record", str(bag), "--single-process")
    head = []
    rec_pid = None
    try:
        out = subprocess.run(["pgrep", "-f", f"record.py --all --progress -o {bag}"], capture_output=True,
                             text=True).stdout.split()
        t0 = time.monotonic()
        while not out and time.monotonic() - t0 < 60:
            time.sleep(0.05)
            out = subprocess.run(["pgrep", "-f", f"record.py --all --progress -o {bag}"],
                                 capture_output=True, text=True).stdout.split()
        assert out, "recorder not started"
        rec_pid = int(out[0])
        wait_progress(p, 1.0, head)  # the run is under way
        os.kill(rec_pid, signal.SIGSTOP)
        for line in p.stderr:  # frozen until the simulator says it holds the run for the recorder
            head.append(line)
            if "holding for the recorder" in line:
                break
        else:
            raise AssertionError("the run ended without holding for the frozen recorder: " + "".join(head[-20:]))
        os.kill(rec_pid, signal.SIGCONT)
        rc, out, err = reap(p, 240)
    finally:
        if rec_pid is not None:
            try:
                os.kill(rec_pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert rc == 0, ("".join(head) + err)[-3000:]
    b = open_bag(bag)
    want = set(range(t_end * 1000 + 1))
    for topic in (t for t in tp.STAMPED_TOPICS if t not in tp.ONCE_TOPICS):
        steps = set()
        for _, _, m in b.decoded(topics=[topic]):
            st = m.clock if topic == tp.CLOCK else m.header.stamp
            steps.add(round((st.sec * 10**9 + st.nanosec) / 10**6))
        assert steps == want, f"{topic}: missing {len(want - steps)} steps, first {sorted(want - steps)[:5]}"


@pytest.mark.parallel
def test_recorded_run_with_decimated_telemetry_and_clock_ends_without_waiting_for_missing_steps(tmp_path, ros_domain):
    """With --telemetry-every 7 and --clock-every 3 the stamped topics share only every 21st step: the
    simulator's hold for the recorder (lag and end of run) counts in those steps, so the run ends at
    once instead of waiting out recorder_timeout_s for stamps that never come, and the bag has every
    /clock step (multiples of 3) and every telemetry step (multiples of 7)."""
    from ftx8_interfaces_py import topics as tp
    from ftx8_interfaces_py.bag import open_bag

    bag = tmp_path / "dec"
    rc, out, err = run_launch(ros_domain, "--t-end", "0.5", "--record", str(bag), "--telemetry-every", "7",
                              "--clock-every", "3", timeout=120)
    assert rc == 0, err[-3000:]
    # the failure this guards against: a hold on stamps that never come, ended by the recorder
    # timeout ("... no progress on /ftx8/record/progress for 10.0 s; finishing: the bag may lack the
    # last steps"); a hold while a loaded machine's recorder catches up ("holding for the recorder
    # at t = ... (272 steps behind, step)") is the flow control working, and is allowed
    assert "no progress on" not in err and "may lack" not in err, err[-3000:]
    b = open_bag(bag)

    def steps(topic, get):
        return {round((get(m).sec * 10**9 + get(m).nanosec) / 10**6) for _, _, m in b.decoded(topics=[topic])}
    assert steps(tp.CLOCK, lambda m: m.clock) == set(range(0, 501, 3))
    assert steps(tp.CONTACT_FORCE, lambda m: m.header.stamp) == set(range(0, 501, 7))
    assert steps(tp.ODOM, lambda m: m.header.stamp) == set(range(501))


@pytest.mark.parallel
def test_second_graph_on_the_same_domain_is_refused_and_the_first_run_is_undisturbed(tmp_path, ros_domain):
    """Two `launch.py --domain-id N` a few seconds apart used to corrupt each other silently (the
    first run's MAE_a 4.9x a lone run's). Now the second refuses to start (exit 2, naming the running
    graph) and the first completes clean with exactly the lone (batch) run's numbers, contact
    included (fixed admittance with contact brought forward to 3 s: test/helpers/configs.py)."""
    import json

    from ftx8_sim.batch import run
    from helpers.configs import EARLY_T1, early_contact_config
    cfg, t_end = early_contact_config(tmp_path / "cfg"), EARLY_T1 + 1.0
    first = start_launch(ros_domain, "--t-end", str(t_end), "--controller", "fa", "--config-dir", str(cfg),
                         "--json", str(tmp_path / "a.json"))
    seen = wait_progress(first, 0.5)
    second = run_launch(ros_domain, "--t-end", str(t_end), timeout=120)
    rc, out, err = reap(first, 240)
    assert second[0] == 2, second[2][-2000:]
    assert "an ftx8 graph already runs on ROS_DOMAIN_ID=" in second[2] and "(nodes ['/ftx8/" in second[2]
    assert rc == 0, ("".join(seen) + err)[-3000:]
    rec = json.loads((tmp_path / "a.json").read_text())
    assert rec["status"] == "ok" and rec["failsafe_s"] == 0 and not any(rec["rejected"].values())
    ref, _ = run("yb", "fa", 1.0, t_end=t_end, config_dir=cfg)
    assert ref["t_c"][0] > EARLY_T1       # the run compared has contact
    for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
        assert rec[k] == pytest.approx(ref[k], rel=1e-9), k
