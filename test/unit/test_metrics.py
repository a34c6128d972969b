"""The paper's metrics (Sec. 4.1) on hand-made signals with known answers."""
import math

import numpy as np
import pytest

from ftx8_sim.metrics import PAPER, compute_metrics, contact_interval, format_comparison

WINDOW = (10.0, 36.0)


def _signals(dt=1e-3, t_end=40.0):
    t = np.arange(0.0, t_end + dt / 2, dt)
    a = np.tile([0.0, 1.0, 0.0], (t.size, 1))
    return t, a


def test_constant_signals_give_exact_values():
    t, a = _signals()
    in_c = (t >= 12.0) & (t <= 30.0)
    f = np.zeros((t.size, 3))
    f[in_c, 1] = 0.2                      # 0.2 N along a_n inside [12, 30], zero elsewhere
    f[in_c, 0] = 5.0                      # off-axis force must not count
    p = np.zeros((t.size, 3))
    q = np.zeros((t.size, 4))
    p[:, 1] = 1e-3                        # |e_a| = 1 mm everywhere
    p[:, 2] = 0.5                         # off-axis error must not count
    xi = np.zeros((t.size, 3))
    xi[in_c, 1] = -0.019
    m = compute_metrics(t, a, p, q, f, xi, WINDOW)
    assert m["t_c"] == pytest.approx([12.0, 30.0], abs=1e-9)
    assert m["MAE_a"] == pytest.approx(1e-3, rel=1e-12)
    assert m["F_max"] == pytest.approx(0.2, rel=1e-12)
    assert m["F_MA"] == pytest.approx(0.2, rel=1e-12)
    assert m["xi_max"] == pytest.approx(0.019, rel=1e-12)


def test_sine_force_mean_absolute_value():
    # |A sin(w t)| over whole periods has mean 2A/pi; the trapezoid on 1 ms samples is exact to ~1e-6.
    t, a = _signals()
    A, w = 0.3, 2 * math.pi
    f = np.zeros((t.size, 3))
    mask = (t >= 10.0) & (t <= 36.0)
    f[mask, 1] = A * np.abs(np.sin(w * (t[mask] - 10.0))) + 0.0
    f[mask, 1] += 0.01                       # keep above the 1 mN threshold everywhere inside
    z = np.zeros((t.size, 3))
    m = compute_metrics(t, a, z, np.zeros((t.size, 4)), f, z, WINDOW)
    assert m["t_c"] == pytest.approx([10.0, 36.0])
    assert m["F_MA"] == pytest.approx(2 * A / math.pi + 0.01, rel=1e-5)
    assert m["F_max"] == pytest.approx(A + 0.01, rel=1e-6)


def test_interval_ignores_force_outside_window_and_below_threshold():
    t, a = _signals()
    fa = np.zeros(t.size)
    fa[(t > 5) & (t < 8)] = 1.0            # before T1: ignored
    fa[(t >= 11) & (t <= 20)] = 5e-4       # below 1 mN: ignored
    fa[(t >= 15) & (t <= 16)] = 0.1
    fa[(t > 37)] = 1.0                     # after the window: ignored
    i0, i1 = contact_interval(t, fa, WINDOW)
    assert t[i0] == pytest.approx(15.0) and t[i1] == pytest.approx(16.0)
    # along a tilted a_n the projection is used, and a negative (pulling) component counts by |.|
    a2 = np.tile([0.0, math.sqrt(0.5), math.sqrt(0.5)], (t.size, 1))
    f = np.zeros((t.size, 3))
    f[(t >= 15) & (t <= 16), 1] = -0.1
    m = compute_metrics(t, a2, f * 0, np.zeros((t.size, 4)), f, f * 0, WINDOW)
    assert m["F_max"] == pytest.approx(0.1 * math.sqrt(0.5))


def test_no_contact_gives_nan_not_zero():
    t, a = _signals()
    z = np.zeros((t.size, 3))
    m = compute_metrics(t, a, z, np.zeros((t.size, 4)), z, z, WINDOW)
    assert all(math.isnan(m[k]) for k in ("MAE_a", "F_max", "F_MA", "xi_max"))


def test_shape_mismatch_is_named():
    t, a = _signals()
    z = np.zeros((t.size, 3))
    with pytest.raises(ValueError, match="xi"):
        compute_metrics(t, a, z, np.zeros((t.size, 4)), z, z[:-1], WINDOW)


def test_paper_tables_and_comparison_text():
    assert PAPER[("yb", "aa", 1.25)]["F_max"] == 0.394
    assert PAPER[("zb", "fa", 0.75)]["MAE_a"] == 1.26e-3
    assert len(PAPER) == 12
    rec = dict(case="yb", controller="aa", alpha=1.0, MAE_a=9.66e-4 * 2, F_max=0.317, F_MA=0.183,
               xi_max=1.96e-2, t_c=[10.0, 36.0])
    text = format_comparison(rec)
    assert "2.000" in text and "1.000" in text
