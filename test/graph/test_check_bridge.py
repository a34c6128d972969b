"""scripts/check_bridge.py against the stand-in bridge and the bridge template.

Each stand-in fault (``launch.py --bridge --mode free --bridge-fault F``) is named by its check,
whatever the machine's load: ``latency`` stamps every measurement 15 ms before its sample (the
median age on arrival is then >= 15 ms, the contract allows 5), ``drop`` publishes one sample in
three (at most 333/s, the contract asks for 60 % of 1 kHz), ``nan`` a NaN velocity in every 20th
odometry, ``frame`` ROS's map/base_link frame names. With ``none`` every check of the contract's
content passes (types, QoS, monotonic stamps on the system clock, frames, units, limits, finite
values); the timing checks (rate, jitter, latency) are this 2-core machine's capacity under
whatever else runs on it and are printed, not asserted here. With the controllers commanding the
stand-in the checker sends no command (a second rotor_cmd publisher stops a run by design); the
reactions to NaN, out-of-range and lost commands are checked against the template with the plant
as its vehicle and no controllers: bad commands rejected and never applied, then hover, silence,
and the template reports the loss.
"""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from ftx8_control.nodes.bridge_check import CHECKS
from helpers.graph import ROOT, env_for, start_launch, wait_progress

pytestmark = pytest.mark.graph

CHECK = ROOT / "scripts" / "check_bridge.py"
CONTENT = ("types", "qos", "monotonic", "clock", "frames", "units", "limits", "finite", "reaction")
NAMED = {"latency": "latency", "drop": "rate", "nan": "finite", "frame": "frames"}


def _check(domain, *extra):
    r = subprocess.run([sys.executable, str(CHECK), "--domain-id", str(domain), "--duration", "2", *extra],
                       env=env_for(domain), capture_output=True, text=True, timeout=120, cwd=str(ROOT))
    return r, set(re.findall(r"^VIOLATION (\w+):", r.stdout, re.M)), set(re.findall(r"^ok (\w+)$", r.stdout, re.M))


@pytest.mark.parametrize("fault", ["none", "latency", "nan", "drop", "frame"])
def test_checker_passes_the_stand_in_and_names_each_fault(fault, ros_domain):
    p = start_launch(ros_domain, "--bridge", "--mode", "free", "--layout", "single", "--t-end", "60",
                     "--hold-s", "5", "--bridge-fault", fault)
    try:
        wait_progress(p, 0.5)
        r, bad, ok = _check(ros_domain)
        ended = p.poll() is not None  # the stand-in stopped by itself while it was checked
    finally:
        p.send_signal(signal.SIGINT)
        try:
            _out, err = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            _out, err = p.communicate()
    if ended and p.returncode != 0:
        # a machine too starved for the stand-in (its failsafe, named): nothing left to check
        assert "failsafe" in err and "died (exit code 4" in err, err[-3000:]
        return
    assert bad | ok == set(CHECKS), r.stdout
    if fault == "none":
        assert not bad & set(CONTENT), r.stdout
        assert r.returncode == (1 if bad else 0), r.stdout + r.stderr
    else:
        assert NAMED[fault] in bad and r.returncode == 1, r.stdout
        assert NAMED[fault] in r.stderr  # the summary line names it too
    if fault == "frame":
        assert "header.frame_id 'map'" in r.stdout
    assert "command reactions not checked: 1 rotor_cmd publisher(s)" in r.stdout  # the controllers' one


def test_checker_sees_the_template_react_to_lost_commands(ros_domain):
    # the template with the plant as vehicle, armed as soon as the checker's commands are good
    env = env_for(ros_domain)
    p = subprocess.Popen([sys.executable, "-m", "ftx8_control.nodes.bridge_template", "--ros-args", "-r", "__ns:=/ftx8",
                          "-p", "mode:=free", "-p", "arm_on_start:=true",
                          "-p", "vehicle_io:=ftx8_sim.nodes.plant_io:PlantIO"],
                         env=env, cwd=str(ROOT), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        r, bad, ok = _check(ros_domain)
    finally:
        p.send_signal(signal.SIGINT)
        try:
            log, _ = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            log, _ = p.communicate()
    assert "reaction" in ok, r.stdout
    assert "command reactions not checked" not in r.stdout
    assert "armed -> lost" in log, log[-3000:]
    assert not bad & set(CONTENT), r.stdout


def test_bad_arguments_exit_2():
    out_of_range = str(233)  # rcl's ROS_DOMAIN_ID limit is 232; nothing is joined
    r = subprocess.run([sys.executable, str(CHECK), "--domain-id", out_of_range], capture_output=True, text=True)
    assert r.returncode == 2 and "--domain-id" in r.stderr
    # refused before any ROS start, so no domain is joined (the id is only parsed)
    r = subprocess.run([sys.executable, str(CHECK), "--domain-id", out_of_range[:1], "--duration", "0"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--duration" in r.stderr
