"""FT-X8 geometry vs the paper's Lambda (Section 2), rank, and the hover equilibrium of eq. (4)."""
import math
from pathlib import Path

import numpy as np
import pytest

from ftx8_interfaces_py.config import load_section, with_overrides
from ftx8_control.vehicle import (VehicleParams, geometry_effectiveness, hover_rotor_speeds, nominal_lambda,
                              rotor_geometry)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def vp():
    return load_section(ROOT / "config" / "vehicle.yaml", VehicleParams, "vehicle")


def test_geometry_equals_lambda_with_zero_heights_and_unit_effectiveness(vp):
    ideal = with_overrides(vp, h_t=0.0, h_b=0.0, lower_effectiveness=1.0)
    G = geometry_effectiveness(ideal)
    np.testing.assert_allclose(G, nominal_lambda(vp), rtol=0, atol=1e-15)
    # the ideal=True shortcut is the same model
    np.testing.assert_allclose(geometry_effectiveness(vp, ideal=True), G, rtol=0, atol=1e-15)


@pytest.mark.parametrize("beta_deg", [5.0, 31.0, 60.0, 85.0])
def test_lambda_rank_six_for_beta_in_open_interval(vp, beta_deg):
    v = with_overrides(vp, beta_deg=beta_deg)
    assert np.linalg.matrix_rank(nominal_lambda(v)) == 6
    assert np.linalg.matrix_rank(geometry_effectiveness(v)) == 6


def test_lambda_sigma_entries_match_paper_formulas(vp):
    L = nominal_lambda(vp)
    b = math.radians(31.0)
    D = 2 * 0.0885
    s1 = math.sqrt(2) / 4 * D * math.cos(b)
    s2 = s1 - 1.04e-8 / 1.21e-6 * math.sin(b)
    s3 = 1.04e-8 / 1.21e-6 * math.cos(b) + math.sqrt(2) / 4 * D * math.sin(b)
    assert L[4, 0] == pytest.approx(s1, rel=1e-12)
    assert L[3, 1] == pytest.approx(s2, rel=1e-12)
    assert L[5, 0] == pytest.approx(s3, rel=1e-12)
    np.testing.assert_allclose(L[2], -math.cos(b), rtol=1e-12)


def test_thrust_axes_are_unit_and_tilted_by_beta(vp):
    _, axes, spin, _ = rotor_geometry(vp)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.degrees(np.arccos(-axes[:, 2])), 31.0, rtol=1e-12)
    # coaxial pairs (1,6), (2,5), (3,8), (4,7) counter-rotate: hover reaction torque cancels
    for i, j in ((0, 5), (1, 4), (2, 7), (3, 6)):
        assert spin[i] == -spin[j]


def test_hover_speeds_of_real_geometry_give_zero_net_wrench(vp):
    G = geometry_effectiveness(vp)
    w = hover_rotor_speeds(vp)
    wrench = G @ (vp.k_f * w ** 2)
    gravity = np.array([0, 0, vp.mass * vp.g, 0, 0, 0])
    np.testing.assert_allclose(wrench + gravity, 0.0, atol=1e-12)
    assert np.all((w > vp.w_min) & (w < vp.w_max))
    # docs/paper-notes.md, note 7: about 1117 rad/s with the 0.8 factor, about 1060 rad/s nominal
    assert np.mean(w) == pytest.approx(1117, rel=0.03)
    w_nom = hover_rotor_speeds(vp, nominal_lambda(vp))
    assert np.mean(w_nom) == pytest.approx(1060, rel=0.03)


def test_real_geometry_loses_lift_against_nominal(vp):
    """The 0.8 lower-rotor factor costs about 10% of lift at equal speeds (docs/paper-notes.md, note 7)."""
    f = np.full(8, 1.0)
    lift_real = -(geometry_effectiveness(vp) @ f)[2]
    lift_nom = -(nominal_lambda(vp) @ f)[2]
    assert lift_real / lift_nom == pytest.approx(0.9, abs=1e-12)
