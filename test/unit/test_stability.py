"""ftx8_sim.linearise against systems with known poles, and scripts/stability.py's main path."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from ftx8_sim import linearise as L

ROOT = Path(__file__).resolve().parents[2]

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


@pytest.fixture(scope="module")
def hover():
    """zb AA in the hover before contact (t = 5 s), default config: state and parameters."""
    return L.hold_state("zb", "aa", None, 5.0)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_hold_state_is_the_batch_runs_state(hover):
    from ftx8_sim import batch

    x = hover[0]
    _, log = batch.run("zb", "aa", None, log=True, t_end=5.0, log_internals=False)
    assert log["t"][-1] == x.t == 5.0
    np.testing.assert_array_equal(log["p_n"][-1], x.p_n)      # the same steps, bit for bit
    np.testing.assert_array_equal(log["omega"][-1], x.w)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_packer_round_trip_and_the_map_at_the_operating_point(hover):
    x, cs, sc, pp, cp = hover
    pk = L.StatePacker(x, cs, x.q)
    v = pk.pack(x, cs)
    assert v.size == pk.n == len(pk.labels)
    att = v[[i for i, lab in enumerate(pk.labels) if lab.startswith("plant.att_")]]
    np.testing.assert_allclose(att, 0.0, atol=1e-15)         # the chart is based at the hold attitude
    x2, cs2 = pk.unpack(v, x, cs)
    np.testing.assert_allclose(pk.pack(x2, cs2), v, atol=1e-15)
    np.testing.assert_allclose(x2.q, x.q, atol=1e-15)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_closed_loop_linearisation_in_hover(hover):
    x, cs, sc, pp, cp = hover
    lin = L.linearise(x, cs, sc, pp, cp)
    assert lin.A.shape == (len(lin.labels), len(lin.labels))
    # the task origins and the observer's reference momenta are constants: dropped, not modes
    assert {"position.origin_z", "aa.origin_z", "observer.h0_z"} <= set(lin.dropped)
    # the default config is stable in hover; its z loop mode is the vehicle's (p_z, v_z)
    assert lin.max_sigma < 0.0
    zmodes = [m for m in L.non_neutral(lin) if m.freq_hz > 0.3 and m.top[0][0] in ("plant.v_b_z", "plant.p_n_z")]
    assert zmodes
    # freezing the z integrators (Theta_z, K_d,z) removes them from the state
    fr = L.linearise(x, cs, sc, pp, cp, freeze=["position.Theta3_z", "position.Kd_z"])
    assert fr.frozen == ["position.Theta3_z", "position.Kd_z"]
    with pytest.raises(ValueError, match="matches no state"):
        L.linearise(x, cs, sc, pp, cp, freeze=["position.nothing"])


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_script_main_path_sweep(tmp_path, capsys):
    from ftx8_sim.cli import stability

    js = tmp_path / "s.json"
    rc = stability.main(["--t-hold", "5", "--sweep", "control.yaml:position.position.Gamma_Theta",
                         "--values", "2", "30", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "predicted onset (max Re s = 0): Gamma_Theta =" in out
    rows = json.loads(js.read_text())["sweep"]
    assert [r["value"] for r in rows] == [2, 30]
    # Gamma_Theta = 30 is unstable in hover: the batch run's z oscillation grows (docs/beyond.md section 8)
    assert rows[0]["max_re_s"] < 0.0 < rows[1]["max_re_s"]
    assert rows[1]["dominant_oscillatory"]["top"][0][0] in ("plant.v_b_z", "plant.p_n_z")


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
