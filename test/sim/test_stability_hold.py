"""The closed-loop linearisation at the batch run's operating point (hover and hold) and the stability
script's main path."""
import json

import numpy as np
import pytest

from ftx8_sim import linearise as L


@pytest.fixture(scope="module")
def hover():
    """zb AA in the hover before contact (t = 5 s), default config: state and parameters."""
    return L.hold_state("zb", "aa", None, 5.0)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_hold_state_is_the_batch_runs_state(hover):
    from ftx8_sim import batch

    x = hover[0]
    _, log = batch.run("zb", "aa", None, log=True, t_end=5.0, log_internals=False)
    assert log["t"][-1] == x.t == 5.0
    np.testing.assert_array_equal(log["p_n"][-1], x.p_n)      # the same steps, bit for bit
    np.testing.assert_array_equal(log["omega"][-1], x.w)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_packer_round_trip_and_the_map_at_the_operating_point(hover):
    x, cs, sc, pp, cp = hover
    pk = L.StatePacker(x, cs, x.q)
    v = pk.pack(x, cs)
    assert v.size == pk.n == len(pk.labels)
    att = v[[i for i, lab in enumerate(pk.labels) if lab.startswith("plant.att_")]]
    np.testing.assert_allclose(att, 0.0, atol=1e-15)         # the chart is based at the hold attitude
    x2, cs2 = pk.unpack(v, x, cs)
    np.testing.assert_allclose(pk.pack(x2, cs2), v, atol=1e-15)
    np.testing.assert_allclose(x2.q, x.q, atol=1e-15)


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_closed_loop_linearisation_in_hover(hover):
    x, cs, sc, pp, cp = hover
    lin = L.linearise(x, cs, sc, pp, cp)
    assert lin.A.shape == (len(lin.labels), len(lin.labels))
    # the task origins and the observer's reference momenta are constants: dropped, not modes
    assert {"position.origin_z", "aa.origin_z", "observer.h0_z"} <= set(lin.dropped)
    # the default config is stable in hover; its z loop mode is the vehicle's (p_z, v_z)
    assert lin.max_sigma < 0.0
    zmodes = [m for m in L.non_neutral(lin) if m.freq_hz > 0.3 and m.top[0][0] in ("plant.v_b_z", "plant.p_n_z")]
    assert zmodes
    # freezing the z integrators (Theta_z, K_d,z) removes them from the state
    fr = L.linearise(x, cs, sc, pp, cp, freeze=["position.Theta3_z", "position.Kd_z"])
    assert fr.frozen == ["position.Theta3_z", "position.Kd_z"]
    with pytest.raises(ValueError, match="matches no state"):
        L.linearise(x, cs, sc, pp, cp, freeze=["position.nothing"])


@pytest.mark.sim  # runs the batch runner to the operating point (seconds)
def test_script_main_path_sweep(tmp_path, capsys):
    from ftx8_sim.cli import stability

    js = tmp_path / "s.json"
    rc = stability.main(["--t-hold", "5", "--sweep", "control.yaml:position.position.Gamma_Theta",
                         "--values", "2", "30", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "predicted onset (max Re s = 0): Gamma_Theta =" in out
    rows = json.loads(js.read_text())["sweep"]
    assert [r["value"] for r in rows] == [2, 30]
    # Gamma_Theta = 30 is unstable in hover: the batch run's z oscillation grows (docs/beyond.md section 8)
    assert rows[0]["max_re_s"] < 0.0 < rows[1]["max_re_s"]
    assert rows[1]["dominant_oscillatory"]["top"][0][0] in ("plant.v_b_z", "plant.p_n_z")
