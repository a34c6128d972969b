"""Allocation through the controllers' rotor model Lambda_c = Lambda diag(e) (Section 2): exactness, limits, hover, documented degradation."""
import numpy as np
import pytest

from ftx8_control.allocation import allocation_init, allocation_step
from ftx8_control.attitude import AttitudeParams
from ftx8_control.checks import BadInputError
from ftx8_interfaces_py.config import load_section
from ftx8_control.vehicle import VehicleParams, geometry_effectiveness, hover_rotor_speeds
from ftx8_control.rotor_model import RotorModelParams, controller_lambda


@pytest.fixture(scope="module")
def setup():
    vp = load_section("config/vehicle.yaml", VehicleParams, "vehicle")
    ap = load_section("config/control.yaml", AttitudeParams, "attitude", node="attitude").allocation
    L = controller_lambda(vp, load_section("config/vehicle.yaml", RotorModelParams, "rotor_model"))
    return vp, ap, allocation_init(ap, vp, Lam=L), L


def test_feasible_wrenches_reproduced_exactly(setup):
    vp, ap, st, L = setup
    rng = np.random.default_rng(0)
    for _ in range(200):
        f = rng.uniform(vp.f_min, vp.f_max, 8)
        u = L @ f                       # feasible by construction (often not the min-norm one)
        _, out = allocation_step(st, u, ap)
        assert np.allclose(L @ out.f_r_cmd, u, atol=1e-7)
        assert np.all(out.f_r_cmd >= vp.f_min - 1e-12) and np.all(out.f_r_cmd <= vp.f_max + 1e-12)
        assert np.allclose(out.w_cmd, np.sqrt(out.f_r_cmd / vp.k_f))


def test_hover_gives_hover_speeds(setup):
    vp, ap, st, L = setup
    _, out = allocation_step(st, np.array([0, 0, -vp.mass * vp.g, 0, 0, 0.0]), ap)
    assert not out.saturated
    assert np.allclose(out.w_cmd, hover_rotor_speeds(vp, L), rtol=1e-12)
    # the rotor model knows the lower rotors' 0.8 (Section 2), so its hover is the plant's: upper
    # rotors 1170 rad/s, lower 1047 rad/s (the nominal Lambda's 1060 on all eight lifts 10 % short)
    assert np.allclose(out.w_cmd, hover_rotor_speeds(vp, geometry_effectiveness(vp)), rtol=1e-9)
    assert np.all(np.abs(out.w_cmd[:4] - 1170.4) < 0.5) and np.all(np.abs(out.w_cmd[4:] - 1046.8) < 0.5)


@pytest.mark.parametrize("extra, kept", [
    (np.array([25.0, 0, 0, 0, 0, 0]), [2, 3, 4, 5]),          # huge f_x: the rest kept
    (np.array([0, 0, 0, 0, 0, 3.0]), [2, 3, 4]),              # huge yaw: attitude and f_z kept
    (np.array([8.0, 8.0, 0, 0, 0, 1.0]), [2, 3, 4]),
])
def test_infeasible_degrades_in_documented_order(setup, extra, kept):
    vp, ap, st, L = setup
    u = np.array([0, 0, -vp.mass * vp.g, 0.02, -0.01, 0.0]) + extra
    _, out = allocation_step(st, u, ap)
    assert out.saturated
    f = out.f_r_cmd
    assert np.all(np.isfinite(f)) and np.all(f >= vp.f_min - 1e-12) and np.all(f <= vp.f_max + 1e-12)
    ach = L @ f
    assert np.allclose(ach[kept], u[kept], atol=2e-3 * max(1.0, np.abs(u[kept]).max()))
    dropped = [i for i in range(6) if i not in kept]
    assert np.linalg.norm(ach[dropped] - u[dropped]) > 1e-3          # it really was infeasible
    # degraded components move toward the request, never past it or away from it
    assert np.all(np.sign(ach[dropped]) * np.sign(u[dropped]) >= 0)


def test_thrust_beyond_capacity_no_nan_no_negative(setup):
    vp, ap, st, L = setup
    for u in (np.array([0, 0, -100.0, 0, 0, 0]), np.array([0, 0, 10.0, 0, 0, 0]),
              np.array([50.0, -50.0, -100.0, 5.0, -5.0, 5.0])):
        _, out = allocation_step(st, u, ap)
        assert np.all(np.isfinite(out.w_cmd)) and np.all(out.f_r_cmd >= vp.f_min - 1e-12)
        assert np.all(out.w_cmd <= vp.w_max + 1e-9) and np.all(out.w_cmd >= vp.w_min - 1e-9)


def test_nan_rejected(setup):
    vp, ap, st, L = setup
    with pytest.raises(BadInputError, match="u_b_cmd"):
        allocation_step(st, np.array([0, 0, np.nan, 0, 0, 0]), ap)
