"""Free-running start-up: the run starts when the chain first answers, in whatever order
the stages come up.

A per-node run on this machine once flew F_max 3.10 N against the lock-step 0.21 N with a clean
record: one DDS link of the graph had matched seconds late, so the simulator flew its plant open
loop on the initial rotor speeds while the admittance's reference was already on its way, and the
position MRAC met a large setpoint step when it finally started. ``test/fixtures/late_stage`` makes
a stage deaf to one input for its first seconds on purpose. What the code guarantees, at any speed:
the plant waits at t = 0 until the chain answers (the record's ``start_wait_s`` covers the deaf
time), the admittance's reference runs from the announced run start (``/ftx8/run/start``), and a
run whose record says clean flies the batch run's trajectory, up to the reference's start lag it
reports (``start_lag_s``).
"""
import json

import numpy as np
import pytest

from helpers.graph import ROOT, free_outcome, reap, start_launch

FAULT_DIR = ROOT / "test" / "fixtures" / "late_stage"
DEAF_S = 2.0
T_END = 4.0
#: m: free-running against the batch run, beyond what the reported start lag explains (measured
#: 0.15 mm in a clean 40-s per-node run; before the fix a 3-s deaf position node left the vehicle
#: 0.49 m behind in the first 4 s)
P_TOL = 0.01


@pytest.mark.graph
def test_a_stage_that_comes_up_late_delays_the_run_instead_of_missing_its_start(tmp_path, ros_domain):
    import os
    env = {"PYTHONPATH": os.pathsep.join(p for p in (str(FAULT_DIR), os.environ.get("PYTHONPATH", "")) if p),
           "FTX8_TEST_DEAF": f"position:/ftx8/setpoint/pose:{DEAF_S}"}
    p = start_launch(ros_domain, "--mode", "free", "--layout", "per-node", "--t-end", str(T_END),
                     "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"), extra_env=env)
    rc, out, err = reap(p, 240)
    assert "test fault: position deaf to /ftx8/setpoint/pose" in err, err[-3000:]   # the fault was applied
    if free_outcome(rc, err) == "failsafe":
        return  # named and non-zero: a machine too starved to fly 4 s free-running
    rec = json.loads((tmp_path / "f.json").read_text())
    # the position node could not step before DEAF_S had passed, so neither could the chain answer
    assert rec["start_wait_s"] >= DEAF_S, rec
    assert rec["start_lag_s"] is not None, rec
    g = np.load(tmp_path / "f.npz")
    from ftx8_sim.batch import run
    _, b = run("yb", "aa", 1.0, log=True, t_end=T_END)
    assert g["t"].shape == b["t"].shape and np.all(np.isfinite(g["p_n"]))
    assert np.array_equal(g["p_n"][0], b["p_n"][0])   # t = 0 is the initial state: it did not fly open loop
    if rec["status"] != "ok":
        return  # not clean (slips drop real time, so the plant runs behind the stamps): said so, exit 3
    assert rc == 0
    v_max = float(np.max(np.linalg.norm(np.diff(b["p_n"], axis=0), axis=1)) / (b["t"][1] - b["t"][0]))
    dev = float(np.max(np.linalg.norm(g["p_n"] - b["p_n"], axis=1)))
    assert dev < P_TOL + v_max * rec["start_lag_s"], (dev, v_max, rec["start_lag_s"])
