"""FA (eq. 5) against the analytic critically damped response; AA (Section 3.2) Lyapunov facts."""
import math

import numpy as np
import pytest

from ftx8_control.admittance import (AAParams, AdmittanceInputs, FAParams, aa_ideal_gains, aa_init,
                                     aa_step, fa_gains, fa_init, fa_step)
from ftx8_control.checks import BadInputError
from ftx8_interfaces_py.config import ConfigError, load_section, with_overrides

DT = 1e-3


@pytest.fixture(scope="module")
def fa():
    return load_section("config/control.yaml", FAParams, "fa", node="admittance")


@pytest.fixture(scope="module")
def aa():
    return load_section("config/control.yaml", AAParams, "aa", node="admittance")


def _inp(r=None, rd=None, rdd=None, f=None):
    z = np.zeros(4)
    return AdmittanceInputs(z.copy() if r is None else r, z.copy() if rd is None else rd,
                            z.copy() if rdd is None else rdd, z.copy() if f is None else f)


def test_fa_gains_are_the_papers(fa):
    M, C, K, w = fa_gains(fa)
    assert np.allclose(w, 2.0) and np.allclose(K, 4.0) and np.allclose(C, 4.0) and np.allclose(M, 1.0)


def test_fa_force_step_equals_analytic_critically_damped(fa):
    """M e'' + C e' + K e = F: e = F/K (1 - (1 + w t) e^{-w t}), zeta = 1, w = 2 rad/s."""
    s = fa_init(fa, DT)
    F = np.array([1.0, -0.5, 2.0, 0.1])
    r = np.array([1.0, 1.0, -1.0, 0.3])
    K, w = 4.0, 2.0
    err = 0.0
    for k in range(6000):
        t = k * DT
        s, o = fa_step(s, _inp(r=r, f=F), fa, DT)
        e = F / K * (1.0 - (1.0 + w * t) * math.exp(-w * t))
        ed = F / K * w * w * t * math.exp(-w * t)
        edd = F / K * w * w * (1.0 - w * t) * math.exp(-w * t)
        err = max(err, np.max(np.abs(o.q_sp - r - e)), np.max(np.abs(o.q_sp_dot - ed)),
                  np.max(np.abs(o.q_sp_ddot - edd)))
    assert err < 1e-10
    # no overshoot (zeta = 1) and the static compliance F / K
    assert np.allclose(o.q_sp - r, F / K, atol=1e-3 * np.abs(F).max())


def test_fa_without_force_is_the_reference(fa):
    s = fa_init(fa, DT)
    for k in range(500):
        r = np.array([math.sin(k * DT), 0.0, 0.0, 0.0])
        s, o = fa_step(s, _inp(r=r, rd=np.array([math.cos(k * DT), 0, 0, 0])), fa, DT)
        assert np.array_equal(o.q_sp, r)


def _ref(t):
    """Smooth, persistently exciting reference (two sinusoids) and its derivatives."""
    a = np.array([0.5, 0.3, 0.2, 0.1])
    w1, w2 = 0.7, 1.9
    r = a * (np.sin(w1 * t) + 0.5 * np.sin(w2 * t))
    rd = a * (w1 * np.cos(w1 * t) + 0.5 * w2 * np.cos(w2 * t))
    rdd = -a * (w1 * w1 * np.sin(w1 * t) + 0.5 * w2 * w2 * np.sin(w2 * t))
    return r, rd, rdd


def _smooth_step(t, T=2.0):
    """Raised-cosine move to a = (0.5, 0.3, 0.2, 0.1) over T, then hold (C1, with r'')."""
    a = np.array([0.5, 0.3, 0.2, 0.1])
    if t >= T:
        return a.copy(), np.zeros(4), np.zeros(4)
    x = math.pi * t / T
    return (a * 0.5 * (1.0 - math.cos(x)), a * 0.5 * math.pi / T * math.sin(x),
            a * 0.5 * (math.pi / T) ** 2 * math.cos(x))


def test_aa_ideal_gains_follow_reference_model_whatever_the_force(aa, fa):
    """At the ideal gains u cancels f_hat exactly (docs/paper-notes.md, note 1): q_sp = reference model."""
    frozen = with_overrides(aa, Gamma_a1=0.0, Gamma_a0=0.0, Gamma_b=0.0)
    s = aa_init(frozen, fa, np.zeros(4), np.zeros(4), DT)
    rng = np.random.default_rng(1)
    emax = 0.0
    for k in range(3000):
        r, rd, rdd = _ref(k * DT)
        s, o = aa_step(s, _inp(r, rd, rdd, f=rng.normal(0.0, 3.0, 4)), frozen, DT)
        emax = max(emax, np.abs(o.e_m).max())
    assert emax < 1e-12


def test_aa_matched_error_to_zero_and_lyapunov_not_increasing(aa, fa):
    frozen = with_overrides(aa, Gamma_a1=0.0, Gamma_a0=0.0, Gamma_b=0.0)
    s = aa_init(frozen, fa, np.zeros(4), np.zeros(4), DT)
    s.theta[0] += 1.0      # K1 off the ideal
    s.theta[1] -= 0.5      # K2
    s.theta[2] += 0.5      # Kr
    s.theta[3] += 0.2      # Kd
    V, E = [], []
    for k in range(12000):
        r, rd, rdd = _smooth_step(k * DT)
        s, o = aa_step(s, _inp(r, rd, rdd, f=np.full(4, 2.0)), frozen, DT)
        V.append(o.V_m.copy())
        E.append(np.abs(o.e_m).max(axis=1))
    V, E = np.array(V), np.array(E)
    dV = np.diff(V, axis=0)
    # V_q^m non-increasing to integration tolerance: forward Euler adds O(dt^2) per step
    assert np.max(dV) <= DT ** 2 * V[0].max()
    assert np.all(np.sum(np.maximum(dV, 0.0), axis=0) < 1e-3 * (V[0] - V[-1]))
    assert np.all(V[-1] < V[0])
    peak = E[:3000].max(axis=0)
    assert np.all(E[-1000:].max(axis=0) < 0.01 * peak)     # e^m -> 0


