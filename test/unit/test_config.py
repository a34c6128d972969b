"""Strict loading of config/vehicle.yaml and config/sim.yaml: every bad file stops with a ConfigError
that names the file, the key, the value and the bound (section 3)."""
from pathlib import Path

import pytest
import yaml

from ftx8_interfaces_py.config import ConfigError
from ftx8_sim.plant import PlantParams, load_plant_params

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = ROOT / "config" / "vehicle.yaml"
SIM = ROOT / "config" / "sim.yaml"
SCEN = dict(a_b=(0.0, 1.0, 0.0), alpha=1.0, p_T0=(1.0, 1.0, -1.0))


def _edit(tmp_path, which: str, section: str, key: str, value=None, delete=False):
    """Copy both files to tmp_path with one change in ``which`` ('vehicle' or 'sim')."""
    paths = {"vehicle": tmp_path / "vehicle.yaml", "sim": tmp_path / "sim.yaml"}
    for name, src in (("vehicle", VEHICLE), ("sim", SIM)):
        doc = yaml.safe_load(src.read_text())
        if name == which:
            node = "/**" if name == "vehicle" else "ftx8_sim"
            sect = doc[node]["ros__parameters"][section]
            if delete:
                del sect[key]
            else:
                sect[key] = value
        paths[name].write_text(yaml.safe_dump(doc))
    return paths


def _load(paths, **scen):
    return load_plant_params(paths["vehicle"], paths["sim"], **{**SCEN, **scen})


def test_shipped_files_load():
    pp = load_plant_params(VEHICLE, SIM, **SCEN)
    assert pp.vehicle.mass == 0.95 and pp.beam.K_B == (2.6e6, 10.78, 10.78)
    assert pp.contact.F_max_c == 12.0 and pp.arm.T1 == 10.0 and pp.substeps >= 1
    assert tuple(pp.p_0_n) == (0.0, 1.0, -1.0)  # beam base p_T0 - L_B x_n


# (file, section, key, bad value, expected bound text in the message)
OUT_OF_RANGE = [
    ("vehicle", "vehicle", "mass", 0.0, "> 0.0"),
    ("vehicle", "vehicle", "mass", -0.95, "> 0.0"),
    ("vehicle", "vehicle", "beta_deg", 0.0, "> 0.0"),
    ("vehicle", "vehicle", "beta_deg", 90.0, "< 90.0"),
    ("vehicle", "vehicle", "beta_deg", 120.0, "< 90.0"),
    ("vehicle", "vehicle", "tau_motor", 0.0, "> 0.0"),
    ("vehicle", "vehicle", "lower_effectiveness", 1.5, "<= 1.0"),
    ("sim", "beam", "K_B", [2.6e6, -10.78, 10.78], ">= 0.0"),
    ("sim", "beam", "M_B", [0.1, 0.0, 0.02], "> 0.0"),
    ("sim", "beam", "C_B", [-1.0, 0.25, 0.25], ">= 0.0"),
    ("sim", "contact", "delta_max", 0.0, "> 0.0"),
    ("sim", "contact", "delta_max", -0.02, "> 0.0"),
    ("sim", "contact", "k_c", -600.0, "> 0.0"),
    ("sim", "contact", "b_c", -2.41, ">= 0.0"),
    ("sim", "contact", "F_max_c", 0.0, "> 0.0"),
    ("sim", "arm", "T_ramp", 0.0, "> 0.0"),
    ("sim", "plant", "substeps", 0, ">= 1"),
]


@pytest.mark.parametrize("which,section,key,value,bound", OUT_OF_RANGE)
def test_out_of_range_value_names_file_key_value_bound(tmp_path, which, section, key, value, bound):
    paths = _edit(tmp_path, which, section, key, value)
    with pytest.raises(ConfigError) as exc:
        _load(paths)
    msg = str(exc.value)
    assert str(paths[which]) in msg
    assert f"{section}.{key}" in msg
    bad = value if not isinstance(value, list) else next(v for v in value if not _ok(v, bound))
    assert repr(float(bad) if isinstance(bad, float) else bad) in msg
    assert bound in msg


