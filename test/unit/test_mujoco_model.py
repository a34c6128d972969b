"""The MuJoCo model generated from the config (ftx8_sim.mujoco.mjcf): rigid body, rotor map, contact
stiffness, elastic beam.

* mass and inertia of the vehicle body = vehicle.yaml (Table 1, J); the tip beam's per-axis mass,
  stiffness and damping = alpha (M_B, K_B, C_B);
* the 6x8 map from rotor thrusts to the body wrench, read from MuJoCo's actuator moment arms, equals
  the controllers' Lambda diag(e) (vehicle.py, rotor_model.py) within 1e-9 for the geometry
  without rotor heights, and our plant's G of eq. (4) with them (at any attitude);
* the motor lag is MuJoCo's exact first-order filter with tau_motor, clamped to [w_min, w_max];
* the static force-penetration curve of MuJoCo's contact = eq. (9)'s k_c within 2 % (settled pushes);
* the elastic cantilever's static tip stiffness = K_B within 1 % (settled tip loads) and its first
  bending mode (from MuJoCo's mass matrix) = the tip model's sqrt(K_B / M_B).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import mujoco  # noqa: E402  (pinned in requirements.txt: missing, the tests fail rather than skip)

from ftx8_control.vehicle import geometry_effectiveness, model_lambda  # noqa: E402
from ftx8_control.rotor_model import RotorModelParams  # noqa: E402
from ftx8_interfaces_py.config import load_section, with_overrides  # noqa: E402
from ftx8_sim.batch import setup  # noqa: E402
from ftx8_sim.mujoco.mjcf import build_model, load_mujoco_params, rotor_moment_map  # noqa: E402
from ftx8_sim.mujoco.world import MujocoWorld  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"


@pytest.fixture(scope="module")
def yb():
    sc, pp, cp = setup("yb", "aa")
    return sc, pp, cp, load_mujoco_params(CONFIG / "mujoco.yaml")


def _world(sc, pp, mjp, beam="tip"):
    return MujocoWorld(pp, sc.p_start, sc.psi0, sc.dt, mjp, beam)


def test_vehicle_mass_and_inertia(yb):
    sc, pp, _, mjp = yb
    m = build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp).model
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ftx8")
    assert abs(m.body_mass[b] - pp.vehicle.mass) < 1e-12
    np.testing.assert_allclose(m.body_inertia[b], pp.vehicle.J, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.body_ipos[b], 0.0, atol=1e-15)
    np.testing.assert_allclose(m.body_iquat[b], (1, 0, 0, 0), atol=1e-15)
    # the whole vehicle's mass in MuJoCo's generalised inertia: slides see m, the ball J
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    np.testing.assert_allclose(np.diag(M)[0:3], pp.vehicle.mass, rtol=1e-12)
    np.testing.assert_allclose(np.diag(M)[3:6], pp.vehicle.J, rtol=1e-12)


@pytest.mark.parametrize("alpha", [0.25, 1.0, 1.25])
def test_tip_beam_axes_are_alpha_scaled_table_2(alpha):
    sc, pp, _ = setup("yb", "aa", alpha)
    mjp = load_mujoco_params(CONFIG / "mujoco.yaml")
    m = build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp).model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    for i, ax in enumerate("xyz"):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"xi{ax}")
        dof = m.jnt_dofadr[j]
        assert M[dof, dof] == pytest.approx(alpha * pp.beam.M_B[i], rel=1e-9)
        assert m.jnt_stiffness[j] == pytest.approx(alpha * pp.beam.K_B[i], rel=1e-12)
        assert m.dof_damping[dof] == pytest.approx(alpha * pp.beam.C_B[i], rel=1e-12)


def _random_attitude(m, seed=3):
    d = mujoco.MjData(m)
    q = np.random.default_rng(seed).normal(size=4)
    d.qpos[3:7] = q / np.linalg.norm(q)
    return d


def test_rotor_map_equals_lambda_diag_e_without_heights(yb):
    """The controllers' Lambda diag(e) is eq. (4) without rotor heights: MuJoCo's moment arms of
    that geometry reproduce it within 1e-9, at qpos0 and at a random attitude (F_b rows)."""
    sc, pp, _, mjp = yb
    flat = dataclasses.replace(pp, vehicle=with_overrides(pp.vehicle, h_t=0.0, h_b=0.0))
    e = load_section(CONFIG / "vehicle.yaml", RotorModelParams, "rotor_model").effectiveness
    assert e == (1.0, 1.0, 1.0, 1.0, pp.vehicle.lower_effectiveness, pp.vehicle.lower_effectiveness,
                 pp.vehicle.lower_effectiveness, pp.vehicle.lower_effectiveness)
    L = model_lambda(pp.vehicle, e)
    m = build_model(flat, sc.p_start, sc.psi0, sc.dt, mjp).model
    W = rotor_moment_map(m)
    assert W.shape == (6, 8)
    np.testing.assert_allclose(W, L, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rotor_moment_map(m, _random_attitude(m)), L, rtol=0, atol=1e-9)


def test_rotor_map_equals_plant_geometry_with_heights(yb):
    """With Table 1's heights MuJoCo and our plant share eq. (4)'s G; it differs from Lambda diag(e)
    only in the moment rows (the heights' force-to-moment coupling the controllers leave out)."""
    sc, pp, _, mjp = yb
    m = build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp).model
    G = geometry_effectiveness(pp.vehicle)
    np.testing.assert_allclose(rotor_moment_map(m), G, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rotor_moment_map(m, _random_attitude(m, 7)), G, rtol=0, atol=1e-9)
    L = model_lambda(pp.vehicle, [1, 1, 1, 1, 0.8, 0.8, 0.8, 0.8])
    np.testing.assert_allclose(G[0:3], L[0:3], rtol=0, atol=1e-15)
    assert np.abs(G[3:6] - L[3:6]).max() > 1e-3


