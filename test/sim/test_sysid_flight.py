"""The identification flight on a perturbed plant, identified from its bag alone, as a tested property.

Plant A of docs/sysid.md (mass x1.13, lower effectiveness 0.72, tau 0.12 s, J about +12 %), the sensor
model on at plausible noise (scripts/sysid_validate.py's SENSOR), flown by the nominal controllers
through the 60-s sysid scenario: the mass within 2 %, effectiveness, tau and J within 5 %, the
rotor commands inside the limits and the allocation never saturated. Cost: the 60-s flight (the
Python loop, 1-2.3 ms a step on the 2-core machine) and the fit, 2-4 min.
"""
import importlib.util
from pathlib import Path

import pytest

from ftx8_control.vehicle import VehicleParams
from ftx8_interfaces_py.config import load_section
from ftx8_interfaces_py.config.edit import override_config
from ftx8_sim.sysid import data, estimate, flight

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("sysid_validate", ROOT / "scripts" / "sysid_validate.py")
validate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(validate)


def test_identification_flight_recovers_plant_a(tmp_path):
    truth = {k: validate.PLANTS["A"][k] for k in ("mass", "lower_effectiveness", "tau_motor", "J")}
    plant = override_config(ROOT / "config", tmp_path / "plant",
                            {**{validate.V + k: v for k, v in truth.items()}, **validate.SENSOR})
    s = flight.fly(tmp_path / "bag", plant_config_dir=plant)
    assert s["saturated_share"] == 0.0
    assert s["w_min"] < s["w_cmd_min"] and s["w_cmd_max"] < s["w_max"]
    vp = load_section(ROOT / "config" / "vehicle.yaml", VehicleParams, "vehicle")
    est = estimate.identify(data.read_bag(tmp_path / "bag"), vp)["estimates"]
    assert abs(est["mass"] / truth["mass"] - 1) < 0.02, est["mass"]
    for key in ("lower_effectiveness", "tau_motor"):
        assert abs(est[key] / truth[key] - 1) < 0.05, (key, est[key])
    for j, jt in zip(est["J"], truth["J"]):
        assert abs(j / jt - 1) < 0.05, est["J"]
