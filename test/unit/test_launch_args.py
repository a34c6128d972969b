"""launch.py's command line without a graph: --help, bad rates and contradictory plant options refused,
control.yaml's node names."""
import subprocess
import sys

import pytest

from helpers.graph import LAUNCH, ROOT


@pytest.mark.unit
def test_help():
    r = subprocess.run([sys.executable, str(LAUNCH), "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "--single-process" in r.stdout and "--json" in r.stdout


@pytest.mark.unit
def test_launch_rejects_bad_rates_and_bench_graph_help():
    r = subprocess.run([sys.executable, str(LAUNCH), "--telemetry-every", "0"], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 2 and "--telemetry-every 0" in r.stderr
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench" / "bench_graph.py"), "--help"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0 and "--repeat" in r.stdout and "lock-step node graph" in r.stdout


@pytest.mark.unit
def test_control_yaml_targets_the_controller_nodes():
    """config/control.yaml's top-level keys are the controller nodes' names, so --params-file reaches
    them (an edited copy is then refused by name: next test)."""
    import yaml

    from ftx8_interfaces_py import topics as tp

    doc = yaml.safe_load((ROOT / "config" / "control.yaml").read_text())
    assert set(doc) == set(tp.CONTROL_NODES)


@pytest.mark.parametrize("args,named", [
    (["--beam", "elastic"], "--beam elastic: only with --plant mujoco"),
    (["--plant", "mujoco", "--bridge"], "--plant mujoco with --bridge"),
    (["--plant", "mujoco", "--scenario", "sysid"], "--plant mujoco --scenario sysid"),
])
def test_plant_mujoco_contradictions_are_refused(args, named):
    r = subprocess.run([sys.executable, str(LAUNCH), *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and named in r.stderr, r.stderr
