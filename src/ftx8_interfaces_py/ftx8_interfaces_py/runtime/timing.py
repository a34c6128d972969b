"""Time keeping, lock-step bookkeeping and input checking shared by every ftx8 node.

* Step times: in lock-step the simulator publishes step k at t_k = k dt, stamped with the integer
  nanoseconds ``round(t_k * 1e9)``; a node recovers k from the stamp (:func:`step_index`) and uses
  ``t_k = k * dt``, exactly the float the batch runner uses (``ftx8_sim.batch.run``).
* :class:`InputGuard`: every subscriber checks what it receives. A sample is *rejected* when it is
  not finite, has the wrong length, leaves its documented range, or its stamp is not newer than the
  last accepted one (stale, out of order or repeated). The node then *holds* the last good value for
  at most ``hold_s`` of node time; beyond that the input is in *failsafe* and the node applies its
  documented failsafe value (each node's docstring says which). In free-running mode a value older
  than ``max_age_s`` counts as missing in the same way.
* Stamp rules, so that no stream can make a good one look stale: free-running, a stamp
  more than ``future_tol_s`` (:data:`FUTURE_TOL_S`, 2 ms by default; the clocks of one machine, or of a
  vehicle with time sync) ahead of the receiver's clock is rejected; since an accepted stamp is at
  most that far ahead, genuine samples are locked out for at most ``future_tol_s`` after it, well
  inside ``max_age_s``. Lock-step, a node computes the steps in order: the only stamp it accepts as
  new is the next step's (:func:`next_step_ns`); a stamp ahead of it is rejected (it cannot have
  been published yet), an older one is stale, the current one is a resend.
* :class:`StampSync`: collects the inputs of one step by stamp, so a node steps exactly once per
  stamp, when every required input of that stamp has arrived (valid or not).
* :class:`StepClock`: free-running, the time a node integrates per step, measured from the stamps
  of its trigger input (the measurement time that flows down the chain), bounded and documented
  there, so that a late or early sample neither slows nor speeds the node's internal time.

No rclpy import here: the logic is tested without middleware.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from operator import le as _le

__all__ = ["NS", "FUTURE_TOL_S", "t_ns_of", "step_index", "next_step_ns", "FRESH", "HELD", "FAILSAFE", "InputGuard", "StampSync",
           "RateMeter", "StepClock", "LoopStats", "run_times"]

NS = 1_000_000_000
#: s: free-running, how far ahead of the receiver's clock a stamp may be (see the module docstring)
FUTURE_TOL_S = 0.002
FRESH, HELD, FAILSAFE = "fresh", "held", "failsafe"


def t_ns_of(k: int, dt: float) -> int:
    """Integer-nanosecond stamp of step k (t_k = k dt)."""
    return int(round(k * dt * NS))


def step_index(t_ns: int, dt: float) -> int:
    """Step index k of a stamp (inverse of :func:`t_ns_of`)."""
    return int(round(t_ns / (dt * NS)))


def next_step_ns(t_last_ns: Optional[int], dt: float) -> int:
    """Lock-step: the stamp of the step after the one computed last (step 0 before any)."""
    return 0 if t_last_ns is None else t_ns_of(step_index(t_last_ns, dt) + 1, dt)


@dataclass
class InputGuard:
    """Validate one input stream; hold the last good value for ``hold_s``, then report failsafe.

    ``lo``/``hi``: element-wise bounds (scalars or arrays of ``size``). ``initial``: the value used
    before the first good sample (status ``held`` from t = 0, so a silent input reaches failsafe
    after ``hold_s`` like any other). ``log(line)`` is called for rejections, throttled per kind
    of reason (:meth:`reject`).
    """

    name: str
    size: int
    lo: object = -math.inf
    hi: object = math.inf
    hold_s: float = 0.1
    max_age_s: float = 0.0
    future_tol_s: float = FUTURE_TOL_S
    initial: Optional[np.ndarray] = None
    log: Callable[[str], None] = print
    log_period_s: float = 1.0
    value: Optional[np.ndarray] = field(default=None, init=False)
    t_good_ns: Optional[int] = field(default=None, init=False)
    rejected: int = field(default=0, init=False)
    last_reason: str = field(default="", init=False)
    _logged: dict = field(default_factory=dict, init=False, repr=False)
    _quiet: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        self._lo = np.broadcast_to(np.asarray(self.lo, dtype=float), (self.size,))
        self._hi = np.broadcast_to(np.asarray(self.hi, dtype=float), (self.size,))
        self._lo_t, self._hi_t = tuple(self._lo.tolist()), tuple(self._hi.tolist())
        self._bounded = bool(np.all(np.isfinite(self._lo)) and np.all(np.isfinite(self._hi)))
        if self.initial is not None:
            self.value = np.array(self.initial, dtype=float)

    def check(self, values) -> str:
        """'' if ``values`` is acceptable, else the reason (non-finite, length, range).

        Fast path for a sequence of floats (the nodes' decoded messages): one comparison chain per
        element, which is False for NaN; +-Inf is caught by ``math.isfinite`` only when a bound is
        infinite. The numpy path below only runs to word the reason of a rejection.
        """
        try:
            if (len(values) == self.size and all(map(_le, self._lo_t, values))
                    and all(map(_le, values, self._hi_t))
                    and (self._bounded or all(map(math.isfinite, values)))):
                return ""
        except TypeError:
            pass
        v = np.asarray(values, dtype=float)
        if v.shape != (self.size,):
            return f"expected {self.size} values, got shape {v.shape}"
        if not np.all(np.isfinite(v)):
            return f"non-finite value(s) {v.tolist()}"
        bad = (v < self._lo) | (v > self._hi)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            return f"element {i} = {v[i]:.6g} outside [{self._lo[i]:.6g}, {self._hi[i]:.6g}]"
        return ""

    def offer(self, t_ns: int, values, now_ns: Optional[int] = None) -> bool:
        """Accept ``values`` stamped ``t_ns`` (True) or reject it with a logged reason (False).

        A stamp not newer than the last accepted one is rejected (stale, out of order or repeated).
        With ``now_ns`` (free-running), a stamp more than ``future_tol_s`` ahead of the node's clock
        is rejected too: accepted, it would make the genuine samples up to it look stale.
        """
        reason = self.check(values)
        if not reason and self.t_good_ns is not None and t_ns <= self.t_good_ns:
            reason = (f"stale stamp {t_ns * 1e-9:.6f} s not newer than the last good sample "
                      f"{self.t_good_ns * 1e-9:.6f} s")
        if not reason and now_ns is not None and (t_ns - now_ns) * 1e-9 > self.future_tol_s:
            reason = f"stamp {(t_ns - now_ns) * 1e-9:.4f} s in the future"
        if reason:
            self.reject(reason)
            return False
        v = np.array(values)  # (dtype=float is ~3x slower for a tuple of floats)
        self.value = v if v.dtype == np.float64 else v.astype(float)
        self.t_good_ns = t_ns
        return True

    def reject(self, reason: str) -> None:
        """Count and log a rejected sample (also for messages that could not even be decoded).

        The log is throttled per kind of reason (its first word: non-finite, element, stale,
        stamp, expected, cannot): at most one line per ``log_period_s`` each, with the count of
        the similar rejections not logged since, so one flood cannot hide another kind.
        """
        self.rejected += 1
        self.last_reason = reason
        kind = reason.split(" ", 1)[0]
        now = time.monotonic()
        if now - self._logged.get(kind, -math.inf) < self.log_period_s:
            self._quiet[kind] = self._quiet.get(kind, 0) + 1
            return
        self._logged[kind] = now
        more = self._quiet.pop(kind, 0)
        self.log(f"{self.name}: rejected ({reason}); holding the last good value"
                 + (f" [{more} similar rejections since the last line]" if more else ""))

    def status(self, now_ns: int) -> str:
        """``fresh`` (good sample at most max_age_s old), ``held`` (up to hold_s beyond that) or
        ``failsafe``. Before any good sample the ``initial`` value counts as held since t = 0."""
        if self.value is None:
            return FAILSAFE
        ref = self.t_good_ns if self.t_good_ns is not None else 0
        age = (now_ns - ref) * 1e-9
        if self.t_good_ns is not None and age <= self.max_age_s:
            return FRESH
        return HELD if age <= self.max_age_s + self.hold_s else FAILSAFE

    def get(self, now_ns: int, failsafe_value=None):
        """(value, status) at node time ``now_ns``; in failsafe the given failsafe value is returned."""
        st = self.status(now_ns)
        if st == FAILSAFE:
            if failsafe_value is None:
                return self.value, st
            return np.asarray(failsafe_value, dtype=float), st
        return self.value, st


def run_times(t_ns: int, run_start_ns: Optional[int], n: int, dt: float) -> tuple:
    """s, the run's time at each of the ``n`` block steps of one free-running node step whose
    trigger is stamped ``t_ns``: the last at ``t_ns - run_start_ns``, each earlier one ``dt`` before
    it (the whole periods a ZOH-discretised block steps, StepClock), none below 0. Before the run
    start is known (``run_start_ns`` None, ``/ftx8/run/start`` not yet received) every time is 0: a
    reference r_q(t) waits at r_q(0), at rest. The stamps are the node's clock, so this is the time
    the plant has run (its ``t``) less the simulator's dropped time (slips) and plus at most one tick
    of publication lag."""
    if run_start_ns is None:
        return (0.0,) * n
    last = (t_ns - run_start_ns) * 1e-9
    return tuple(max(0.0, last - (n - 1 - i) * dt) for i in range(n))


def answer_age_now_ns(now_ns: int, t_answered_ns: Optional[int], published, own_gap_ns: int = 0) -> int:
    """The time at which a plant that publishes measurements judges the command answering them.

    ``published``: the stamps of its recent measurements, oldest first (a deque); ``t_answered_ns``:
    the stamp the newest good command carries (the measurement it answers, ``InputGuard.t_good_ns``).
    The command is late by the time since the first measurement it has *not* answered: returns
    ``now_ns - (first unanswered - t_answered_ns)``, so that ``InputGuard.status`` of that value
    ages the command from the first unanswered measurement, and ``t_answered_ns`` itself (age 0)
    when every measurement published so far is answered. A plant process that was not run for a
    while (it published nothing) therefore does not blame the controllers for its own stall,
    while controllers that stop answering measurements reach failsafe after ``hold_s`` as before.
    ``own_gap_ns``: how long the plant's own loop was not run just before this judgement (its tick
    late by that much beyond one period), subtracted too: its last measurement may have been
    answered meanwhile, the answer still waiting in its queue behind this tick. Before the first
    command (``t_answered_ns`` None) ``now_ns`` unchanged. ``published`` must reach back to the first
    unanswered measurement (a deque that drops old stamps caps the age at its span: with 256 stamps
    the simulator's 0.37-s loss of command was never declared); its oldest stamp newer than
    ``t_answered_ns`` is taken as the first unanswered one without a walk."""
    if t_answered_ns is None or not published:
        return now_ns
    if published[0] > t_answered_ns:   # none answered (a caller may drop the answered ones: no walk)
        return now_ns - (published[0] - t_answered_ns) - max(0, int(own_gap_ns))
    first = None
    for s in reversed(published):  # the newest first: a healthy chain is a step or two behind
        if s <= t_answered_ns:
            break
        first = s
    if first is None:
        return t_answered_ns
    return now_ns - (first - t_answered_ns) - max(0, int(own_gap_ns))


class StampSync:
    """Per-stamp collection of a step's inputs: ``put(topic, t_ns, item)``; ``pop_ready()``.

    A stamp is ready when every topic in ``required`` has delivered an item with that stamp. Older
    incomplete stamps are dropped when a newer stamp completes (they can never complete in order).
    """

    def __init__(self, required, keep: int = 8):
        self.required = tuple(required)
        self.keep = keep
        self._by_stamp: dict[int, dict] = {}

    def put(self, topic: str, t_ns: int, item) -> None:
        by = self._by_stamp
        slot = by.get(t_ns)
        if slot is None:
            slot = by[t_ns] = {}
            if len(by) > self.keep:
                for old in sorted(by)[:-self.keep]:
                    del by[old]
        slot[topic] = item

    def pop_ready(self):
        """(t_ns, {topic: item}) of the oldest complete stamp, or None."""
        best = None
        for t_ns, slot in self._by_stamp.items():
            if (best is None or t_ns < best) and all(tp in slot for tp in self.required):
                best = t_ns
        if best is None:
            return None
        slot = self._by_stamp[best]
        for old in [s for s in self._by_stamp if s <= best]:
            del self._by_stamp[old]
        return best, slot

    def missing(self, t_ns: int) -> list:
        slot = self._by_stamp.get(int(t_ns), {})
        return [tp for tp in self.required if tp not in slot]


class StepClock:
    """Free-running step times of a node with nominal period ``dt`` (= 1 / its ``rate_hz``), from the
    stamps of its trigger input.

    :meth:`advance` (stamp ``t_ns`` of a trigger sample) returns ``(n, dt_meas)``:

    * ``n = 0``: the sample came less than ``3/4 dt`` after the last step (a faster source, e.g.
      rotor speeds at 1 kHz into a 500 Hz node, or a duplicate), or it would not move the internal
      time by a whole period (an early sample after late ones): no step, the sample is decimated.
    * ``n >= 1``: the node's internal time ``t_ns_int`` advances by ``n`` whole periods, the number
      that keeps it within half a period of the stamps; a block discretised for ``dt`` at init
      (ZOH reference models: admittance, position) is stepped ``n`` times with ``dt``, inputs held.
    * ``dt_meas``: the stamp difference to the last step, for blocks whose ``dt`` only scales an
      Euler step or a first-order filter (observer, attitude), which take it as their ``dt``.

    Bound: one step integrates at most ``max_periods`` periods (the nodes use ``max_age_s`` of
    the run parameters: beyond that age an input counts as missing anyway). A longer gap integrates
    ``max_periods`` and drops the rest: counted in ``slips`` (events) and ``dropped_ns`` (time),
    the internal clock re-anchored on the stamp. The first sample anchors the clock (``n = 1``,
    ``dt_meas = dt``). Stamps going backwards give ``n = 0``.
    """

    def __init__(self, dt: float, max_periods: int):
        if not dt > 0 or max_periods < 1:
            raise ValueError(f"StepClock: dt = {dt} must be > 0 and max_periods = {max_periods} >= 1")
        self.dt = float(dt)
        self.dt_ns = int(round(dt * NS))
        self.max_periods = int(max_periods)
        self.t0_ns: Optional[int] = None   # internal time of the first step
        self.t_ns_int: Optional[int] = None  # internal time of the last step
        self.s_last: Optional[int] = None  # stamp of the last step
        self.slips = 0
        self.dropped_ns = 0
        self.decimated = 0

    def advance(self, t_ns: int):
        if self.t_ns_int is None:
            self.t0_ns = self.t_ns_int = self.s_last = int(t_ns)
            return 1, self.dt
        elapsed = t_ns - self.s_last
        if 4 * elapsed < 3 * self.dt_ns:
            self.decimated += 1
            return 0, 0.0
        n = (t_ns - self.t_ns_int + self.dt_ns // 2) // self.dt_ns
        if n < 1:  # early against the internal time (jitter): the next sample catches up
            self.decimated += 1
            return 0, 0.0
        if n > self.max_periods:
            self.slips += 1
            self.dropped_ns += (n - self.max_periods) * self.dt_ns
            self.t_ns_int = t_ns - self.max_periods * self.dt_ns
            n = self.max_periods
        self.t_ns_int += n * self.dt_ns
        self.s_last = t_ns
        return int(n), min(elapsed, self.max_periods * self.dt_ns) * 1e-9

    @property
    def t(self) -> float:
        """s, internal time of the last step since the first."""
        return (self.t_ns_int - self.t0_ns) * 1e-9 if self.t0_ns is not None else 0.0


class LoopStats:
    """Free-running loop figures of one node (wall clock): step period, compute time per step, and
    latency from the measurement stamp its trigger carried to its publication (stamp clock = the
    node's clock, one machine). ``summary()`` gives median, p99 and max in microseconds, and the
    deadline misses: periods longer than 1.5 nominal periods."""

    def __init__(self, dt: float):
        self.dt = dt
        self.period: list[float] = []
        self.compute: list[float] = []
        self.latency: list[float] = []
        self._last: Optional[float] = None

    def add(self, t_start: float, t_end: float, latency_s: Optional[float]) -> None:
        if self._last is not None:
            self.period.append(t_start - self._last)
        self._last = t_start
        self.compute.append(t_end - t_start)
        if latency_s is not None:
            self.latency.append(latency_s)

    @staticmethod
    def _stats(xs):
        if not xs:
            return dict(n=0, median_us=float("nan"), p99_us=float("nan"), max_us=float("nan"))
        a = np.asarray(xs) * 1e6
        return dict(n=int(a.size), median_us=float(np.median(a)), p99_us=float(np.percentile(a, 99)),
                    max_us=float(a.max()))

    def summary(self) -> dict:
        per = np.asarray(self.period)
        return dict(period=self._stats(self.period), compute=self._stats(self.compute),
                    latency=self._stats(self.latency),
                    deadline_misses=int(np.sum(per > 1.5 * self.dt)) if per.size else 0)


class RateMeter:
    """Per-step wall latency statistics (median, p99) in constant memory: a histogram of
    ``BINS_PER_DECADE`` logarithmic bins from 0.1 us to 100 s, so a quantile is exact to within one
    bin (0.5 % of the value) whatever the run's length; samples outside the range are clipped."""

    BINS_PER_DECADE = 200
    LO_S, DECADES = 1e-7, 9

    def __init__(self):
        self.counts = np.zeros(self.BINS_PER_DECADE * self.DECADES + 1, dtype=np.int64)
        self.n = 0

    def add(self, seconds: float) -> None:
        if seconds > 0:
            i = int(math.log10(seconds / self.LO_S) * self.BINS_PER_DECADE)
        else:
            i = 0
        self.counts[min(max(i, 0), self.counts.size - 1)] += 1
        self.n += 1

    def quantile(self, q: float) -> float:
        """Seconds at quantile ``q`` (the geometric centre of its bin); NaN before any sample."""
        if not self.n:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(self.counts), q * self.n, side="left"))
        return self.LO_S * 10 ** ((i + 0.5) / self.BINS_PER_DECADE)

    def summary(self) -> dict:
        if not self.n:
            return dict(n=0, median_us=float("nan"), p99_us=float("nan"))
        return dict(n=int(self.n), median_us=self.quantile(0.5) * 1e6, p99_us=self.quantile(0.99) * 1e6)
