"""Lock-step node graph (real rclpy, real DDS) against the batch runner, both process modes.

The time series the metrics use (t, p_n, q_sp, f_T_n, xi, a_n) must equal the batch run's sample for
sample (the graph calls the same step functions with the same inputs). One run per case goes past
T1 = 10 s so that contact is included and the metrics themselves are compared (1e-9 relative).
"""
import json
import math

import numpy as np
import pytest

from ftx8_sim.batch import run
from helpers.graph import run_launch

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / start-up only (test/conftest.py)

KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


@pytest.mark.parametrize("case,controller,mode", [
    ("yb", "aa", []),
    ("zb", "fa", ["--single-process"]),
])
def test_short_lockstep_run_equals_batch_sample_for_sample(tmp_path, case, controller, mode, ros_domain):
    t_end = 0.4
    rc, out, err = run_launch(ros_domain, "--scenario", case, "--controller", controller, "--t-end", str(t_end),
                              "--log", str(tmp_path / "g.npz"), "--quiet", *mode, timeout=90)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "g.npz")
    _, b = run(case, controller, 1.0, log=True, t_end=t_end)
    for k in KEYS:
        assert g[k].shape == b[k].shape, k
        np.testing.assert_allclose(g[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)
    assert "real-time factor" in out


@pytest.mark.parametrize("case,early", [("yb", False), ("zb", True)])
def test_lockstep_metrics_with_contact_equal_batch(tmp_path, case, early, ros_domain):
    # y_b: the paper's timing (contact after T1 = 10 s as s(t) ramps; 11 s makes T_c non-empty);
    # z_b: contact brought forward to 3 s (test/helpers/configs.py), 0.3 s of it
    from helpers.configs import EARLY_T1, early_contact_config
    cfg = early_contact_config(tmp_path / "cfg") if early else None
    t_end = EARLY_T1 + 0.3 if early else 11.0
    rc, out, err = run_launch(ros_domain, "--scenario", case, "--controller", "aa", "--t-end", str(t_end),
                              *(["--config-dir", str(cfg)] if early else []),
                              "--json", str(tmp_path / "r.json"), "--single-process", "--quiet", timeout=170)
    assert rc == 0, err[-3000:]
    rec = json.loads((tmp_path / "r.json").read_text())
    ref, _ = run(case, "aa", 1.0, t_end=t_end, config_dir=cfg)
    assert set(ref) <= set(rec) and rec["mode"] == "lockstep" and rec["slips"] == 0
    for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
        assert math.isfinite(ref[k]) and ref[k] > 0, (k, ref[k])
        assert rec[k] == pytest.approx(ref[k], rel=1e-9, abs=0), k
    assert rec["t_c"] == pytest.approx(ref["t_c"], rel=1e-12)


def test_plant_config_dir_reaches_the_plant_only(tmp_path, ros_domain):
    """``launch.py --plant-config-dir DIR``: the simulator flies a plant 13 % heavier than the
    controllers' model, sample for sample as the batch runner's ``plant_config_dir`` does (the
    controllers keep the repository's config), and not as the nominal plant."""
    from ftx8_control.vehicle import VehicleParams
    from ftx8_interfaces_py.config import default_config_dir, load_section
    from ftx8_interfaces_py.config.edit import override_config

    cfg = default_config_dir("ftx8_sim")
    mass = load_section(cfg / "vehicle.yaml", VehicleParams, "vehicle").mass
    heavy = override_config(cfg, tmp_path / "heavy", {"vehicle.yaml:/**.vehicle.mass": mass * 1.13})
    t_end = 0.4
    rc, out, err = run_launch(ros_domain, "--t-end", str(t_end), "--plant-config-dir", str(heavy), "--single-process",
                              "--log", str(tmp_path / "g.npz"), "--quiet", timeout=90)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "g.npz")
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end, plant_config_dir=heavy)
    _, nominal = run("yb", "aa", 1.0, log=True, t_end=t_end)
    for k in KEYS:
        np.testing.assert_allclose(g[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)
    assert np.max(np.abs(g["p_n"] - nominal["p_n"])) > 1e-6   # another plant than the nominal one
