"""Rigid body, rotors and motors of the plant against analytic answers (eqs. 1-4, Section 2)."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ftx8_control import flat

from ftx8_interfaces_py.config import with_overrides
from ftx8_sim.plant import PlantInputError, initial_state, load_plant_params, outputs, step
from ftx8_control.rotation import R_from_quat

ROOT = Path(__file__).resolve().parents[2]
DT = 1e-3


@pytest.fixture(scope="module")
def pp():
    return load_plant_params(ROOT / "config" / "vehicle.yaml", ROOT / "config" / "sim.yaml",
                             a_b=(0.0, 1.0, 0.0), alpha=1.0, p_T0=(1.0, 1.0, -1.0))


def _run(x, w_cmd, pp, n, dt=DT):
    for _ in range(n):
        x = step(x, w_cmd, pp, dt)
    return x


def _speeds_for(pp, wrench):
    """Constant rotor speeds whose real-geometry wrench is exactly ``wrench`` (all thrusts > 0)."""
    f = np.linalg.pinv(pp.G) @ np.asarray(wrench, float)
    assert np.all(f > pp.vehicle.f_min) and np.all(f < pp.vehicle.f_max)
    return np.sqrt(f / pp.vehicle.k_f)


def test_hover_speeds_hold_the_vehicle_still(pp):
    x0 = initial_state(pp, p_n0=(0.3, -0.2, -1.0), psi0=0.7)
    x = _run(x0, x0.w, pp, 2000)
    np.testing.assert_allclose(x.p_n, x0.p_n, atol=1e-9)
    np.testing.assert_allclose(x.v_b, 0.0, atol=1e-9)
    np.testing.assert_allclose(x.omega_b, 0.0, atol=1e-9)
    np.testing.assert_allclose(x.q, x0.q, atol=1e-9)
    o = outputs(x, pp)
    np.testing.assert_allclose(o.w_b + [0, 0, pp.vehicle.mass * pp.vehicle.g, 0, 0, 0], 0.0, atol=1e-9)


@pytest.mark.parametrize("psi0", [0.0, 1.2])
def test_free_fall_at_w_min_matches_analytic_drop(pp, psi0):
    """Equal speeds give a pure -z_b thrust (no moment); z'' = g + f_z/m - (C_t,z/m) z' exactly."""
    vp = pp.vehicle
    w0 = np.full(8, vp.w_min)
    x = initial_state(pp, psi0=psi0, w0=w0)
    fz = (pp.G @ (vp.k_f * w0 ** 2))[2]
    a0, c = vp.g + fz / vp.mass, vp.C_t[2] / vp.mass
    T = 1.0
    x = _run(x, w0, pp, int(round(T / DT)))
    z = a0 / c * (T - (1 - math.exp(-c * T)) / c)
    vz = a0 / c * (1 - math.exp(-c * T))
    # the scheme is second order: 1 ms leaves < 0.2 um after a 4 m drop (see the order test below)
    assert x.p_n[2] == pytest.approx(z, abs=2e-7)
    assert (R_from_quat(x.q) @ x.v_b)[2] == pytest.approx(vz, abs=2e-7)
    np.testing.assert_allclose(x.p_n[:2], 0.0, atol=1e-10)
    np.testing.assert_allclose(x.omega_b, 0.0, atol=1e-10)
    assert z > 3.5  # it does fall (w_min thrust is ~1.0 N of 9.3 N weight)


def test_free_fall_error_is_second_order_in_the_step(pp):
    vp = pp.vehicle
    w0 = np.full(8, vp.w_min)
    fz = (pp.G @ (vp.k_f * w0 ** 2))[2]
    a0, c = vp.g + fz / vp.mass, vp.C_t[2] / vp.mass
    z = a0 / c * (1.0 - (1 - math.exp(-c)) / c)
    err = []
    for n in (1, 2, 4):
        p = dataclasses.replace(pp, substeps=n)
        x = _run(initial_state(p, w0=w0), w0, p, 1000)
        err.append(abs(x.p_n[2] - z))
    assert 3.5 < err[0] / err[1] < 4.5 and 3.5 < err[1] / err[2] < 4.5


