"""Recorder flow control of the lock-step simulator: a recorder that falls behind slows
the run instead of losing messages.

A recorder (``launch.py --record`` or ``record.py --progress``) publishes the newest stamp it has
written on ``/ftx8/record/progress`` (rosgraph_msgs/Clock). Before the simulator publishes step k+1
it asks :meth:`RecorderFlow.behind`; while the recorder is more than ``max_lag`` steps behind (plus
the decimation of the stamped topics, ``rec_every``), the step is held; at the last step the run's
end is held until the recorder has the last step that every stamped topic carries. A hold whose
recorder makes no progress for ``timeout_s`` wall seconds stops the run (exit 3) or, at the end,
finishes with a warning.

Recorders that join a running graph (``record.py`` attached later) publish their progress
on their own topic ``/ftx8/record/progress/<id>``; the simulator discovers them and they take part
from the step at which they appear (:meth:`RecorderFlow.join`, then :meth:`RecorderFlow.progress`
with ``source``): the step is held
while any recorder is behind, and a recorder whose topic has lost its publisher leaves
(:meth:`RecorderFlow.leave`). Joined recorders get ``JOINED_LAG`` steps (the graph's writers keep
``qos.RECORDED_WRITER_DEPTH`` samples in lock-step, so such a lag loses nothing).
"""
from __future__ import annotations

import time

from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.runtime.exits import EXIT_TIMEOUT, GraphStop

__all__ = ["RecorderFlow", "HOLD_REPORT_S", "JOINED_LAG"]

#: steps a joined recorder may fall behind before the next step is held (as launch.py --record's)
JOINED_LAG = 250

#: s (wall) a recorder hold lasts before the simulator says so (once per hold)
HOLD_REPORT_S = 0.5


class RecorderFlow:
    """Holds of the next step (``"step"``) or of the end (``"finish"``) for a recorder.

    ``max_lag`` = 0 switches flow control off (no recorder to wait for): :attr:`active` is False
    and :meth:`behind` always False."""

    def __init__(self, dt: float, rec_every: int, max_lag: int, timeout_s: float, log,
                 joined_lag: int = JOINED_LAG):
        self.dt = dt
        self.rec_every = rec_every
        self.lag_ns = timing.t_ns_of(max_lag + rec_every, dt) if max_lag else 0
        self.joined_lag_ns = timing.t_ns_of(joined_lag + rec_every, dt)
        self.joined: dict[str, list] = {}  # source -> [newest stamp, wall time of its last progress]
        self.timeout_s = timeout_s
        self.log = log
        self.rec_ns = -1                 # newest stamp the recorder reported
        self.t_rec = time.monotonic()    # wall time of its last progress
        self.held = None                 # None, "step" or "finish"
        self.t_hold = None
        self.reported = False

    @property
    def active(self) -> bool:
        return bool(self.lag_ns)

    def behind(self, what: str, k: int) -> bool:
        """Is a recorder too far behind for step k+1 (``"step"``: more than the allowed lag) or for
        the end at step k (``"finish"``: it lacks the last step that every stamped topic carries)?"""
        stamps = ([(self.rec_ns, self.lag_ns)] if self.lag_ns else []) + \
            [(ns, self.joined_lag_ns) for ns, _t in self.joined.values()]
        if what == "finish":
            last = timing.t_ns_of((k // self.rec_every) * self.rec_every, self.dt)
            return any(ns < last for ns, _lag in stamps)
        t_k = timing.t_ns_of(k, self.dt)
        return any(t_k - ns > lag for ns, lag in stamps)

    def join(self, source: str, ns: int) -> None:
        """Joined recorder ``source`` has appeared (its progress topic has a publisher) at step time
        ``ns``: from now on the run stays within the lag of what it has written, counted from ``ns``
        until it reports (so it loses nothing of its first steps either)."""
        self.joined.setdefault(source, [ns, time.monotonic()])

    def leave(self, source: str, k: int):
        """A joined recorder has gone: it no longer holds the run. Returns the hold this releases."""
        if self.joined.pop(source, None) is None:
            return None
        return self._release(k)

    def _release(self, k: int):
        held = self.held
        if held is not None and not self.behind(held, k):
            self.held, self.reported = None, False
            return held
        return None

    def hold(self, what: str) -> None:
        self.held, self.t_hold = what, time.monotonic()

    def progress(self, data: bytes, k: int, source: str | None = None):
        """A progress message (raw CDR) of the primary recorder, or of joined recorder ``source``
        (which takes part from this message on). Returns the hold it releases or None."""
        ns = cdr.stamp_from_cdr(data)  # rosgraph_msgs/Clock: the stamp comes first, as in a Header
        if source is None:
            if ns > self.rec_ns:
                self.rec_ns, self.t_rec = ns, time.monotonic()
        else:
            have = self.joined.setdefault(source, [ns, time.monotonic()])
            if ns > have[0]:
                have[0], have[1] = ns, time.monotonic()
            self.t_rec = max(self.t_rec, have[1])
        return self._release(k)

    def _steps_behind(self, k: int) -> float:
        oldest = min([self.rec_ns] * bool(self.lag_ns) + [ns for ns, _t in self.joined.values()] or [self.rec_ns])
        return (timing.t_ns_of(k, self.dt) - oldest) / timing.t_ns_of(1, self.dt)

    def watchdog(self, now: float, k: int) -> bool:
        """Called while a hold lasts. Reports a long hold once; a recorder silent for ``timeout_s``
        stops the run (GraphStop, exit 3) or, on a held end, releases it with a warning: returns True
        when the caller must finish now."""
        silent = now - max(self.t_hold, self.t_rec)
        if now - self.t_hold > HOLD_REPORT_S and not self.reported:
            self.reported = True  # once per hold: a slow recorder slows the run, visibly
            self.log.info(f"holding for the recorder at t = {k * self.dt:.3f} s "
                          f"({self._steps_behind(k):.0f} steps behind, {self.held})")
        if silent <= self.timeout_s:
            return False
        msg = (f"recorder {self._steps_behind(k):.0f} steps behind and no progress on "
               f"{topics.RECORD_PROGRESS} for {silent:.1f} s")
        if self.held == "finish":
            self.log.warn(msg + "; finishing: the bag may lack the last steps")
            self.held = None
            return True
        raise GraphStop(EXIT_TIMEOUT, msg + f" at t = {k * self.dt:.3f} s; stopping")
