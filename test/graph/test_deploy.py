"""The controllers deploy without the simulator.

Only ftx8_interfaces_py and ftx8_control are installed (not editable) into a fresh venv that sees
the ROS wheels, numpy and scipy of the project's venv but not its editable ftx8 packages, so
``import ftx8_sim`` fails there. The four controller nodes start from their console scripts with
the config the packages installed (share/ftx8_control/config, found through the ament index), and a
bridge written here stands in for the hardware: it publishes odometry and rotor speeds of a
vehicle hovering at the reference's start, stamp by stamp (lock-step), and reads the rotor
commands. Every command must be finite and inside [w_min, w_max], and stay near the hover speeds.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / start-up only (test/conftest.py)

ROOT = Path(__file__).resolve().parents[2]
NODES = ("observer_node", "admittance_node", "position_node", "attitude_node")
N_STEPS = 200
DT = 0.001


def _site_packages(prefix: Path) -> Path:
    return prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


@pytest.fixture(scope="module")
def control_only(tmp_path_factory) -> Path:
    """A venv with ftx8_interfaces_py and ftx8_control installed from a copy of src/ and config/."""
    tmp = tmp_path_factory.mktemp("deploy")
    for pkg in ("ftx8_interfaces_py", "ftx8_control"):
        shutil.copytree(ROOT / "src" / pkg, tmp / "src" / pkg,
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    shutil.copytree(ROOT / "config", tmp / "config")
    venv = tmp / "venv"
    subprocess.run([sys._base_executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    # the project venv's site-packages as a plain path entry: its .pth files (the editable ftx8
    # packages' finders) are not run, so only what is installed there for real is importable
    (_site_packages(venv) / "project_venv.pth").write_text(str(_site_packages(Path(sys.prefix))) + "\n")
    py = venv / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps",
                        "--no-build-isolation", str(tmp / "src" / "ftx8_interfaces_py"),
                        str(tmp / "src" / "ftx8_control")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return venv


def _env(venv: Path, domain: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1", AMENT_PREFIX_PATH=f"{venv}:{os.environ.get('AMENT_PREFIX_PATH', '')}",
                PATH=f"{venv / 'bin'}:{os.environ['PATH']}")


def test_installed_without_the_simulator(control_only, ros_domain):
    py = control_only / "bin" / "python"
    code = ("import importlib.util, ftx8_control, ftx8_interfaces_py\n"
            "from ftx8_interfaces_py.config import default_config_dir\n"
            "print(importlib.util.find_spec('ftx8_sim') is None, ftx8_control.__file__, "
            "default_config_dir('ftx8_control'))")
    r = subprocess.run([str(py), "-c", code], capture_output=True, text=True, timeout=120,
                       env=_env(control_only, ros_domain))
    assert r.returncode == 0, r.stderr[-3000:]
    no_sim, mod, cfg = r.stdout.split()
    assert no_sim == "True"
    assert str(control_only) in mod  # the installed copy, not the source tree
    assert cfg == str(control_only / "share" / "ftx8_control" / "config")
    assert sorted(p.name for p in Path(cfg).iterdir()) == ["control.yaml", "reference.yaml", "vehicle.yaml"]


def test_controller_nodes_hover_on_a_bridge_written_here(control_only, ros_domain):
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from ftx8_control.vehicle import VehicleParams, hover_rotor_speeds
    from ftx8_interfaces_py import cdr, qos, topics
    from ftx8_interfaces_py.runtime import timing
    from ftx8_interfaces_py.config import load_section

    cfg = control_only / "share" / "ftx8_control" / "config"
    vp = load_section(cfg / "vehicle.yaml", VehicleParams, "vehicle")
    w_hover = hover_rotor_speeds(vp)      # the plant's real geometry: what the bridge "measures"
    scripts = {n: shutil.which(n, path=str(control_only / "bin")) for n in NODES}
    assert all(scripts.values()), scripts
    env = _env(control_only, ros_domain)
    procs = [subprocess.Popen([scripts[n], "--ros-args", "-r", f"__ns:={topics.NAMESPACE}", "-p", "mode:=lockstep",
                               "-p", f"dt:={DT}"],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              start_new_session=True) for n in NODES]
    rclpy.init(domain_id=ros_domain)
    node = rclpy.create_node("test_bridge")
    cmds = {}
    try:
        pub_odom = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        pub_w = node.create_publisher(JointState, topics.ROTOR_SPEED, qos.CONTROL)

        def on_cmd(data):
            t_ns, w = cdr.rotor_from_cdr(data)
            cmds[timing.step_index(t_ns, DT)] = np.asarray(w, dtype=float)
        node.create_subscription(JointState, topics.ROTOR_CMD, on_cmd, qos.CONTROL, raw=True)
        q = (1.0, 0.0, 0.0, 0.0)
        deadline = time.monotonic() + 300.0  # a bound for a broken graph (discovery under load), not a speed
        for k in range(N_STEPS):
            t_ns = timing.t_ns_of(k, DT)
            sent = None
            while k not in cmds:
                assert time.monotonic() < deadline, f"no rotor command for step {k}; nodes said:\n" + "".join(
                    (p.poll() is not None and p.stdout.read()[-1500:]) or "" for p in procs)
                assert all(p.poll() is None for p in procs), [p.stdout.read()[-1500:] for p in procs]
                if sent is None or time.monotonic() - sent > 0.5:  # resend until the chain answers
                    pub_odom.publish(cdr.odom_cdr(t_ns, (0.0, 0.0, 0.0), q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
                    pub_w.publish(cdr.rotor_cdr(t_ns, w_hover.tolist()))
                    sent = time.monotonic()
                rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        codes = []
        for p in procs:
            try:
                codes.append(p.wait(timeout=30))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                codes.append(p.wait())
    assert codes == [0] * len(NODES), [p.stdout.read()[-1500:] for p in procs]
    W = np.array([cmds[k] for k in range(N_STEPS)])
    assert W.shape == (N_STEPS, 8)
    assert np.all(np.isfinite(W))
    assert np.all(W >= vp.w_min) and np.all(W <= vp.w_max)
    # hovering where the reference starts: the commands stay near the hover speeds
    assert np.max(np.abs(W / w_hover - 1.0)) < 0.1, np.max(np.abs(W / w_hover - 1.0))
