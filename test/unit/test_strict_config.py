"""Config strictness: duplicate YAML keys, an infeasible vehicle and --t-end 0 are errors
naming file, key and value (the scripts through a subprocess: exit code 2 and the message)."""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py.config import ConfigError, load_section, load_yaml, parse_yaml

ROOT = Path(__file__).resolve().parents[2]
SIMULATE = ROOT / "scripts" / "simulate.py"
LAUNCH = ROOT / "scripts" / "launch.py"


def _py(*args, timeout=120):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def _config_copy(tmp_path) -> Path:
    cfg = tmp_path / "config"
    shutil.copytree(ROOT / "config", cfg)
    return cfg


# --- duplicate keys -----------------------------------------------------------------------------

def test_duplicate_key_names_file_full_key_and_both_lines(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("/**:\n  ros__parameters:\n    vehicle:\n      mass: 0.95\n      g: 9.81\n      mass: 2.0\n")
    with pytest.raises(ConfigError) as e:
        load_yaml(f)
    assert str(e.value).startswith(f"{f}:6: duplicate key /**.ros__parameters.vehicle.mass (first given at line 4)")


def test_duplicate_keys_anywhere_in_the_tree_and_not_elsewhere():
    from ftx8_interfaces_py.config import DuplicateKeyError
    with pytest.raises(DuplicateKeyError) as e:
        parse_yaml("a:\n  - {x: 1, x: 2}\n")
    assert e.value.path == "a[0].x" and e.value.line == 2
    with pytest.raises(DuplicateKeyError):
        parse_yaml("a: 1\na: 1\n")  # even with the same value: one of them is a mistake
    # the same name in two different mappings is no duplicate; numbers keep ROS 2's reading
    assert parse_yaml("a: {x: 1}\nb: {x: 2.6e6}\n") == {"a": {"x": 1}, "b": {"x": 2.6e6}}
    assert parse_yaml("") is None


def test_simulate_refuses_a_config_file_with_a_duplicate_key(tmp_path):
    cfg = _config_copy(tmp_path)
    text = (cfg / "control.yaml").read_text()
    assert "      K_F: 1.0" in text
    (cfg / "control.yaml").write_text(text.replace("      K_F: 1.0", "      K_F: 1.0\n      K_F: 3.0", 1))
    line = text.splitlines().index(next(ln for ln in text.splitlines() if ln.startswith("      K_F: 1.0"))) + 2
    r = _py(SIMULATE, "--config-dir", cfg, "--t-end", "0.1", "--quiet")
    assert r.returncode == 2, r.stderr[-2000:]
    assert f"{cfg / 'control.yaml'}:{line}: duplicate key observer.ros__parameters.observer.K_F" in r.stderr
    assert "Traceback" not in r.stderr


def test_bag_metadata_with_a_duplicate_key_is_a_bag_error(tmp_path):
    from ftx8_interfaces_py.bag import BagError, open_bag
    bag = tmp_path / "b"
    shutil.copytree(ROOT / "test" / "fixtures" / "rosbag2", bag)  # .mcap files only
    for f in bag.glob("*.mcap"):
        if f.name != "talker.mcap":
            f.unlink()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 9\n  version: 8\n")
    with pytest.raises(BagError, match="duplicate key rosbag2_bagfile_information.version"):
        open_bag(bag)


# --- infeasible vehicle -------------------------------------------------------------------------

def _heavy(tmp_path, mass="2.5") -> Path:
    cfg = _config_copy(tmp_path)
    text = (cfg / "vehicle.yaml").read_text()
    assert "      mass: 0.95 " in text
    (cfg / "vehicle.yaml").write_text(text.replace("      mass: 0.95 ", f"      mass: {mass} ", 1))
    return cfg


def test_hover_check_uses_the_rotor_model_and_names_the_bound(tmp_path):
    from ftx8_control.chain import load_chain_params
    from ftx8_control.feasibility import check_hover, hover_mass_range
    from ftx8_control.rotor_model import RotorModelParams, controller_lambda
    from ftx8_control.vehicle import VehicleParams, hover_rotor_speeds
    cfg = _heavy(tmp_path)
    vp = load_section(cfg / "vehicle.yaml", VehicleParams, "vehicle")
    rm = load_section(cfg / "vehicle.yaml", RotorModelParams, "rotor_model")
    G = controller_lambda(vp, rm)
    w = hover_rotor_speeds(vp, G)
    assert w.max() > vp.w_max  # the premise: 2.5 kg needs more than w_max
    # the heaviest hoverable mass puts the fastest rotor exactly at w_max (w ~ sqrt(m))
    lo, hi = hover_mass_range(vp, G)
    import dataclasses
    assert hover_rotor_speeds(dataclasses.replace(vp, mass=hi), G).max() == pytest.approx(vp.w_max, rel=1e-12)
    assert hover_rotor_speeds(dataclasses.replace(vp, mass=lo), G).min() == pytest.approx(vp.w_min, rel=1e-12)
    np.testing.assert_allclose(check_hover(dataclasses.replace(vp, mass=0.95), G),
                               hover_rotor_speeds(dataclasses.replace(vp, mass=0.95), G))
    with pytest.raises(ConfigError) as e:
        load_chain_params(cfg / "vehicle.yaml", cfg / "control.yaml", "aa")
    msg = str(e.value)
    assert msg.startswith(f"{cfg / 'vehicle.yaml'}: vehicle.mass = 2.5: infeasible: hover needs rotor")
    assert "above vehicle.w_max = 1774.0 rad/s" in msg and "controllers' rotor model" in msg
    # too light: every rotor below w_min
    cfg2 = _heavy(tmp_path / "light", mass="0.05")
    with pytest.raises(ConfigError, match=r"vehicle.mass = 0.05: infeasible: .* below vehicle.w_min = 350.0"):
        load_chain_params(cfg2 / "vehicle.yaml", cfg2 / "control.yaml", "aa")


def test_simulate_with_an_infeasible_vehicle_exits_2_naming_file_key_value(tmp_path):
    cfg = _heavy(tmp_path)
    r = _py(SIMULATE, "--config-dir", cfg, "--t-end", "0.1", "--quiet")
    assert r.returncode == 2, r.stderr[-2000:]
    assert f"{cfg / 'vehicle.yaml'}: vehicle.mass = 2.5: infeasible" in r.stderr
    assert "w_max = 1774.0" in r.stderr and "Traceback" not in r.stderr


# --- --t-end 0 ----------------------------------------------------------------------------------

@pytest.mark.parametrize("script", [SIMULATE, LAUNCH], ids=["simulate", "launch"])
@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_t_end_zero_is_an_error_not_the_default_duration(script, value):
    r = _py(script, "--t-end", value, "--quiet", timeout=60)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert f"--t-end {float(value):g}: must be" in r.stderr
    assert "leave it out for the scenario file's duration" in r.stderr


def test_config_edit_refuses_a_source_file_with_a_duplicate_key(tmp_path):
    """config_edit reads through the same parser: a sweep over a file with a repeated key stops."""
    from ftx8_interfaces_py.config.edit import override_config
    cfg = _config_copy(tmp_path)
    text = (cfg / "control.yaml").read_text()
    (cfg / "control.yaml").write_text(text.replace("      K_F: 1.0", "      K_F: 1.0\n      K_F: 3.0", 1))
    with pytest.raises(ConfigError, match=r"control.yaml:\d+: duplicate key observer.ros__parameters.observer.K_F"):
        override_config(cfg, tmp_path / "out", {"control.yaml:observer.observer.K_tau": 4.0})
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
