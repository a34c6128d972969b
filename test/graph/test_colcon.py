"""colcon (from PyPI, colcon-ros's ament_python build) builds the three packages of src/ into an
install space, in the order their package.xml declare, and an installed controller node starts
from that install space with the config installed beside it (share/ftx8_control/config).

The copy of config/ that is built gets a distinct observer gain (K_F = 1.5, the repository's is 1.0)
and the node is given another one on the command line: the start-up refusal names the installed
value, so the node read the installed file, not the source tree's."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / start-up only (test/conftest.py)

ROOT = Path(__file__).resolve().parents[2]
PKGS = ("ftx8_interfaces_py", "ftx8_control", "ftx8_sim")


def test_colcon_build_and_an_installed_node_reads_the_installed_config(tmp_path, ros_domain):
    ws = tmp_path / "ws"
    for p in PKGS:
        shutil.copytree(ROOT / "src" / p, ws / "src" / p,
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    shutil.copytree(ROOT / "config", ws / "config")
    control = ws / "config" / "control.yaml"
    text = control.read_text()
    assert "      K_F: 1.0 " in text
    control.write_text(text.replace("      K_F: 1.0 ", "      K_F: 1.5 ", 1))
    r = subprocess.run([sys.executable, "-m", "colcon", "--log-base", str(ws / "log"), "build",
                        "--base-paths", "src", "--build-base", "build", "--install-base", "install"],
                       cwd=ws, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    order = [line.split()[-1] for line in r.stdout.splitlines() if line.startswith("Starting >>>")]
    assert order == list(PKGS)          # interfaces <- control <- sim, from package.xml
    inst = ws / "install"
    share = inst / "ftx8_control" / "share" / "ftx8_control" / "config"
    assert sorted(p.name for p in share.iterdir()) == ["control.yaml", "reference.yaml", "vehicle.yaml"]
    assert (inst / "ftx8_sim" / "share" / "ftx8_sim" / "config" / "scenarios" / "yb.yaml").is_file()
    site = f"lib/python{sys.version_info.major}.{sys.version_info.minor}/site-packages"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=os.pathsep.join(str(inst / p / site) for p in PKGS),
               AMENT_PREFIX_PATH=os.pathsep.join([*(str(inst / p) for p in PKGS),
                                                  os.environ.get("AMENT_PREFIX_PATH", "")]))
    where = subprocess.run([sys.executable, "-c", "import ftx8_control; print(ftx8_control.__file__)"],
                           env=env, capture_output=True, text=True, timeout=120)
    assert where.stdout.strip().startswith(str(inst / "ftx8_control")), where.stdout + where.stderr
    node = inst / "ftx8_control" / "lib" / "ftx8_control" / "observer_node"
    r = subprocess.run([str(node), "--ros-args", "-p", "observer.K_F:=5.0"], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-2000:]
    assert "observer.K_F = 5.0 given to the node differs from 1.5 in the config files" in r.stderr
