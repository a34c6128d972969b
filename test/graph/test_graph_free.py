"""Free-running mode (wall clock) in one process: what the code guarantees whatever the machine's load.

How well a starved 2-core machine flies free-running is a capacity figure (scripts/bench/bench_graph.py
prints it); these tests assert what holds at any speed:
- the run ends by itself, either complete (exit 0, record and log written) or in a failsafe that is
  named (the simulator's exit code 4, reported by the launcher), never hanging or exiting 0 silently;
- a complete run passes no NaN: every logged state is finite, every setpoint after the first is;
- real time the simulator could not keep is detected, counted (the record's ``slips``) and reported
  on stderr: a whole-process stall of 0.3 s (SIGSTOP) is at least one slip at any speed, since the
  simulator catches up at most 50 ms; a slower machine only makes the stall longer;
- it is not secretly lock-step: the timers' phase makes the flight differ from the batch run.
"""
import json
import re
import os
import signal
import time

import numpy as np
import pytest

from ftx8_sim.batch import run
from helpers.graph import free_outcome, reap, start_launch, wait_children, wait_progress

pytestmark = pytest.mark.graph


_outcome = free_outcome


def _stalled_run(ros_domain, n_proc, pick, stop_s, *args):
    """Start a free-running launch with ``args``; once it flies, stop the process ``pick(kids)``
    (of its ``n_proc`` children) for ``stop_s`` (SIGSTOP/SIGCONT: the stall only grows under
    load); return ``(rc, out, err)`` with every stderr line."""
    from helpers.graph import cmdline
    p = start_launch(ros_domain, "--mode", "free", *args)
    seen = []
    try:
        kids = wait_children(p, n_proc)
        pid = pick(kids, cmdline)
        assert pid is not None, [cmdline(k) for k in kids]
        wait_progress(p, 0.5, seen)  # flying on the wall clock
        os.kill(pid, signal.SIGSTOP)
        time.sleep(stop_s)
        os.kill(pid, signal.SIGCONT)
        rc, out, err = reap(p, 120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    return rc, out, "".join(seen) + err


def _only(kids, _cmdline):
    (pid,) = kids
    return pid


def test_free_running_stall_is_counted_and_reported_and_nothing_non_finite_passes(tmp_path, ros_domain):
    t_end = 3.0
    # --hold-s 2: the controllers, stalled with the simulator, then see odometry 0.3 s old; with the
    # default 0.1 s hold they would spend a moment in their failsafe (test below), which this test
    # keeps out of its exact checks
    rc, out, err = _stalled_run(ros_domain, 1, _only, 0.3, "--single-process", "--t-end", str(t_end), "--hold-s",
                                "2.0", "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"))
    if _outcome(rc, err) == "failsafe":
        return  # named and non-zero: the guarantee for a machine too starved to hold even 2 s
    rec = json.loads((tmp_path / "f.json").read_text())
    assert rec["mode"] == "free" and rec["sim_s"] == pytest.approx(t_end)
    assert rec["slips"] >= 1, rec
    assert rc == 3 and rec["status"] != "ok" and "slips" in rec["status"], (rc, rec)  # not clean, said so
    # the real-time factor counts the dropped time (it used to read 1.000 after a stall)
    assert rec["rtf"] < 1.0 and rec["wall_s"] > t_end, rec
    assert "RUN NOT CLEAN" in out
    assert "free-running: simulator" in err and "behind the wall clock; dropping" in err, err[-3000:]
    assert f"slips {rec['slips']} (real time dropped)" in out
    g = np.load(tmp_path / "f.npz")
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end)
    assert g["t"].shape == b["t"].shape  # every step of the scenario was simulated (and logged)
    for k in ("p_n", "f_T_n", "xi", "a_n"):
        assert np.all(np.isfinite(g[k])), k
    q_sp = g["q_sp"]
    first = int(np.argmax(np.all(np.isfinite(q_sp), axis=1)))  # NaN = no setpoint received yet
    assert np.all(np.isfinite(q_sp[first:]))
    assert np.max(np.abs(g["p_n"] - b["p_n"])) > 1e-6  # free-running, not lock-step