def test_motor_lag_is_exact_first_order_and_limited(yb):
    sc, pp, _, mjp = yb
    w = _world(sc, pp, mjp)
    vp = pp.vehicle
    w0 = w.measurement().w.copy()
    wc = np.full(8, 1500.0)
    for _ in range(20):
        w.step(wc)
    t = 20 * sc.dt
    np.testing.assert_allclose(w.measurement().w, wc + (w0 - wc) * math.exp(-t / vp.tau_motor), rtol=0, atol=1e-9)
    for _ in range(3000):
        w.step(np.full(8, 5000.0))      # above w_max: clamped by MuJoCo's ctrlrange
    assert np.all(w.measurement().w <= vp.w_max + 1e-9)
    assert np.all(w.measurement().w > vp.w_max - 1.0)


def _settled_push(sc, pp, mjp, F):
    """The vehicle (no gravity, no thrust, heavy drag) pushed along a_n with F against a stiff beam
    tip: at rest the contact force equals F; returns (contact force on a_n, penetration)."""
    w = _world(sc, pp, mjp)
    m, d = w.model, w.data
    m.opt.gravity[:] = 0.0
    m.actuator_gainprm[:, 0] = 0.0
    w.k = int(round(pp.arm.T1 / sc.dt))             # the world's clock at T1: contact on, s(T1) = 0
    w._set_arm(w.t, lead=0.0)                       # the arm tip at the CoM
    d.qpos[0:3] = pp.p_T0
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ftx8")
    d.xfrc_applied[b, 0:3] = F * np.array(pp.a_b)
    mujoco.mj_step(m, d, 16000)                     # 4 s
    assert np.abs(d.qvel).max() < 1e-6
    w._fresh = False
    tr = w.truth()
    return float(tr.a_n @ tr.f_T_n), tr.delta


def test_contact_static_curve_matches_k_c(yb):
    """Eq. (9) at rest is F = k_c delta: MuJoCo's settled contact force over its penetration is k_c
    within 2 % from 0.5 N to 11 N (delta 0.8 to 18 mm), the force on the beam along +a_n."""
    sc, pp0, _, mjp = yb
    stiff = dataclasses.replace(pp0.beam, K_B=(2.6e6, 2.6e4, 2.6e4), C_B=(204.74, 50.0, 50.0))
    pp = dataclasses.replace(pp0, beam=stiff, vehicle=with_overrides(pp0.vehicle, C_t=(20.0, 20.0, 20.0)))
    for F in (0.5, 2.0, 6.0, 11.0):
        f, delta = _settled_push(sc, pp, mjp, F)
        assert f == pytest.approx(F, rel=1e-3)
        assert f / delta == pytest.approx(pp.contact.k_c, rel=0.02), (F, f, delta)


def test_contact_calibration_reads_mujocos_regulariser(yb):
    """The calibrated solref is k_c d R, b_c d R with MuJoCo's R of the pair; R = (1 - d) / d A_0 and
    A_0 is the vehicle's and the tip's inverse masses (MuJoCo's diagonal approximation)."""
    sc, pp, _, mjp = yb
    cal = build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp).calib
    assert cal["A0"] == pytest.approx(1.0 / pp.vehicle.mass + 1.0 / pp.beam.M_B[1], rel=0.05)
    assert cal["stiffness"] == pytest.approx(pp.contact.k_c * mjp.impedance * cal["R"], rel=1e-12)
    assert cal["damping"] == pytest.approx(pp.contact.b_c * mjp.impedance * cal["R"], rel=1e-12)


