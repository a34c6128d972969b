"""Contact (eq. 9 with the Section 4 limits), the external wrench on the vehicle, the arm profile s(t),
and the energy of push-release cycles through the full plant."""
import dataclasses
import math
from pathlib import Path

import numpy as np

from ftx8_control import flat
import pytest

from ftx8_interfaces_py.config import with_overrides
from ftx8_sim.plant import (arm_offset, contact_magnitude, initial_state, load_plant_params, outputs,
                            step)
from ftx8_control.rotation import R_from_euler, quat_from_euler

ROOT = Path(__file__).resolve().parents[2]
DT = 1e-3


def _pp(a_b=(0.0, 1.0, 0.0), alpha=1.0):
    return load_plant_params(ROOT / "config" / "vehicle.yaml", ROOT / "config" / "sim.yaml",
                             a_b=a_b, alpha=alpha, p_T0=(1.0, 1.0, -1.0))


# --- the law -----------------------------------------------------------------------------------------
def test_force_law_saturation_and_clamp():
    cp = _pp().contact
    k, b = cp.k_c, cp.b_c
    assert contact_magnitude(0.005, 0.0, cp) == pytest.approx(k * 0.005)
    assert contact_magnitude(0.005, 0.1, cp) == pytest.approx(k * 0.005 + b * 0.1)  # approaching: more
    assert contact_magnitude(0.005, -0.1, cp) == pytest.approx(k * 0.005 - b * 0.1)  # receding: less
    # penetration saturated at delta_max: beyond it the spring force stays k delta_max
    assert contact_magnitude(0.05, -1.0, cp) == pytest.approx(k * cp.delta_max - b * 1.0)
    # total clamped to F_max,c even though k delta + b delta' exceeds it (docs/paper-notes.md, note 12)
    assert k * 0.019 + b * 1.0 > cp.F_max_c
    assert contact_magnitude(0.019, 1.0, cp) == cp.F_max_c
    assert contact_magnitude(0.05, 5.0, cp) == cp.F_max_c
    # never pulls: a fast retreat gives zero, not a negative force
    assert contact_magnitude(0.001, -10.0, cp) == 0.0
    # separated: zero whatever the approach speed (delta' is gated by I{delta > 0})
    assert contact_magnitude(-0.001, 10.0, cp) == 0.0
    assert contact_magnitude(0.0, 10.0, cp) == 0.0


def test_arm_profile():
    arm = _pp().arm
    s_star, T1, Tr, Th = arm.s_star, arm.T1, arm.T_ramp, arm.T_hold
    assert arm_offset(T1 - 1e-9, arm) == (0.0, 0.0)
    assert arm_offset(T1 + Tr / 2, arm)[0] == pytest.approx(s_star / 2)
    assert arm_offset(T1 + Tr / 2, arm)[1] == pytest.approx(s_star / 2 * math.pi / Tr)  # peak rate
    assert arm_offset(T1 + Tr + Th / 2, arm) == (s_star, 0.0)
    # symmetric ramp down
    for u in (0.3, 1.1, 2.9):
        up, dn = arm_offset(T1 + u, arm), arm_offset(T1 + 2 * Tr + Th - u, arm)
        assert dn[0] == pytest.approx(up[0], abs=1e-15) and dn[1] == pytest.approx(-up[1], abs=1e-15)
    assert arm_offset(T1 + 2 * Tr + Th + 1e-9, arm) == (0.0, 0.0)
    # s' is the derivative of s, and s stays in [0, s*]
    t = np.linspace(T1 - 1, T1 + 2 * Tr + Th + 1, 20001)
    s = np.array([arm_offset(x, arm)[0] for x in t])
    sd = np.array([arm_offset(x, arm)[1] for x in t])
    np.testing.assert_allclose(np.gradient(s, t), sd, atol=2e-5)
    assert s.min() == 0.0 and s.max() == pytest.approx(s_star)


# --- the wrench on the vehicle -----------------------------------------------------------------------
def _state_at(pp, t, eta, pen, v_b=(0.0, 0.0, 0.0)):
    """A state at time t with attitude eta whose arm tip penetrates the undeformed tip by ``pen``."""
    R = R_from_euler(*eta)
    a_n = R @ np.array(pp.a_b)
    s, _ = arm_offset(t, pp.arm)
    r_c = np.array(pp.arm.r_a_b) + s * np.array(pp.a_b)
    p_n = np.array(pp.p_T0) + pen * a_n - R @ r_c
    x = initial_state(pp)
    return flat.replace(x, t=t, p_n=p_n, q=quat_from_euler(*eta), v_b=np.array(v_b, float)), R


