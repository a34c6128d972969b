"""Momentum observer (Section 3.1, [16]) against closed-form rigid-body motion."""
import math

import numpy as np
import pytest

from ftx8_control.observer import ObserverInputs, ObserverParams, observer_init, observer_step
from ftx8_control.checks import BadInputError
from ftx8_interfaces_py.config import load_section, with_overrides
from ftx8_control.rotation import quat_from_euler
from ftx8_control.vehicle import VehicleParams, hover_rotor_speeds
from ftx8_control.rotor_model import RotorModelParams, controller_lambda

CFG = "config"

#: the controllers' rotor model of config/vehicle.yaml (Lambda_c = Lambda diag(e), Section 2)
RM = load_section(f"{CFG}/vehicle.yaml", RotorModelParams, "rotor_model")
DT = 1e-3


@pytest.fixture(scope="module")
def vp():
    return load_section(f"{CFG}/vehicle.yaml", VehicleParams, "vehicle")


@pytest.fixture(scope="module")
def par():
    p = load_section(f"{CFG}/control.yaml", ObserverParams, "observer", node="observer")
    return with_overrides(p, bias_freeze_time=0.0)      # raw observer


def _translating(vp, f_e_n, psi, T):
    """Vehicle at nominal hover thrust, yaw psi, pushed by f_e_n: closed-form v_n(t) (isotropic C_t)."""
    w = hover_rotor_speeds(vp, controller_lambda(vp, RM))
    q = quat_from_euler(0.0, 0.0, psi)
    R = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    c = vp.C_t[0] / vp.mass
    a0 = np.asarray(f_e_n) / vp.mass     # hover thrust cancels gravity exactly through Lambda
    for k in range(int(round(T / DT)) + 1):
        t = k * DT
        v_n = a0 / c * (1.0 - math.exp(-c * t))
        yield t, ObserverInputs(t, R.T @ v_n, np.zeros(3), q, w)


def _run(vp, par, gen):
    state = None
    out = []
    for t, inp in gen:
        if state is None:
            state = observer_init(par, vp, inp, Lam=controller_lambda(vp, RM))
            continue
        state, o = observer_step(state, inp, par, DT)
        out.append((t, o.w_hat.copy()))
    return np.array([t for t, _ in out]), np.array([w for _, w in out])


def test_zero_in_undisturbed_hover(vp, par):
    t, w = _run(vp, par, _translating(vp, np.zeros(3), 0.3, 2.0))
    assert np.max(np.abs(w)) < 1e-9


def test_constant_force_first_order_time_constant(vp, par):
    f_e = np.array([0.6, -0.4, 0.3])
    t, w = _run(vp, par, _translating(vp, f_e, 0.5, 8.0))
    # direction and first-order shape: each component is f_e (1 - exp(-K_F t))
    frac = w[:, 0] / f_e[0]
    k63 = np.argmax(frac >= 1.0 - math.exp(-1.0))
    tau = t[k63]
    assert abs(tau - 1.0 / par.K_F) / (1.0 / par.K_F) < 0.02
    assert np.allclose(w[-1, :3], f_e, rtol=0, atol=1e-3 * np.linalg.norm(f_e))
    ideal = f_e[None, :] * (1.0 - np.exp(-par.K_F * t))[:, None]
    assert np.max(np.abs(w[:, :3] - ideal)) < 0.01 * np.linalg.norm(f_e)
    assert np.max(np.abs(w[:, 3])) < 1e-9


def test_constant_yaw_moment_recovered(vp, par):
    """tau_e about z: J_z w' = tau - c_r w, psi = int w (closed form); m_psi -> tau with 1/K_tau."""
    tau_e = 0.004
    Jz, cr = vp.J[2], vp.C_r[2]
    wh = hover_rotor_speeds(vp, controller_lambda(vp, RM))

    def gen():
        for k in range(4001):
            t = k * DT
            om = tau_e / cr * (1.0 - math.exp(-cr / Jz * t))
            psi = tau_e / cr * (t - Jz / cr * (1.0 - math.exp(-cr / Jz * t)))
            yield t, ObserverInputs(t, np.zeros(3), np.array([0.0, 0.0, om]),
                                    quat_from_euler(0.0, 0.0, psi), wh)

    t, w = _run(vp, par, gen())
    k63 = np.argmax(w[:, 3] / tau_e >= 1.0 - math.exp(-1.0))
    assert abs(t[k63] - 1.0 / par.K_tau) * par.K_tau < 0.02
    assert abs(w[-1, 3] - tau_e) < 1e-3 * tau_e
    assert np.max(np.abs(w[:, :3])) < 1e-6


def test_tare_removes_model_bias_before_freeze(vp, par):
    """A constant bias present from the start is tared out; a push after the freeze is recovered."""
    p = with_overrides(par, bias_freeze_time=6.0, bias_tau=0.5)
    bias = np.array([0.0, 0.0, 0.9])
    push = np.array([0.0, 0.5, 0.0])
    state = None
    w_before = w_after = None
    for k in range(14001):
        t = k * DT
        f = bias + (push if t >= 7.0 else 0.0)
        # quasi-static: momentum held at zero by equal and opposite known thrust (not modelled)
        wrench_w = hover_rotor_speeds(vp, controller_lambda(vp, RM))
        inp = ObserverInputs(t, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), wrench_w)
        if state is None:
            state = observer_init(p, vp, inp, Lam=controller_lambda(vp, RM))
            vel = np.zeros(3)
            continue
        # integrate the vehicle under f (rectangle rule, C_t ignored at these speeds: tiny)
        vel = vel + DT * (f - np.array(vp.C_t) * vel) / vp.mass
        inp.v_b = vel.copy()
        state, o = observer_step(state, inp, p, DT)
        if abs(t - 6.9) < DT / 2:
            w_before = o.w_hat.copy()
        w_after = o.w_hat.copy()
    assert np.max(np.abs(w_before[:3])) < 0.01          # bias gone before the push
    assert np.allclose(w_after[:3], push, atol=0.01)     # the push itself is seen


def test_nan_rejected(vp, par):
    wh = hover_rotor_speeds(vp, controller_lambda(vp, RM))
    inp = ObserverInputs(0.0, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0, 0]), wh)
    s = observer_init(par, vp, inp, Lam=controller_lambda(vp, RM))
    bad = ObserverInputs(0.001, np.array([0.0, np.nan, 0.0]), np.zeros(3), inp.q, wh)
    with pytest.raises(BadInputError, match="v_b"):
        observer_step(s, bad, par, DT)
    bad = ObserverInputs(0.001, np.zeros(3), np.zeros(3), inp.q, np.where(np.arange(8) == 3, np.inf, wh))
    with pytest.raises(BadInputError, match="'w'"):
        observer_step(s, bad, par, DT)
