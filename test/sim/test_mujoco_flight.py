"""The unchanged controllers flying the MuJoCo plant (ftx8_sim.mujoco): hover, the in-process run
against our plant, the crosscheck script's main path, the bridge plug.

Closed-loop runs (seconds each): tier ``sim``.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mujoco  # noqa: E402  (pinned in requirements.txt: missing, the tests fail rather than skip)

from ftx8_sim.batch import run, setup  # noqa: E402
from ftx8_sim.metrics import RECORD_KEYS  # noqa: E402
from ftx8_sim.mujoco.run import make_world, run_mujoco  # noqa: E402

pytestmark = pytest.mark.sim
ROOT = Path(__file__).resolve().parents[2]


def test_open_loop_hover_holds_still():
    """At the real geometry's hover speeds (eq. 4, ftx8_control.vehicle.hover_rotor_speeds) MuJoCo's
    vehicle stays put: the rotor map, mass and gravity agree."""
    sc, pp, _ = setup("yb", "aa")
    w = make_world(sc, pp)
    w0 = w.measurement().w.copy()
    for _ in range(2000):
        w.step(w0)
    y = w.measurement()
    assert np.abs(y.p_n - np.array(sc.p_start)).max() < 1e-9
    assert np.abs(y.omega_b).max() < 1e-9
    np.testing.assert_allclose(y.w, w0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("beam", ["tip", "elastic"])
def test_closed_loop_flight_follows_our_plant(beam):
    """The controllers fly MuJoCo along the approach as they fly our plant: the first 3 s within
    0.1 mm (the free flight is beam-independent: no contact before T1)."""
    rm, Lm = run_mujoco("yb", "aa", beam=beam, log=True, t_end=3.0)
    ro, Lo = run("yb", "aa", log=True, t_end=3.0)
    assert set(RECORD_KEYS) <= set(rm) and rm["plant"] == "mujoco" and rm["beam"] == beam
    assert Lm["p_n"].shape == Lo["p_n"].shape
    dev = np.abs(Lm["p_n"] - Lo["p_n"]).max()
    assert dev < 1e-4, dev
    assert np.abs(Lm["p_n"][-1] - Lo["p_n"][-1]).max() < 1e-4
    assert np.all(Lm["f_T_n"] == 0.0)                  # no contact before T1


def test_contact_run_force_and_observer():
    """Through the ramp into the hold: MuJoCo's mj_contactForce on a_n and our eq. (9) agree within
    1 % once s' = 0 (hold, t = 13.5 s; during the ramp MuJoCo's contact damping cannot see the arm's
    s', docs/mujoco.md), the metrics so far within 5 %, and the observer sees MuJoCo's force as it
    sees ours (at 13.5 s its estimate of the reaction -f still lags the ramp by its bandwidth: the
    hold-mean comparison over the 20-s hold is the cross-check's, docs/mujoco.md)."""
    rm, Lm = run_mujoco("yb", "aa", log=True, t_end=13.5)
    ro, Lo = run("yb", "aa", log=True, t_end=13.5)
    fm = np.einsum("ij,ij->i", Lm["a_n"], Lm["f_T_n"])
    fo = np.einsum("ij,ij->i", Lo["a_n"], Lo["f_T_n"])
    assert fm[-1] > 0.1
    assert fm[-1] == pytest.approx(fo[-1], rel=0.01)
    est_m = -np.dot(Lm["a_n"][-1], Lm["w_hat"][-1][:3])
    est_o = -np.dot(Lo["a_n"][-1], Lo["w_hat"][-1][:3])
    assert 0.5 * fm[-1] < est_m < fm[-1]               # the observer follows the ramp with its lag
    assert est_m == pytest.approx(est_o, rel=0.03)       # ... as on our plant
    for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
        assert rm[k] == pytest.approx(ro[k], rel=0.05), k


def test_crosscheck_script_main_path(tmp_path):
    out = tmp_path / "cc"
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "crosscheck.py"), "--out", str(out), "--t-end", "0.3",
                        "--cases", "yb", "--quiet"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "crosscheck.json").read_text())
    assert res["beam"] == "tip" and len(res["runs"]) == 6
    r0 = res["runs"][0]
    assert set(r0) >= {"case", "controller", "alpha", "ours", "mujoco", "paper"}
    assert set(r0["ours"]) == set(r0["mujoco"]) == {"MAE_a", "F_max", "F_MA", "xi_max"}
    assert 0.0 <= res["free_flight_max_dev_m"] < 1e-4
    assert "| yb | FA | 0.25 | MAE_a |" in (out / "crosscheck.md").read_text()
    for n in (5, 6, 7):
        assert (out / f"fig{n}_overlay.png").stat().st_size > 0
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "crosscheck.py"), "--out", str(out), "--cases", "xb"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--cases" in bad.stderr


def test_mujoco_io_is_the_bridge_plug():
    """The VehicleIO over MuJoCo: held on the stand until armed, stepped to the clock once armed, and
    after a loss of command flying the vehicle's own reaction (PlantIO's)."""
    import time
    from ftx8_sim.mujoco.io import MujocoIO
    io = MujocoIO()
    s0 = io.read(0)
    assert io.k == 0
    io.write(np.array(s0.w))
    io.arm()
    time.sleep(0.05)
    s1 = io.read(0)
    assert io.k >= 1                  # at least one step of the 50 ms that passed
    assert np.abs(np.array(s1.p_n) - np.array(s0.p_n)).max() < 1e-6    # hover command: still
    io.on_command_lost()   # the vehicle's own reaction (sim.yaml command_loss: hold) flies it on
    k = io.k
    time.sleep(0.02)
    s2 = io.read(0)
    assert io.k > k and io.lost_ns is not None and io.loss.active and io.loss.reaction == "hold"
    assert np.abs(np.array(s2.p_n) - np.array(s0.p_n)).max() < 1e-3    # held where it was
