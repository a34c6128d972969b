"""The MuJoCo world behind the bridge plug, free-running on real DDS: the hardware-bridge template
with ``ftx8_sim.mujoco.io:MujocoIO`` as its vehicle passes scripts/check_bridge.py's content checks
and reacts to NaN, out-of-range and lost commands as with our plant (test_check_bridge.py), and ends
clean on SIGINT. The timing checks are the machine's capacity: printed by the checker, not asserted.
"""
import os
import re
import signal
import subprocess
import sys

import pytest

import mujoco  # noqa: E402,F401  (pinned in requirements.txt: missing, the tests fail rather than skip)

from helpers.graph import ROOT, env_for  # noqa: E402

pytestmark = pytest.mark.graph

CHECK = ROOT / "scripts" / "check_bridge.py"
CONTENT = ("types", "qos", "monotonic", "clock", "frames", "units", "limits", "finite", "reaction")


@pytest.mark.parametrize("beam", ["tip", "elastic"])
def test_template_flies_mujoco_through_the_plug(ros_domain, beam):
    env = dict(env_for(ros_domain), FTX8_MUJOCO_BEAM=beam)
    p = subprocess.Popen([sys.executable, "-m", "ftx8_control.nodes.bridge_template", "--ros-args", "-r", "__ns:=/ftx8",
                          "-p", "mode:=free", "-p", "arm_on_start:=true",
                          "-p", "vehicle_io:=ftx8_sim.mujoco.io:MujocoIO"],
                         env=env, cwd=str(ROOT), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        r = subprocess.run([sys.executable, str(CHECK), "--domain-id", str(ros_domain), "--duration", "2"],
                           env=env_for(ros_domain), capture_output=True, text=True, timeout=180, cwd=str(ROOT))
    finally:
        p.send_signal(signal.SIGINT)
        try:
            log, _ = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            log, _ = p.communicate()
    bad = set(re.findall(r"^VIOLATION (\w+):", r.stdout, re.M))
    ok = set(re.findall(r"^ok (\w+)$", r.stdout, re.M))
    assert "reaction" in ok, r.stdout + log[-3000:]
    assert "armed -> lost" in log, log[-3000:]
    assert not bad & set(CONTENT), r.stdout
    assert p.returncode in (0, -signal.SIGINT), log[-3000:]
