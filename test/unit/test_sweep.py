"""ftx8_sim.sweep (a grid study of ftx8_sim.study) and the config copies it runs on: overridden keys,
plant-only overrides, and the CLI main path."""
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from ftx8_sim import batch
from ftx8_control.observer import ObserverParams
from ftx8_interfaces_py.config.edit import parse_key, parse_value
from ftx8_sim.study.configs import effective_values, override_validated as override_config, validate_config_dir
from ftx8_sim.sweep import SweepSpec, run_sweep
from ftx8_interfaces_py.config import ConfigError, load_section, load_yaml
from ftx8_sim.scenario import CONFIG_DIR
from ftx8_control.vehicle import VehicleParams

ROOT = Path(__file__).resolve().parents[2]
K_F = "control.yaml:observer.observer.K_F"
MASS = "vehicle.yaml:/**.vehicle.mass"


def _tree_hash(d: Path) -> dict:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def test_parse_key_forms():
    k = parse_key(K_F)
    assert (k.file, k.node, k.path, k.index) == ("control.yaml", "observer", ("observer", "K_F"), None)
    assert parse_key("control.yaml:observer.ros__parameters.observer.K_F").path == k.path
    j = parse_key("vehicle.yaml:/**.vehicle.J[2]")
    assert (j.node, j.path, j.index) == ("/**", ("vehicle", "J"), 2)
    for bad in ("K_F", "control.yaml:K_F", "control.yaml:observer.observer", "x:y.z.w"):
        with pytest.raises(ConfigError, match="override key"):
            parse_key(bad)
    assert parse_value("2.6e6") == 2.6e6 and parse_value("5") == 5 and parse_value("[1, 2.5]") == [1, 2.5]


def test_override_changes_only_the_keys_and_keeps_the_rest(tmp_path):
    before = _tree_hash(CONFIG_DIR)
    out = override_config(CONFIG_DIR, tmp_path / "cfg",
                          {K_F: 5.0, MASS: 1.1, "vehicle.yaml:/**.vehicle.J[2]": 8.0e-3})
    assert _tree_hash(CONFIG_DIR) == before  # the source is only read
    # the strict loaders read the new values
    obs = load_section(out / "control.yaml", ObserverParams, "observer", node="observer")
    veh = load_section(out / "vehicle.yaml", VehicleParams, "vehicle")
    nom = load_section(CONFIG_DIR / "vehicle.yaml", VehicleParams, "vehicle")
    assert obs.K_F == 5.0 and veh.mass == 1.1 and veh.J == (nom.J[0], nom.J[1], 8.0e-3)
    validate_config_dir(out)
    # every other value is unchanged: documents equal up to the overridden keys
    src_doc, new_doc = load_yaml(CONFIG_DIR / "vehicle.yaml"), load_yaml(out / "vehicle.yaml")
    src_doc["/**"]["ros__parameters"]["vehicle"].update(mass=1.1, J=[nom.J[0], nom.J[1], 8.0e-3])
    assert new_doc == src_doc
    # files not overridden are byte copies; edited files keep every line but the edited ones, comments too
    after = _tree_hash(out)
    for name in before:
        if name not in ("control.yaml", "vehicle.yaml"):
            assert after[name] == before[name], name
    for name, n_changed in (("control.yaml", 1), ("vehicle.yaml", 2)):
        a = (CONFIG_DIR / name).read_text().splitlines()
        b = (out / name).read_text().splitlines()
        assert len(a) == len(b)
        changed = [(x, y) for x, y in zip(a, b) if x != y]
        assert len(changed) == n_changed
        for x, y in changed:  # the comment of the edited line survives
            assert x.split("#", 1)[1] == y.split("#", 1)[1]


@pytest.mark.parametrize("key, value, match", [
    ("control.yaml:observer.observer.K_G", 1.0, r"control\.yaml: key .*K_G.* does not exist.*K_F"),
    ("control.yaml:ftx8_nobody.observer.K_F", 1.0, r"control\.yaml: key .* no 'ftx8_nobody'"),
    ("nofile.yaml:/**.vehicle.mass", 1.0, r"nofile\.yaml.*no such parameter file"),
    (MASS, "heavy", r"vehicle\.yaml.*mass = 'heavy': expected a number"),
    ("vehicle.yaml:/**.vehicle.J", [1.0], r"expected a list of 3"),
    ("vehicle.yaml:/**.vehicle.J[3]", 1.0, r"index 3 out of range"),
    (MASS, float("nan"), r"mass = nan: must be finite"),
    (MASS, -1.0, r"vehicle\.yaml: vehicle\.mass = -1\.0: must be > 0"),   # strict loader's bound
])
def test_bad_override_is_a_clear_error_and_leaves_nothing(tmp_path, key, value, match):
    before = _tree_hash(CONFIG_DIR)
    with pytest.raises(ConfigError, match=match):
        override_config(CONFIG_DIR, tmp_path / "cfg", {key: value})
    assert not (tmp_path / "cfg").exists()
    assert _tree_hash(CONFIG_DIR) == before