def test_a_stall_of_the_simulators_own_process_is_a_slip_not_a_lost_command(tmp_path, ros_domain):
    """With the default 0.1 s hold, a 0.3 s stall of the whole single process (simulator and
    controllers, SIGSTOP) used to end the run in the simulator's failsafe: on resuming, the command
    it held answered its last measurement, published 0.3 s before, and counted as 0.3 s old. The
    simulator now ages its command from the first measurement the controllers have not answered
    (timing.answer_age_now_ns), so its own stall is counted as its slip and the run completes, not
    clean (exit 3: slips, and the controllers' failsafe time after seeing 0.3 s old odometry)."""
    t_end = 3.0
    rc, out, err = _stalled_run(ros_domain, 1, _only, 0.3, "--single-process", "--t-end", str(t_end),
                                "--json", str(tmp_path / "f.json"))
    assert "died (exit code 4" not in err, err[-3000:]
    assert rc == 3, (rc, err[-3000:])
    rec = json.loads((tmp_path / "f.json").read_text())
    assert rec["sim_slips"] >= 1 and rec["slips"] >= 1 and "slips" in rec["status"], rec
    assert rec["sim_s"] == pytest.approx(t_end)


def test_a_stalled_stage_is_met_by_the_controllers_failsafe_before_the_plant_stops(tmp_path, ros_domain):
    """One process per node; the observer's process stopped for 0.2 s (SIGSTOP): the chain behind it
    has no trigger, and each stage steps on its fallback timer with its failsafe reaction after
    max_age_s + hold_s (0.12 s) plus its 10 ms watchdog, which keeps rotor commands coming. The
    plant's own loss-of-command reaction comes only after max_age_s + hold_s + command_grace_s
    (0.37 s): before the grace it stopped at 0.12 s, first, and the controllers' failsafe reactions never reached it. The run
    completes, not clean, the failsafe time in its record (degrading safely, not a cascade)."""
    t_end = 3.0

    def observer(kids, cmdline):
        return next((k for k in kids if "ftx8_control.nodes.stages observer" in cmdline(k)), None)
    rc, out, err = _stalled_run(ros_domain, 5, observer, 0.2, "--layout", "per-node", "--t-end", str(t_end),
                                "--json", str(tmp_path / "f.json"))
    assert "died (exit code 4" not in err, err[-3000:]
    assert rc == 3, (rc, err[-3000:])
    rec = json.loads((tmp_path / "f.json").read_text())
    assert rec["failsafe_s"] > 0 and "failsafe" in rec["status"], rec
    assert "stepping on the clock" in err  # a stage behind the observer flew its failsafe reaction
    assert rec["command_loss_reaction"] == "none", rec   # the controllers' failsafe reached the plant first


def test_bench_graph_free_mode_alternates_schedulers_and_counts_clean_runs(tmp_path, ros_domain):
    """scripts/bench/bench_graph.py --mode free, its main path: the lock-step reference, then each run of
    each variant (--ab-rt: the fair scheduler and --rt-priority P, alternated), the record of every
    run in --json ({variant layout: [record per run]}) and the clean-run count. Whether the runs
    are clean is the machine's capacity: printed, not asserted."""
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    from ftx8_sim.launcher.args import rt_problem
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = tmp_path / "b.json"
    ab = [] if rt_problem(5) else ["--ab-rt", "5"]
    r = subprocess.run([sys.executable, str(root / "scripts/bench/bench_graph.py"), "--mode", "free", "--t-end", "0.5",
                        "--layouts", "single", "--json", str(out), "--logs", str(tmp_path / "logs"), *ab],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "lock-step reference: MAE_a" in r.stdout, r.stdout[-3000:]
    res = json.loads(out.read_text())
    keys = ["fair single", "fifo5 single"] if ab else ["single"]
    assert list(res) == keys, list(res)
    for k in keys:
        (m,) = res[k]
        assert "exit" in m
        if "loops" in m:  # a complete run (not a named failsafe on a starved machine)
            assert m["mode"] == "free" and set(m["loops"]) == {"ftx8_sim", "observer", "admittance", "position",
                                                               "attitude"}
            fifo = [s["realtime"] for s in m["sched"].values()]
            assert all(len(x) == (1 if k.startswith("fifo") else 0) for x in fifo), (k, m["sched"])
            log = np.load(tmp_path / "logs" / f"{k.replace(' ', '_')}0.npz")   # --logs keeps the run's series
            assert log["t"][0] == 0.0 and len(log["t"]) > 100
        assert re.search(rf"^  {k}\s+\d of 1; slips per run .*; clean and within 25%: \d of 1$", r.stdout,
                         re.M), r.stdout[-2000:]
