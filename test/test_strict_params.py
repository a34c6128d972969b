"""Unknown keys in a node's --params-file are errors (issue 12): file, key and value named, exit 2.
rclpy keeps an override that no parameter declaration asks for unused, so a typo ran on the default."""
import subprocess
import sys

import pytest

from graph_helpers import LAUNCH, ROOT, env_for

pytestmark = pytest.mark.graph


def _node(domain, *argv, timeout=60):
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=timeout,
                          env=env_for(domain), cwd=str(ROOT))


def test_typo_key_in_a_controller_nodes_params_file_stops_it(tmp_path, ros_domain):
    f = tmp_path / "typo.yaml"
    f.write_text("/**:\n  ros__parameters:\n    hold_S: 0.5\n")
    r = _node(ros_domain, "-m", "ftx8_control.nodes.stages", "observer", "--ros-args", "--params-file", str(f))
    assert r.returncode == 2, r.stderr[-2000:]
    assert f"{f}: /**.ros__parameters.hold_S = 0.5: unknown parameter of node /observer" in r.stderr
    assert "did you mean hold_s" in r.stderr


def test_typo_in_a_nested_model_key_and_in_a_p_argument(tmp_path, ros_domain):
    f = tmp_path / "control.yaml"
    src = (ROOT / "config" / "control.yaml").read_text()
    f.write_text(src.replace("      K_tau: 5.0", "      K_tua: 5.0", 1))
    r = _node(ros_domain, "-m", "ftx8_control.nodes.stages", "observer", "--ros-args", "--params-file", str(f),
              "-p", "max_age:=0.5")
    assert r.returncode == 2, r.stderr[-2000:]
    # the node declares observer.K_tau from the config files; the file's misspelt one is named
    assert f"{f}: observer.ros__parameters.observer.K_tua = 5.0: unknown parameter of node /observer" in r.stderr
    assert "-p max_age:=0.5 = 0.5: unknown parameter" in r.stderr


def test_the_launchers_own_run_file_has_no_unknown_key(tmp_path, ros_domain):
    """The check must not refuse what launch.py passes every node (run file with /**, /**/ftx8_sim,
    /**/admittance sections) in a namespace."""
    r = subprocess.run([sys.executable, str(LAUNCH), "--domain-id", str(ros_domain), "--t-end", "0.2", "--quiet",
                        "--single-process"], capture_output=True, text=True, timeout=180, env=env_for(ros_domain),
                       cwd=str(ROOT))
    assert r.returncode == 0, r.stderr[-3000:]