def test_external_wrench_uses_R_n_b_and_r_c_cross_f():
    base = _pp()
    arm = with_overrides(base.arm, r_a_b=[0.08, -0.03, 0.05])
    pp = dataclasses.replace(base, arm=arm)
    eta = (0.3, -0.2, 0.8)
    t = pp.arm.T1 + pp.arm.T_ramp + 1.0  # hold: s = s*, s' = 0
    x, R = _state_at(pp, t, eta, 0.005)
    o = outputs(x, pp)
    F = pp.contact.k_c * 0.005
    a_n = R @ np.array(pp.a_b)
    np.testing.assert_allclose(o.a_n, a_n, atol=1e-15)
    np.testing.assert_allclose(o.f_T_n, F * a_n, rtol=1e-9)
    assert o.delta == pytest.approx(0.005, rel=1e-9) and o.delta_dot == pytest.approx(0.0, abs=1e-12)
    f_e_b = -R.T @ o.f_T_n
    np.testing.assert_allclose(o.w_e_b[:3], f_e_b, atol=1e-12)
    assert np.linalg.norm(o.w_e_b[:3] - (-R @ o.f_T_n)) > 0.5  # the paper's -R_b^n f_T would differ
    r_c = np.array(arm.r_a_b) + o.s * np.array(pp.a_b)
    np.testing.assert_allclose(o.w_e_b[3:], np.cross(r_c, f_e_b), atol=1e-12)
    np.testing.assert_allclose(o.p_c_n, np.array(pp.p_T0) + 0.005 * a_n, atol=1e-12)


def test_arm_at_the_com_gives_no_moment():
    pp = _pp()
    t = pp.arm.T1 + pp.arm.T_ramp + 1.0
    x, _ = _state_at(pp, t, (0.1, 0.05, -0.4), 0.004)
    o = outputs(x, pp)
    assert np.linalg.norm(o.f_T_n) > 1.0
    np.testing.assert_allclose(o.w_e_b[3:], 0.0, atol=1e-15)


def test_no_force_before_T1_even_when_penetrating():
    pp = _pp()
    x, _ = _state_at(pp, pp.arm.T1 - 0.5, (0.0, 0.0, 0.0), 0.01)
    o = outputs(x, pp)
    assert o.delta == pytest.approx(0.01) and np.all(o.f_T_n == 0.0) and np.all(o.w_e_b == 0.0)
    # through step(): nothing moves until T1 although the tip is 1 cm inside the beam
    early = dataclasses.replace(pp, arm=dataclasses.replace(pp.arm, T1=0.2))
    x, _ = _state_at(early, 0.0, (0.0, 0.0, 0.0), 0.01)
    p0 = x.p_n.copy()
    for _ in range(200):
        x = step(x, x.w, early, DT)
    assert x.t == pytest.approx(0.2) and np.all(x.xi == 0.0) and np.allclose(x.p_n, p0, atol=1e-12)
    assert outputs(x, early).f_T_n[1] == pytest.approx(early.contact.k_c * 0.01, rel=1e-6)
    x = step(x, x.w, early, DT)
    assert x.xi[1] > 0.0 and x.p_n[1] < p0[1]  # now the beam is pushed and the vehicle pushed back


def test_no_force_when_separated():
    pp = _pp()
    t = pp.arm.T1 + pp.arm.T_ramp + 1.0
    x, _ = _state_at(pp, t, (0.0, 0.0, 0.0), -0.01, v_b=(0.0, 2.0, 0.0))  # approaching fast, 1 cm away
    o = outputs(x, pp)
    assert o.delta == 0.0 and o.delta_dot == 0.0 and np.all(o.f_T_n == 0.0)


# --- energy ------------------------------------------------------------------------------------------
def _energy(x, pp):
    """Vehicle kinetic + beam + contact-spring energy (thrust balances gravity at hover speeds)."""
    vp = pp.vehicle
    J = np.array(vp.J)
    M = pp.alpha * np.array(pp.beam.M_B)
    K = pp.alpha * np.array(pp.beam.K_B)
    o = outputs(x, pp)
    d, k, dm = o.delta, pp.contact.k_c, pp.contact.delta_max
    e_c = 0.5 * k * min(d, dm) ** 2 + k * dm * max(0.0, d - dm)
    return (0.5 * vp.mass * x.v_b @ x.v_b + 0.5 * x.omega_b @ (J * x.omega_b)
            + 0.5 * M @ x.xi_dot ** 2 + 0.5 * K @ x.xi ** 2 + e_c), o


def _bounce(a_b, alpha, conservative, v0=0.3, T=2.5):
    """Free vehicle (hover speeds, zero net force) flies into the beam tip along a_b and comes back."""
    pp = _pp(a_b=a_b, alpha=alpha)
    arm = dataclasses.replace(pp.arm, s_star=0.0, T1=0.0)  # rigid arm tip at the CoM, contact live
    if conservative:
        vp = with_overrides(pp.vehicle, C_t=[0.0] * 3, C_r=[0.0] * 3)
        beam = with_overrides(pp.beam, C_B=[0.0] * 3)
        cp = with_overrides(pp.contact, b_c=0.0)
        pp = dataclasses.replace(pp, vehicle=vp, beam=beam, contact=cp, arm=arm)
    else:
        pp = dataclasses.replace(pp, arm=arm)
    a = np.array(a_b, float)
    x = initial_state(pp, p_n0=np.array(pp.p_T0) - 0.01 * a)
    x = flat.replace(x, v_b=v0 * a)
    E0, _ = _energy(x, pp)
    Es, F = [], []
    for _ in range(int(T / DT)):
        x = step(x, x.w, pp, DT)
        e, o = _energy(x, pp)
        Es.append(e)
        F.append(np.linalg.norm(o.f_T_n))
    return E0, np.array(Es), np.array(F), x


