"""The identification scenario ``sysid`` through the node graph (real rclpy, real DDS).

``launch.py --scenario sysid``: the admittance node flies the excitation reference
(``ftx8_control.excitation``, read from the run's reference file) instead of the approach, so the
lock-step graph equals the batch runner's ``sysid`` run sample for sample, as ``test_graph.py``
checks for y_b and z_b; and a recorded ``sysid`` bag is read by ``scripts/identify.py``'s loader
(``ftx8_sim.sysid.data.read_bag``) with every bridge topic at every step.
"""
import numpy as np
import pytest

from ftx8_interfaces_py.config import default_config_dir
from ftx8_interfaces_py.config.edit import override_config
from ftx8_sim.batch import run
from ftx8_sim.scenario import load_scenario
from helpers.graph import run_launch

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step only (test/conftest.py)

KEYS = ("t", "p_n", "q_sp", "a_n")
CFG = default_config_dir("ftx8_sim")


def _early_steps(tmp_path):
    """A copy of config/ whose sysid excitation begins its first x move at 0.25 s (climb 0.2 s, hover
    0.05 s), so a short run covers the climb's end and the start of a per-axis move."""
    ex = "scenarios/sysid.yaml:/**.excitation."
    return override_config(CFG, tmp_path / "early", {ex + "T_climb": 0.2, ex + "T_hover": 0.05,
                                                     "scenarios/sysid.yaml:/**.scenario.T_approach": 0.2})


@pytest.mark.parametrize("early,mode", [(False, []), (True, ["--single-process"])])
def test_sysid_lockstep_equals_batch_sample_for_sample(tmp_path, ros_domain, early, mode):
    t_end = 0.5
    cfg = _early_steps(tmp_path) if early else None
    extra = ["--config-dir", str(cfg)] if cfg else []
    rc, out, err = run_launch(ros_domain, "--scenario", "sysid", "--t-end", str(t_end), *extra,
                              "--log", str(tmp_path / "g.npz"), "--quiet", *mode, timeout=90)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "g.npz")
    _, b = run("sysid", "aa", None, log=True, config_dir=cfg, t_end=t_end)
    for k in KEYS:
        assert g[k].shape == b[k].shape, k
        np.testing.assert_allclose(g[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)
    ex = load_scenario("sysid", config_dir=cfg).excitation
    # the setpoint follows the excitation, not the approach to the beam tip p_T0 = [5, 5, -1]
    assert np.max(np.abs(b["r"][:, 0:3] - np.array(ex.p_hover))) <= np.max(np.abs(np.array(ex.p_hover)))
    if early:   # the x channel has left the hover point: a per-axis move is inside the run
        x_moves = b["r"][b["t"] > ex.T_climb + ex.T_hover, 0]
        assert np.max(np.abs(x_moves - ex.p_hover[0])) > 1e-3
    assert "the sysid scenario" in out


def test_recorded_sysid_bag_is_read_by_identify(tmp_path, ros_domain):
    """``launch.py --scenario sysid --record BAG``: ``read_bag`` (identify.py's loader) finds
    /ftx8/odom, /ftx8/rotor_speed and /ftx8/rotor_cmd on the 1-ms grid of the run, and they are the
    batch runner's measurement and rotor commands at the same samples (no identification: the
    loader needs 2 s of flight, the fit much more)."""
    from ftx8_sim.sysid import data

    t_end = 2.2
    bag = tmp_path / "bag"
    rc, out, err = run_launch(ros_domain, "--scenario", "sysid", "--t-end", str(t_end), "--record", str(bag),
                              "--single-process", "--quiet", timeout=150)
    assert rc == 0, err[-3000:]
    d = data.read_bag(bag)
    assert d.dt == pytest.approx(1e-3, rel=1e-12) and d.max_gap_s == pytest.approx(1e-3, rel=1e-9)
    k = np.rint(d.t / 1e-3).astype(int)
    np.testing.assert_allclose(d.t, k * 1e-3, atol=1e-12)
    assert k[0] == 0 and k[-1] >= int(round(t_end / 1e-3)) - 1 and np.all(np.diff(k) == 1)
    _, b = run("sysid", "aa", None, log=True, t_end=t_end)
    np.testing.assert_allclose(d.w_cmd, b["omega_cmd"][k], rtol=1e-12)
    np.testing.assert_allclose(d.w, b["w_meas"][k], rtol=1e-12)
    np.testing.assert_allclose(d.p_n, b["p_meas"][k], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d.omega_b, b["omega_b"][k], rtol=1e-12, atol=1e-15)
