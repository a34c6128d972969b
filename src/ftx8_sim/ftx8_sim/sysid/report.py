"""What the identification hands on: the controllers' ``vehicle.yaml``, the JSON record and a table.

:func:`write_config` writes a full copy of the controllers' config directory (so it can be given as
``--config-dir``) through the one config editor (``ftx8_interfaces_py.config.edit.override_config``)
with four keys of ``vehicle.yaml`` changed, every other key and comment as it was:

* ``vehicle.mass``, ``vehicle.J``, ``vehicle.tau_motor``: the estimates;
* ``rotor_model.effectiveness``: [1, 1, 1, 1, e, e, e, e] (the controllers' Lambda diag(e),
  ``ftx8_control.rotor_model``), e the estimated lower-rotor effectiveness (capped at 1, the bound
  of the key).

``vehicle.lower_effectiveness`` is the plant's key (the simulator's truth) and is left alone, as are
k_f and k_m (the scale and, when identified, k_m are reported, not written). The copy is loaded
strictly by the controllers' loader (``ftx8_control.chain.load_chain_params``, which also checks that
the vehicle can hover inside its rotor limits); an error removes it.
"""
from __future__ import annotations

import json
from pathlib import Path

from ftx8_control.chain import load_chain_params
from ftx8_control.rotor_model import RotorModelParams
from ftx8_control.vehicle import ROTOR_UPPER, VehicleParams
from ftx8_interfaces_py.config import load_section
from ftx8_interfaces_py.config.edit import override_config

__all__ = ["current_model", "write_config", "write_json", "table"]

_KEY = "vehicle.yaml:/**."


def current_model(config_dir) -> dict:
    """The identified quantities as ``config_dir/vehicle.yaml`` has them (the table's first column);
    ``lower_effectiveness`` is the controllers' (``rotor_model.effectiveness`` of rotors 5-8)."""
    path = Path(config_dir) / "vehicle.yaml"
    vp = load_section(path, VehicleParams, "vehicle")
    rm = load_section(path, RotorModelParams, "rotor_model")
    lower = [e for e, up in zip(rm.effectiveness, ROTOR_UPPER) if not up]
    return {"mass": vp.mass, "lower_effectiveness": sum(lower) / len(lower), "tau_motor": vp.tau_motor,
            "J": list(vp.J), "k_f": vp.k_f, "k_m": vp.k_m, "C_t": list(vp.C_t), "C_r": list(vp.C_r)}


def write_config(result: dict, config_dir, out_dir) -> Path:
    """``out_dir``: a copy of ``config_dir`` with the identified mass, J, tau_motor and
    rotor_model.effectiveness (module doc); returns the path of its ``vehicle.yaml``."""
    est = result["estimates"]
    e = min(1.0, float(est["lower_effectiveness"]))
    overrides = {
        _KEY + "vehicle.mass": float(est["mass"]),
        _KEY + "vehicle.J": [float(v) for v in est["J"]],
        _KEY + "vehicle.tau_motor": float(est["tau_motor"]),
        _KEY + "rotor_model.effectiveness": [1.0 if up else e for up in ROTOR_UPPER],
    }

    def validate(d: Path) -> None:
        load_chain_params(d / "vehicle.yaml", d / "control.yaml", "aa")

    out = override_config(config_dir, out_dir, overrides, validate=validate)
    return Path(out) / "vehicle.yaml"


def write_json(result: dict, path) -> None:
    Path(path).write_text(json.dumps(result, indent=2) + "\n")


def _rows(result: dict, current: dict):
    est, unc = result["estimates"], result["uncertainty"]
    for key, unit in (("mass", "kg"), ("lower_effectiveness", "-"), ("tau_motor", "s"), ("J", "kg m^2"),
                      ("k_f", "N s^2"), ("k_m", "N m s^2"), ("C_t", "N s/m"), ("C_r", "N m s")):
        if isinstance(est[key], list):
            for i, ax in enumerate("xyz"):
                yield f"{key}_{ax}", unit, current[key][i], est[key][i], unc[key][i]
        else:
            yield key, unit, current[key], est[key], unc[key]


def table(result: dict, current: dict, truth: dict | None = None) -> str:
    """The estimates beside the current model (and a known truth, for validation), one row each:
    quantity, unit, current, estimate, 1 sd, change from current (and error against the truth) in %."""
    head = f"{'quantity':<22}{'unit':<9}{'vehicle.yaml':>13}{'estimate':>13}{'+- 1 sd':>11}{'change':>9}"
    if truth is not None:
        head += f"{'truth':>13}{'error':>9}"
    lines = [head, "-" * len(head)]
    for name, unit, cur, val, sd in _rows(result, current):
        ch = 100.0 * (val - cur) / cur if cur else float("nan")
        line = f"{name:<22}{unit:<9}{cur:>13.5g}{val:>13.5g}{sd:>11.2g}{ch:>+8.1f}%"
        if truth is not None:
            key, _, ax = name.rpartition("_") if name[-2:] in ("_x", "_y", "_z") else (name, "", "")
            tv = truth.get(key)
            if isinstance(tv, list):
                tv = tv["xyz".index(ax)]
            line += (f"{tv:>13.5g}{100.0 * (val - tv) / tv:>+8.2f}%" if tv else f"{'':>13}{'':>9}")
        lines.append(line)
    return "\n".join(lines)
