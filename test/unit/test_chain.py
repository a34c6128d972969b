"""The controller chain closed around the plant (no contact: t < T1) and around a pushed rigid body."""
import dataclasses
import math

import numpy as np
import pytest

from ftx8_control.chain import (ChainParams, Measurement, Reference, chain_init, chain_step,
                                load_chain_params)
from ftx8_control.checks import BadInputError
from ftx8_sim import plant
from ftx8_interfaces_py.config import with_overrides
from ftx8_control.rotation import R_from_quat, quat_integrate
from ftx8_control.vehicle import geometry_effectiveness, hover_rotor_speeds
from ftx8_control.rotor_model import controller_lambda

DT = 1e-3
Z4 = np.zeros(4)


def _params(ctrl) -> ChainParams:
    return load_chain_params("config/vehicle.yaml", "config/control.yaml", ctrl)


def _meas(x):
    return Measurement(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w)


def _closed_loop(ctrl, r, T):
    P = _params(ctrl)
    pp = plant.load_plant_params("config/vehicle.yaml", "config/sim.yaml", a_b=(0.0, 1.0, 0.0),
                                 alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    x = plant.initial_state(pp)
    ref = Reference(np.asarray(r, float), Z4, Z4)
    st = chain_init(P, _meas(x), Reference(Z4, Z4, Z4), DT)
    P_, E, T_ = [], [], []
    for k in range(int(T / DT)):
        st, o = chain_step(st, _meas(x), ref, P, DT)
        x = plant.step(x, o.w_cmd, pp, DT)
        P_.append(x.p_n.copy())
        E.append(np.abs(R_from_quat(x.q)[2, :2]).max())      # tilt (sin of roll/pitch)
        T_.append(x.t)
    return np.array(T_), np.array(P_), np.array(E), o, st


@pytest.mark.parametrize("ctrl", ["fa", "aa"])
def test_hover_holds_position(ctrl):
    """The controllers' rotor model knows the lower rotors' 0.8 (Section 2) and the rotor heights
    move no force, so its hover is the plant's: the vehicle stays put and the raw observer reads no
    lift bias (measured 1e-15; with the nominal Lambda it sags 5 cm and reads 1.0 N, see
    test_effectiveness.py)."""
    t, p, tilt, o, st = _closed_loop(ctrl, Z4, 6.0)
    assert np.abs(p).max() < 1e-9
    assert np.abs(o.w_hat_raw).max() < 1e-9 and np.abs(o.w_hat).max() < 1e-9
    assert tilt.max() < 0.01
    assert np.all(np.isfinite(o.w_cmd))


def _designed_step(t, w_ref, w_pos):
    """Unit-step response of the designed cascade: AA reference model (critically damped, w_ref)
    then the position reference model (critically damped, w_pos), state-space, exact."""
    from scipy.signal import lti, step
    a, b = w_ref, w_pos
    num = [a * a * b * b]
    den = np.polymul([1.0, 2 * a, a * a], [1.0, 2 * b, b * b])
    return step(lti(num, den), T=t)[1]


def test_aa_one_metre_step_in_each_axis_follows_designed_response():
    """AA: q_sp follows the 3 s reference model (zeta = 1, w' = 4/3), the vehicle its 1 s position
    model (w_p = 4): the designed response has no overshoot and is in the 2 % band after ~4.7 s."""
    r = np.array([1.0, 1.0, 1.0, 0.0])
    t, p, tilt, o, st = _closed_loop("aa", r, 6.0)
    y_d = _designed_step(t, 4.0 / 3.0, 4.0)
    t_set = t[np.nonzero(np.abs(y_d - 1.0) > 0.02)[0][-1] + 1]
    assert 4.0 < t_set < 5.5
    for axis in range(3):
        y = p[:, axis]
        assert y.max() < 1.03                               # a few percent overshoot at most
        assert np.abs(y - y_d).max() < 0.05                 # tracks the designed response (5 %)
        assert np.abs(y[t >= t_set + 0.5] - 1.0).max() < 0.02
    assert tilt.max() < 0.1        # measured 0.077: the real rotor heights' moment coupling


class _RigidBody:
    """Minimal 6-DoF body with first-order motors and a constant external push (test plant); its
    rotors are exactly the controllers' rotor model (no model error)."""

    def __init__(self, vp, f_push_n, G):
        self.vp, self.G = vp, G
        self.p, self.v, self.om = np.zeros(3), np.zeros(3), np.zeros(3)
        self.q = np.array([1.0, 0, 0, 0])
        self.w = hover_rotor_speeds(vp, self.G)
        self.f = np.asarray(f_push_n, float)
        self.t = 0.0

    def step(self, w_cmd, dt, push_on):
        vp = self.vp
        self.w = self.w + (1.0 - math.exp(-dt / vp.tau_motor)) * (w_cmd - self.w)
        wb = self.G @ (vp.k_f * self.w ** 2)
        R = R_from_quat(self.q)
        fe = R.T @ self.f if push_on else np.zeros(3)
        vd = (vp.mass * vp.g * R[2] - np.array(vp.C_t) * self.v + wb[:3] + fe) / vp.mass \
            - np.cross(self.om, self.v)
        J = np.array(vp.J)
        omd = (-np.cross(self.om, J * self.om) - np.array(vp.C_r) * self.om + wb[3:]) / J
        self.v = self.v + dt * vd
        self.om = self.om + dt * omd
        self.p = self.p + dt * (R @ self.v)
        self.q = quat_integrate(self.q, self.om, dt)
        self.t += dt


@pytest.mark.parametrize("ctrl", ["fa", "aa"])
def test_constant_push(ctrl):
    """0.5 N along y_n from t = 0.5 s. Observer: f_hat -> 0.5 N. FA: q_sp yields by f/K = 0.125 m
    and the vehicle follows it; AA (force cancelled, docs/paper-notes.md, note 1): q_sp stays on r and the
    position MRAC holds the vehicle there against the push."""
    P = _params(ctrl)
    P = ChainParams(vehicle=P.vehicle, observer=with_overrides(P.observer, bias_freeze_time=0.0),
                    fa=P.fa, aa=P.aa, position=P.position, attitude=P.attitude,
                    rotor_model=P.rotor_model, controller=ctrl)
    push = np.array([0.0, 0.5, 0.0])
    body = _RigidBody(P.vehicle, push, controller_lambda(P.vehicle, P.rotor_model))
    m = lambda: Measurement(body.t, body.p.copy(), body.v.copy(), body.om.copy(), body.q.copy(),
                            body.w.copy())
    st = chain_init(P, m(), Reference(Z4, Z4, Z4), DT)
    for k in range(8000):
        st, o = chain_step(st, m(), Reference(Z4, Z4, Z4), P, DT)
        body.step(o.w_cmd, DT, push_on=body.t >= 0.5)
    assert abs(o.w_hat[1] - 0.5) < 0.01 and np.abs(o.w_hat[[0, 2, 3]]).max() < 0.01
    if ctrl == "fa":
        assert abs(o.q_sp[1] - 0.5 / 4.0) < 0.005
        assert abs(body.p[1] - o.q_sp[1]) < 0.005
    else:
        assert np.abs(o.q_sp[:3]).max() < 1e-6
        assert abs(body.p[1]) < 0.005
        # K_d took up the push: x'' = u + d with u = ... - K_d, so K_d -> d = 0.5 N / m
        assert abs(o.K_d[1] - 0.5 / P.vehicle.mass) < 0.05


def test_bad_measurement_is_reported_not_propagated():
    P = _params("aa")
    pp = plant.load_plant_params("config/vehicle.yaml", "config/sim.yaml", a_b=(0.0, 1.0, 0.0),
                                 alpha=1.0, p_T0=(1.0, 1.0, -1.0))
    x = plant.initial_state(pp)
    st = chain_init(P, _meas(x), Reference(Z4, Z4, Z4), DT)
    bad = _meas(x)
    bad.omega_b = np.array([0.0, np.nan, 0.0])
    theta = st.admittance.theta.copy()
    with pytest.raises(BadInputError, match="omega_b"):
        chain_step(st, bad, Reference(Z4, Z4, Z4), P, DT)
    with pytest.raises(BadInputError, match="r_ddot"):
        chain_step(st, _meas(x), Reference(Z4, Z4, np.array([0, 0, np.inf, 0])), P, DT)
    assert np.array_equal(st.admittance.theta, theta)


def test_bench_script_help_and_main(capsys):
    import runpy
    import sys
    mod = runpy.run_path("scripts/bench/bench_control.py", run_name="bench")
    with pytest.raises(SystemExit) as exc:
        mod["main"](["--help"])
    assert exc.value.code == 0
    assert mod["main"](["--steps", "20", "--controller", "fa"]) == 0
    out = capsys.readouterr().out
    assert "chain" in out and "us/step" in out


def test_control_yaml_loaded_strictly(tmp_path):
    from ftx8_interfaces_py.config import ConfigError
    text = open("config/control.yaml").read()
    bad = tmp_path / "control.yaml"
    bad.write_text(text.replace("Gamma_d: 10.0", "Gamma_dd: 10.0"))
    with pytest.raises(ConfigError, match="Gamma_dd"):
        load_chain_params("config/vehicle.yaml", bad, "aa")
    bad.write_text(text.replace("b_bounds: [0.5, 2.0]", "b_bounds: [2.0, 0.5]"))
    with pytest.raises(ConfigError, match="b_bounds"):
        load_chain_params("config/vehicle.yaml", bad, "aa")
    with pytest.raises(ConfigError, match="controller"):
        load_chain_params("config/vehicle.yaml", "config/control.yaml", "pid")


def _moving_meas(k, w_h):
    """A measurement that changes every step (tilted, moving, rotating, unequal rotors)."""
    from ftx8_control.rotation import quat_from_euler
    t = k * DT
    return Measurement(t, np.array([0.1 * math.sin(t), -0.05, 0.02 * t]),
                       np.array([0.2, -0.1 * math.cos(3 * t), 0.05]),
                       np.array([0.01, -0.02, 0.03 * math.sin(2 * t)]),
                       quat_from_euler(0.02, -0.01, 0.3 + 0.1 * t),
                       w_h * (1.0 + 0.02 * np.sin(np.arange(8) + t)))


@pytest.mark.parametrize("ctrl", ["fa", "aa"])
def test_chain_outputs_are_the_block_outputs(ctrl):
    """chain_step's ChainOutputs reads the block outputs by name: every field must be the block output
    of the same name, checked against the blocks called by hand in the data-flow order."""
    from ftx8_control.admittance import AdmittanceInputs, aa_step, fa_step
    from ftx8_control.attitude import AttitudeInputs, attitude_step
    from ftx8_control.observer import ObserverInputs, observer_step
    from ftx8_control.position import PositionInputs, position_step
    P = _params(ctrl)
    # the tare on (off by default), so that w_hat and w_hat_raw are distinct signals (last assert)
    P = dataclasses.replace(P, observer=with_overrides(P.observer, bias_freeze_time=9.5))
    w_h = hover_rotor_speeds(P.vehicle, geometry_effectiveness(P.vehicle))
    ref = Reference(np.array([0.3, -0.2, 0.1, 0.05]), np.array([0.1, 0.0, -0.1, 0.02]),
                    np.array([0.01, 0.02, 0.0, -0.01]))
    st = chain_init(P, _moving_meas(0, w_h), ref, DT)
    obs, adm, pos, att = (getattr(chain_init(P, _moving_meas(0, w_h), ref, DT), n)
                          for n in ("observer", "admittance", "position", "attitude"))
    step = fa_step if ctrl == "fa" else aa_step
    for k in range(1, 300):
        m = _moving_meas(k, w_h)
        st, co = chain_step(st, m, ref, P, DT)
        obs, o = observer_step(obs, ObserverInputs(m.t, m.v_b, m.omega_b, m.q, m.w), P.observer, DT)
        adm, a = step(adm, AdmittanceInputs(ref.r, ref.r_dot, ref.r_ddot, o.w_hat),
                      P.fa if ctrl == "fa" else P.aa, DT)
        pos, p = position_step(pos, PositionInputs(a.q_sp[:3], m.p_n, m.v_b, m.q, m.w), P.position, DT)
        att, t = attitude_step(att, AttitudeInputs(p.a_cmd, float(a.q_sp[3]), m.q, m.omega_b),
                               P.attitude, DT)
    expect = dict(w_hat=o.w_hat, w_hat_raw=o.w_hat_raw, a_cmd=p.a_cmd, x_ref_p=p.x_ref,
                  psi_sp=float(a.q_sp[3]), u_b_cmd=t.u_b_cmd, f_r_cmd=t.alloc.f_r_cmd,
                  w_cmd=t.alloc.w_cmd, saturated=t.alloc.saturated)
    for name in ("q_sp", "q_sp_dot", "q_sp_ddot", "K_q1", "K_q2", "K_qr", "K_qd", "a1", "a0", "b",
                 "M_hat", "C_hat", "K_hat", "e_m", "V_m", "V_c"):
        expect[name] = getattr(a, name)
    for name in ("K_x", "K_r", "Theta", "K_d", "e_p", "V_p"):
        expect[name] = getattr(p, name)
    assert set(expect) == set(co.FIELDS)
    for name, val in expect.items():
        assert np.array_equal(np.asarray(getattr(co, name)), np.asarray(val), equal_nan=True), name
    # the fields are distinct signals here, so a swapped pair of equal shape would have been seen
    assert not np.array_equal(co.w_hat, co.w_hat_raw) and not np.array_equal(co.q_sp, co.q_sp_dot)


@pytest.mark.parametrize("ctrl", ["fa", "aa"])
def test_outputs_and_states_are_not_overwritten_by_later_steps(ctrl):
    """The hot paths build each step's arrays as views of one fresh buffer: what the batch runner
    keeps of step k (outputs, and states if a caller keeps them) must not change at step k + 1."""
    import dataclasses
    P = _params(ctrl)
    w_h = hover_rotor_speeds(P.vehicle, geometry_effectiveness(P.vehicle))
    ref = Reference(np.array([0.3, -0.2, 0.1, 0.05]), Z4, Z4)
    st = chain_init(P, _moving_meas(0, w_h), ref, DT)

    def snapshot(obj):
        """Every array a caller can read: dataclass fields, the named views of flat states and
        outputs (ftx8_control.flat), the names of ChainOutputs."""
        names = (list(obj.FIELDS) if hasattr(obj, "FIELDS") else
                 [f.name for f in dataclasses.fields(obj)] + list(getattr(type(obj), "LAYOUT", ())))
        out = {}
        for name in names:
            v = getattr(obj, name)
            if isinstance(v, np.ndarray):
                out[name] = (v, v.copy())
            elif dataclasses.is_dataclass(v) and not isinstance(v, type):
                out.update({f"{name}.{k}": x for k, x in snapshot(v).items()})
        return out

    kept = []
    for k in range(1, 50):
        st, co = chain_step(st, _moving_meas(k, w_h), ref, P, DT)
        kept.append(snapshot(co))
        kept.append(snapshot(st))
    for snap in kept:
        for name, (arr, copy) in snap.items():
            assert np.array_equal(arr, copy, equal_nan=True), name


def test_block_entry_checks_every_input():
    """NaN, +Inf, -Inf and an Inf - Inf pair in any input of any block are caught at its entry
    (one isfinite over the input sum, then the per-input message) and name the input; huge but
    finite inputs whose sum overflows are not rejected by it (range is the nodes' InputGuard)."""
    from ftx8_control import admittance, allocation, attitude, observer, position
    P = _params("aa")
    w_h = hover_rotor_speeds(P.vehicle, geometry_effectiveness(P.vehicle))
    m = _moving_meas(1, w_h)
    st = chain_init(P, m, Reference(Z4, Z4, Z4), DT)
    fa_st = admittance.fa_init(P.fa, DT)
    cases = [
        (observer.observer_step, st.observer, observer.ObserverInputs(m.t, m.v_b, m.omega_b, m.q, m.w),
         P.observer),
        (admittance.aa_step, st.admittance, admittance.AdmittanceInputs(Z4, Z4, Z4, Z4), P.aa),
        (admittance.fa_step, fa_st, admittance.AdmittanceInputs(Z4, Z4, Z4, Z4), P.fa),
        (position.position_step, st.position,
         position.PositionInputs(m.p_n, m.p_n, m.v_b, m.q, m.w), P.position),
        (attitude.attitude_step, st.attitude, attitude.AttitudeInputs(np.zeros(3), 0.1, m.q, m.omega_b),
         P.attitude),
    ]
    import dataclasses
    for fn, s, inp, par in cases:
        for f in dataclasses.fields(inp):
            good = getattr(inp, f.name)
            if isinstance(good, np.ndarray):
                bads = []
                for v in (np.nan, np.inf, -np.inf):
                    b = good.astype(float)
                    b[-1] = v
                    bads.append(b)
                if good.size > 1:
                    b = good.astype(float)
                    b[0], b[1] = np.inf, -np.inf      # the sum is NaN, not Inf
                    bads.append(b)
            else:
                bads = [math.nan, math.inf, -math.inf]
            for b in bads:
                with pytest.raises(BadInputError, match=f"'{f.name}'"):
                    fn(s, dataclasses.replace(inp, **{f.name: b}), par, DT)
    al = st.attitude.alloc
    ap = P.attitude.allocation
    for v in (np.nan, np.inf):
        with pytest.raises(BadInputError, match="u_b_cmd"):
            allocation.allocation_step(al, np.array([0.0, 0.0, v, 0.0, 0.0, 0.0]), ap)
    # finite inputs whose sum overflows to Inf: the slow path finds them finite, no error
    big = admittance.AdmittanceInputs(Z4, Z4, Z4, np.array([1.5e308, 1.5e308, 0.0, 0.0]))
    admittance.fa_step(fa_st, big, P.fa, DT)


def test_buffer_layout_follows_the_block_sizes():
    """chain_kernel's buffer is declared once, from each block's own state and output sizes: the
    blocks' parts follow each other without gap or overlap in the graph's order, and the values
    one block hands the next are the fields of those names in its outputs' layout."""
    from ftx8_control import chain
    from ftx8_control.admittance import AAState, AdmittanceOutputs, FAState
    from ftx8_control.allocation import AllocationOutputs
    from ftx8_control.attitude import AttitudeOutputs, AttitudeState
    from ftx8_control.observer import ObserverOutputs, ObserverState
    from ftx8_control.position import PositionOutputs, PositionState
    parts = [("observer", ObserverState.SIZE + ObserverOutputs.SIZE),
             ("admittance", max(FAState.SIZE, AAState.SIZE) + AdmittanceOutputs.SIZE),
             ("position", PositionState.SIZE + PositionOutputs.SIZE),
             ("attitude", AttitudeState.SIZE + AttitudeOutputs.SIZE + AllocationOutputs.SIZE)]
    assert list(chain.B_LAYOUT) == [name for name, _ in parts]
    start = 0
    for name, n in parts:
        assert chain.B_LAYOUT[name] == (start, start + n), name
        start += n
    assert chain.B_SIZE == start
    assert chain.B_W_HAT - chain.B_OBS_OUT == ObserverOutputs.LAYOUT["w_hat"][0]
    assert chain.B_A_CMD - chain.B_POS_OUT == PositionOutputs.LAYOUT["a_cmd"][0]
    assert chain.B_W_CMD - chain.B_ALLOC == AllocationOutputs.LAYOUT["w_cmd"][0]
    assert chain.B_ALLOC - chain.B_ATT_OUT == AttitudeOutputs.SIZE
    for aa, st in ((True, AAState), (False, FAState)):
        assert chain.adm_out_start(aa) == chain.B_LAYOUT["admittance"][0] + st.SIZE