@pytest.mark.parametrize("a_b,alpha", [((0.0, 1.0, 0.0), 1.0), ((0.0, 0.0, 1.0), 0.75),
                                       ((1.0, 0.0, 0.0), 1.25)])
def test_conservative_push_release_cycle_keeps_energy(a_b, alpha):
    """b_c = C_B = C_t = C_r = 0: the contact is a spring; energy after separation equals before
    (to 0.1%: the residue is the O(dt) timing of touch-down and lift-off inside a step)."""
    E0, E, F, x = _bounce(a_b, alpha, conservative=True)
    assert F.max() > 0.5 and F[-1] == 0.0  # contact happened and ended
    assert np.max(E) <= E0 * (1 + 1e-3)  # never more energy than at the start
    assert E[-1] == pytest.approx(E0, rel=1e-3)
    v_along = x.v_b @ np.array(a_b)
    assert v_along < 0.0  # the vehicle came back


@pytest.mark.parametrize("a_b,alpha", [((0.0, 1.0, 0.0), 1.0), ((1.0, 0.0, 0.0), 1.25)])
def test_dissipative_push_release_cycle_loses_energy_monotonically(a_b, alpha):
    E0, E, F, _ = _bounce(a_b, alpha, conservative=False)
    assert F.max() > 0.5
    assert E[-1] < 0.95 * E0
    assert np.all(np.diff(np.concatenate([[E0], E])) <= 1e-6 * E0)


@pytest.mark.parametrize("a_b,alpha,expect_mm", [((0.0, 1.0, 0.0), 0.25, 19.9), ((0.0, 1.0, 0.0), 1.0, 19.65),
                                                 ((0.0, 0.0, 1.0), 1.25, 19.56),
                                                 ((1.0, 0.0, 0.0), 1.25, 0.0037)])
def test_held_vehicle_and_arm_at_s_star_deflect_beam_by_series_springs(a_b, alpha, expect_mm):
    """Vehicle held (huge mass, same hover thrust), arm at s*: contact and beam springs in series,
    xi = s* k_c / (k_c + alpha K_B) (docs/paper-notes.md, note 1: 19.9 / 19.65 / 19.56 mm for alpha
    0.25 / 1 / 1.25, close to Table 3's 20.1 / 19.6 / 19.5 mm)."""
    pp = _pp(a_b=a_b, alpha=alpha)
    vp = with_overrides(pp.vehicle, mass=1e7, g=pp.vehicle.mass * pp.vehicle.g / 1e7, J=[1e6] * 3)
    arm = dataclasses.replace(pp.arm, T1=0.0, T_ramp=0.5, T_hold=5.0)
    pp = dataclasses.replace(pp, vehicle=vp, arm=arm)
    x = initial_state(pp, p_n0=pp.p_T0)
    for _ in range(1500):
        x = step(x, x.w, pp, DT)
    i = int(np.argmax(np.abs(a_b)))
    k, K, s = pp.contact.k_c, alpha * pp.beam.K_B[i], pp.arm.s_star
    assert x.xi[i] == pytest.approx(s * k / (k + K), rel=1e-4)
    assert 1e3 * x.xi[i] == pytest.approx(expect_mm, abs=0.015)  # the notes round to 0.05 mm
    assert outputs(x, pp).f_T_n[i] == pytest.approx(K * x.xi[i], rel=1e-4)  # force balance on the tip


def test_contact_truth_equals_outputs():
    from ftx8_sim.plant import contact_truth
    pp = _pp()
    t = pp.arm.T1 + 1.0  # on the ramp: s' > 0 enters through b_c
    for eta, pen in (((0.2, -0.1, 0.5), 0.004), ((0.0, 0.0, 0.0), -0.01), ((0.1, 0.0, 0.0), 0.03)):
        x, _ = _state_at(pp, t, eta, pen, v_b=(0.01, -0.02, 0.03))
        x = flat.replace(x, xi=np.array([1e-6, 2e-3, -1e-3]), xi_dot=np.array([0.0, 0.01, 0.0]))
        f, a = contact_truth(x, pp)
        o = outputs(x, pp)
        np.testing.assert_allclose(f, o.f_T_n, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(a, o.a_n, rtol=1e-12, atol=1e-15)
    x, _ = _state_at(pp, pp.arm.T1 - 1.0, (0.0, 0.0, 0.0), 0.01)
    assert np.all(contact_truth(x, pp)[0] == 0.0)