def _ok(v, bound):
    op, b = bound.split()
    return {"<": v < float(b), "<=": v <= float(b), ">": v > float(b), ">=": v >= float(b)}[op]


def test_w_min_not_below_w_max_is_rejected(tmp_path):
    paths = _edit(tmp_path, "vehicle", "vehicle", "w_min", 2000.0)
    with pytest.raises(ConfigError) as exc:
        _load(paths)
    msg = str(exc.value)
    assert str(paths["vehicle"]) in msg and "w_min = 2000.0" in msg and "w_max = 1774.0" in msg


@pytest.mark.parametrize("which,section", [("vehicle", "vehicle"), ("sim", "beam"), ("sim", "contact"),
                                           ("sim", "arm"), ("sim", "plant")])
def test_unknown_key_is_an_error(tmp_path, which, section):
    paths = _edit(tmp_path, which, section, "typo_key", 1.0)
    with pytest.raises(ConfigError) as exc:
        _load(paths)
    msg = str(exc.value)
    assert str(paths[which]) in msg and section in msg and "typo_key" in msg and "unknown" in msg


@pytest.mark.parametrize("which,section,key", [("vehicle", "vehicle", "k_f"), ("sim", "beam", "K_B"),
                                               ("sim", "contact", "delta_max"), ("sim", "arm", "T1"),
                                               ("sim", "plant", "substeps")])
def test_missing_key_is_an_error(tmp_path, which, section, key):
    paths = _edit(tmp_path, which, section, key, delete=True)
    with pytest.raises(ConfigError) as exc:
        _load(paths)
    msg = str(exc.value)
    assert str(paths[which]) in msg and f"{section}.{key}" in msg and "missing" in msg


@pytest.mark.parametrize("which,section,key,value,expect", [
    ("vehicle", "vehicle", "mass", "heavy", "expected a number"),
    ("vehicle", "vehicle", "J", 4.0e-3, "expected a list"),
    ("vehicle", "vehicle", "J", [4e-3, 4e-3], "length 3"),
    ("sim", "contact", "k_c", True, "expected a number"),
    ("sim", "plant", "substeps", 1.5, "expected an integer"),
    ("sim", "arm", "r_a_b", "zero", "expected a list"),
])
def test_wrong_type_is_an_error(tmp_path, which, section, key, value, expect):
    paths = _edit(tmp_path, which, section, key, value)
    with pytest.raises(ConfigError) as exc:
        _load(paths)
    msg = str(exc.value)
    assert str(paths[which]) in msg and f"{section}.{key}" in msg and repr(value) in msg and expect in msg


def test_missing_section_and_missing_file(tmp_path):
    doc = yaml.safe_load(SIM.read_text())
    del doc["ftx8_sim"]["ros__parameters"]["contact"]
    bad = tmp_path / "sim.yaml"
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="missing section 'contact'"):
        load_plant_params(VEHICLE, bad, **SCEN)
    with pytest.raises(ConfigError, match="cannot read"):
        load_plant_params(VEHICLE, tmp_path / "nope.yaml", **SCEN)


@pytest.mark.parametrize("scen,expect", [
    (dict(alpha=0.0), "alpha = 0.0"),
    (dict(alpha=-1.0), "alpha = -1.0"),
    (dict(alpha=float("nan")), "alpha = nan"),
    (dict(a_b=(0.0, 2.0, 0.0)), "unit vector"),
    (dict(a_b=(0.0, 1.0)), "3 finite numbers"),
    (dict(p_T0=(1.0, float("inf"), -1.0)), "3 finite numbers"),
])
def test_bad_scenario_values_are_rejected(scen, expect):
    with pytest.raises(ConfigError) as exc:
        load_plant_params(VEHICLE, SIM, **{**SCEN, **scen})
    assert "scenario" in str(exc.value) and expect in str(exc.value)


def test_direct_construction_validates_too():
    pp = load_plant_params(VEHICLE, SIM, **SCEN)
    with pytest.raises(ConfigError, match="substeps"):
        PlantParams(vehicle=pp.vehicle, beam=pp.beam, contact=pp.contact, arm=pp.arm, a_b=pp.a_b,
                    alpha=1.0, p_T0=pp.p_T0, substeps=0)