def test_override_refuses_a_non_empty_output(tmp_path):
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "x").write_text("")
    with pytest.raises(ConfigError, match="not empty"):
        override_config(CONFIG_DIR, tmp_path / "cfg", {K_F: 2.0})


def test_plant_only_gives_the_plant_another_mass_than_the_controllers(tmp_path):
    out = override_config(CONFIG_DIR, tmp_path / "cfg", {MASS: 1.1})
    sc, pp, cp = batch.setup("yb", "fa", 1.0, CONFIG_DIR, plant_config_dir=out)
    assert pp.vehicle.mass == 1.1 and cp.vehicle.mass == 0.95
    assert effective_values(MASS, sc, pp, cp) == (1.1, 0.95)
    sc, pp, cp = batch.setup("yb", "fa", 1.0, out)  # without plant-only both read the copy
    assert pp.vehicle.mass == cp.vehicle.mass == 1.1
    # the spec refuses a plant-only override of a file the plant does not read
    with pytest.raises(ConfigError, match="plant-only"):
        SweepSpec(key=K_F, values=(1.0,), plant_only=True).validate()
    # a scenario key the run sets itself would be silently overridden
    with pytest.raises(ConfigError, match="alphas"):
        SweepSpec(key="scenarios/yb.yaml:/**.scenario.alpha", values=(2.0,)).validate()


def test_run_sweep_plant_only_mass_changes_the_flight(tmp_path):
    """Before contact (t < T1 = 10 s) the nominal controllers hold a plant 0.25 kg heavier than they
    believe: same grid point, only the plant's mass differs, so the runs must differ while each
    record shows the plant's and the controllers' mass."""
    spec = SweepSpec(key=MASS, values=(0.95, 1.2), cases=("yb",), controllers=("fa",), plant_only=True,
                     t_end=10.6, jobs=2, work_dir=tmp_path / "w")
    seen = []
    recs = run_sweep(spec, progress=lambda i, n, r: seen.append((i, n)))
    assert sorted(seen) == [(1, 2), (2, 2)]
    assert [r["value"] for r in recs] == [0.95, 1.2]
    assert [(r["value_plant"], r["value_chain"]) for r in recs] == [(0.95, 0.95), (1.2, 0.95)]
    assert all(r["plant_only"] and "error" not in r for r in recs)
    assert all(math.isfinite(r["MAE_a"]) for r in recs)  # contact has started: the metric exists
    assert recs[0]["MAE_a"] != recs[1]["MAE_a"]


def _py(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_cli_help_and_bad_input():
    res = _py("--help")
    assert res.returncode == 0 and "--plant-only" in res.stdout and "vehicle.yaml:/**.vehicle.mass" in res.stdout
    res = _py("--param", "control.yaml:observer.observer.K_X", "--values", "1", "--out", "/tmp/unused-sweep")
    assert res.returncode == 2 and "K_X" in res.stderr and "does not exist" in res.stderr
    assert "Traceback" not in res.stderr
    res = _py("--param", K_F, "--values", "-3", "--out", "/tmp/unused-sweep", "--t-end", "1")
    assert res.returncode == 2 and "K_F = -3.0: must be > 0.0" in res.stderr and "Traceback" not in res.stderr
    res = _py("--param", K_F, "--out", "/tmp/unused-sweep")
    assert res.returncode == 2 and "--values" in res.stderr


def test_cli_main_path_observer_bandwidth(tmp_path):
    out = tmp_path / "sw"
    res = _py("--param", K_F, "--values", "1", "20", "--cases", "yb", "--controllers", "fa",
              "--t-end", "11", "--out", out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.count("yb FA alpha 1") == 2  # a progress line per run
    recs = json.loads((out / "sweep.json").read_text())
    assert [(r["value"], r["value_chain"]) for r in recs] == [(1, 1.0), (20, 20.0)]
    assert all(r["sim_s"] == 11.0 and 10.0 <= r["t_c"][0] < 11.0 for r in recs)
    # a 20x faster observer changes the FA setpoint during contact, hence the error metric
    assert all(math.isfinite(r["MAE_a"]) for r in recs) and recs[0]["MAE_a"] != recs[1]["MAE_a"]
    md = (out / "sweep.md").read_text()
    assert "## case yb" in md and "| 20 | 1 |" in md and "AA/FA" in md
    for m in ("MAE_a", "F_max", "F_MA", "xi_max"):
        assert (out / f"sweep_{m}.png").stat().st_size > 1000
    assert load_section(out / "configs" / "value_1" / "control.yaml", ObserverParams, "observer",
                        node="observer").K_F == 20.0
