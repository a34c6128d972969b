"""The shared MRAC machinery (ftx8_control.mrac) against analytic answers: the Lyapunov matrix solves
P A + A^T P = -Q, sigma and e^T P e are what they say, and every adaptive-law step equals forward
Euler through the Lavretsky-Wise projection (written out here from its definition) and a clamp."""
from __future__ import annotations

import numpy as np
import pytest

from ftx8_control.mrac import ProjBox, euler_project, inner_band, lyap, proj_euler, second_order_zoh, sigma_and_quad

pytestmark = pytest.mark.unit
DT = 1e-3


def _proj_definition(theta, y, lo, hi, eps):
    """Proj(theta, y) for the scalar convex f of the box, straight from the definition:
    y - f grad f grad f y / |grad f|^2 where f > 0 and y grad f > 0 (scalar: y (1 - f))."""
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    f = ((1.0 + eps) * ((theta - c) / h) ** 2 - 1.0) / eps
    grad = 2.0 * (1.0 + eps) * (theta - c) / (h * h * eps)
    if f > 0.0 and y * grad > 0.0:
        return y - grad * grad * y * min(f, 1.0) / (grad * grad)
    return y


def test_lyap_solves_the_lyapunov_equation():
    w, zeta, Q = np.array([2.0, 4.0 / 3.0]), np.array([1.0, 0.7]), (1.0, 2.0)
    P = lyap(w, zeta, Q)
    for i in range(2):
        A = np.array([[0.0, 1.0], [-w[i] ** 2, -2.0 * zeta[i] * w[i]]])
        assert np.allclose(P[i] @ A + A.T @ P[i], -np.diag(Q), atol=1e-12)
        assert np.all(np.linalg.eigvalsh(P[i]) > 0.0)
        e = np.array([0.3, -1.7])
        sigma, quad = sigma_and_quad(P[i, 0, 0], P[i, 0, 1], P[i, 1, 1], *e)
        assert sigma == pytest.approx(e @ P[i] @ np.array([0.0, 1.0]), rel=1e-14)
        assert quad == pytest.approx(e @ P[i] @ e, rel=1e-14)


def test_second_order_zoh_is_the_exact_step_response():
    """ZOH of a unit input on x2 from rest: x1(t) = (1 - e^{-wt}(1 + wt)) / w^2 for zeta = 1."""
    w, dt = np.array([2.0]), 0.05
    Phi, Gam = second_order_zoh(w, np.array([1.0]), dt)
    x = np.zeros(2)
    for _ in range(40):
        x = Phi[0] @ x + Gam[0]
    t = 40 * dt
    assert x[0] == pytest.approx((1.0 - np.exp(-w[0] * t) * (1.0 + w[0] * t)) / w[0] ** 2, rel=1e-12)


def test_proj_euler_is_euler_through_proj_then_clamp():
    rng = np.random.default_rng(4)
    outer = 0
    for _ in range(300):
        lo = rng.uniform(-50.0, 50.0)
        hi = lo + rng.uniform(1e-3, 100.0)
        eps = rng.uniform(1e-3, 1.0)
        b = ProjBox([lo], [hi], eps)
        band = b.bands[0]
        assert band == inner_band((lo, hi, float(b.c[0]), float(b.inv_h[0]), b.eps))
        in_lo, in_hi = band[:2]
        assert lo < in_lo < in_hi < hi
        for t in np.r_[rng.uniform(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo), 10), rng.uniform(in_lo, in_hi, 5)]:
            y = rng.normal(0.0, 1e3)
            want = min(max(t + DT * _proj_definition(t, y, lo, hi, eps), lo), hi)
            assert proj_euler(t, y, band, DT) == pytest.approx(want, rel=1e-12, abs=1e-12 * (hi - lo))
            if in_lo < t < in_hi:   # the inner band: Proj = y exactly, no formula evaluated
                assert proj_euler(t, y, band, DT) == min(max(t + DT * y, lo), hi)
            else:
                outer += 1
    assert outer > 500


def test_euler_project_is_proj_euler_per_element():
    rng = np.random.default_rng(9)
    lo, hi = rng.uniform(-2.0, 0.0, (3, 7)), rng.uniform(0.5, 3.0, (3, 7))
    box = ProjBox(lo, hi, 0.1)
    theta = rng.uniform(lo - 0.1, hi + 0.1)
    rate = rng.normal(0.0, 100.0, (3, 7))
    got = euler_project(theta, rate, box, DT)
    assert got.shape == (3, 7)
    for idx in np.ndindex(3, 7):
        assert got[idx] == proj_euler(theta[idx], rate[idx], box.bands[idx[0] * 7 + idx[1]], DT)
    assert np.all(got >= lo) and np.all(got <= hi)


def test_init_matrices_are_memoised_as_copies_equal_to_the_direct_computation():
    from ftx8_control import mrac
    w, zeta, dt = np.array([2.0, 3.5]), np.array([0.7, 1.0]), 1e-3
    Phi, Gam = mrac.second_order_zoh(w, zeta, dt)
    P0, G0 = mrac._second_order_zoh(w, zeta, dt)
    assert np.array_equal(Phi, P0) and np.array_equal(Gam, G0)
    Phi[:] = 99.0                                  # a caller's copy: the memo is not touched
    Phi2, _ = mrac.second_order_zoh(w, zeta, dt)
    assert np.array_equal(Phi2, P0)
    assert not np.array_equal(mrac.second_order_zoh(w, zeta, 2e-3)[0], P0)   # dt is part of the key
    P = mrac.lyap(w, zeta, np.array([1.0, 2.0]))
    assert np.array_equal(P, mrac._lyap(w, zeta, np.array([1.0, 2.0])))
