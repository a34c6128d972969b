"""Attitude/rate stage (PX4-style cascade, level-frame body force) and its closed loop."""
import math

import numpy as np
import pytest

from ftx8_control.attitude import AttitudeInputs, AttitudeParams, attitude_init, attitude_step
from ftx8_control.checks import BadInputError
from ftx8_interfaces_py.config import load_section
from ftx8_control.rotation import R_from_quat, euler_from_quat, quat_from_euler, quat_integrate
from ftx8_control.vehicle import VehicleParams, geometry_effectiveness, hover_rotor_speeds
from ftx8_control.rotor_model import RotorModelParams, controller_lambda

#: the controllers' rotor model of config/vehicle.yaml (Lambda_c = Lambda diag(e), Section 2)
RM = load_section("config/vehicle.yaml", RotorModelParams, "rotor_model")


DT = 1e-3


@pytest.fixture(scope="module")
def env():
    vp = load_section("config/vehicle.yaml", VehicleParams, "vehicle")
    ap = load_section("config/control.yaml", AttitudeParams, "attitude", node="attitude")
    return vp, ap


def _once(env, a_cmd, psi_sp, q, om=np.zeros(3)):
    vp, ap = env
    st = attitude_init(ap, vp, om, Lam=controller_lambda(vp, RM))
    return attitude_step(st, AttitudeInputs(np.asarray(a_cmd, float), psi_sp, q, om), ap, DT)[1]


def test_level_hover_wrench(env):
    vp, _ = env
    o = _once(env, np.zeros(3), 0.0, np.array([1.0, 0, 0, 0]))
    assert np.allclose(o.u_b_cmd, [0, 0, -vp.mass * vp.g, 0, 0, 0], atol=1e-12)


def test_body_force_is_level_frame_at_current_heading(env):
    """f_b = m R_z(psi)^T (a - g z_n): a north command at heading 90 deg is -y_b, whatever the tilt."""
    vp, _ = env
    for roll in (0.0, 0.1):
        q = quat_from_euler(roll, -0.05 * (roll > 0), math.pi / 2)
        o = _once(env, [1.0, 0.0, 0.0], math.pi / 2, q)
        assert np.allclose(o.u_b_cmd[:3], vp.mass * np.array([0.0, -1.0, -vp.g]), atol=1e-12)


def test_attitude_error_moments_restore(env):
    o = _once(env, np.zeros(3), 0.0, quat_from_euler(0.05, 0.0, 0.0))
    assert o.u_b_cmd[3] < 0 and abs(o.u_b_cmd[4]) < 1e-12
    o = _once(env, np.zeros(3), 0.0, quat_from_euler(0.0, -0.05, 0.0))
    assert o.u_b_cmd[4] > 0
    o = _once(env, np.zeros(3), 0.3, np.array([1.0, 0, 0, 0]))       # yaw toward psi_sp
    assert o.u_b_cmd[5] > 0


def test_closed_loop_recovers_tilt_with_real_geometry(env):
    """Rigid body with the real rotor geometry (eq. 4) and 0.15 s motors, started tilted."""
    vp, ap = env
    G = geometry_effectiveness(vp)
    J, Cr = np.array(vp.J), np.array(vp.C_r)
    q = quat_from_euler(0.1, -0.1, 0.2)
    om = np.zeros(3)
    w = hover_rotor_speeds(vp, G)
    st = attitude_init(ap, vp, om, Lam=controller_lambda(vp, RM))
    errs = []
    for k in range(3000):
        st, o = attitude_step(st, AttitudeInputs(np.zeros(3), 0.0, q, om), ap, DT)
        w = w + (1.0 - math.exp(-DT / vp.tau_motor)) * (o.alloc.w_cmd - w)
        m_b = (G @ (vp.k_f * w * w))[3:]
        om = om + DT * (m_b - Cr * om - np.cross(om, J * om)) / J
        q = quat_integrate(q, om, DT)
        errs.append(np.abs(euler_from_quat(q)).max())
    errs = np.array(errs)
    assert errs.max() < 0.25
    assert errs[-1000:].max() < 0.01 * 0.2                  # < 1 % of the initial 0.2 rad error


def test_nan_rejected(env):
    with pytest.raises(BadInputError, match="a_cmd"):
        _once(env, [0.0, np.nan, 0.0], 0.0, np.array([1.0, 0, 0, 0]))
    with pytest.raises(BadInputError, match="psi_sp"):
        _once(env, [0.0, 0.0, 0.0], float("inf"), np.array([1.0, 0, 0, 0]))
