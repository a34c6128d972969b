"""plot.py --paper and the bag -> log-dict conversion, on a bag written the way the simulator and the
admittance node publish (ftx8_interfaces_py.conversions), from known analytic signals."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import BagError, BagWriter, open_bag
from ftx8_interfaces_py.bag.series import run_log

from ftx8_sim.figures import plot_paper
from helpers.run_bag import QOS, run_signals, write_run_bag

ROOT = Path(__file__).resolve().parents[2]
@pytest.fixture(scope="module")
def yb_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("paper") / "yb_run"
    log = run_signals("yb")
    write_run_bag(path, log)
    return path, log


def test_run_log_reproduces_the_publishedrun_signals(yb_bag):
    path, log = yb_bag
    got = run_log(open_bag(path))
    np.testing.assert_allclose(got["t"], log["t"], atol=1e-9)
    for key in ("p_n", "q_sp", "r", "f_T_n", "xi", "a_n", "s", "delta"):
        np.testing.assert_allclose(got[key], log[key], atol=1e-9, err_msg=key)


def test_plot_paper_draws_the_figures_the_run_supports(yb_bag, tmp_path):
    path, _log = yb_bag
    out = tmp_path / "figs"
    r = subprocess.run([sys.executable, str(ROOT / "scripts/plot.py"), str(path), "--paper", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    # y_b, AA (the default controller), alpha 1: Fig. 4 and Figs. 5-7, PNG and vector PDF; no z_b figures
    assert names == sorted(f"{s}.{e}" for s in ("fig4_yb_positions", "fig5_yb_axis_position",
                                               "fig6_yb_deformation", "fig7_yb_force") for e in ("png", "pdf"))
    assert "(yb, aa, alpha=1)" in r.stdout and "fig5_yb_axis_position.png" in r.stdout
    _case, ctrl, _alpha, paths = plot_paper(path, tmp_path / "fa", controller="fa")
    assert ctrl == "fa" and paths and not any("fig4" in p.name for p in paths)  # Fig. 4: AA run only


def test_zb_case_detected_from_the_arm_axis(tmp_path):
    path = tmp_path / "zb_run"
    write_run_bag(path, run_signals("zb", n=201))
    case, _ctrl, _alpha, _paths = plot_paper(path, tmp_path / "f")
    assert case == "zb"
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == sorted(
        f"{s}.{e}" for s in ("fig10_zb_deformation", "fig11_zb_force", "fig8_zb_setup", "fig9_zb_axis_position")
        for e in ("png", "pdf"))


def test_a_bag_that_is_not_a_run(tmp_path):
    path = tmp_path / "other"
    with BagWriter(path) as w:
        w.add_topic(tp.ODOM, tp.TOPIC_TYPES[tp.ODOM], [QOS])
    with pytest.raises(BagError, match=r"not a recorded ftx8 run.*/ftx8/setpoint/pose"):
        run_log(open_bag(path))
    r = subprocess.run([sys.executable, str(ROOT / "scripts/plot.py"), str(path), "--paper", "-o",
                        str(tmp_path / "f")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and not (tmp_path / "f").exists()
