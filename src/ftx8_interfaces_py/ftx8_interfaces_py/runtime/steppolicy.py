"""Step policies: each execution mode's stamp rules in one place, given to a node at start-up.

A node of the graph (the four controller stages, the simulator, the stand-in bridge) asks its policy
what to do with an input's stamp, when it may step, what counts as stale or future, how long an
input is held before its failsafe, how its outputs are stamped and which steps carry telemetry; it
never asks which mode it runs in. ``policy_for(rp)`` picks the policy of the run parameter ``mode``:

* :class:`LockstepPolicy` (``lockstep``): the simulator owns time. Step k is stamped
  t_k = k dt in integer nanoseconds (``timing.t_ns_of``), the only new stamp a node accepts is the
  next step's (``timing.next_step_ns``); a stamp ahead of it is rejected (it cannot have been
  published yet), an older one is stale, the current one a resend. Inputs never age (``max_age_s``
  0): a step waits for its inputs, and a rejected input is held ``hold_s`` of step time. Telemetry
  goes out on the steps k that are multiples of ``telemetry_every``, the same steps in every node.
* :class:`FreePolicy` (``free``): the wall clock owns time. A controller runs at its own ``rate_hz``
  (nominal period dt = 1 / rate_hz), stepping on its trigger input with the measured time
  (``timing.StepClock``); outputs and measurements carry the node's clock; a stamp more than
  ``future_tol_s`` ahead of the receiver's clock is rejected, an input older than ``max_age_s`` counts
  as missing and is held ``hold_s`` beyond that; a trigger already older than ``max_age_s`` on arrival
  updates the input but is not stepped on (``late``). Telemetry goes out every ``telemetry_every``-th
  step or publication.

The rules themselves (guards, step clock, stamp arithmetic) are ``timing``'s; a policy only chooses
among them. No rclpy import: tested without middleware.
"""
from __future__ import annotations

from typing import Optional

from ftx8_interfaces_py.runtime import timing

__all__ = ["LockstepPolicy", "FreePolicy", "POLICIES", "policy_for", "NEXT", "RESEND", "STALE", "AHEAD"]

#: lock-step verdicts on an input's stamp (:meth:`LockstepPolicy.judge`)
NEXT, RESEND, STALE, AHEAD = "next", "resend", "stale", "ahead"


class _Policy:
    """What both modes share: the run parameters a policy reads and the guard it builds."""

    mode = ""
    #: an input's stamp is judged against the receiver's clock (future stamps, ages)
    judges_clock = False

    def __init__(self, rp: dict, dt: Optional[float] = None):
        self.hold_s = float(rp["hold_s"])
        self.future_tol_s = float(rp["future_tol_s"])
        self.dt = float(dt) if dt is not None else self.node_period(rp)

    @staticmethod
    def node_period(rp: dict) -> float:  # pragma: no cover - per mode
        raise NotImplementedError

    #: s: age beyond which an input counts as missing (0: never, lock-step)
    max_age_s = 0.0

    def guard(self, name: str, size: int, lo, hi, log, initial=None, grace_s: float = 0.0) -> timing.InputGuard:
        """The input guard of one stream under this mode's failsafe timing: held ``hold_s`` (plus
        ``grace_s`` where the mode grants one, the simulator's ``command_grace_s``), aged by
        ``max_age_s``, future stamps refused beyond ``future_tol_s``."""
        return timing.InputGuard(name, size, lo=lo, hi=hi, hold_s=self.hold_s + self.grace(grace_s),
                                 initial=initial, max_age_s=self.max_age_s,
                                 future_tol_s=self.future_tol_s, log=log)

    def grace(self, grace_s: float) -> float:
        return 0.0

    def clock_for_offer(self, now_ns: int) -> Optional[int]:
        """The clock ``InputGuard.offer`` judges a stamp against (None: no future check)."""
        return now_ns if self.judges_clock else None


