"""Publication-grade figures: the file format follows the extension, the paper figures have their
panels, mathtext labels, nothing clipped at the border, legends clear of the data."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers.run_bag import run_signals, write_run_bag

ROOT = Path(__file__).resolve().parents[2]

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


def _format_ok(path: Path) -> bool:
    head = path.read_bytes()[:400]
    ext = path.suffix[1:]
    return head.startswith(MAGIC[ext]) and (ext != "svg" or b"<svg" in head)


@pytest.fixture(scope="module")
def runs():
    return {("yb", "aa", 1.0): run_signals("yb"), ("yb", "fa", 1.0): run_signals("yb"),
            ("zb", "aa", 1.0): run_signals("zb"), ("zb", "fa", 1.0): run_signals("zb")}


def test_paper_figures_in_every_format_with_their_panels(runs, tmp_path):
    from ftx8_sim.figures import PANELS, paper_figures
    paths = paper_figures(runs, tmp_path, formats=("png", "pdf", "svg"))
    assert {p.name for p in paths} == {f"{s}.{e}" for s in PANELS for e in ("png", "pdf", "svg")}
    for p in paths:
        assert _format_ok(p), p
    for stem, n in PANELS.items():
        svg = (tmp_path / f"{stem}.svg").read_text()
        assert svg.count('<g id="axes_') == n, stem
        assert "$" in svg, f"{stem}: no mathtext label"
    force = (tmp_path / "fig7_yb_force.svg").read_text()
    assert r"$\hat{a}_n^\top f_{T,n}$" in force


def test_nothing_clipped_and_legends_clear_of_the_data(runs, tmp_path):
    from ftx8_sim.figures import PANELS, build_figures, paper_figures
    import matplotlib.image as mpimg
    figs = build_figures(runs)
    assert set(figs) == set(PANELS)
    for stem, fig in figs.items():
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        box = fig.bbox
        axes = [ax for ax in fig.axes if ax.has_data()]
        assert len(axes) == PANELS[stem], stem
        artists = [fig._suptitle, *fig.legends] + [t for ax in axes for t in
                                                     (ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts)]
        for a in artists:
            if a is None or not a.get_visible() or (hasattr(a, "get_text") and not a.get_text()):
                continue
            e = a.get_window_extent(r)
            assert e.x0 >= box.x0 - 0.5 and e.y0 >= box.y0 - 0.5 and e.x1 <= box.x1 + 0.5 \
                and e.y1 <= box.y1 + 0.5, f"{stem}: {a} clipped ({e} outside {box})"
        assert fig.legends, f"{stem}: no legend"
        for leg in fig.legends:
            le = leg.get_window_extent(r)
            for ax in axes:
                assert not le.overlaps(ax.get_window_extent(r)), f"{stem}: legend over a panel"
    # and the written PNGs have a white border: nothing runs off the page
    for p in paper_figures(runs, tmp_path, formats=("png",)):
        img = mpimg.imread(p)[..., :3]
        border = np.concatenate([img[:2].reshape(-1, 3), img[-2:].reshape(-1, 3),
                                 img[:, :2].reshape(-1, 3), img[:, -2:].reshape(-1, 3)])
        assert border.min() > 0.99, f"{p.name}: drawing touches the border"


def test_one_run_gives_every_panel_of_its_figures(tmp_path):
    from ftx8_sim.figures import PANELS, build_figures
    figs = build_figures({("yb", "aa", 1.0): run_signals("yb")})
    assert set(figs) == {"fig4_yb_positions", "fig5_yb_axis_position", "fig6_yb_deformation", "fig7_yb_force"}
    for stem, fig in figs.items():
        assert sum(ax.has_data() for ax in fig.axes) == PANELS[stem], stem


@pytest.mark.parametrize("ext", ["png", "pdf", "svg"])
def test_plot_output_format_follows_the_extension(tmp_path, ext):
    bag = tmp_path / "run"
    write_run_bag(bag, run_signals("yb", n=101))
    out = tmp_path / f"p.{ext}"
    r = subprocess.run([sys.executable, str(ROOT / "scripts/plot.py"), str(bag), "odom:pose.pose.position",
                        "odom:twist.twist.angular", "contact/force:wrench.force", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert _format_ok(out)
    if ext == "svg":  # three units, three panels, each y axis with quantity and unit
        svg = out.read_text()
        assert svg.count('<g id="axes_') == 3
        for label in ("position (m)", "angular rate (rad/s)", "force (N)"):
            assert f"<!-- {label} -->" in svg, label


def test_plot_refuses_an_unknown_extension(tmp_path):
    bag = tmp_path / "run"
    write_run_bag(bag, run_signals("yb", n=11))
    r = subprocess.run([sys.executable, str(ROOT / "scripts/plot.py"), str(bag), "odom:pose.pose.position",
                        "-o", str(tmp_path / "p.jpg")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and ".jpg" in r.stderr and not (tmp_path / "p.jpg").exists()


def test_units_of_standard_fields_and_named_states():
    from ftx8_interfaces_py.bag.units import quantity_unit
    assert quantity_unit("nav_msgs/msg/Odometry", "pose.pose.position.z") == ("position", "m")
    assert quantity_unit("nav_msgs/msg/Odometry", "twist.twist.angular.x") == ("angular rate", "rad/s")
    assert quantity_unit("sensor_msgs/msg/JointState", "velocity[3]") == ("rotor speed", "rad/s")
    assert quantity_unit("std_msgs/msg/Float64MultiArray", "q_sp[3]") == ("setpoint", "rad")
    assert quantity_unit("std_msgs/msg/Float64MultiArray", "w_hat[1]") == ("wrench estimate", "N")
    assert quantity_unit("std_msgs/msg/Float64MultiArray", "e_m[0][1]") == ("admittance tracking error", "m/s")
    assert quantity_unit("std_msgs/msg/Float64MultiArray", "K_q1[0]")[1] == "-"
