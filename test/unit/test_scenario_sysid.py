"""The identification scenario ``sysid`` as a scenario (``config/scenarios/sysid.yaml``).

The scenario loader knows it (with its ``excitation`` section, the controllers' reference), the
places that iterate over the paper's Section 4 cases keep to y_b and z_b, the run's reference file
carries the excitation to the admittance node, and every reference user computes it through the one
compiled kernel.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_control.excitation import ExcitationParams, excitation_arrays, excitation_duration
from ftx8_control.reference import (ReferenceParams, load_trajectory, reference_arrays, trajectory_kernel,
                                    trajectory_vectors)
from ftx8_interfaces_py.config import ConfigError, default_config_dir
from ftx8_sim.scenario import CASES, SCENARIOS, SYSID, ScenarioParams, SysidScenarioParams, load_scenario

ROOT = Path(__file__).resolve().parents[2]
CFG = default_config_dir("ftx8_sim")
SYSID_TEXT = (CFG / "scenarios" / "sysid.yaml").read_text()


def test_sysid_is_a_scenario_but_not_a_section_4_case():
    assert CASES == ("yb", "zb") and SCENARIOS == CASES + (SYSID,)
    assert sorted(p.stem for p in (CFG / "scenarios").glob("*.yaml")) == sorted(SCENARIOS)
    sc = load_scenario("sysid")
    assert isinstance(sc, SysidScenarioParams) and sc.name == "sysid"
    assert isinstance(sc.reference, ExcitationParams) and sc.reference is sc.excitation
    assert sc.t_end >= excitation_duration(sc.excitation)
    for case in CASES:
        yb = load_scenario(case)
        assert type(yb) is ScenarioParams and isinstance(yb.reference, ReferenceParams)


def test_section_4_iterations_keep_to_yb_and_zb():
    from ftx8_sim import reproduction, sweep
    from ftx8_sim.study import configs

    assert {case for case, _c, _a in reproduction.runs_list()} == set(CASES)
    assert sweep.SweepSpec.__dataclass_fields__["cases"].default == CASES
    configs.validate_config_dir(CFG)        # every scenario file, sysid's too, loads strictly


def test_the_scenario_choices_are_the_loaders():
    from ftx8_sim.launcher import args
    from ftx8_sim.nodes.sim_node import SIM_EXTRA

    assert args.SCENARIOS == SCENARIOS and SIM_EXTRA["scenario"][2] == SCENARIOS
    assert args.parse(["--scenario", "sysid"], description="-").scenario == "sysid"


def test_a_shorter_run_is_an_override_the_file_must_cover_the_excitation(tmp_path):
    assert load_scenario("sysid", t_end=0.5).t_end == 0.5
    (tmp_path / "s.yaml").write_text(SYSID_TEXT.replace("t_end: 60.0", "t_end: 20.0"))
    end = excitation_duration(load_scenario("sysid").excitation)
    with pytest.raises(ConfigError, match=rf"s.yaml: scenario.t_end = 20.0: must be >= {end:.3f} s \(the excitation"):
        load_scenario(str(tmp_path / "s.yaml"))


@pytest.mark.parametrize("edit,match", [
    (lambda t: t[:t.index("    excitation:")], r"scenario.name = 'sysid': missing section 'excitation'"),
    (lambda t: t.replace("name: sysid", "name: yb"), r"section 'excitation' belongs to the scenario 'sysid'"),
    (lambda t: t.replace("      psi0: 0.0                 # rad, = scenario.psi0",
                         "      psi0: 0.1"), r"excitation.psi0 = 0.1 must equal scenario.psi0 = 0.0"),
    (lambda t: t.replace("T_dwell: 1.0", "T_dwel: 1.0"), r"s.yaml: excitation: unknown key\(s\) \['T_dwel'\]"),
    (lambda t: t.replace("T_move: 0.8", "T_move: 0.01"), r"s.yaml: excitation.T_move = 0.01: must be > 0.05"),
])
def test_bad_sysid_files_name_file_key_and_bound(tmp_path, edit, match):
    (tmp_path / "s.yaml").write_text(edit(SYSID_TEXT))
    with pytest.raises(ConfigError, match=match):
        load_scenario(str(tmp_path / "s.yaml"))


def test_a_section_4_file_named_sysid_needs_the_excitation(tmp_path):
    yb = (CFG / "scenarios" / "yb.yaml").read_text().replace("name: yb", "name: sysid")
    (tmp_path / "s.yaml").write_text(yb)
    with pytest.raises(ConfigError, match=r"missing section 'excitation'"):
        load_scenario(str(tmp_path / "s.yaml"))


def test_the_run_reference_file_carries_either_reference(tmp_path):
    """launch.py's reference file for the admittance node: the approach under ``reference``, the
    excitation under ``excitation``; read back equal; a file with both is refused."""
    from ftx8_sim.launcher.run_file import write_reference_file

    for case in ("yb", "sysid"):
        ref = load_scenario(case).reference
        write_reference_file(tmp_path / f"{case}.yaml", ref)
        assert load_trajectory(tmp_path / f"{case}.yaml") == ref
    # the excitation section (below admittance.ros__parameters) appended to the approach's file
    both = (tmp_path / "yb.yaml").read_text() + "".join(
        line + "\n" for line in (tmp_path / "sysid.yaml").read_text().splitlines()[2:])
    (tmp_path / "both.yaml").write_text(both)
    with pytest.raises(ConfigError, match=r"both 'reference' and 'excitation'"):
        load_trajectory(tmp_path / "both.yaml")


def test_every_path_computes_the_reference_through_one_kernel():
    """The fused loop's trajectory_kernel, the node's reference_arrays and the flight's
    excitation_arrays agree bit for bit, for the approach and for the excitation."""
    ex = load_scenario("sysid").reference
    ap = load_scenario("yb").reference
    out = np.empty(12)
    for t in (0.0, 1.3, 7.2, 7.95, 20.0, 59.0):
        RC, EV = trajectory_vectors(ex)
        fused = trajectory_kernel(t, RC, EV, out).copy()
        assert np.array_equal(fused, np.concatenate(reference_arrays(t, ex)))
        assert np.array_equal(fused, np.concatenate(excitation_arrays(t, ex)))
        RC, EV = trajectory_vectors(ap)
        assert np.array_equal(trajectory_kernel(t, RC, EV, out), np.concatenate(reference_arrays(t, ap)))


def test_simulate_flies_sysid_and_says_there_is_no_contact(tmp_path):
    js = tmp_path / "r.json"
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", "sysid",
                          "--t-end", "0.5", "--json", str(js), "--quiet"], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    rec = json.loads(js.read_text())
    assert rec["case"] == "sysid" and rec["status"] == "ok" and rec["sim_s"] == 0.5
    assert "the sysid scenario (the identification flight) has no contact" in res.stdout
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario", "sysid",
                          "--plant", "mujoco"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert bad.returncode == 2 and "--scenario sysid flies our plant only" in bad.stderr
