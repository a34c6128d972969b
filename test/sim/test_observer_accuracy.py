"""Observer accuracy in the Section 4 hold, as a tested property.

For every case (y_b, z_b), controller (FA, AA) and the paper's alphas (Tables 3, 4): the mean
estimate of the interaction force on the vehicle over the hold [T1 + T_ramp, T1 + T_ramp + T_hold]
= [13, 33] s is within 5 % of the mean true force -f_T,n (eq. 9), along the arm axis.

Why the whole hold: the first-order observer (time constant 1/K_F = 1 s) lags a force that still
changes after the ramp (FA yields for seconds), so over [13, 20] s alone FA reads up to 22 % high
(measured); averaged over the hold the lag costs exactly (f_hat(33) - f_hat(13)) / (K_F T_hold)
(f_hat' = K_F (f - f_hat) integrated over the hold), which the second check removes to show that
what is left, the model bias, is a fraction of a percent.

Cost: twelve runs of 33 s of simulated time (the hold's end; the ramp down and the tail are not
needed), about 4-6 s each on the 2-core development machine.
"""
from pathlib import Path

import numpy as np
import pytest

from ftx8_sim import batch
from ftx8_interfaces_py.config import load_section
from ftx8_sim.arm import ArmParams
from ftx8_control.observer import ObserverParams
from ftx8_sim.scenario import load_scenario

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
ARM = load_section(ROOT / "config" / "sim.yaml", ArmParams, "arm", node="ftx8_sim")
K_F = load_section(ROOT / "config" / "control.yaml", ObserverParams, "observer", node="observer").K_F
T_A = ARM.T1 + ARM.T_ramp
T_B = T_A + ARM.T_hold
RUNS = [(case, ctrl, a) for case in ("yb", "zb") for ctrl in ("fa", "aa")
        for a in load_scenario(case).alphas]


@pytest.mark.parametrize("case, ctrl, alpha", RUNS)
def test_mean_estimate_over_the_hold_within_5_percent(case, ctrl, alpha):
    _, L = batch.run(case, ctrl, alpha, log=True, log_internals=False, t_end=T_B)
    t = L["t"]
    hold = (t >= T_A - 1e-9) & (t <= T_B + 1e-9)
    a_n = L["a_n"][hold].mean(axis=0)                    # arm axis (level: y_n or z_n)
    f_true = -(L["f_T_n"][hold] @ a_n)                   # force on the vehicle along the arm
    f_est = L["w_hat"][hold, :3] @ a_n
    rel = (f_est.mean() - f_true.mean()) / f_true.mean()
    assert abs(rel) < 0.05, f"{case} {ctrl} alpha={alpha}: {100 * rel:+.2f} %"
    # what the lag explains: mean(f - f_hat) = (f_hat(T_B) - f_hat(T_A)) / (K_F T_hold)
    lag = (f_est[-1] - f_est[0]) / (K_F * (T_B - T_A))
    bias = (f_est.mean() + lag - f_true.mean()) / f_true.mean()
    assert abs(bias) < 0.01, f"{case} {ctrl} alpha={alpha}: model bias {100 * bias:+.2f} %"