def test_motor_step_response_has_time_constant_tau(pp):
    vp = pp.vehicle
    x = initial_state(pp, w0=np.full(8, vp.w_min))
    cmd = np.full(8, vp.w_max)
    tau = vp.tau_motor
    for k in range(1, 451):
        x = step(x, cmd, pp, DT)
        if k in (15, 150, 300, 450):
            expect = vp.w_max - (vp.w_max - vp.w_min) * math.exp(-k * DT / tau)
            np.testing.assert_allclose(x.w, expect, rtol=1e-12)
    # at t = tau the speed has covered 1 - 1/e of the step
    x = initial_state(pp, w0=np.full(8, vp.w_min))
    x = _run(x, cmd, pp, int(round(tau / DT)))
    frac = (x.w - vp.w_min) / (vp.w_max - vp.w_min)
    np.testing.assert_allclose(frac, 1 - math.exp(-1), rtol=1e-12)


def test_command_and_speed_are_clamped_to_limits(pp):
    vp = pp.vehicle
    x0 = initial_state(pp)
    hi = _run(x0, np.full(8, 1e5), pp, 100)
    ref = _run(x0, np.full(8, vp.w_max), pp, 100)
    np.testing.assert_array_equal(hi.w, ref.w)
    lo = _run(x0, np.full(8, -50.0), pp, 3000)
    assert np.all(lo.w >= vp.w_min) and np.all(lo.w <= vp.w_min + 1e-3)


