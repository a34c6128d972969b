"""Cross-checks of a loaded vehicle that no single field's bounds can express: can it hover at all?

The strict loader checks each value against its own bounds (``ftx8_interfaces_py.config``) and
``VehicleParams.validate`` the pair ``w_min < w_max``. What remains is the combination: a 2.5 kg
vehicle with Table 1's rotors needs 1899 rad/s on the upper rotors to hover, above w_max = 1774
rad/s, so the plant cannot even be trimmed (it used to stop with a traceback deep in
``plant.initial_state``) and the allocation would saturate from the first step.

:func:`check_hover` is the one check, called by the loaders (``ftx8_control.chain.load_chain_params``
for every controller node and the batch runner, ``ftx8_sim.plant.load_plant_params`` for the
simulator): the hover thrust split f = G^+ [0, 0, -m g, 0, 0, 0] (eq. 4, minimum norm,
``vehicle.hover_rotor_speeds``) through the rotor model given (the controllers' Lambda diag(e) of
``rotor_model.controller_lambda``, or the plant's geometry with rotor heights) must give rotor speeds
w_i = sqrt(f_i / k_f) inside [w_min, w_max]. A failure is a :class:`ConfigError` naming the file,
the key ``vehicle.mass`` and its value, the rotor speed needed and the bound it crosses, and the
mass range that would hover (w ~ sqrt(m) at a fixed thrust split).

Numpy only; no rclpy.
"""
from __future__ import annotations

import numpy as np

from ftx8_interfaces_py.config import ConfigError

from .rotor_model import RotorModelParams, controller_lambda
from .vehicle import VehicleParams, geometry_effectiveness, hover_rotor_speeds

__all__ = ["check_vehicle", "check_hover", "hover_mass_range"]


def hover_mass_range(vehicle: VehicleParams, G: np.ndarray | None = None) -> tuple[float, float]:
    """(lightest, heaviest) mass, kg, that hovers with every rotor inside [w_min, w_max] through G
    (default: the plant's geometry). Hover thrusts scale with m, so speeds with sqrt(m)."""
    w = hover_rotor_speeds(vehicle, G)
    m = vehicle.mass
    return m * (vehicle.w_min / float(w.min())) ** 2, m * (vehicle.w_max / float(w.max())) ** 2


def check_hover(vehicle: VehicleParams, G: np.ndarray | None = None, *, where: str = "vehicle",
                model: str = "the plant's rotor geometry") -> np.ndarray:
    """Raise :class:`ConfigError` unless the vehicle hovers with every rotor in [w_min, w_max].

    ``G`` (6, 8): the effectiveness matrix w_b = G f_r the check uses (default: the plant's geometry,
    ``vehicle.geometry_effectiveness``); ``model`` names it in the message; ``where`` is the file.
    Returns the hover rotor speeds (8,) rad/s.
    """
    G = geometry_effectiveness(vehicle) if G is None else G
    try:
        w = hover_rotor_speeds(vehicle, G)
    except ValueError as exc:  # a negative thrust in the minimum-norm split: no hover at all
        raise ConfigError(f"{where}: vehicle.mass = {vehicle.mass!r}: infeasible with {model}: {exc}") from None
    lo, hi = hover_mass_range(vehicle, G)
    i_max, i_min = int(np.argmax(w)), int(np.argmin(w))
    if w[i_max] > vehicle.w_max:
        raise ConfigError(
            f"{where}: vehicle.mass = {vehicle.mass!r}: infeasible: hover needs rotor {i_max + 1} at "
            f"{w[i_max]:.1f} rad/s ({model}), above vehicle.w_max = {vehicle.w_max!r} rad/s; "
            f"this vehicle hovers with mass in [{lo:.3f}, {hi:.3f}] kg")
    if w[i_min] < vehicle.w_min:
        raise ConfigError(
            f"{where}: vehicle.mass = {vehicle.mass!r}: infeasible: hover needs rotor {i_min + 1} at "
            f"{w[i_min]:.1f} rad/s ({model}), below vehicle.w_min = {vehicle.w_min!r} rad/s; "
            f"this vehicle hovers with mass in [{lo:.3f}, {hi:.3f}] kg")
    return w


def check_vehicle(vehicle: VehicleParams, rotor_model: RotorModelParams | None = None, *, where="vehicle"):
    """The loaders' one call: :func:`check_hover` through the controllers' rotor model
    (``rotor_model`` given: Lambda diag(e), what observer, position MRAC and allocation believe) or
    the plant's geometry (``rotor_model`` None). Returns ``vehicle``."""
    if rotor_model is None:
        check_hover(vehicle, where=str(where))
    else:
        check_hover(vehicle, controller_lambda(vehicle, rotor_model), where=str(where),
                    model="the controllers' rotor model Lambda diag(e)")
    return vehicle
