"""What must not need ROS's client library imports with rclpy blocked.

The numerical core (every module of ftx8_control and ftx8_sim but the rclpy side: the node shells
and the bridge checker under ``nodes/``, and the benchmark harness under ``ftx8_sim/bench/``) is tested and run without ROS, and so are the parts of ftx8_interfaces_py it and the rclpy-free
tools build on: the interface's topics, CDR codec and quaternion helpers, ``config/``, the bag
reader/writer stack, and the rclpy-free half of ``runtime/`` (stamp rules and step clock, the
in-process bus, domain claims, run identities, real-time settings, exit codes). A subprocess installs
an import hook that makes ``import rclpy`` (and any ``rclpy.*``) raise, then imports each of them: a
module that needs rclpy, at its top or through another module, fails the test by name.
"""
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit

#: ftx8_interfaces_py modules that must import without rclpy (the rest: runtime.node/params/executor/
#: integrity, qos, conversions, bag.recorder/player are rclpy's side of the split)
INTERFACES_WITHOUT_RCLPY = (
    "ftx8_interfaces_py.topics", "ftx8_interfaces_py.cdr", "ftx8_interfaces_py.quaternion",
    "ftx8_interfaces_py.config", "ftx8_interfaces_py.config.loader", "ftx8_interfaces_py.config.edit",
    "ftx8_interfaces_py.bag", "ftx8_interfaces_py.bag.reader", "ftx8_interfaces_py.bag.writer",
    "ftx8_interfaces_py.bag.series", "ftx8_interfaces_py.bag.fmt", "ftx8_interfaces_py.bag.units",
    "ftx8_interfaces_py.bag.salvage", "ftx8_interfaces_py.bag.qos", "ftx8_interfaces_py.bag.msgdefs",
    "ftx8_interfaces_py.bag.chunks", "ftx8_interfaces_py.bag.layout",
    "ftx8_interfaces_py.runtime", "ftx8_interfaces_py.runtime.timing", "ftx8_interfaces_py.runtime.localbus",
    "ftx8_interfaces_py.runtime.domains", "ftx8_interfaces_py.runtime.runs", "ftx8_interfaces_py.runtime.rt",
    "ftx8_interfaces_py.runtime.transport",
    "ftx8_interfaces_py.runtime.exits", "ftx8_interfaces_py.runtime.steppolicy",
)

CODE = r"""
import importlib, importlib.abc, pkgutil, sys

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError(f"rclpy is blocked in this test (imported as {name})")
        return None

sys.meta_path.insert(0, Block())
import ftx8_sim, ftx8_control
mods, bad = [], []
names = []
for pkg in (ftx8_sim, ftx8_control):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if not {"nodes", "bench"} & set(info.name.split(".")):  # the rclpy side of the split
            names.append(info.name)
names += sys.argv[1:]
for name in names:
    try:
        importlib.import_module(name)
        mods.append(name)
    except ImportError as exc:
        bad.append(f"{name}: {exc}")
assert "ftx8_sim.plant" in mods and "ftx8_control.mrac" in mods, mods
print(len(mods), "modules imported with rclpy blocked")
print("\n".join(bad))
sys.exit(1 if bad else 0)
"""


def test_what_must_not_need_rclpy_imports_with_rclpy_blocked():
    r = subprocess.run([sys.executable, "-c", CODE, *INTERFACES_WITHOUT_RCLPY], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    n = int(r.stdout.split()[0])
    assert n >= 40 + len(INTERFACES_WITHOUT_RCLPY), r.stdout  # the walk saw both packages (41 modules today)


def test_the_block_catches_a_module_that_needs_rclpy():
    """The check itself: a node module (which needs rclpy) fails under the block, naming rclpy."""
    r = subprocess.run([sys.executable, "-c", CODE, "ftx8_interfaces_py.runtime.node"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 1 and "ftx8_interfaces_py.runtime.node: rclpy is blocked" in r.stdout, r.stdout + r.stderr