def test_aa_large_persistent_disturbance_stays_bounded(aa, fa):
    s = aa_init(aa, fa, np.zeros(4), np.zeros(4), DT)
    box = s.consts.box
    for k in range(15000):
        t = k * DT
        r, rd, rdd = _ref(t)
        f = np.array([10.0, -10.0, 8.0, 2.0]) + 5.0 * math.sin(3.0 * t)
        s, o = aa_step(s, _inp(r, rd, rdd, f=f), aa, DT)
        assert np.all(s.theta >= box.lo) and np.all(s.theta <= box.hi)
    assert np.all(np.isfinite(s.theta)) and np.all(np.abs(o.q_sp) < 10.0)
    assert np.all(o.M_hat >= 0.5) and np.all(o.M_hat <= 2.0)
    assert np.all(o.C_hat > 0.0) and np.all(o.K_hat > 0.0) and np.all(o.b > 0.0)


def test_aa_nan_rejected_state_untouched(aa, fa):
    s = aa_init(aa, fa, np.zeros(4), np.zeros(4), DT)
    before = s.theta.copy()
    with pytest.raises(BadInputError, match="w_hat"):
        aa_step(s, _inp(f=np.array([0.0, np.nan, 0.0, 0.0])), aa, DT)
    assert np.array_equal(s.theta, before)


def test_aa_bounds_must_contain_ideal(aa, fa):
    bad = with_overrides(aa, Kr_bounds=[5.0, 20.0])     # Kr* = 16/9 = 1.78 outside
    with pytest.raises(ConfigError, match="Kr"):
        aa_init(bad, fa, np.zeros(4), np.zeros(4), DT)
    M, C, K, _ = fa_gains(fa)
    K1, K2, Kr, Kd = aa_ideal_gains(M, C, K, 4.0 / 3.0, 1.0)
    assert np.allclose(Kr, 16.0 / 9.0) and np.allclose(K1, 4.0 - 16.0 / 9.0)


def _outer_band_fraction(theta, box):
    """Share of the parameters where the projection formula acts (f(theta) > 0)."""
    z = (theta - box.c) * box.inv_h
    return float(np.mean((1.0 + box.eps) * z * z - 1.0 > 0.0))


def test_aa_step_projection_active_is_proj_euler_per_element(aa, fa):
    """Every gain started in the outer band of its box (f > 0), one channel's just outside its box
    (the clamp puts it on the face), all driven by a large force: each new gain is mrac.proj_euler
    (inner-band shortcut, formula, clamp) of the old one with the adaptive law's rate (module doc)."""
    from ftx8_control.mrac import proj_euler
    s1 = aa_init(aa, fa, np.zeros(4), np.zeros(4), DT)
    box = s1.consts.box
    start = np.where(np.arange(7)[:, None] % 2 == 0, box.lo + 0.02 * (box.hi - box.lo),
                     box.hi - 0.02 * (box.hi - box.lo)) * np.ones((1, 4))
    start[:, 3] = np.where(np.arange(7) % 2 == 0, box.lo[:, 3] - 0.1, box.hi[:, 3] + 0.1)
    s1.theta[:] = start
    assert _outer_band_fraction(s1.theta, box) == 1.0
    rng = np.random.default_rng(11)
    active = []
    G = np.array([-aa.Gamma_1, -aa.Gamma_2, -aa.Gamma_r, aa.Gamma_d, aa.Gamma_a1, aa.Gamma_a0, -aa.Gamma_b])
    for k in range(2000):
        r, rd, rdd = _ref(k * DT)
        inp = _inp(r, rd, rdd, f=rng.normal(0.0, 40.0, 4))
        old = s1
        s1, o1 = aa_step(s1, inp, aa, DT)
        # the laws' rates from the step's own outputs (Sec. 3.2): sigma = (P01 e1 + P11 e2) b, ...
        c = old.consts
        e1, e2 = o1.e_m[:, 0], o1.e_m[:, 1]
        rr = inp.r - old.origin
        sigma = (c.P01 * e1 + c.P11 * e2) * old.theta[6]
        ec, ecd = old.x1 - rr, old.x2 - inp.r_dot
        sc = c.Pc[:, 0, 1] * (ec - old.xm1) + c.Pc[:, 1, 1] * (ecd - old.xm2)
        rates = G[:, None] * np.array([old.x1 * sigma, old.x2 * sigma, rr * sigma, sigma, ecd * sc,
                                       ec * sc, inp.w_hat * sc])
        want = np.array([[proj_euler(old.theta[j, i], rates[j, i], box.bands[4 * j + i], DT)
                          for i in range(4)] for j in range(7)])
        assert np.allclose(s1.theta, want, rtol=1e-12, atol=1e-12 * (box.hi - box.lo))
        if k == 0:      # clamped onto the faces
            assert np.array_equal(s1.theta[:, 3], np.where(np.arange(7) % 2 == 0, box.lo[:, 3],
                                                           box.hi[:, 3]))
        active.append(_outer_band_fraction(s1.theta, box))
    assert min(active) > 0.1      # the formula acted on part of the gains at every step
