"""Recorder flow control of the lock-step simulator (issue 7): a recorder that falls behind slows
the run instead of losing messages.

A recorder (``launch.py --record`` or ``record.py --progress``) publishes the newest stamp it has
written on ``/ftx8/record/progress`` (rosgraph_msgs/Clock). Before the simulator publishes step k+1
it asks :meth:`RecorderFlow.behind`; while the recorder is more than ``max_lag`` steps behind (plus
the decimation of the stamped topics, ``rec_every``), the step is held; at the last step the run's
end is held until the recorder has the last step that every stamped topic carries. A hold whose
recorder makes no progress for ``timeout_s`` wall seconds stops the run (exit 3) or, at the end,
finishes with a warning.
"""
from __future__ import annotations

import time

from ftx8_interfaces_py import conversions as cv, timing, topics
from ftx8_interfaces_py.runtime import EXIT_TIMEOUT, GraphStop

__all__ = ["RecorderFlow", "HOLD_REPORT_S"]

#: s (wall) a recorder hold lasts before the simulator says so (once per hold)
HOLD_REPORT_S = 0.5


class RecorderFlow:
    """Holds of the next step (``"step"``) or of the end (``"finish"``) for a recorder.

    ``max_lag`` = 0 switches flow control off (no recorder to wait for): :attr:`active` is False
    and :meth:`behind` always False."""

    def __init__(self, dt: float, rec_every: int, max_lag: int, timeout_s: float, log):
        self.dt = dt
        self.rec_every = rec_every
        self.lag_ns = timing.t_ns_of(max_lag + rec_every, dt) if max_lag else 0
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
        """Is the recorder too far behind for step k+1 (``"step"``: more than the allowed lag) or for
        the end at step k (``"finish"``: it lacks the last step that every stamped topic carries)?"""
        if not self.lag_ns:
            return False
        if what == "finish":
            return self.rec_ns < timing.t_ns_of((k // self.rec_every) * self.rec_every, self.dt)
        return timing.t_ns_of(k, self.dt) - self.rec_ns > self.lag_ns

    def hold(self, what: str) -> None:
        self.held, self.t_hold = what, time.monotonic()

    def progress(self, data: bytes, k: int):
        """A progress message (raw CDR). Returns the hold it releases (``"step"``/``"finish"``) or None."""
        ns = cv.stamp_from_cdr(data)  # rosgraph_msgs/Clock: the stamp comes first, as in a Header
        if ns > self.rec_ns:
            self.rec_ns, self.t_rec = ns, time.monotonic()
        held = self.held
        if held is not None and not self.behind(held, k):
            self.held, self.reported = None, False
            return held
        return None

    def _steps_behind(self, k: int) -> float:
        return (timing.t_ns_of(k, self.dt) - self.rec_ns) / timing.t_ns_of(1, self.dt)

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
