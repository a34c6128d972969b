"""Free-running controllers at other rates: odometry at 250 Hz, control at 500 Hz and 1 kHz.

``scripts/bench/bench_rates.py`` flies the four unchanged controller nodes in free-running mode against
the plant, in the plant's time (/clock), so what is asserted holds whatever the machine's load:
- each node steps exactly on the trigger samples its rate takes (1 kHz: every rotor-speed sample;
  500 Hz: every other one, the rest decimated by the stamps), with no slip and no failsafe step
  while odometry arrives only every 4 ms (held by the input guards);
- the measured time is right: the setpoint follows the batch run's (all 1 kHz) within 1 cm while
  the reference travels 0.5 m in these 1.5 s; a node integrating one 1 ms period per 2 ms sample
  (the time it would lose at 500 Hz without measured dt) would be 0.29 m behind by then;
- the vehicle flies the batch run's trajectory within 1 cm.
"""
import json
import subprocess
import sys

import pytest

from helpers.graph import ROOT, env_for

pytestmark = pytest.mark.graph


def test_controllers_at_500_hz_and_1_khz_with_250_hz_odometry_fly_the_batch_run(tmp_path, ros_domain):
    out = tmp_path / "rates.json"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench" / "bench_rates.py"), "--t-end", "1.5",
                        "--rates", "1000,500", "--odom-hz", "250", "--json", str(out)],
                       env=env_for(ros_domain), capture_output=True, text=True, timeout=600, cwd=str(ROOT))
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(out.read_text())
    n = 1501  # plant steps 0..1500
    for run, every in zip(res["runs"], (1, 2)):
        assert set(run["steps"].values()) == {(n - 1) // every + 1}, run
        assert sum(run["slips"].values()) == 0 and sum(run["failsafe_steps"].values()) == 0, run
        assert run["first_setpoint_s"] == 0.0
        assert run["max_dq_sp_m"] < 0.01, run
        assert run["max_dp_m"] < 0.01, run
    assert "control 500 Hz, odometry 250 Hz" in r.stdout
