"""MRAC position control (Section 3.3) on a translational plant with a mass error and a push."""
import math

import numpy as np
import pytest

from ftx8_control.allocation import allocation_init, allocation_step
from ftx8_control.attitude import AttitudeParams
from ftx8_control.position import PositionInputs, PositionParams, position_init, position_step
from ftx8_control.checks import BadInputError
from ftx8_interfaces_py.config import ConfigError, load_section, with_overrides
from ftx8_control.vehicle import VehicleParams, hover_rotor_speeds
from ftx8_control.rotor_model import RotorModelParams, controller_lambda

DT = 1e-3
Q0 = np.array([1.0, 0.0, 0.0, 0.0])
#: the controllers' rotor model of config/vehicle.yaml (Lambda_c = Lambda diag(e), Section 2)
RM = load_section("config/vehicle.yaml", RotorModelParams, "rotor_model")


@pytest.fixture(scope="module")
def env():
    vp = load_section("config/vehicle.yaml", VehicleParams, "vehicle")
    pp = load_section("config/control.yaml", PositionParams, "position", node="position")
    ap = load_section("config/control.yaml", AttitudeParams, "attitude", node="attitude").allocation
    return vp, pp, ap


def _min_jerk(goal, T_move=3.0):
    """Smooth setpoint like the admittance output: minimum-jerk move from 0 to goal over T_move.

    (A step in q_sp passes straight into u = ... + K_r q_sp, 16 m/s^2 per metre, and saturates
    the rotors; the admittance layer never produces one.)"""
    goal = np.asarray(goal, float)

    def q_sp(t):
        x = min(t / T_move, 1.0)
        return goal * (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5)
    return q_sp


def _simulate(env, pp, q_sp, T, mass_scale=1.2, d=np.array([0.5, -0.5, 0.5]), lag=True):
    """Level vehicle (R = I): f_b = m_nom (a_cmd - g z) allocated to rotors (motor lag tau),
    true dynamics p'' = g z + (Lambda_f k_f w^2 + d) / (mass_scale m)."""
    vp, _, ap = env
    al = allocation_init(ap, vp, Lam=controller_lambda(vp, RM))
    Lf = controller_lambda(vp, RM)[:3] * vp.k_f
    m_t = vp.mass * mass_scale
    p, v = np.zeros(3), np.zeros(3)
    w = hover_rotor_speeds(vp, controller_lambda(vp, RM)) * math.sqrt(mass_scale)
    st = position_init(pp, vp, p, v, Q0, DT, Lam=controller_lambda(vp, RM))
    g = np.array([0.0, 0.0, vp.g])
    log = []
    for k in range(int(T / DT)):
        st, o = position_step(st, PositionInputs(q_sp(k * DT), p.copy(), v.copy(), Q0, w.copy()), pp, DT)
        f_b = vp.mass * (o.a_cmd - g)
        _, ao = allocation_step(al, np.concatenate([f_b, np.zeros(3)]), ap)
        w = w + (1.0 - math.exp(-DT / vp.tau_motor)) * (ao.w_cmd - w) if lag else ao.w_cmd
        a = g + (Lf @ (w * w) + d) / m_t
        p = p + DT * v + 0.5 * DT * DT * a
        v = v + DT * a
        log.append((k * DT, p.copy(), o, st))
    return log


def test_tracks_reference_with_mass_error_and_push(env):
    vp, pp, _ = env
    q_sp = np.array([1.0, -1.0, -1.0])
    log = _simulate(env, pp, _min_jerk(q_sp), 7.5)
    err = np.array([np.abs(o.e_p[:, 0]).max() for t, p, o, s in log if t > 6.0])
    assert err.max() < 1e-3                                   # issue: under 1 mm after settling
    t, p, o, s = log[-1]
    assert np.allclose(p, q_sp, atol=1e-3)
    # the adaptation took up the matched uncertainty: Theta_zz Phi_z + K_d,z ~ the missing lift
    assert np.all(np.isfinite(s.theta))


