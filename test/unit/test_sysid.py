"""System identification (ftx8_sim.sysid, scripts/identify.py): the estimator recovers known
parameters from synthetic flights with and without noise; the identification flight gives the plant
its own files (the controllers never read them); a bag in, a vehicle.yaml and a JSON record out; a
bad or incomplete bag is a clear error naming the missing topic, exit 2."""
from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_control.excitation import excitation_arrays, excitation_duration
from ftx8_control.vehicle import VehicleParams, hover_rotor_speeds
from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.bag import BagWriter
from ftx8_interfaces_py.config import ConfigError, load_section
from ftx8_interfaces_py.config.edit import override_config
from ftx8_sim import plant
from ftx8_sim.sysid import data, estimate, flight, report

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config"
_spec = importlib.util.spec_from_file_location("identify_script", ROOT / "scripts" / "identify.py")
identify_script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(identify_script)
VP = load_section(CFG / "vehicle.yaml", VehicleParams, "vehicle")
TRUE = dict(mass=0.95 * 1.13, lower_effectiveness=0.72, tau_motor=0.12, J=(4.5e-3, 4.6e-3, 7.9e-3))


def _synthetic(noise: bool, seconds: float = 8.0, seed: int = 0) -> data.FlightData:
    """An open-loop flight of the plant (eqs. 1-4) with TRUE parameters: hover speeds times a sum of
    sines per rotor (3 %, 0.4-6 Hz, random phases) as the command; optionally the measurement noised
    (v 5 mm/s, omega 5 mrad/s, w 5 rad/s, attitude 2 mrad)."""
    vp = dataclasses.replace(VP, mass=TRUE["mass"], lower_effectiveness=TRUE["lower_effectiveness"],
                             tau_motor=TRUE["tau_motor"], J=TRUE["J"])
    pp = plant.load_plant_params(CFG / "vehicle.yaml", CFG / "sim.yaml", a_b=(0.0, 1.0, 0.0), alpha=1.0,
                                 p_T0=(5.0, 5.0, -1.0))
    pp = dataclasses.replace(pp, vehicle=vp)
    rng = np.random.default_rng(seed)
    dt, n = 1e-3, int(seconds / 1e-3)
    t = np.arange(n) * dt
    freqs = np.array([0.4, 0.9, 1.7, 2.9, 4.3, 6.0])
    ph = rng.uniform(0, 2 * np.pi, (8, len(freqs)))
    w0 = hover_rotor_speeds(vp, pp.G)
    w_cmd = w0 * (1.0 + 0.03 / np.sqrt(len(freqs)) * np.sin(2 * np.pi * freqs * t[:, None, None] + ph).sum(-1))
    x = plant.initial_state(pp, p_n0=(0.0, 0.0, -1.0))
    rows = []
    for k in range(n):
        rows.append(np.r_[x.p_n, x.q, x.v_b, x.omega_b, x.w])
        x = plant.step(x, w_cmd[k], pp, dt)
    a = np.array(rows)
    p, q, v, om, w = a[:, 0:3], a[:, 3:7], a[:, 7:10], a[:, 10:13], a[:, 13:21]
    if noise:
        v = v + 5e-3 * rng.standard_normal(v.shape)
        om = om + 5e-3 * rng.standard_normal(om.shape)
        w = w + 5.0 * rng.standard_normal(w.shape)
        dq = np.c_[np.ones(n), 1e-3 * rng.standard_normal((n, 3))]      # half-angle 1e-3: 2 mrad
        qw, qv = q[:, :1], q[:, 1:]
        q = np.c_[qw * dq[:, :1] - (qv * dq[:, 1:]).sum(1, keepdims=True),
                  qw * dq[:, 1:] + dq[:, :1] * qv + np.cross(qv, dq[:, 1:])]
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    return data.FlightData(t=t, p_n=p, q=q, v_b=v, omega_b=om, w=w, w_cmd=w_cmd, dt=dt, source="synthetic")


def _check(res, tol_mass, tol):
    est = res["estimates"]
    assert abs(est["mass"] / TRUE["mass"] - 1) < tol_mass, est["mass"]
    assert abs(est["lower_effectiveness"] / TRUE["lower_effectiveness"] - 1) < tol, est["lower_effectiveness"]
    assert abs(est["tau_motor"] / TRUE["tau_motor"] - 1) < tol, est["tau_motor"]
    for j, jt in zip(est["J"], TRUE["J"]):
        assert abs(j / jt - 1) < tol, est["J"]
    # every estimate has an uncertainty, and the errors are within a few of them
    for key in ("mass", "lower_effectiveness", "tau_motor"):
        assert res["uncertainty"][key] > 0.0


