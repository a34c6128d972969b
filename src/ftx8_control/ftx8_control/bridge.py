"""The hardware-bridge template's logic (no rclpy): the plug a user writes, and the safety state machine.

A bridge sits between the controller graph and a vehicle (docs/hardware_bridge.md). The node
shell is ``ftx8_control/nodes/bridge_template.py``; everything it decides is here, so it is tested
without middleware (``test/unit/test_bridge_template.py``).

The plug: :class:`VehicleIO`
---------------------------
The one place where vehicle I/O is written. ``read()`` returns the newest :class:`VehicleSample`
(odometry and rotor speeds in the contract's frames and units, or None when nothing new came);
``write(w)`` sends 8 rotor-speed commands (rad/s, ``ftx8_control.vehicle`` numbering, already
checked); ``arm()`` / ``disarm()`` switch the motors; ``on_command_lost()`` is the vehicle's
reaction when the controllers fall silent (the template's default: disarm; on a real vehicle
typically the flight controller's own land or hold mode).

The state machine: :class:`BridgeCore`
--------------------------------------
``waiting`` -> ``ready`` -> ``armed`` -> (``lost`` | ``disarmed``)

* **Safe start.** Nothing is written to the vehicle before every input is good: the vehicle's own
  sample (finite, in range, unit quaternion) *and* a rotor command stream (``min_good`` consecutive
  good commands, none older than ``max_age_s``). Until then the bridge only publishes the
  measurement, which the controllers need to start (``waiting``); then ``ready``.
* **Arm / disarm.** ``ready`` -> ``armed`` on an arm request (or at once with ``arm_on_start``);
  ``disarm`` from any state. Commands are written only while ``armed``.
* **Run start.** The first arming is the run's t = 0 (``armed_ns``): the node announces it on
  ``/ftx8/run/start`` and the admittance's reference r_q(t) runs from it (held at r_q(0) before).
  A re-arming after a loss of command is not a new start.
* **Command checks.** A rotor command with NaN/Inf, the wrong length, a value outside
  ``[0, w_max]`` or a stamp older than the last good one (or ahead of the clock) is rejected and the
  last good command held, for at most ``hold_s`` beyond ``max_age_s``.
* **Loss of command.** Past that (no good command for ``max_age_s + hold_s``) the bridge calls
  ``on_command_lost()`` once and stops writing: ``lost``, latched until a new arm request after
  the command stream is good again. A vehicle sample missing or invalid for as long counts the same
  (the controllers' inputs are gone): ``on_command_lost()`` too. A tick that comes more than
  ``max_age_s`` after the previous one (the bridge itself stalled: the commands that arrived
  meanwhile are still queued) writes nothing and decides nothing; the next one does (``stalls``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ftx8_interfaces_py.runtime import timing

__all__ = ["VehicleSample", "VehicleIO", "BridgeCore", "WAITING", "READY", "ARMED", "LOST", "DISARMED",
           "STATES"]

WAITING, READY, ARMED, LOST, DISARMED = "waiting", "ready", "armed", "lost", "disarmed"
STATES = (WAITING, READY, ARMED, LOST, DISARMED)


@dataclass
class VehicleSample:
    """One measurement of the vehicle, in the contract's frames and units (docs/hardware_bridge.md):
    ``p_n`` (m, NED), ``q`` = (w, x, y, z) rotating FRD body to NED, ``v_b`` (m/s) and ``omega_b``
    (rad/s) in FRD body axes, ``w`` (8 rotor speeds, rad/s, ftx8_control.vehicle numbering, >= 0);
    ``t_ns``: when it was sampled (the bridge's clock, ns), or None for "now"."""

    p_n: np.ndarray
    q: np.ndarray
    v_b: np.ndarray
    omega_b: np.ndarray
    w: np.ndarray
    t_ns: Optional[int] = None


class VehicleIO:
    """The plug: subclass it and fill in these methods for your vehicle (module doc)."""

    def read(self, now_ns: int) -> Optional[VehicleSample]:  # pragma: no cover - the user's
        raise NotImplementedError

    def write(self, w_cmd: np.ndarray) -> None:  # pragma: no cover - the user's
        raise NotImplementedError

    def arm(self) -> None:
        pass

    def disarm(self) -> None:
        pass

    def on_command_lost(self) -> None:
        """Loss-of-command reaction (default: disarm)."""
        self.disarm()


def sample_problem(s: VehicleSample, w_max: float) -> str:
    """'' if the vehicle sample is acceptable, else why not."""
    for name, v, n in (("p_n", s.p_n, 3), ("q", s.q, 4), ("v_b", s.v_b, 3), ("omega_b", s.omega_b, 3),
                       ("w", s.w, 8)):
        a = np.asarray(v, dtype=float)
        if a.shape != (n,):
            return f"{name}: expected {n} values, got shape {a.shape}"
        if not np.all(np.isfinite(a)):
            return f"{name}: non-finite {a.tolist()}"
    nq = float(np.linalg.norm(s.q))
    if abs(nq - 1.0) > 1e-3:
        return f"q: norm {nq:.6f} is not 1 (a unit quaternion (w, x, y, z) is required)"
    w = np.asarray(s.w, float)
    if np.any(w < 0) or np.any(w > 2.0 * w_max):
        return f"w: rotor speeds {w.tolist()} outside [0, {2.0 * w_max:g}] rad/s"
    return ""


class BridgeCore:
    """The template's decisions (module doc). Call :meth:`command` for every rotor command that
    arrives, :meth:`tick` once per sensor period; ``log(line)`` reports transitions."""

    def __init__(self, io: VehicleIO, w_max: float, hold_s: float = 0.1, max_age_s: float = 0.02,
                 min_good: int = 3, arm_on_start: bool = False, log=print):
        self.io = io
        self.w_max = float(w_max)
        self.min_good = int(min_good)
        self.arm_on_start = bool(arm_on_start)
        self.log = log
        self.guard = timing.InputGuard("rotor_cmd", 8, lo=0.0, hi=self.w_max, hold_s=hold_s,
                                       max_age_s=max_age_s, log=log)
        self.hold_s, self.max_age_s = float(hold_s), float(max_age_s)
        self.state = WAITING
        self.good_run = 0          # consecutive good commands
        self.arm_requested = False
        self.sample_bad_since: Optional[int] = None
        self.sample_ok_ns: Optional[int] = None
        self.sample_rejected = 0
        self.last_sample_problem = ""
        self.writes = 0
        self.lost_events = 0
        self.last_tick_ns: Optional[int] = None
        self.stalls = 0
        self.armed_ns: Optional[int] = None   # the first arming: the run's t = 0 (module doc)

    # -- inputs ------------------------------------------------------------------------------------
    def command(self, t_ns: int, w, now_ns: int) -> bool:
        """A rotor command stamped t_ns arrived; True if accepted."""
        ok = self.guard.offer(t_ns, w, now_ns=now_ns)
        if ok and now_ns - t_ns > self.max_age_s * 1e9:
            ok = False  # a late one: kept as the newest value, but it does not count as a good stream
        self.good_run = self.good_run + 1 if ok else 0
        return ok

    def request_arm(self, arm: bool) -> None:
        if arm:
            self.arm_requested = True
        else:
            self.arm_requested = False
            if self.state in (ARMED, READY, LOST):
                if self.state == ARMED:
                    self.io.disarm()
                self._set(DISARMED, "disarm requested")

    # -- per period -----------------------------------------------------------------------------
    def tick(self, now_ns: int):
        """One sensor period: read the vehicle, decide, write. Returns the sample to publish (or
        None when the vehicle gave nothing new or something invalid)."""
        s = self.io.read(now_ns)
        if s is not None:
            why = sample_problem(s, self.w_max)
            if why:
                self.sample_rejected += 1
                self.last_sample_problem = why
                s = None
            else:
                self.sample_ok_ns = now_ns if s.t_ns is None else s.t_ns
        stalled = self.last_tick_ns is not None and (now_ns - self.last_tick_ns) * 1e-9 > self.max_age_s
        self.last_tick_ns = now_ns
        if stalled:
            self.stalls += 1
        sample_good = (self.sample_ok_ns is not None
                       and (now_ns - self.sample_ok_ns) * 1e-9 <= self.max_age_s + self.hold_s)
        cmd, st = (self.guard.get(now_ns) if self.guard.t_good_ns is not None else (None, timing.FAILSAFE))
        stream_good = self.good_run >= self.min_good and st == timing.FRESH
        if self.state == WAITING and sample_good and stream_good:
            self._set(READY, "every input good (vehicle sample and rotor command stream)")
        if self.state in (READY, DISARMED) and stream_good and sample_good and (
                self.arm_requested or (self.arm_on_start and self.state == READY)):
            self.io.arm()
            self._set(ARMED, "armed")
            if self.armed_ns is None:
                self.armed_ns = now_ns
        if self.state == LOST and self.arm_requested and stream_good and sample_good:
            self.io.arm()
            self._set(ARMED, "re-armed after loss of command")
        if self.state == ARMED:
            if (st == timing.FAILSAFE or not sample_good) and not stalled:
                why = (f"no good rotor command for {self.max_age_s + self.hold_s:.3f} s "
                       f"(last: {self.guard.last_reason or 'none'})" if st == timing.FAILSAFE else
                       f"no good vehicle sample for {self.max_age_s + self.hold_s:.3f} s "
                       f"(last: {self.last_sample_problem or 'none'})")
                self.lost_events += 1
                self.arm_requested = False
                self.io.on_command_lost()
                self._set(LOST, why)
            elif st != timing.FAILSAFE:
                self.io.write(cmd)
                self.writes += 1
        return s

    def _set(self, state: str, why: str) -> None:
        if state != self.state:
            self.log(f"bridge: {self.state} -> {state}: {why}")
            self.state = state

    def status(self) -> dict:
        return dict(state=float(STATES.index(self.state)), armed=float(self.state == ARMED),
                    writes=float(self.writes), cmd_rejected=float(self.guard.rejected),
                    sample_rejected=float(self.sample_rejected), lost_events=float(self.lost_events),
                    stalls=float(self.stalls))