def test_constant_yaw_moment_gives_first_order_yaw_rate(pp):
    """J_z r' = M_z - c_r r (eq. 3 with p = q = 0): r(t) = M_z/c_r (1 - exp(-c_r t / J_z))."""
    vp = pp.vehicle
    Mz = 0.01
    w = _speeds_for(pp, [0, 0, -vp.mass * vp.g, 0, 0, Mz])
    x = initial_state(pp, w0=w)
    T = 0.5
    x = _run(x, w, pp, int(round(T / DT)))
    Jz, cr = vp.J[2], vp.C_r[2]
    k = cr / Jz
    r = Mz / cr * (1 - math.exp(-k * T))
    psi = Mz / cr * (T - (1 - math.exp(-k * T)) / k)
    assert x.omega_b[2] == pytest.approx(r, rel=1e-7)
    assert outputs(x, pp).eta[2] == pytest.approx(psi, rel=1e-6)
    np.testing.assert_allclose(x.omega_b[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(x.p_n, 0.0, atol=1e-9)


def test_body_force_is_rotated_into_ned(pp):
    """Yawed by +90 deg, a thrust along +x_b accelerates the vehicle east (+y_n) at F/m (eq. 2)."""
    vp = pp.vehicle
    C0 = with_overrides(vp, C_t=[0.0, 0.0, 0.0])
    p0 = dataclasses.replace(pp, vehicle=C0)
    F = 0.5
    w = _speeds_for(p0, [F, 0, -vp.mass * vp.g, 0, 0, 0])
    x = initial_state(p0, psi0=math.pi / 2, w0=w)
    T = 0.4
    x = _run(x, w, p0, int(round(T / DT)))
    assert x.p_n[1] == pytest.approx(0.5 * F / vp.mass * T ** 2, rel=1e-9)
    assert abs(x.p_n[0]) < 1e-9 and abs(x.p_n[2]) < 1e-9


def test_gyroscopic_coupling_conserves_angular_momentum(pp):
    """Torque-free, undamped: |J omega| and the kinetic energy stay constant (eq. 3)."""
    vp = with_overrides(pp.vehicle, C_r=[0.0, 0.0, 0.0], C_t=[0.0, 0.0, 0.0])
    p0 = dataclasses.replace(pp, vehicle=vp)
    x = initial_state(p0)
    x = flat.replace(x, omega_b=np.array([1.0, 0.2, 2.0]))
    J = np.array(vp.J)
    L0, E0 = np.linalg.norm(J * x.omega_b), 0.5 * x.omega_b @ (J * x.omega_b)
    x = _run(x, x.w, p0, 2000)
    R = R_from_quat(x.q)
    assert np.linalg.norm(J * x.omega_b) == pytest.approx(L0, rel=1e-5)
    assert 0.5 * x.omega_b @ (J * x.omega_b) == pytest.approx(E0, rel=1e-5)
    assert abs(np.linalg.det(R) - 1) < 1e-12 and abs(np.linalg.norm(x.q) - 1) < 1e-12


def test_outputs_are_consistent(pp):
    vp = pp.vehicle
    w = _speeds_for(pp, [0.2, -0.1, -vp.mass * vp.g, 1e-3, -2e-3, 5e-4])
    x = _run(initial_state(pp, psi0=0.3), w, pp, 300)
    o = outputs(x, pp)
    np.testing.assert_allclose(o.w_b, pp.G @ (vp.k_f * x.w ** 2), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(o.R_nb, R_from_quat(x.q), atol=1e-15)
    np.testing.assert_allclose(o.v_n, o.R_nb @ x.v_b, atol=1e-15)
    phi, theta, psi = o.eta
    from ftx8_control.rotation import R_from_euler
    np.testing.assert_allclose(R_from_euler(phi, theta, psi), o.R_nb, atol=1e-12)
    assert o.t == x.t and o.s == 0.0 and np.all(o.f_T_n == 0.0)


def test_clock_stays_on_the_dt_grid(pp):
    x = _run(initial_state(pp), initial_state(pp).w, pp, 1234)
    assert x.t == 1234 * DT


def test_two_runs_are_bit_identical(pp):
    """Deterministic: same inputs, same bits, through the contact (T1 early) and sub-steps."""
    arm = dataclasses.replace(pp.arm, T1=0.05, T_ramp=0.1, T_hold=0.1)
    p = dataclasses.replace(pp, arm=arm, substeps=2)

    def run():
        rng = np.random.default_rng(7)
        x = initial_state(p, p_n0=p.p_T0)
        traj = []
        for _ in range(400):
            x = step(x, x.w + rng.normal(0.0, 20.0, 8), p, DT)
            traj.append(np.concatenate([x.p_n, x.v_b, x.q, x.omega_b, x.w, x.xi, x.xi_dot,
                                        outputs(x, p).f_T_n]))
        return np.array(traj)

    a, b = run(), run()
    assert np.array_equal(a, b)
    assert np.max(np.abs(a[:, -3:])) > 0.1  # the contact was active


def test_step_does_not_mutate_its_input(pp):
    x0 = initial_state(pp)
    copy = dataclasses.replace(x0, **{f.name: np.copy(getattr(x0, f.name))
                                      for f in dataclasses.fields(x0) if f.name != "t"})
    step(x0, x0.w + 50, pp, DT)
    for f in dataclasses.fields(x0):
        assert np.array_equal(getattr(x0, f.name), getattr(copy, f.name))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_command_is_rejected(pp, bad):
    x = initial_state(pp)
    w = x.w.copy()
    w[3] = bad
    with pytest.raises(PlantInputError, match="w_cmd"):
        step(x, w, pp, DT)


def test_bad_inputs_are_rejected(pp):
    x = initial_state(pp)
    with pytest.raises(PlantInputError, match="w_cmd: expected 8"):
        step(x, np.ones(7) * 1000, pp, DT)
    for dt in (0.0, -1e-3, float("nan"), "x"):
        with pytest.raises(PlantInputError, match="dt"):
            step(x, x.w, pp, dt)
    bad = flat.replace(x, v_b=np.array([0.0, np.nan, 0.0]))
    with pytest.raises(PlantInputError, match="state"):
        step(bad, x.w, pp, DT)
    with pytest.raises(PlantInputError, match="w0"):
        initial_state(pp, w0=np.full(8, 10.0))
    # plain sequences are accepted and give the same result as arrays
    a = step(x, x.w, pp, DT)
    b = step(dataclasses.replace(x, S=list(x.S)), list(x.w), pp, DT)
    assert np.array_equal(a.p_n, b.p_n) and np.array_equal(a.w, b.w)


def test_params_pickle_and_copy_round_trip(pp):
    """The batch may run cases in worker processes: params must pickle and give the same bits."""
    import copy
    import pickle
    q = pickle.loads(pickle.dumps(pp))
    assert q == pp and copy.deepcopy(pp) == pp
    x = initial_state(pp)
    assert np.array_equal(step(x, x.w + 30, pp, DT).p_n, step(x, x.w + 30, q, DT).p_n)
