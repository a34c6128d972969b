"""Sensor model (ftx8_sim.sensor): off = the true state; on = seeded noise, bias and delay, the same
in the batch runner and the simulator node (one implementation)."""
import numpy as np
import pytest

from ftx8_sim import batch
from ftx8_sim import plant
from ftx8_interfaces_py.config import ConfigError, from_dict, to_dict, with_overrides
from ftx8_sim.sensor import SensorParams, load_sensor_params, sensor_init, sensor_step

SIM = "config/sim.yaml"


@pytest.fixture(scope="module")
def pp():
    return plant.load_plant_params("config/vehicle.yaml", SIM, a_b=(0.0, 1.0, 0.0), alpha=1.0,
                                   p_T0=(1.0, 1.0, -1.0))


def test_default_is_off_and_returns_the_true_state(pp):
    sp = load_sensor_params(SIM)
    assert sp.enabled is False
    x = plant.initial_state(pp)
    _, y = sensor_step(sensor_init(sp), x, sp)
    # the true state itself, not a copy: views of the plant state's vector
    assert all(np.shares_memory(v, x.S) for v in (y.p_n, y.w, y.q)) and y.f_s_b is None
    assert np.array_equal(y.p_n, x.p_n) and np.array_equal(y.q, x.q)


def test_strict_loading():
    d = to_dict(load_sensor_params(SIM))
    with pytest.raises(ConfigError, match=r"noise_p = -0.1: must be >= 0.0"):
        from_dict(SensorParams, dict(d, noise_p=-0.1), where="sim.yaml: sensor")
    with pytest.raises(ConfigError, match=r"unknown key"):
        from_dict(SensorParams, dict(d, noise_q=0.1), where="sim.yaml: sensor")


def _states(pp, n):
    """n plant states of a vehicle moving at 1 m/s along x (distinct per step)."""
    x = plant.initial_state(pp)
    out = []
    for k in range(n):
        out.append(plant.make_state(k * 1e-3, x.p_n + np.array([k * 1e-3, 0, 0]), x.v_b + 1.0, x.q, x.omega_b,
                                    x.w + k, x.xi, x.xi_dot))
    return out


def test_noise_bias_latency_statistics_and_seed(pp):
    sp = with_overrides(load_sensor_params(SIM), enabled=True, seed=7, latency_steps=3, noise_p=1e-3,
                        noise_v=5e-3, noise_w=2.0, noise_att=2e-3, noise_f=0.01, bias_p=(0.01, 0.0, -0.02),
                        bias_w=0.01, bias_f=(0.0, 0.1, 0.0))
    xs = _states(pp, 20000)
    ss = sensor_init(sp)
    ys = []
    for x in xs:
        ss, y = sensor_step(ss, x, sp, f_e_b=np.array([0.0, -0.2, 0.0]))
        ys.append(y)
    # latency: step k carries the truth of step k - 3 (step 0 until then)
    k = 1000
    e_p = np.array([y.p_n for y in ys[3:]]) - np.array([x.p_n for x in xs[:-3]])
    np.testing.assert_allclose(e_p.mean(axis=0), sp.bias_p, atol=3e-5)     # 5 sigma of the mean
    np.testing.assert_allclose(e_p.std(axis=0), 1e-3, rtol=0.03)
    assert np.allclose(ys[2].w, xs[0].w * 1.01, atol=10.0) and abs(ys[k].w.mean() - 1.01 * xs[k - 3].w.mean()) < 5
    e_w = np.array([y.w for y in ys[3:]]) - 1.01 * np.array([x.w for x in xs[:-3]])
    assert abs(e_w.std() - 2.0) < 0.05 and abs(e_w.mean()) < 0.02
    f = np.array([y.f_s_b for y in ys])
    np.testing.assert_allclose(f.mean(axis=0), [0.0, -0.1, 0.0], atol=3e-4)
    qn = np.linalg.norm(np.array([y.q for y in ys]), axis=1)
    np.testing.assert_allclose(qn, 1.0, atol=1e-12)
    # the same seed repeats bit for bit, another seed differs
    ss2 = sensor_init(sp)
    for x, y in zip(xs[:50], ys[:50]):
        ss2, y2 = sensor_step(ss2, x, sp, f_e_b=np.array([0.0, -0.2, 0.0]))
        assert np.array_equal(y2.p_n, y.p_n) and np.array_equal(y2.w, y.w) and np.array_equal(y2.q, y.q)
    ss3 = sensor_init(with_overrides(sp, seed=8))
    _, y3 = sensor_step(ss3, xs[0], sp)
    assert not np.array_equal(y3.p_n, ys[0].p_n)


def _noisy_config(tmp_path, **values):
    from ftx8_sim.study.configs import override_validated
    from ftx8_sim.scenario import CONFIG_DIR
    return override_validated(CONFIG_DIR, tmp_path / "cfg",
                           {f"sim.yaml:ftx8_sim.sensor.{k}": v for k, v in values.items()})


def test_batch_runner_measures_through_the_sensor_and_repeats(tmp_path):
    cfg = _noisy_config(tmp_path, enabled=True, noise_p=1e-3, noise_w=2.0, latency_steps=2, seed=3)
    r1, L1 = batch.run("yb", "aa", 1.0, log=True, log_internals=False, config_dir=cfg, t_end=0.5)
    r2, L2 = batch.run("yb", "aa", 1.0, log=True, log_internals=False, config_dir=cfg, t_end=0.5)
    assert np.array_equal(L1["p_n"], L2["p_n"]) and np.array_equal(L1["p_meas"], L2["p_meas"])
    d = L1["p_meas"][2:] - L1["p_n"][:-2]        # two steps of delay, 1 mm noise
    assert 0.8e-3 < d.std() < 1.2e-3
    _, L0 = batch.run("yb", "aa", 1.0, log=True, log_internals=False, t_end=0.5)
    assert np.array_equal(L0["p_meas"], L0["p_n"]) and np.isnan(L0["f_s_b"]).all()
    assert not np.array_equal(L0["p_n"], L1["p_n"])   # the noise reached the closed loop