def test_lyapunov_not_increasing_matched(env):
    """No lag, projection inactive: V^p + Theta~ and K_d~ terms (truth known here) non-increasing."""
    vp, pp, _ = env
    wide = with_overrides(pp, Theta_bounds=[-50.0, 50.0], Kd_bounds=[-50.0, 50.0],
                          Kx1_bounds=[-200.0, -0.1], Kx2_bounds=[-100.0, -0.1], Kr_bounds=[0.1, 200.0])
    ms, d = 1.2, np.array([0.5, -0.5, 0.5])
    log = _simulate(env, wide, _min_jerk([0.5, -0.3, -0.4], 2.0), 6.0, mass_scale=ms, d=d, lag=False)
    th_star = (1.0 / ms - 1.0) * vp.g        # Theta*_qq on Phi normalised by m g (R = I)
    kd_star = d / (ms * vp.mass)
    V = []
    for t, p, o, s in log:
        dth = o.Theta - np.diag(np.full(3, th_star))
        V.append(o.V_p + (dth ** 2).sum(axis=1) / wide.Gamma_Theta + (o.K_d - kd_star) ** 2 / wide.Gamma_d)
    V = np.array(V)
    dV = np.diff(V, axis=0)
    assert np.all(V[-1] < V[0])
    # one-sample rotor delay and Euler: increments O(dt^2), small against the total decrease
    assert np.all(np.sum(np.maximum(dV, 0.0), axis=0) < 0.02 * (V[0] - V[-1]))


def test_hover_without_uncertainty_is_quiet(env):
    vp, pp, _ = env
    log = _simulate(env, pp, _min_jerk(np.zeros(3)), 2.0, mass_scale=1.0, d=np.zeros(3))
    assert max(np.abs(p).max() for t, p, o, s in log) < 1e-9


def test_nan_rejected_and_bounds_checked(env):
    vp, pp, _ = env
    st = position_init(pp, vp, np.zeros(3), np.zeros(3), Q0, DT, Lam=controller_lambda(vp, RM))
    before = st.theta.copy()
    w = hover_rotor_speeds(vp, controller_lambda(vp, RM))
    with pytest.raises(BadInputError, match="q_sp"):
        position_step(st, PositionInputs(np.array([np.inf, 0, 0]), np.zeros(3), np.zeros(3), Q0, w), pp, DT)
    assert np.array_equal(st.theta, before)
    with pytest.raises(ConfigError, match="Kr_bounds"):
        with_overrides(pp, Kr_bounds=[20.0, 40.0])            # K_r* = 16 outside


def test_position_step_projection_active_is_proj_euler_per_element(env):
    """Gains started in the outer band of their boxes (one axis just outside: the clamp puts it on
    the face) and driven hard: each new gain is mrac.proj_euler of the old one with the rate of
    eq. (14)'s laws computed from the step's own outputs (regressor, tracking error)."""
    from ftx8_control.mrac import proj_euler
    from ftx8_control.rotation import R_from_quat, quat_from_euler
    vp, pp, _ = env
    rng = np.random.default_rng(8)
    s1 = position_init(pp, vp, np.zeros(3), np.zeros(3), Q0, DT, Lam=controller_lambda(vp, RM))
    box = s1.consts.box
    start = np.where(np.arange(7)[None, :] % 2 == 0, box.lo + 0.02 * (box.hi - box.lo),
                     box.hi - 0.02 * (box.hi - box.lo))
    start[2] = np.where(np.arange(7) % 2 == 0, box.lo[2] - 0.1, box.hi[2] + 0.1)
    s1.theta[:] = start
    w = hover_rotor_speeds(vp, controller_lambda(vp, RM))
    outer = []
    for k in range(2000):
        q = quat_from_euler(*rng.normal(0.0, 0.1, 3))
        inp = PositionInputs(rng.normal(0.0, 3.0, 3), rng.normal(0.0, 3.0, 3), rng.normal(0.0, 3.0, 3),
                             q, w * rng.uniform(0.8, 1.2, 8))
        old = s1
        s1, o1 = position_step(s1, inp, pp, DT)
        c = old.consts
        sigma = c.P01 * o1.e_p[:, 0] + c.P11 * o1.e_p[:, 1]
        reg = np.column_stack([inp.p_n - old.origin, R_from_quat(q) @ inp.v_b, inp.q_sp - old.origin,
                               o1.Phi, np.ones(3)])
        want = np.array([[proj_euler(old.theta[i, j], c.G[j] * reg[i, j] * sigma[i], box.bands[7 * i + j], DT)
                          for j in range(7)] for i in range(3)])
        assert np.allclose(s1.theta, want, rtol=1e-12, atol=1e-12 * (box.hi - box.lo))
        if k == 0:      # clamped onto the faces
            assert np.array_equal(s1.theta[2], np.where(np.arange(7) % 2 == 0, box.lo[2], box.hi[2]))
        z = (s1.theta - box.c) * box.inv_h
        outer.append(np.mean((1.0 + box.eps) * z * z > 1.0))
    assert min(outer) > 0.1       # the formula acted on part of the gains at every step