@pytest.mark.parametrize("axis", [1, 2])
def test_elastic_beam_static_stiffness_and_first_mode(yb, axis):
    """A 0.1 N tip load on the elastic cantilever settles at K_B within 1 %; its first bending mode
    (eig of M^-1 K of MuJoCo's beam dofs) is the tip model's sqrt(K_B / M_B) = 23.2 rad/s (3.69 Hz)."""
    sc, pp, _, mjp = yb
    w = _world(sc, pp, mjp, "elastic")
    m, d = w.model, w.data
    m.opt.gravity[:] = 0.0
    bid = m.site_bodyid[w._site_tip]
    F = np.zeros(3)
    F[axis] = 0.1
    for _ in range(8000):                           # 2 s, the first mode's damping ratio 0.27
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, F, np.zeros(3), d.site_xpos[w._site_tip], bid, d.qfrc_applied)
        mujoco.mj_step(m, d)
    xi = d.site_xpos[w._site_tip] - np.array(pp.p_T0)
    assert 0.1 / xi[axis] == pytest.approx(pp.beam.K_B[axis], rel=0.01)
    # first mode from MuJoCo's mass matrix at rest and the joints' stiffness
    d0 = mujoco.MjData(m)
    mujoco.mj_forward(m, d0)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d0, M)
    beam = np.arange(6, m.nv)
    K = np.diag([m.jnt_stiffness[m.dof_jntid[i]] for i in beam])
    w1 = math.sqrt(min(np.linalg.eigvals(np.linalg.solve(M[np.ix_(beam, beam)], K)).real))
    assert w1 == pytest.approx(math.sqrt(pp.beam.K_B[1] / pp.beam.M_B[1]), rel=0.01)
    assert w1 == pytest.approx(w.built.design.omega1, rel=1e-9)


def test_mjcf_out_writes_a_model_mujoco_loads(yb, tmp_path):
    sc, pp, _, mjp = yb
    for beam in ("tip", "elastic"):
        path = tmp_path / f"{beam}.xml"
        built = build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp, beam, mjcf_out=path)
        m = mujoco.MjModel.from_xml_path(str(path))
        assert m.nu == 8 and m.npair == 1
        np.testing.assert_array_equal(m.pair_solref, built.model.pair_solref)


def test_bad_beam_and_anisotropic_drag_are_config_errors(yb):
    from ftx8_interfaces_py.config import ConfigError
    sc, pp, _, mjp = yb
    with pytest.raises(ConfigError, match="beam"):
        build_model(pp, sc.p_start, sc.psi0, sc.dt, mjp, "rod")
    bad = dataclasses.replace(pp, vehicle=with_overrides(pp.vehicle, C_t=(0.1, 0.2, 0.1)))
    with pytest.raises(ConfigError, match="vehicle.C_t"):
        build_model(bad, sc.p_start, sc.psi0, sc.dt, mjp)


def test_measurement_frames_are_the_contracts(yb):
    """The world's measurement: the ball joint's rates are omega_b in F_b, v_b = R^T v_n (FRD)."""
    sc, pp, _, mjp = yb
    w = _world(sc, pp, mjp)
    d = w.data
    d.qpos[3:7] = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))     # yaw 90 deg
    d.qvel[0:3] = (1.0, 0.0, 0.0)
    d.qvel[3:6] = (1.0, 0.0, 0.0)
    w._R_k = -1
    mujoco.mj_forward(w.model, d)
    v = np.zeros(6)
    b = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, "ftx8")
    mujoco.mj_objectVelocity(w.model, d, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
    np.testing.assert_allclose(v[0:3], (0.0, 1.0, 0.0), atol=1e-12)          # body x points along y_n
    y = w.measurement()
    np.testing.assert_allclose(y.omega_b, (1.0, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(y.v_b, (0.0, -1.0, 0.0), atol=1e-12)         # x_n seen from the yawed body


def test_mujoco_plant_has_the_plant_modules_calls(yb):
    """``MujocoPlant`` (the simulator node's lock-step plant): initial_state / step / outputs /
    contact_truth as ftx8_sim.plant's, one MuJoCo control step per step; a stale state is refused."""
    from ftx8_sim.mujoco.io import MujocoPlant
    sc, pp, _, mjp = yb
    P = MujocoPlant(sc, pp)
    x0 = P.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    x = x0
    for _ in range(5):
        x = P.step(x, x0.w, pp, sc.dt)
    assert x.t == pytest.approx(5 * sc.dt)
    o = P.outputs(x, pp)
    assert o.w_e_b.shape == (6,) and o.f_T_n.shape == (3,) and o.delta == 0.0 and o.s == 0.0
    f, a_n = P.contact_truth(x, pp)
    np.testing.assert_allclose(a_n, pp.a_b, atol=1e-9)
    with pytest.raises(ValueError, match="stateful"):
        P.step(x0, x0.w, pp, sc.dt)
