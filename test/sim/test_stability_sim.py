"""The linearised closed loop against the nonlinear one: a perturbed hold decays at the predicted rate.

Runs the z_b AA scenario to the contact hold (20 s) and 13 s of perturbed hold, so it is in the
`sim` tier. The 10 % bound is the onset tolerance the stability study uses, applied to the decay rate.
"""
from pathlib import Path

import pytest

from ftx8_sim.study.configs import override_validated as override_config
from ftx8_sim import linearise as L
from ftx8_sim.scenario import CONFIG_DIR

pytestmark = pytest.mark.sim


def test_perturbed_hold_decays_at_the_predicted_rate(tmp_path: Path):
    x, cs, sc, pp, cp = L.hold_state("zb", "aa", None, 20.0)
    d = override_config(CONFIG_DIR, tmp_path / "gt30", {"control.yaml:position.position.Gamma_Theta": 30.0})
    sc2, pp2, cp2 = L.setup("zb", "aa", None, d)
    lin = L.linearise(x, cs, sc2, pp2, cp2)
    z = L.non_neutral(lin)[0]                       # the least stable non-neutral mode
    assert z.top[0][0] in ("plant.v_b_z", "plant.p_n_z") and z.sigma < 0.0
    sim = L.perturbed_growth(x, cs, sc2, pp2, cp2, duration=13.0)
    assert sim["rate"] == pytest.approx(z.sigma, rel=0.10)
