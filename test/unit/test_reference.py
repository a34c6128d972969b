"""Approach reference: C2 quintic from p_start to p_T0, derivatives consistent, done before T_arr."""
import numpy as np
import pytest

from ftx8_control.reference import reference_arrays
from ftx8_sim.scenario import load_scenario


@pytest.mark.parametrize("case", ["yb", "zb"])
def test_endpoints_and_hold(case):
    sc = load_scenario(case)
    r, rd, rdd = reference_arrays(0.0, sc)
    assert np.allclose(r[:3], sc.p_start) and np.allclose(rd, 0) and np.allclose(rdd, 0)
    for t in (sc.T_approach, sc.T_arr, 30.0):
        r, rd, rdd = reference_arrays(t, sc)
        assert np.allclose(r[:3], sc.p_T0, atol=1e-15) and np.allclose(rd, 0) and np.allclose(rdd, 0)
    assert sc.T_approach < sc.T_arr


def test_derivatives_match_finite_differences_and_are_continuous():
    sc = load_scenario("yb")
    h = 1e-5
    for t in np.linspace(0.01, sc.T_approach - 0.01, 37):
        r_p, rd_p, _ = reference_arrays(t + h, sc)
        r_m, rd_m, _ = reference_arrays(t - h, sc)
        _, rd, rdd = reference_arrays(t, sc)
        assert np.allclose((r_p - r_m) / (2 * h), rd, atol=1e-8)
        assert np.allclose((rd_p - rd_m) / (2 * h), rdd, atol=1e-6)
    # C2 at the junctions: r'' -> 0 at both ends of the blend
    for t in (1e-7, sc.T_approach - 1e-7):
        assert np.abs(reference_arrays(t, sc)[2]).max() < 1e-4
    # peak speed of a quintic is 15/8 * distance / T
    speeds = [np.linalg.norm(reference_arrays(t, sc)[1][:3]) for t in np.linspace(0, sc.T_approach, 601)]
    dist = np.linalg.norm(np.subtract(sc.p_T0, sc.p_start))
    assert max(speeds) == pytest.approx(15 / 8 * dist / sc.T_approach, rel=1e-4)


def test_reference_yaml_is_the_scenarios_reference():
    """The admittance node's own reference (config/reference.yaml, what it flies without a
    scenario) is the Section 4 one both scenarios give it (ScenarioParams.reference), and the
    trajectory depends only on those four parameters."""
    from ftx8_control.reference import ReferenceParams, load_reference_params
    from ftx8_interfaces_py.config import default_config_dir

    own = load_reference_params(default_config_dir("ftx8_control") / "reference.yaml")
    assert isinstance(own, ReferenceParams)
    for case in ("yb", "zb"):
        sc = load_scenario(case)
        assert sc.reference == own
        for t in (0.0, 1.3, 2.9, 5.0):
            for a, b in zip(reference_arrays(t, sc), reference_arrays(t, own)):
                assert np.array_equal(a, b)
