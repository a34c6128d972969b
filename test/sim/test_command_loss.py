"""The simulated vehicle's own reaction to a loss of command (ftx8_sim.command_loss), flown on the
plant through the function the simulator node, the stand-in bridge and PlantIO call before each
plant step (``CommandLoss.rotor_speeds``), from the state of a batch-equivalent AA flight in contact
at t = 11 s (the chain's step functions and plant.step, as the batch runner composes them)."""

import numpy as np
import pytest

from ftx8_control import chain as chain_mod
from ftx8_control.reference import reference
from ftx8_control.rotation import R_from_quat, euler_from_quat
from ftx8_interfaces_py.config import ConfigError
from ftx8_sim import plant
from ftx8_sim.batch import measure, setup
from ftx8_sim.command_loss import NONE, CommandLoss, CommandLossParams, load_command_loss_params

pytestmark = pytest.mark.sim

T_LOSS, LOSS_S = 11.0, 4.0


@pytest.fixture(scope="module")
def in_contact():
    """(scenario, plant params, state at T_LOSS, the last rotor command) of the yb AA flight."""
    sc, pp, cp = setup("yb", "aa", 1.0)
    dt = sc.dt
    x = plant.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    cs = chain_mod.chain_init(cp, measure(x), reference(0.0, sc.reference))
    w = None
    for k in range(int(round(T_LOSS / dt))):
        cs, out = chain_mod.chain_step(cs, measure(x), reference(k * dt, sc.reference), cp, dt)
        w = np.array(out.w_cmd)
        x = plant.step(x, w, pp, dt)
    assert np.linalg.norm(plant.outputs(x, pp).f_T_n) > 1e-3   # in contact when the command is lost
    return sc, pp, x, w


def _fly(in_contact, reaction, seconds=LOSS_S):
    sc, pp, x, w = in_contact
    loss = CommandLoss(CommandLossParams(reaction=reaction), pp)
    assert loss.reaction == NONE and not loss.active
    line = loss.start(x, w, T_LOSS)
    assert loss.active and loss.reaction == reaction and reaction in line
    p0, xs, f = np.array(x.p_n), [], []
    for k in range(int(round(seconds / sc.dt))):
        x = plant.step(x, loss.rotor_speeds(x, T_LOSS + k * sc.dt), pp, sc.dt)
        xs.append(x)
        f.append(np.linalg.norm(plant.outputs(x, pp).f_T_n))
    return p0, xs, np.array(f), pp


def test_hold_keeps_the_vehicle_where_the_loss_began_level_and_the_contact_force_bounded(in_contact):
    p0, xs, f, pp = _fly(in_contact, "hold")
    exc = max(np.linalg.norm(x.p_n - p0) for x in xs)
    assert exc < 0.05, exc                                       # the target: within 5 cm
    assert f.max() < pp.contact.F_max_c, f.max()
    tilt = max(np.degrees(np.abs(euler_from_quat(x.q)[:2])).max() for x in xs)
    assert tilt < 1.0, tilt
    # open loop on the last command (what the plant did before) drifts further
    sc, pp, x, w = in_contact
    for _ in range(int(round(LOSS_S / sc.dt))):
        x = plant.step(x, w, pp, sc.dt)
    assert np.linalg.norm(x.p_n - p0) > np.linalg.norm(xs[-1].p_n - p0)


def test_land_descends_level_at_half_a_metre_per_second(in_contact):
    p0, xs, f, pp = _fly(in_contact, "land")
    v_n = R_from_quat(xs[-1].q) @ xs[-1].v_b
    assert v_n[2] == pytest.approx(0.5, abs=0.02) and np.linalg.norm(v_n[:2]) < 0.02, v_n   # NED: down
    assert np.linalg.norm(xs[-1].p_n[:2] - p0[:2]) < 0.05
    assert max(np.degrees(np.abs(euler_from_quat(x.q)[:2])).max() for x in xs) < 1.0


def test_disarm_commands_zero_rotor_speeds_and_the_vehicle_falls(in_contact):
    sc, pp, x, w = in_contact
    loss = CommandLoss(CommandLossParams(reaction="disarm"), pp)
    loss.start(x, w, T_LOSS)
    assert np.array_equal(loss.rotor_speeds(x, T_LOSS), np.zeros(8))
    p0, xs, _, _ = _fly(in_contact, "disarm", 0.5)
    assert xs[-1].p_n[2] - p0[2] > 0.5 * 9.81 * 0.5 ** 2 * 0.5 and np.all(xs[-1].w < w)


def test_retake_rule_arm_needs_a_new_arm_request_fresh_does_not(in_contact):
    sc, pp, x, w = in_contact
    arm = CommandLoss(CommandLossParams(), pp)              # the default: retake: arm
    assert arm.params.retake == "arm" and arm.params.reaction == "hold"
    arm.request_arm(True)                                   # before any loss: nothing to take back
    arm.start(x, w, T_LOSS)
    assert not arm.may_retake()
    arm.request_arm(True)
    assert arm.may_retake()
    arm.end(T_LOSS + 1.0)
    assert not arm.active and arm.reaction == "hold" and arm.events == 1   # the record keeps what happened
    fresh = CommandLoss(CommandLossParams(retake="fresh"), pp)
    fresh.start(x, w, T_LOSS)
    assert fresh.may_retake()


def test_sim_yaml_section_is_strict_and_optional(tmp_path):
    from ftx8_sim.scenario import CONFIG_DIR
    p = load_command_loss_params(CONFIG_DIR / "sim.yaml")
    assert p == CommandLossParams()                          # the file states the defaults
    bad = tmp_path / "sim.yaml"
    bad.write_text("ftx8_sim:\n  ros__parameters:\n    command_loss:\n      reaction: hover\n")
    with pytest.raises(ConfigError, match=r"command_loss.*reaction.*hover"):
        load_command_loss_params(bad)
    bad.write_text("ftx8_sim:\n  ros__parameters:\n    command_loss:\n      land_speed: 9.0\n")
    with pytest.raises(ConfigError, match=r"land_speed = 9.0: must be <= 3.0"):
        load_command_loss_params(bad)
    none = tmp_path / "none.yaml"
    none.write_text("ftx8_sim:\n  ros__parameters:\n    plant:\n      substeps: 1\n")
    assert load_command_loss_params(none) == CommandLossParams()
