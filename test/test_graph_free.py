"""Free-running mode (wall clock) in one process: the simulator keeps real time, the controllers run
on their own 1 kHz timers against it, and the vehicle flies the start of the y_b approach as the
batch run does, within the jitter of unsynchronised timers (limits: docs/hardware_bridge.md)."""
import json

import numpy as np

from ftx8_control.batch import run
from graph_helpers import run_launch


def test_free_running_single_process_tracks_like_the_batch_run(tmp_path):
    t_end = 3.0
    rc, out, err = run_launch(44, "--mode", "free", "--single-process", "--t-end", str(t_end),
                              "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"),
                              "--quiet", timeout=90)
    assert rc == 0, err[-3000:]
    g = np.load(tmp_path / "f.npz")
    rec = json.loads((tmp_path / "f.json").read_text())
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end)
    assert g["t"].shape == b["t"].shape
    # the simulator held the wall clock (it catches up late ticks; it does not wait)
    assert rec["sim_s"] / rec["wall_s"] > 0.8
    q_sp = g["q_sp"]
    first = int(np.argmax(np.all(np.isfinite(q_sp), axis=1)))  # NaN = no setpoint received yet
    assert first < 500 and np.all(np.isfinite(q_sp[first:])) and np.all(np.isfinite(g["p_n"]))
    dev = np.max(np.abs(g["p_n"] - b["p_n"]))
    # not secretly lock-step (timer phase makes it differ) ...
    assert dev > 1e-6
    # ... but the same flight: ~2 cm at most from controllers starting a few ms late on the moving
    # reference; a controller stepping on stale data or in failsafe would be decimetres off
    assert dev < 0.06, dev
    err_free = np.linalg.norm(g["p_n"][first:] - q_sp[first:, :3], axis=1).max()
    err_batch = np.linalg.norm(b["p_n"] - b["q_sp"][:, :3], axis=1).max()
    assert err_free < err_batch + 0.03
