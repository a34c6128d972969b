"""The controllers' rotor model (Section 2, eq. 4): Lambda_c = Lambda diag(e), one matrix for the
observer, the position MRAC's regressor and the allocation; the nominal Lambda by config."""
import numpy as np
import pytest

from ftx8_control.chain import ChainParams, Measurement, Reference, chain_init, load_chain_params
from ftx8_control.rotor_model import RotorModelParams, controller_lambda
from ftx8_sim import plant
from ftx8_interfaces_py.config import ConfigError, load_section, with_overrides
from ftx8_control.vehicle import (VehicleParams, geometry_effectiveness, hover_rotor_speeds, model_lambda,
                              nominal_lambda)

Z4 = np.zeros(4)
DT = 1e-3


@pytest.fixture(scope="module")
def vp():
    return load_section("config/vehicle.yaml", VehicleParams, "vehicle")


def test_default_is_the_known_lower_rotor_effectiveness():
    rm = load_section("config/vehicle.yaml", RotorModelParams, "rotor_model")
    assert rm.effectiveness == (1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8, 0.8)


def test_model_lambda_is_the_geometry_without_rotor_heights(vp):
    """Lambda diag(e) with the plant's factors = eq. (4) with h_t = h_b = 0; e = 1 is the paper's Lambda."""
    no_heights = with_overrides(vp, h_t=0.0, h_b=0.0)
    e = np.where(np.arange(8) < 4, 1.0, vp.lower_effectiveness)
    np.testing.assert_allclose(model_lambda(vp, e), geometry_effectiveness(no_heights), atol=1e-15)
    np.testing.assert_allclose(model_lambda(vp, np.ones(8)), nominal_lambda(vp), atol=0)
    # the heights move moments only: the force rows of the real geometry are the model's
    np.testing.assert_allclose(model_lambda(vp, e)[:3], geometry_effectiveness(vp)[:3], atol=1e-15)
    for bad in (np.ones(7), np.r_[np.ones(7), 0.0], np.r_[np.ones(7), np.nan]):
        with pytest.raises(ValueError):
            model_lambda(vp, bad)


def test_rotor_model_loaded_strictly(tmp_path):
    src = open("config/vehicle.yaml").read()
    for bad, match in (("[1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8]", "length 8"),
                       ("[1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8, 1.2]", r"effectiveness\[7\] = 1.2: must be <= 1.0"),
                       ("[1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8, 0.0]", r"effectiveness\[7\] = 0.0: must be > 0.0")):
        p = tmp_path / "vehicle.yaml"
        p.write_text(src.replace("[1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8, 0.8]", bad))
        with pytest.raises(ConfigError, match=match):
            load_chain_params(p, "config/control.yaml", "aa")


def _meas(x):
    return Measurement(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w)


@pytest.mark.parametrize("ctrl", ["fa", "aa"])
def test_one_matrix_in_observer_regressor_and_allocation(vp, ctrl):
    P = load_chain_params("config/vehicle.yaml", "config/control.yaml", ctrl)
    pp = plant.load_plant_params("config/vehicle.yaml", "config/sim.yaml", a_b=(0.0, 1.0, 0.0),
                                 alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    st = chain_init(P, _meas(plant.initial_state(pp)), Reference(Z4, Z4, Z4), DT)
    L = controller_lambda(vp, P.rotor_model)
    np.testing.assert_allclose(st.observer.consts.Lam_kf, L * vp.k_f, rtol=1e-15)
    np.testing.assert_allclose(st.attitude.alloc.Lam, L, rtol=1e-15)
    np.testing.assert_allclose(st.position.consts.Lam_f, L[:3] * vp.k_f / (vp.mass * vp.g), rtol=1e-15)


def _hover(P, T=6.0):
    from ftx8_control.chain import chain_step
    pp = plant.load_plant_params("config/vehicle.yaml", "config/sim.yaml", a_b=(0.0, 1.0, 0.0),
                                 alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    x = plant.initial_state(pp)
    st = chain_init(P, _meas(x), Reference(Z4, Z4, Z4), DT)
    zmax = 0.0
    for _ in range(int(T / DT)):
        st, o = chain_step(st, _meas(x), Reference(Z4, Z4, Z4), P, DT)
        x = plant.step(x, o.w_cmd, pp, DT)
        zmax = max(zmax, abs(x.p_n[2]))
    return zmax, o


def test_nominal_lambda_variant_by_config_lifts_short(vp):
    """All-ones effectiveness = the paper's nominal Lambda. Four of eight rotors at 0.8 lift 0.9 of what
    it believes, so in the held hover (real lift = m g) the raw observer reads a lift bias of
    m g (1/0.9 - 1) = 1.04 N, which the tare (bias_freeze_time 9.5 s) removes; the vehicle sags ~5 cm before the MRAC has
    absorbed it. The default model reads none (test_chain.py::test_hover_holds_position)."""
    P = load_chain_params("config/vehicle.yaml", "config/control.yaml", "aa")
    P = ChainParams(vehicle=P.vehicle, observer=with_overrides(P.observer, bias_freeze_time=9.5),
                    fa=P.fa, aa=P.aa, position=P.position, attitude=P.attitude,
                    rotor_model=RotorModelParams(effectiveness=(1.0,) * 8), controller="aa")
    w = hover_rotor_speeds(vp, nominal_lambda(vp))
    lift_nom = -(nominal_lambda(vp) @ (vp.k_f * w * w))[2]
    lift_real = -(geometry_effectiveness(vp) @ (vp.k_f * w * w))[2]
    assert abs(lift_real / lift_nom - 0.9) < 1e-12
    zmax, o = _hover(P)
    assert 0.02 < zmax < 0.08
    assert abs(o.w_hat_raw[2] - vp.mass * vp.g * (1.0 / 0.9 - 1.0)) < 0.01
    assert np.abs(o.w_hat).max() < 0.02