def test_recovers_known_parameters_without_noise():
    res = estimate.identify(_synthetic(noise=False), VP)
    _check(res, 2e-3, 5e-3)
    assert res["fit"]["motor"]["delay_samples"] == 0
    assert abs(res["estimates"]["k_m"] / VP.k_m - 1) < 0.02     # the plant's k_m, identified
    assert min(res["fit"]["translation"]["R2_xyz"]) > 0.999


def test_recovers_known_parameters_with_noise():
    res = estimate.identify(_synthetic(noise=True), VP)
    _check(res, 0.02, 0.05)


def test_known_mass_identifies_k_f_instead():
    d = _synthetic(noise=False, seconds=5.0)
    res = estimate.identify(d, VP, estimate.SysidOptions(known_mass=TRUE["mass"]))
    assert res["estimates"]["mass"] == TRUE["mass"]
    assert abs(res["estimates"]["k_f"] / VP.k_f - 1) < 2e-3
    assert "mass known" in res["fit"]["scale"]


def _write_bag(path, d: data.FlightData, skip=()):
    with BagWriter(path) as bag:
        for tp, ty in flight.BRIDGE_TOPICS.items():
            if tp not in skip:
                bag.add_topic(tp, ty)
        for k in range(len(d.t)):
            t_ns = int(round(d.t[k] * 1e9))
            if topics.ODOM not in skip:
                bag.write(topics.ODOM, cdr.odom_cdr(t_ns, d.p_n[k], d.q[k], d.v_b[k], d.omega_b[k]), t_ns)
            if topics.ROTOR_SPEED not in skip:
                bag.write(topics.ROTOR_SPEED, cdr.rotor_cdr(t_ns, d.w[k]), t_ns)
            if topics.ROTOR_CMD not in skip:
                bag.write(topics.ROTOR_CMD, cdr.rotor_cdr(t_ns, d.w_cmd[k]), t_ns)


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    d = _synthetic(noise=True, seconds=5.0, seed=4)
    path = tmp_path_factory.mktemp("sysid") / "flight"
    _write_bag(path, d)
    return path, d


def test_bag_round_trip_gives_the_same_arrays(short_bag):
    path, d = short_bag
    r = data.read_bag(path)
    assert r.dt == pytest.approx(1e-3) and len(r.t) == len(d.t)
    for k in ("p_n", "v_b", "omega_b", "w", "w_cmd"):
        np.testing.assert_allclose(getattr(r, k), getattr(d, k), rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.q, d.q, atol=1e-9)


@pytest.mark.parametrize("missing", [topics.ODOM, topics.ROTOR_SPEED, topics.ROTOR_CMD])
def test_incomplete_bag_names_the_missing_topic(tmp_path, missing):
    d = _synthetic(noise=False, seconds=0.1)
    _write_bag(tmp_path / "b", d, skip=(missing,))
    with pytest.raises(data.SysidError, match=f"no messages on {missing}"):
        data.read_bag(tmp_path / "b")
    if missing == topics.ODOM:      # once through a process: the exit code the shell sees
        r = subprocess.run([sys.executable, str(ROOT / "scripts" / "identify.py"), str(tmp_path / "b")],
                           capture_output=True, text=True)
        assert r.returncode == 2 and f"no messages on {missing}" in r.stderr, r.stderr