class LockstepPolicy(_Policy):
    """Lock-step stamp rules (module doc)."""

    mode = "lockstep"
    lossless = True   # no step may be lost: ``qos.control_reader``

    @staticmethod
    def node_period(rp: dict) -> float:
        """s: the simulator's step (run parameter ``dt``)."""
        return float(rp["dt"])

    def stamp(self, k: int, now_ns) -> int:
        """Stamp of step k's measurement: t_k in integer ns (``now_ns``, the node's clock, unread)."""
        return timing.t_ns_of(k, self.dt)

    def judge(self, t_ns: int, t_last_ns: Optional[int]) -> tuple[str, str]:
        """(verdict, reason) of an input stamped ``t_ns`` when ``t_last_ns`` is the step computed last:
        ``NEXT`` (collect it), ``RESEND`` (republish the cached outputs), ``STALE`` or ``AHEAD``
        (reject it, with the reason)."""
        if t_last_ns is not None and t_ns <= t_last_ns:
            if t_ns == t_last_ns:
                return RESEND, ""
            return STALE, (f"stale stamp {t_ns * 1e-9:.6f} s older than the step computed last "
                           f"({t_last_ns * 1e-9:.6f} s)")
        nxt = timing.next_step_ns(t_last_ns, self.dt)
        if t_ns != nxt:
            return AHEAD, f"stamp {t_ns * 1e-9:.6f} s ahead of the current step {nxt * 1e-9:.6f} s (lock-step)"
        return NEXT, ""

    def ahead_of(self, t_ns: int, current_ns: Optional[int]) -> str:
        """The simulator's rule for an answer: a stamp after the step it published last is not genuine
        (reason), '' otherwise (None: nothing published yet)."""
        if current_ns is not None and t_ns > current_ns:
            return f"stamp {t_ns * 1e-9:.6f} s ahead of the current step {current_ns * 1e-9:.6f} s (lock-step)"
        return ""

    def step_time(self, t_ns: int) -> tuple[int, float]:
        """(k, t_k) of a step stamped ``t_ns``: t_k = k dt, the batch runner's float."""
        k = timing.step_index(t_ns, self.dt)
        return k, k * self.dt

    @staticmethod
    def telemetry_index(k: int, count: int) -> int:
        """The counter whose multiples of ``telemetry_every`` carry telemetry: the step index."""
        return k


class FreePolicy(_Policy):
    """Free-running stamp rules (module doc)."""

    mode = "free"
    judges_clock = True
    lossless = False

    def __init__(self, rp: dict, dt: Optional[float] = None):
        super().__init__(rp, dt)
        self.max_age_s = float(rp["max_age_s"])
        self.max_age_ns = int(self.max_age_s * 1e9)

    @staticmethod
    def node_period(rp: dict) -> float:
        """s: the node's own period 1 / ``rate_hz`` (the dt its blocks are initialised with)."""
        return 1.0 / rp["rate_hz"]

    def grace(self, grace_s: float) -> float:
        return grace_s

    def stamp(self, k: int, now_ns) -> int:
        """Stamp of a measurement: the node's clock now (``now_ns()``)."""
        return now_ns()

    def late(self, t_ns: int, now_ns: int) -> bool:
        """Older than ``max_age_s`` on arrival: kept as the newest good value, not stepped on."""
        return now_ns - t_ns > self.max_age_ns

    def step_clock(self) -> timing.StepClock:
        """The step clock of a node that steps on its trigger: at most ``max_age_s`` per step."""
        return timing.StepClock(self.dt, max(1, int(self.max_age_s / self.dt)))

    @staticmethod
    def telemetry_index(k: int, count: int) -> int:
        """The counter whose multiples of ``telemetry_every`` carry telemetry: steps (or
        publications) counted by the node."""
        return count


POLICIES = {p.mode: p for p in (LockstepPolicy, FreePolicy)}


def policy_for(rp: dict, dt: Optional[float] = None):
    """The step policy of the run parameter ``mode``; ``dt`` (s) the node's step, default the mode's
    node period (lock-step ``dt``, free-running 1 / ``rate_hz``)."""
    return POLICIES[rp["mode"]](rp, dt)
