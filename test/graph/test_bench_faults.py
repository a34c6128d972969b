"""scripts/bench_faults.py (the name that runs scripts/bench/bench_faults.py), its main path: one case,
the attitude stage's process stopped for 1 s in a short free-running run (per-node layout). A stage
silent for 1 s is a loss of command at any speed (the simulator declares it after max_age_s +
hold_s + command_grace_s = 0.37 s of its own running), so the vehicle's own hold flies, the record
says so and the run is not clean; how far the vehicle went and how regular the world's loop was
depend on the machine and are printed, not asserted."""
import json
import math
import os
import subprocess
import sys

import pytest

from helpers.graph import ROOT

pytestmark = pytest.mark.graph


def test_bench_faults_stops_a_process_and_reports_the_vehicles_reaction(tmp_path, ros_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = tmp_path / "f.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_faults.py"), "--processes", "attitude",
                        "--stop-s", "1", "--t-end", "4", "--fault-at", "1.5", "--json", str(out)],
                       capture_output=True, text=True, env=env, timeout=600, cwd=str(ROOT))
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(out.read_text())
    assert list(res) == ["attitude stop"], list(res)
    (m,) = res["attitude stop"]
    assert m["exit"] == 3 and m["reaction"] == "hold" and "command lost" in m["status"], m
    assert m["command_lost_s"] >= 0.37 and m["t_fault"] >= 1.5, m
    for k in ("sim_period_max_ms", "failsafe_s", "excursion_m", "f_peak_N"):
        assert math.isfinite(m[k]), (k, m)
    assert "run 1  attitude stop" in r.stdout and "world period max" in r.stdout, r.stdout[-2000:]
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_faults.py"), "--processes", "pilot"],
                         capture_output=True, text=True, env=env, timeout=60, cwd=str(ROOT))
    assert bad.returncode == 2 and "pilot" in bad.stderr and "attitude" in bad.stderr, bad.stderr
