"""simulate.py's worlds: ``--plant mujoco`` (with ``--mjcf-out``) and ``--plant-config-dir`` (a plant that
differs from the controllers' model), main paths on short runs."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco  # noqa: F401  (pinned in requirements.txt)
import numpy as np
import pytest

from ftx8_control.vehicle import VehicleParams
from ftx8_interfaces_py.config import load_section
from ftx8_interfaces_py.config.edit import override_config

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "scripts" / "simulate.py"


def _simulate(*args):
    return subprocess.run([sys.executable, str(SIM), "--quiet", "--t-end", "1.0", *map(str, args)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_mujoco_plant_runs_and_writes_its_model(tmp_path):
    r = _simulate("--plant", "mujoco", "--json", tmp_path / "r.json", "--mjcf-out", tmp_path / "m.xml")
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads((tmp_path / "r.json").read_text())
    assert rec["plant"] == "mujoco" and rec["beam"] == "tip" and rec["status"] == "ok"
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "m.xml"))   # the model written loads in MuJoCo
    assert model.nu == 8                                              # eight rotor actuators


def test_mujoco_options_need_the_mujoco_plant_and_a_plant_dir_needs_ours(tmp_path):
    r = _simulate("--beam", "elastic")
    assert r.returncode == 2 and "--plant mujoco" in r.stderr
    r = _simulate("--plant", "mujoco", "--plant-config-dir", tmp_path)
    assert r.returncode == 2 and "--plant-config-dir" in r.stderr
    r = _simulate("--plant-config-dir", tmp_path / "missing")
    assert r.returncode == 2 and "not a directory" in r.stderr


def test_plant_config_dir_changes_the_plant_only(tmp_path):
    """A plant 13 % heavier than the controllers' model: the vehicle sinks below the nominal run's
    hover in the first second (the position MRAC has not yet taken up the extra weight), and the
    same copy given as --config-dir (controllers and plant) flies like the nominal again."""
    mass = load_section(ROOT / "config" / "vehicle.yaml", VehicleParams, "vehicle").mass
    heavy = override_config(ROOT / "config", tmp_path / "heavy", {"vehicle.yaml:/**.vehicle.mass": mass * 1.13})
    logs = {}
    for name, extra in (("nominal", []), ("plant", ["--plant-config-dir", heavy]), ("both", ["--config-dir", heavy])):
        r = _simulate("--log", tmp_path / f"{name}.npz", *extra)
        assert r.returncode == 0, r.stderr[-2000:]
        logs[name] = np.load(tmp_path / f"{name}.npz")["p_n"][:, 2]   # z, NED: down is +
    assert logs["plant"][-1] - logs["nominal"][-1] > 1e-4               # sinks: m g beyond the feed-forward
    assert abs(logs["both"][-1] - logs["nominal"][-1]) < 0.2 * (logs["plant"][-1] - logs["nominal"][-1])
