"""The simulated vehicle's own reaction to a loss of command: the stand-in for an autopilot's failsafe.

A real vehicle under offboard control does not fly its last rotor command forever when the offboard
computer falls silent: PX4 leaves offboard after ``COM_OF_LOSS_T`` and flies its configured
failsafe (``COM_OBL_RC_ACT``: hold, land, ...); the bridge template's default is to disarm
(docs/hardware_bridge.md). The simulated plants do the same, with the law in this one place, used by
the simulator node (``nodes/sim_modes.FreeSim``), the stand-in bridge (a simulator node),
``nodes/plant_io.PlantIO`` (the bridge template's plug) and the tests, each calling
:meth:`CommandLoss.rotor_speeds` before every ``plant.step``. It only acts once a loss has been
declared (:meth:`CommandLoss.start`): a run without a loss, and so Tables 3 and 4 and lock-step =
batch, is untouched.

Reactions (``sim.yaml``: ``command_loss.reaction``; docs/paper-notes.md):

* ``hold`` (default): a simple position and attitude hold of the vehicle's own, where the loss
  began (position p_0, level, yaw psi_0). Force in F_n
  ``F_n = F_ff + m (w_p^2 (p_r - p_n) + 2 w_p (v_r - v_n))`` (critically damped PD), ``F_ff`` the
  force the last good rotor command gave through the plant's effectiveness G (eq. (4)), rotated to
  F_n at the loss: it carries the weight and the push on the beam the controllers were holding, so the
  PD only corrects the drift. Torque ``tau = J (-w_a^2 e_R - 2 w_a omega_b)``, e_R the attitude
  error vee(R_d^T R - R^T R_d) / 2 to R_d = R_z(psi_0). The wrench [R^T F_n; tau] is allocated
  through the minimum-norm thrusts G^+ (clipped to [f_min, f_max]), w_i = sqrt(f_i / k_f). This is
  not the paper's controller and is not meant to be good: it is an autopilot's position hold,
  knowing only its own state estimate (here the true state).
* ``land``: the same law with the reference descending at ``land_speed`` (0.5 m/s), level;
  touch-down is not modelled.
* ``disarm``: zero rotor speeds (the vehicle falls; the bridge template's default).

Whether the controllers take the vehicle back when fresh commands return is ``retake``: ``arm``
(default, as PX4: only after a new arm request, ``bridge/arm`` true; a vehicle that failed over
stays in its failsafe) or ``fresh`` (as soon as the command stream is fresh again).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from ftx8_control.rotation import R_from_quat, euler_from_quat
from ftx8_interfaces_py.config import ConfigError, node_params, param, from_dict

__all__ = ["REACTIONS", "RETAKE", "NONE", "CommandLossParams", "load_command_loss_params", "CommandLoss",
           "reaction_rotor_speeds"]

REACTIONS = ("hold", "land", "disarm")
RETAKE = ("arm", "fresh")
#: the record's ``command_loss_reaction`` of a run without a loss
NONE = "none"


@dataclasses.dataclass(frozen=True)
class CommandLossParams:
    """``ftx8_sim: command_loss`` of sim.yaml (module doc); every key has its default."""

    reaction: str = param("-", "what the vehicle does after max_age_s + hold_s without a good rotor command",
                          choices=REACTIONS, default="hold")
    retake: str = param("-", "arm: the controllers take the vehicle back only after a new arm request; "
                             "fresh: as soon as their commands are fresh again", choices=RETAKE, default="arm")
    hold_omega: float = param("rad/s", "position hold natural frequency w_p (critically damped)",
                              gt=0.0, le=6.0, default=4.0)
    att_omega: float = param("rad/s", "attitude hold natural frequency w_a (critically damped)",
                             gt=0.0, le=12.0, default=8.0)
    land_speed: float = param("m/s", "descent speed of land", gt=0.0, le=3.0, default=0.5)


def load_command_loss_params(sim_yaml) -> CommandLossParams:
    """The ``command_loss`` section of sim.yaml, strictly; the defaults when the file has none."""
    params = node_params(sim_yaml, "ftx8_sim")
    return from_dict(CommandLossParams, params.get("command_loss", {}), where=f"{sim_yaml}: command_loss")


def _vee_att_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    E = 0.5 * (R_d.T @ R - R.T @ R_d)
    return np.array([E[2, 1], E[0, 2], E[1, 0]])


def reaction_rotor_speeds(x, vp, G_pinv, cl: CommandLossParams, reaction: str, p0, psi0: float, f_ff_n,
                          elapsed_s: float) -> np.ndarray:
    """Rotor speeds (8,) of ``reaction`` for plant state ``x`` ``elapsed_s`` after the loss began at
    ``p0`` (m, F_n) with yaw ``psi0``; ``f_ff_n`` the feed-forward force in F_n; ``vp`` the plant's
    VehicleParams, ``G_pinv`` the pseudo-inverse of its effectiveness G (module doc)."""
    if reaction == "disarm":
        return np.zeros(8)
    if reaction not in REACTIONS:
        raise ConfigError(f"command_loss.reaction = {reaction!r}: must be one of {REACTIONS}")
    R = R_from_quat(x.q)
    v_n = R @ np.asarray(x.v_b, float)
    p_r = np.array(p0, float)
    v_r = np.zeros(3)
    if reaction == "land":
        p_r[2] += cl.land_speed * elapsed_s   # NED: down is +z
        v_r[2] = cl.land_speed
    wp, wa = cl.hold_omega, cl.att_omega
    F_n = np.asarray(f_ff_n, float) + vp.mass * (wp * wp * (p_r - np.asarray(x.p_n, float)) + 2.0 * wp * (v_r - v_n))
    c, s = math.cos(psi0), math.sin(psi0)
    R_d = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    tau = np.asarray(vp.J, float) * (-wa * wa * _vee_att_error(R_d, R) - 2.0 * wa * np.asarray(x.omega_b, float))
    wrench = np.concatenate([R.T @ F_n, tau])
    f = np.clip(G_pinv @ wrench, vp.k_f * vp.w_min ** 2, vp.k_f * vp.w_max ** 2)
    return np.sqrt(f / vp.k_f)


class CommandLoss:
    """The reaction's state in one plant: ``start`` when the loss is declared, ``rotor_speeds``
    before each plant step while ``active``, ``end`` when the controllers take the vehicle back
    (``may_retake`` says whether they may). ``events``: losses declared; ``reaction``: the record's
    ``command_loss_reaction`` (:data:`NONE` until the first loss)."""

    def __init__(self, params: CommandLossParams, pp):
        self.params, self.pp = params, pp
        self._G = pp._derived.G
        self._G_pinv = np.linalg.pinv(self._G)
        self.active = False
        self.events = 0
        self.reaction = NONE
        self.t0: Optional[float] = None
        self.p0 = self.f_ff_n = None
        self.psi0 = 0.0
        self.arm_requested = False

    def start(self, x, w_last, t: float) -> str:
        """The loss is declared at plant time ``t`` in state ``x``; ``w_last``: the last good rotor
        command (None: hover's weight as the feed-forward). Returns a line for the log."""
        vp = self.pp.vehicle
        self.active, self.events, self.reaction = True, self.events + 1, self.params.reaction
        self.t0, self.p0 = float(t), np.array(x.p_n, float)
        self.psi0 = float(euler_from_quat(x.q)[2])
        if w_last is None:
            self.f_ff_n = np.array([0.0, 0.0, -vp.mass * vp.g])
        else:
            f_b = self._G[:3] @ (vp.k_f * np.asarray(w_last, float) ** 2)
            self.f_ff_n = R_from_quat(x.q) @ f_b
        self.arm_requested = False
        return (f"vehicle reaction to the loss of command: {self.reaction} at t = {t:.3f} s, p_n = "
                f"{np.round(self.p0, 4).tolist()} m (command_loss.retake = {self.params.retake})")

    def rotor_speeds(self, x, t: float) -> np.ndarray:
        return reaction_rotor_speeds(x, self.pp.vehicle, self._G_pinv, self.params, self.reaction, self.p0,
                                     self.psi0, self.f_ff_n, t - self.t0)

    def request_arm(self, arm: bool) -> None:
        """An arm request (``bridge/arm``) while the reaction flies: with ``retake: arm`` the next
        fresh command takes the vehicle back."""
        if self.active:
            self.arm_requested = bool(arm)

    def may_retake(self) -> bool:
        return self.params.retake == "fresh" or self.arm_requested

    def end(self, t: float) -> str:
        self.active = False
        return f"controllers took the vehicle back at t = {t:.3f} s (after {t - self.t0:.3f} s of {self.reaction})"
