"""Scenario files load strictly and describe the paper's Section 4 cases."""
import pytest

from ftx8_interfaces_py.config import ConfigError
from ftx8_sim.scenario import load_scenario


def test_paper_cases():
    yb, zb = load_scenario("yb"), load_scenario("zb")
    assert yb.a_b == (0.0, 1.0, 0.0) and zb.a_b == (0.0, 0.0, 1.0)
    assert yb.alphas == (0.25, 1.0, 1.25) and zb.alphas == (0.75, 1.0, 1.25)
    assert yb.p_T0 == zb.p_T0 == (1.0, 1.0, -1.0)
    assert yb.dt == 0.001 and yb.T_arr == 10.0


def test_bad_values_are_named(tmp_path):
    src = (load_scenario("yb").path("vehicle_file").parent / "scenarios" / "yb.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    for needle in ("a_b: [0.0, 1.0, 0.0]", "T_approach: 3.0", "controller: aa", "dt: 0.001"):
        assert needle in src, needle  # the edits below must hit the file
    bad.write_text(src.replace("a_b: [0.0, 1.0, 0.0]", "a_b: [0.0, 2.0, 0.0]"))
    with pytest.raises(ConfigError, match=r"bad.yaml.*a_b"):
        load_scenario(str(bad))
    bad.write_text(src.replace("T_approach: 3.0", "T_approach: 12.0"))
    with pytest.raises(ConfigError, match="T_approach = 12.0 must be < T_arr"):
        load_scenario(str(bad))
    bad.write_text(src.replace("controller: aa", "controller: pid"))
    with pytest.raises(ConfigError, match=r"controller = 'pid': must be one of"):
        load_scenario(str(bad))
    bad.write_text(src.replace("dt: 0.001", "dt: 0.001\n      extra_key: 1"))
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['extra_key'\]"):
        load_scenario(str(bad))
    with pytest.raises(ConfigError, match="unknown scenario 'xb'"):
        load_scenario("xb")
    with pytest.raises(ConfigError, match="alpha = 0.0: must be > 0.0"):
        load_scenario("yb", alpha=0.0)
