"""The numerical core (ftx8_sim, ftx8_control and every module in them but the node shells, and the
config loading of ftx8_interfaces_py they build on) must not import rclpy: it is tested and run
without ROS (style.md practice 1)."""
import subprocess
import sys

CODE = r"""
import importlib, pkgutil, sys
import ftx8_sim, ftx8_control
mods = []
for pkg in (ftx8_sim, ftx8_control):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        parts = info.name.split(".")
        if "nodes" in parts or parts[-1].startswith("node"):
            continue  # the thin rclpy shells are allowed to import rclpy
        importlib.import_module(info.name)
        mods.append(info.name)
for name in ("ftx8_interfaces_py.config", "ftx8_interfaces_py.config_edit", "ftx8_interfaces_py.topics"):
    importlib.import_module(name)
    mods.append(name)
assert "ftx8_sim.plant" in mods and "ftx8_control.mrac" in mods, mods
bad = sorted(m for m in sys.modules if m == "rclpy" or m.startswith("rclpy."))
print(len(mods), "modules;", "rclpy loaded" if bad else "no rclpy")
sys.exit(1 if bad else 0)
"""


def test_numerical_core_imports_without_rclpy():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "no rclpy" in r.stdout
