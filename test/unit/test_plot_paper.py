"""plot.py --paper and the bag -> log-dict conversion, on a bag written the way the simulator and the
admittance node publish (ftx8_interfaces_py.conversions), from known analytic signals."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py import conversions as cv, topics as tp
from ftx8_interfaces_py.bag import BagError, BagWriter, open_bag
from ftx8_interfaces_py.bag.series import run_log

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
from plot import plot_paper  # noqa: E402
QOS = {"history": "keep_last", "depth": 50, "reliability": "reliable", "durability": "volatile"}


def _signals(case: str, n=801, t_end=40.0):
    t = np.linspace(0.0, t_end, n)
    a_n = np.tile([0.0, 1.0, 0.0] if case == "yb" else [0.0, 0.0, 1.0], (n, 1))
    p_n = np.column_stack([np.sin(0.1 * t), 0.02 * t, -1.0 - 0.01 * t])
    r = np.column_stack([p_n + 0.01, 0.1 * np.sin(0.05 * t)])
    q_sp = np.column_stack([p_n - 0.02, 0.1 * np.cos(0.05 * t)])
    contact = (t > 10) & (t < 36)
    f_T_n = a_n * np.where(contact, -5.0 * np.sin(0.2 * t) ** 2, 0.0)[:, None]
    xi = np.column_stack([0.001 * t, -0.002 * t, 0.0005 * np.cos(t)])
    s = 0.01 * t
    delta = np.where(contact, 0.003, 0.0)
    return dict(t=t, p_n=p_n, r=r, q_sp=q_sp, f_T_n=f_T_n, xi=xi, a_n=a_n, s=s, delta=delta)


def _write_run(path: Path, log: dict):
    from rclpy.serialization import serialize_message as ser
    with BagWriter(path) as w:
        for topic in (tp.ODOM, tp.SETPOINT_POSE, tp.REFERENCE_POSE, tp.CONTACT_FORCE, tp.BEAM_TIP, tp.CONTACT_STATE):
            w.add_topic(topic, tp.TOPIC_TYPES[topic], [QOS])
        labels = ("t", "s", "s_dot", "delta", "delta_dot", "a_n_x", "a_n_y", "a_n_z")
        wall0 = 1_700_000_000_000_000_000
        for k, tk in enumerate(log["t"]):
            t_ns = int(round(tk * 1e9))
            wall = wall0 + 3 * t_ns  # the graph ran at 1/3 real time: log time is not sim time
            msgs = [
                (tp.ODOM, cv.odom_msg(t_ns, log["p_n"][k], (1.0, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(3))),
                (tp.SETPOINT_POSE, cv.pose4_msg(t_ns, log["q_sp"][k])),
                (tp.REFERENCE_POSE, cv.pose4_msg(t_ns, log["r"][k])),
                (tp.CONTACT_FORCE, cv.wrench_msg(t_ns, tp.FRAME_NED, log["f_T_n"][k], np.zeros(3))),
                (tp.BEAM_TIP, cv.tip_msg(t_ns, log["xi"][k], np.zeros(3))),
                (tp.CONTACT_STATE, cv.labelled_msg(labels, [tk, log["s"][k], 0.0, log["delta"][k], 0.0,
                                                            *log["a_n"][k]])),
            ]
            for i, (topic, m) in enumerate(msgs):
                w.write(topic, ser(m), wall + i)


@pytest.fixture(scope="module")
def yb_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("paper") / "yb_run"
    log = _signals("yb")
    _write_run(path, log)
    return path, log


def test_run_log_reproduces_the_published_signals(yb_bag):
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
    _write_run(path, _signals("zb", n=201))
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
