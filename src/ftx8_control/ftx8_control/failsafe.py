"""The reaction to the loss of a vital input in flight, in the attitude node and for a
hardware bridge to copy.

When the attitude node's odometry or setpoint has been invalid or missing for more than ``hold_s``
(the last good values are held until then), it can no longer close any loop. It then commands, open
loop on the rotor model, a profile of collective thrust along the body's thrust axis:

1. ``LEVEL_S`` (1 s): level hover thrust, the rotor speeds that give exactly m g with zero torque
   (``vehicle.hover_rotor_speeds`` through the controllers' effectiveness). A short dropout, or one
   that the observer/position stages ride out, ends here and control resumes.
2. ``DESCENT_ACCEL_S`` (1 s): thrust (1 - a_d / g) m g, a_d = ``DESCENT_ACCEL`` (0.5 m/s^2): the
   vehicle starts down.
3. then hover thrust less the model's drag at that speed, (m g - C_t,z v_d) / (m g): a constant
   descent at v_d = a_d * DESCENT_ACCEL_S = 0.5 m/s (eq. (1)'s drag, as the controllers' vehicle
   model has it) until the input returns or the vehicle lands (touch-down is not modelled; on a
   vehicle, the flight controller's land detector disarms).

Open loop means no attitude correction: it holds only as long as the model's hover speeds give no
net torque (``test_failsafe.py`` flies it on the plant). A real vehicle has an inner loop of its own:
a bridge must hand the vehicle to the flight controller's own failsafe (for PX4 offboard: loss of
the offboard stream -> its configured land/hold action) when the rotor commands stop or go bad, and
may use this profile only where the flight controller has none.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["LEVEL_S", "DESCENT_ACCEL", "DESCENT_ACCEL_S", "thrust_ratio", "failsafe_rotor_speeds"]

LEVEL_S = 1.0          # s of level hover thrust after the hold
DESCENT_ACCEL = 0.5    # m/s^2, downward acceleration of the descent's start
DESCENT_ACCEL_S = 1.0  # s it lasts: descent speed DESCENT_ACCEL * DESCENT_ACCEL_S = 0.5 m/s


def thrust_ratio(elapsed_s: float, vehicle) -> float:
    """Collective thrust / (m g) ``elapsed_s`` after the input went into failsafe (``vehicle``:
    the controllers' VehicleParams: mass, g, C_t)."""
    mg = vehicle.mass * vehicle.g
    if elapsed_s < LEVEL_S:
        return 1.0
    if elapsed_s < LEVEL_S + DESCENT_ACCEL_S:
        return 1.0 - DESCENT_ACCEL / vehicle.g
    return 1.0 - vehicle.C_t[2] * DESCENT_ACCEL * DESCENT_ACCEL_S / mg


def failsafe_rotor_speeds(w_hover: np.ndarray, elapsed_s: float, vehicle) -> np.ndarray:
    """Rotor speeds of the profile: thrust ~ w^2, so every hover speed scales by sqrt(ratio) (the
    torques stay zero, the thrust direction the body's)."""
    return np.asarray(w_hover, dtype=float) * math.sqrt(thrust_ratio(elapsed_s, vehicle))
