"""Replay test: record a lock-step run of the graph (``launch.py``), replay only
the simulator's topics into fresh observer and admittance nodes, and check they reproduce the
recorded wrench estimate and setpoint, stamp by stamp. Also draws --paper from that real bag.

The replay is step-locked (``play.py --step-on /ftx8/record/progress``): each step goes out once the
second recorder has written the nodes' outputs of the previous one, and the recorder is stopped only
after the player has seen the last step written. Nothing depends on the machine's speed (the timed
1x replay lost 241 of 301 stamps on a loaded machine)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import open_bag
from ftx8_sim.bench.bag import wait_for_line

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / step-locked (test/conftest.py)
T_END = 0.3


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def _series(bag, topic, pick):
    from rclpy.serialization import deserialize_message
    from ftx8_interfaces_py.bag import message_class
    cls = message_class(bag.topics[topic].type)
    out = {}
    for _t, _tl, _pt, data in bag.messages([topic]):
        m = deserialize_message(data, cls)
        out[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = pick(m)
    return out


def _wrench(m):
    return np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.z])


def _pose(m):
    p, q = m.pose.position, m.pose.orientation
    return np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w])


def _record_run(bag: Path, domain: int) -> None:
    """Record a lock-step run the way a user does: launch.py --record (the nodes wait for the
    recorder before their first step, so the bag starts at step 0)."""
    r = subprocess.run([PY, str(ROOT / "scripts/launch.py"), "--t-end", str(T_END), "--domain-id", str(domain),
                        "--record", str(bag), "--quiet"], capture_output=True, text=True, timeout=300,
                       env=_env(domain))
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory, ros_domains):
    """A bag of a whole lock-step run, every step from 0 (launch.py --record holds every step: no
    retry, test_launch.py checks that on its own)."""
    tmp = tmp_path_factory.mktemp("replay")
    bag = tmp / "run"
    _record_run(bag, ros_domains())
    return tmp, bag


@pytest.mark.timeout(400)
def test_replay_sim_topics_reproduces_estimate_and_setpoint(recorded_run, ros_domain):
    tmp, bag_path = recorded_run
    bag = open_bag(bag_path)
    n_steps = int(round(T_END / 1e-3)) + 1
    for t in (tp.ODOM, tp.ROTOR_SPEED, tp.CLOCK, tp.WRENCH_ESTIMATE, tp.SETPOINT_POSE):
        assert bag.topics[t].count >= n_steps, f"{t}: {bag.topics[t].count} messages"
    params = tmp / "run.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(
        scenario="yb", controller="aa", alpha=1.0, t_end=T_END, config_dir="", mode="lockstep",
        use_sim_time=True)}}))
    ros = ["--ros-args", "--params-file", str(params), "-r", f"__ns:={tp.NAMESPACE}"]  # the bag's names
    env = _env(ros_domain)
    out_bag = tmp / "replayed"
    procs = []
    logs = {}
    try:
        rec = subprocess.Popen([PY, str(ROOT / "scripts/record.py"), tp.WRENCH_ESTIMATE, tp.SETPOINT_POSE,
                                "--progress", "-o", str(out_bag)], env=env, stderr=subprocess.PIPE)
        procs.append(rec)
        assert wait_for_line(rec, "[record] writing", 30)  # subscribed to both (ftx8 topic map)
        for stage in ("observer", "admittance"):
            logs[stage] = open(tmp / f"{stage}.log", "w")
            procs.append(subprocess.Popen([PY, "-m", "ftx8_control.nodes.stages", stage, *ros], env=env,
                                          stdout=logs[stage], stderr=subprocess.STDOUT))
        # --wait-subscribers: the nodes' subscriptions match the player; --step-on: step k + 1 goes out
        # once the recorder has written both outputs of step k, so a first step that the nodes send
        # before their publishers match the recorder stalls the replay (an error after 60 s) instead of
        # passing unnoticed, and the player returns only once the last step is in the recorder
        play = subprocess.run([PY, str(ROOT / "scripts/play.py"), str(bag_path), "--topics", tp.ODOM,
                               tp.ROTOR_SPEED, tp.CLOCK, "--wait-subscribers", "60", "--delay", "0",
                               "--step-on", tp.RECORD_PROGRESS, "--step-timeout", "60", "--stats"],
                              env=env, capture_output=True, text=True, timeout=600)
        if play.returncode != 0:
            for f in logs.values():
                f.flush()
            pytest.fail(f"play.py exit {play.returncode}: {play.stderr[-1500:]}\n" + "\n".join(
                f"--- {name}:\n" + (tmp / f"{name}.log").read_text()[-2500:] for name in logs))
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    replayed = open_bag(out_bag)
    for topic, pick in ((tp.WRENCH_ESTIMATE, _wrench), (tp.SETPOINT_POSE, _pose)):
        want = _series(bag, topic, pick)
        got = _series(replayed, topic, pick)
        common = sorted(set(want) & set(got))
        assert len(common) == len(want) >= n_steps, f"{topic}: {len(common)} of {len(want)} stamps replayed"
        err = max(np.max(np.abs(want[k] - got[k])) for k in common)
        scale = max(np.max(np.abs(want[k])) for k in common)
        assert err <= 1e-12 * max(1.0, scale), f"{topic}: replay differs by {err}"


@pytest.mark.timeout(120)
def test_paper_figures_from_the_recorded_run(recorded_run):
    tmp, bag_path = recorded_run
    r = subprocess.run([PY, str(ROOT / "scripts/plot.py"), str(bag_path), "--paper", "-o", str(tmp / "figs")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "run (yb, aa, alpha=1)" in r.stdout
    assert sorted(p.name for p in (tmp / "figs").iterdir()) == sorted(  # PNG and vector PDF each
        f"{s}.{e}" for s in ("fig4_yb_positions", "fig5_yb_axis_position", "fig6_yb_deformation", "fig7_yb_force")
        for e in ("png", "pdf"))
