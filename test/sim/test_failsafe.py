"""The loss-of-input reaction (ftx8_control.failsafe) flown open loop on the plant: level hover for
LEVEL_S, then a descent held at DESCENT_ACCEL * DESCENT_ACCEL_S (drag-compensated), level throughout (a physical
check: the profile's thrust on the true plant, far from the beam)."""
import math

import numpy as np
import pytest

from ftx8_control import failsafe
from ftx8_control.rotor_model import controller_lambda
from ftx8_control.rotation import R_from_quat
from ftx8_control.vehicle import hover_rotor_speeds
from ftx8_sim import plant
from ftx8_sim.batch import setup

pytestmark = pytest.mark.sim


def test_thrust_profile():
    from types import SimpleNamespace
    v = SimpleNamespace(mass=1.5, g=9.81, C_t=(0.1, 0.1, 0.2))
    assert failsafe.thrust_ratio(0.0, v) == 1.0 and failsafe.thrust_ratio(0.99, v) == 1.0
    assert failsafe.thrust_ratio(1.5, v) == pytest.approx(1 - 0.5 / 9.81)
    # then drag-compensated hover at 0.5 m/s: m g - C_t,z v_d
    assert failsafe.thrust_ratio(2.0, v) == pytest.approx(1 - 0.2 * 0.5 / (1.5 * 9.81))
    assert failsafe.thrust_ratio(100.0, v) == failsafe.thrust_ratio(2.0, v)
    w = np.arange(1.0, 9.0)
    np.testing.assert_allclose(failsafe.failsafe_rotor_speeds(w, 1.5, v) ** 2, w ** 2 * (1 - 0.5 / 9.81))


def test_profile_flown_on_the_plant_descends_level_at_half_a_metre_per_second():
    sc, pp, cp = setup("yb", "fa", 1.0)
    w_h = hover_rotor_speeds(cp.vehicle, controller_lambda(cp.vehicle, cp.rotor_model))
    x = plant.initial_state(pp, p_n0=(0.0, 0.0, -5.0), psi0=0.0, w0=w_h)
    dt = sc.dt
    v_level = None
    for k in range(int(6.0 / dt)):  # 4 s of steady descent after the profile's 2 s
        x = plant.step(x, failsafe.failsafe_rotor_speeds(w_h, k * dt, cp.vehicle), pp, dt)
        if k == int(failsafe.LEVEL_S / dt) - 1:
            v_level = R_from_quat(x.q) @ x.v_b
    v_n = R_from_quat(x.q) @ x.v_b
    assert np.linalg.norm(v_level) < 0.02, v_level                      # hover: at rest
    v_d = failsafe.DESCENT_ACCEL * failsafe.DESCENT_ACCEL_S
    assert v_n[2] == pytest.approx(v_d, rel=0.05) and np.linalg.norm(v_n[:2]) < 0.05, v_n  # NED: z down
    tilt = math.degrees(math.acos(np.clip(R_from_quat(x.q)[2, 2], -1, 1)))
    assert tilt < 2.0, tilt
