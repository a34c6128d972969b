"""ftx8_sim.linearise against systems with known poles, (at the batch run's operating point, and scripts/stability.py's main path: test/sim/test_stability_hold.py)."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from ftx8_sim import linearise as L


DT = 1e-3


def _msd(m=0.95, k=37.5, c=1.2):
    """Mass-spring-damper m x'' + c x' + k x = 0: A, and its poles -zeta w +- i w sqrt(1 - zeta^2)."""
    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    w = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    return A, w, zeta


def test_mass_spring_damper_poles_through_the_finite_differences():
    A, w, zeta = _msd()
    Ad = expm(A * DT)                          # exact discretisation: z = exp(s dt)
    x0 = np.array([0.3, -0.1])

    def F(x):                                  # nonlinear, with the Jacobian Ad at x0
        d = x - x0
        return x0 + Ad @ d + 0.5 * np.array([d[0] ** 2, d[0] * d[1]])

    J = L.jacobian(F, x0, eps=1e-6)
    np.testing.assert_allclose(J, Ad, atol=1e-9)
    ms = L.modes(J, DT, ["x", "x_dot"])
    assert len(ms) == 1                        # a complex pair is reported once
    m = ms[0]
    assert m.sigma == pytest.approx(-zeta * w, rel=1e-6)
    assert m.freq_hz == pytest.approx(w * math.sqrt(1 - zeta ** 2) / (2 * math.pi), rel=1e-6)
    assert m.zeta == pytest.approx(zeta, rel=1e-5)
    assert sum(share for _, share in m.top) == pytest.approx(1.0)


def test_first_order_lag_chain_poles_and_participation():
    taus = (0.15, 0.5, 2.0)                     # x1' = -x1/t1 + u ; x2' = (x1 - x2)/t2 ; x3' = (x2 - x3)/t3
    A = np.array([[-1 / taus[0], 0, 0], [1 / taus[1], -1 / taus[1], 0], [0, 1 / taus[2], -1 / taus[2]]])
    Ad = expm(A * DT)
    J = L.jacobian(lambda x: Ad @ x, np.zeros(3))
    ms = L.modes(J, DT, ["lag1", "lag2", "lag3"])
    assert [m.sigma for m in ms] == pytest.approx([-1 / taus[2], -1 / taus[1], -1 / taus[0]], rel=1e-7)
    assert all(m.freq_hz == 0.0 and m.zeta == pytest.approx(1.0) for m in ms)
    # lower-triangular A: each pole belongs to its own lag alone
    assert [m.top[0][0] for m in ms] == ["lag3", "lag2", "lag1"]
    assert [m.top[0][1] for m in ms] == pytest.approx([1.0, 1.0, 1.0])


def test_unstable_and_deadbeat_poles():
    s = L.continuous_poles([math.exp(0.5 * DT), 0.0], DT)
    assert s[0].real == pytest.approx(0.5, rel=1e-9) and s[1].real == -math.inf


def test_jacobian_rejects_bad_input():
    with pytest.raises(ValueError, match="x0"):
        L.jacobian(lambda x: x, np.array([np.nan]))
    with pytest.raises(ValueError, match="eps"):
        L.jacobian(lambda x: x, np.zeros(2), eps=0.0)


def test_onset_interpolates_the_sign_change():
    assert L.onset([10, 20, 30], [-0.2, -0.1, 0.1]) == pytest.approx(25.0)
    assert L.onset([10, 20], [-0.2, -0.1]) is None


def test_growth_rate_of_a_known_envelope():
    # e(t + 1 s) = e^sigma e(t): the 1-s bin maxima grow by exactly e^sigma
    t = np.arange(0, 8000) * DT
    for sigma in (-0.4, 0.0, 0.25):
        e = np.exp(sigma * t) * np.sin(2 * math.pi * t + 0.3)
        assert L.growth_rate(t, e, 1.0, 7.0) == pytest.approx(sigma, abs=1e-9)
    with pytest.raises(ValueError, match="3 bins"):
        L.growth_rate(t, e, 1.0, 3.0)


def test_script_help_and_bad_input(capsys):
    from ftx8_sim.cli import stability

    with pytest.raises(SystemExit) as ex:
        stability.main(["--help"])
    assert ex.value.code == 0
    assert stability.main(["--t-hold", "11"]) == 2
    assert "--t-hold = 11.0" in capsys.readouterr().err
    assert stability.main(["--simulate"]) == 2
    assert "--simulate and --perturbed need --sweep" in capsys.readouterr().err
    assert stability.main(["--sweep", "control.yaml:position.position.Gamma_Tht", "--values", "1"]) == 2
    assert "Gamma_Tht" in capsys.readouterr().err
    assert stability.main(["--sweep", "control.yaml:position.position.Gamma_Theta"]) == 2
    assert stability.main(["--t-hold", "8", "--perturbed", "--sweep", "control.yaml:position.position.Gamma_Theta",
                           "--values", "2"]) == 2
    assert "--perturbed: --t-hold = 8.0 must lie in the contact hold" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ex:
        stability.main(["--case", "xb"])
    assert ex.value.code == 2
