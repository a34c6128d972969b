"""Hardware-bridge boundary: a stand-in bridge (3 steps of latency, sensor noise) replaces the
simulator; the controller nodes run unchanged and still fly the approach."""
import numpy as np
import pytest

from ftx8_sim.batch import run
from helpers.graph import run_launch

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / step-locked (test/conftest.py)


def test_stand_in_bridge_replaces_simulator_controllers_unchanged(tmp_path, ros_domain):
    t_end = 1.0
    rc, out, err = run_launch(ros_domain, "--bridge", "--t-end", str(t_end), "--log", str(tmp_path / "b.npz"),
                              "--quiet", timeout=120)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "b.npz")
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end)
    assert g["t"].shape == b["t"].shape
    # the noise and latency are really there: the trajectory is not the simulator's
    assert np.max(np.abs(g["p_n"] - b["p_n"])) > 1e-6
    # and the unchanged controllers still hold the vehicle near the setpoint (within 0.1 m)
    assert np.all(np.isfinite(g["p_n"]))
    assert np.max(np.linalg.norm(g["p_n"] - g["q_sp"][:, :3], axis=1)) < 0.1
