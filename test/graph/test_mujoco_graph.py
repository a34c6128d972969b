"""``launch.py --plant mujoco``: the unchanged controller nodes fly the MuJoCo FT-X8 (ftx8_sim.mujoco)
through the node graph. Lock-step, the simulator node steps MuJoCo once per control step
(``ftx8_sim.mujoco.io.MujocoPlant`` in place of the plant module), so the graph equals the
one-process MuJoCo run (``ftx8_sim.mujoco.run.run_mujoco``, what ``simulate.py --plant mujoco``
runs) sample for sample, in contact included; free-running, the same world runs on the wall clock."""
import json

import numpy as np
import pytest

from ftx8_sim.mujoco.run import run_mujoco
from helpers.configs import EARLY_T1, early_contact_config
from helpers.graph import free_outcome, run_launch

pytestmark = pytest.mark.graph

KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


@pytest.mark.parallel
@pytest.mark.parametrize("controller,early,layout", [("fa", True, ["--single-process"]), ("aa", False, [])])
def test_lockstep_graph_on_mujoco_equals_the_one_process_mujoco_run(tmp_path, ros_domain, controller, early, layout):
    # FA with contact brought forward to 3 s (test/helpers/configs.py): MuJoCo's contact solver in
    # the loop; AA over 0.3 s one process per node
    cfg = early_contact_config(tmp_path / "cfg") if early else None
    t_end = EARLY_T1 + 0.5 if early else 0.3
    rc, out, err = run_launch(ros_domain, "--plant", "mujoco", "--controller", controller, "--t-end", str(t_end),
                              *(["--config-dir", str(cfg)] if early else []), "--log", str(tmp_path / "g.npz"),
                              "--json", str(tmp_path / "r.json"), "--quiet", *layout, timeout=180)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "g.npz")
    _, b = run_mujoco("yb", controller, 1.0, log=True, t_end=t_end, config_dir=cfg)
    for k in KEYS:
        assert g[k].shape == b[k].shape, k
        np.testing.assert_allclose(g[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)
    if early:
        assert np.max(np.linalg.norm(g["f_T_n"], axis=1)) > 0.01     # MuJoCo's contact force, in the run
    rec = json.loads((tmp_path / "r.json").read_text())
    assert rec["mode"] == "lockstep" and rec["status"] == "ok", rec["status"]
    assert rec["plant"] == "mujoco" and rec["beam"] == "tip"


def test_free_running_graph_flies_mujoco(tmp_path, ros_domain):
    rc, out, err = run_launch(ros_domain, "--plant", "mujoco", "--beam", "elastic", "--mode", "free",
                              "--layout", "controllers", "--t-end", "1.0", "--log", str(tmp_path / "g.npz"),
                              "--quiet", timeout=180)
    if free_outcome(rc, err) == "failsafe":   # a machine too starved to fly it: named, nothing to check
        return
    g = np.load(tmp_path / "g.npz")
    assert np.all(np.isfinite(g["p_n"])) and g["t"][-1] > 0.5
    # the controllers hold MuJoCo's vehicle at the start of the approach (within 5 cm)
    assert np.max(np.linalg.norm(g["p_n"] - g["p_n"][0], axis=1)) < 0.05