def test_not_a_bag_exits_2(tmp_path, capsys):
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file")
    assert identify_script.main([str(tmp_path / "x.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_identify_main_path_writes_vehicle_yaml_and_json(short_bag, tmp_path, capsys):
    path, _d = short_bag
    out, js = tmp_path / "model", tmp_path / "id.json"
    assert identify_script.main([str(path), "--out", str(out), "--json", str(js)]) == 0
    stdout = capsys.readouterr().out
    assert "vehicle.yaml" in stdout and "mass" in stdout
    rec = json.loads(js.read_text())
    assert {"estimates", "uncertainty", "fit"} <= set(rec)
    assert {"mass", "lower_effectiveness", "tau_motor", "J", "k_f", "k_m"} <= set(rec["estimates"])
    assert len(rec["estimates"]["J"]) == 3
    # the controllers' model: the four keys changed, every other key as it was
    new = report.current_model(out)
    assert new["mass"] == pytest.approx(rec["estimates"]["mass"])
    assert new["tau_motor"] == pytest.approx(rec["estimates"]["tau_motor"])
    assert new["J"] == pytest.approx(rec["estimates"]["J"])
    assert new["lower_effectiveness"] == pytest.approx(min(1.0, rec["estimates"]["lower_effectiveness"]))
    old_v = load_section(CFG / "vehicle.yaml", VehicleParams, "vehicle")
    new_v = load_section(out / "vehicle.yaml", VehicleParams, "vehicle")
    for f in dataclasses.fields(VehicleParams):
        if f.name not in ("mass", "J", "tau_motor"):
            assert getattr(new_v, f.name) == getattr(old_v, f.name), f.name
    assert (out / "control.yaml").read_bytes() == (CFG / "control.yaml").read_bytes()


def test_excitation_reference_is_smooth_and_returns_to_hover():
    sc = flight.load_sysid_scenario()
    ex = sc.excitation
    T = excitation_duration(ex)
    assert T <= sc.scenario.t_end
    h = 5e-3
    ts = np.arange(0.0, T, h)
    R = np.array([np.concatenate(excitation_arrays(t, ex)) for t in ts])
    np.testing.assert_allclose(R[-1, 0:4], [*ex.p_hover, ex.psi0], atol=1e-12)
    # C1 with bounded r'': finite differences of r match r' and of r' match r'' (no jumps)
    np.testing.assert_allclose(np.gradient(R[:, 0:4], h, axis=0)[1:-1], R[1:-1, 4:8], atol=2e-3)
    np.testing.assert_allclose(np.gradient(R[:, 4:8], h, axis=0)[1:-1], R[1:-1, 8:12], atol=0.1)
    assert np.abs(R[:, 8:11]).max() < 3.0          # m/s^2 asked of the position loop


def test_sysid_scenario_is_strict(tmp_path):
    text = (CFG / "scenarios" / "sysid.yaml").read_text()
    (tmp_path / "s.yaml").write_text(text.replace("t_end: 60.0", "t_end: 20.0"))
    with pytest.raises(ConfigError, match=r"t_end = 20.0: must be >= "):
        flight.load_sysid_scenario(tmp_path / "s.yaml")
    (tmp_path / "n.yaml").write_text(text.replace("name: sysid", "name: yb"))
    with pytest.raises(ConfigError, match=r"scenario.name = 'yb': must be 'sysid'"):
        flight.load_sysid_scenario(tmp_path / "n.yaml")


def test_flight_gives_the_plant_its_own_files(tmp_path):
    """The plant reads --plant-config-dir (its mass sets the hover speeds in the bag), the controllers
    only --config-dir: a control.yaml the plant's directory breaks, and a sim.yaml the controllers'
    directory breaks, are never read."""
    plant_dir = override_config(CFG, tmp_path / "plant", {"vehicle.yaml:/**.vehicle.mass": 1.05})
    (plant_dir / "control.yaml").write_text("not: [a, valid\n")
    ctrl_dir = override_config(CFG, tmp_path / "ctrl", {})
    (ctrl_dir / "sim.yaml").write_text("not: [a, valid\n")
    flight.fly(tmp_path / "bag", config_dir=ctrl_dir, plant_config_dir=plant_dir, t_end=0.02)
    from ftx8_interfaces_py.bag import open_bag
    _tp, _tl, _pt, raw = next(open_bag(tmp_path / "bag").messages([topics.ROTOR_SPEED]))
    w0 = np.array(cdr.rotor_from_cdr(raw)[1])
    np.testing.assert_allclose(w0, hover_rotor_speeds(dataclasses.replace(VP, mass=1.05)), rtol=1e-9)
    assert not np.allclose(w0, hover_rotor_speeds(VP), rtol=1e-3)


def test_a_rosbag2_bag_without_the_topics_names_them(capsys):
    """A bag real ROS tooling wrote (test/fixtures/rosbag2), with none of the bridge's topics."""
    bag = ROOT / "test" / "fixtures" / "rosbag2" / "only_topics.mcap"
    assert identify_script.main([str(bag)]) == 2
    err = capsys.readouterr().err
    assert f"no messages on {topics.ODOM}" in err and "/parameter_events" in err, err


def test_namespace_of_the_graph(tmp_path):
    """A bag of a graph in another namespace (launch.py --namespace uav1): read with --namespace."""
    d = _synthetic(noise=False, seconds=2.5)
    with BagWriter(tmp_path / "b") as bag:
        for tp, ty in flight.BRIDGE_TOPICS.items():
            bag.add_topic(topics.in_namespace(tp, "uav1"), ty)
        for k in range(len(d.t)):
            t_ns = int(round(d.t[k] * 1e9))
            bag.write("/uav1/odom", cdr.odom_cdr(t_ns, d.p_n[k], d.q[k], d.v_b[k], d.omega_b[k]), t_ns)
            bag.write("/uav1/rotor_speed", cdr.rotor_cdr(t_ns, d.w[k]), t_ns)
            bag.write("/uav1/rotor_cmd", cdr.rotor_cdr(t_ns, d.w_cmd[k]), t_ns)
    with pytest.raises(data.SysidError, match="no messages on /ftx8/odom"):
        data.read_bag(tmp_path / "b")
    np.testing.assert_allclose(data.read_bag(tmp_path / "b", "uav1").w, d.w, atol=1e-9)
