"""Beam tip (Section 4, Table 2): exact ZOH step against the analytic static deflection, free vibration
frequency and decay, and the stiff 811 Hz axial mode inside the full plant at 1 ms."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ftx8_sim.beam import beam_natural, beam_step, beam_zoh
from ftx8_sim.plant import initial_state, load_plant_params, outputs, step

ROOT = Path(__file__).resolve().parents[2]
DT = 1e-3


def _pp(a_b=(0.0, 1.0, 0.0), alpha=1.0):
    return load_plant_params(ROOT / "config" / "vehicle.yaml", ROOT / "config" / "sim.yaml",
                             a_b=a_b, alpha=alpha, p_T0=(1.0, 1.0, -1.0))


def _analytic_free(x0, wn, zeta, t):
    """Underdamped free response from xi(0) = x0, xi'(0) = 0."""
    wd = wn * math.sqrt(1 - zeta ** 2)
    return x0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def test_natural_frequencies_are_the_papers_and_alpha_free():
    beam = _pp().beam
    (wx, zx), (wy, zy), (wz, zz) = beam_natural(beam)
    assert wx == pytest.approx(5099.0, rel=1e-3) and wx / (2 * math.pi) == pytest.approx(811.5, rel=1e-3)
    assert wy == pytest.approx(math.sqrt(10.78 / 0.02)) and wz == wy
    for alpha in (0.25, 1.25):
        np.testing.assert_allclose(beam_natural(beam, alpha), beam_natural(beam), rtol=1e-12)


@pytest.mark.parametrize("alpha", [0.25, 1.0, 1.25])
def test_static_deflection_is_force_over_scaled_stiffness(alpha):
    beam = _pp().beam
    zoh = beam_zoh(beam, alpha, DT)
    F = np.array([3.0, -0.4, 0.7])
    xi, xd = np.zeros(3), np.zeros(3)
    for _ in range(8000):  # y, z decay at C/(2M) = 6.25 1/s: 8 s is e^-50
        xi, xd = beam_step(xi, xd, F, zoh)
    np.testing.assert_allclose(xi, F / (alpha * np.array(beam.K_B)), rtol=1e-9)
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)


@pytest.mark.parametrize("alpha", [0.25, 1.25])
def test_free_vibration_samples_equal_the_analytic_response(alpha):
    """Exact ZOH: at 1 ms every sample of every axis, including the 811 Hz axis, is exact."""
    beam = _pp().beam
    zoh = beam_zoh(beam, alpha, DT)
    x0 = np.array([1e-5, 0.01, -0.02])
    xi, xd = x0.copy(), np.zeros(3)
    t = np.arange(1, 301) * DT
    got = []
    for _ in t:
        xi, xd = beam_step(xi, xd, np.zeros(3), zoh)
        got.append(xi)
    got = np.array(got)
    for i, (wn, zeta) in enumerate(beam_natural(beam, alpha)):
        np.testing.assert_allclose(got[:, i], _analytic_free(x0[i], wn, zeta, t), rtol=0,
                                   atol=1e-12 * abs(x0[i]) + 1e-20)


def test_free_vibration_period_and_decay_of_the_bending_axis():
    """Independent of the closed form: zero crossings give the damped period, peaks the decay."""
    beam = _pp().beam
    zoh = beam_zoh(beam, 1.0, DT)
    xi, xd = np.array([0.0, 0.01, 0.0]), np.zeros(3)
    ys = [xi[1]]
    for _ in range(3000):
        xi, xd = beam_step(xi, xd, np.zeros(3), zoh)
        ys.append(xi[1])
    y = np.array(ys)
    t = np.arange(len(y)) * DT
    idx = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    tc = t[idx] - y[idx] * DT / (y[idx + 1] - y[idx])  # linear interpolation of the crossings
    Td = 2 * np.mean(np.diff(tc))
    wn, zeta = beam_natural(beam)[1]
    assert Td == pytest.approx(2 * math.pi / (wn * math.sqrt(1 - zeta ** 2)), rel=1e-3)
    peaks = [k for k in range(1, len(y) - 1) if y[k] > y[k - 1] and y[k] >= y[k + 1]]
    decay = np.log(y[peaks[0]] / y[peaks[3]]) / (t[peaks[3]] - t[peaks[0]])
    assert decay == pytest.approx(zeta * wn, rel=1e-2)  # = C_B / (2 M_B) = 6.25 1/s


def test_axial_mode_in_the_full_plant_at_1ms_is_stable_and_accurate():
    """Arm along x_b pushes on the 811 Hz axis (alpha = 1.25): the 1 ms run matches a 20-sub-step run
    and the tip deflects quasi-statically by f_T,x / (alpha K_B,x)."""
    alpha = 1.25
    base = _pp(a_b=(1.0, 0.0, 0.0), alpha=alpha)
    arm = dataclasses.replace(base.arm, T1=0.02, T_ramp=0.15, T_hold=0.1)
    runs = {}
    for n in (1, 20):
        p = dataclasses.replace(base, arm=arm, substeps=n)
        x = initial_state(p, p_n0=p.p_T0)
        log = []
        for _ in range(450):
            x = step(x, x.w, p, DT)
            o = outputs(x, p)
            log.append(np.concatenate([o.xi, o.f_T_n, o.p_n, o.xi_dot]))
        runs[n] = np.array(log)
    a, ref = runs[1], runs[20]
    assert np.all(np.isfinite(a))
    fx = a[:, 3]
    assert fx.max() > 1.0  # the axis is excited
    np.testing.assert_allclose(a[:, 0], ref[:, 0], rtol=0, atol=1e-3 * np.max(np.abs(ref[:, 0])))
    np.testing.assert_allclose(a[:, 3], ref[:, 3], rtol=0, atol=1e-3 * fx.max())
    push = np.max(np.abs(ref[:, 6] - 1.0))  # the vehicle is pushed back by ~2 cm
    assert push > 0.01
    np.testing.assert_allclose(a[:, 6:9], ref[:, 6:9], rtol=0, atol=1e-3 * push)
    # quasi-static (the 811 Hz mode is far above the few-Hz load): at every sample alpha (K xi + C xi')
    # balances the contact force of eq. (9) at that sample (inertia M xi'' is negligible)
    Kx, Cx = alpha * base.beam.K_B[0], alpha * base.beam.C_B[0]
    loaded = fx > 0.5
    np.testing.assert_allclose((Kx * a[:, 0] + Cx * a[:, 9])[loaded], fx[loaded], rtol=1e-3)
