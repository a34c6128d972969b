"""Real-time scheduling for the timing-critical processes (player, free-running nodes).

On a loaded machine a normal-priority process waits for a core whenever other work runs: a 1 kHz
replay was then up to 4-6 ms late (p99) on this 2-core machine, and free-running nodes stalled
past their stale limits. ``SCHED_FIFO`` (POSIX real-time, Linux ``sched(7)``) lets such a process
preempt normal ones as soon as its sleep ends. It needs root or ``CAP_SYS_NICE`` (or an
``RLIMIT_RTPRIO`` of at least the priority); Linux keeps 5 % of each second for normal processes
(``/proc/sys/kernel/sched_rt_runtime_us``), so a busy real-time process cannot lock the machine.
"""
from __future__ import annotations

import os

__all__ = ["RealtimeError", "PRIORITY_RANGE", "set_fifo_priority"]

#: SCHED_FIFO priorities Linux accepts
PRIORITY_RANGE = (1, 99)


class RealtimeError(RuntimeError):
    """The requested real-time priority could not be set (the message says why)."""


def set_fifo_priority(priority: int, pid: int = 0) -> None:
    """Put process ``pid`` (0 = this one; its later threads and children inherit it) under
    SCHED_FIFO at ``priority`` (1..99). Raises RealtimeError naming the value and the cause."""
    lo, hi = PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise RealtimeError(f"real-time priority = {priority!r}: must be an integer in [{lo}, {hi}]")
    if not hasattr(os, "sched_setscheduler"):
        raise RealtimeError("real-time priority: this platform has no sched_setscheduler (Linux only)")
    try:
        os.sched_setscheduler(pid, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise RealtimeError(f"real-time priority {priority} (SCHED_FIFO) refused: needs root or "
                            "CAP_SYS_NICE, or an RLIMIT_RTPRIO >= the priority (ulimit -r)") from None
    except OSError as exc:
        raise RealtimeError(f"real-time priority {priority} (SCHED_FIFO): {exc.strerror}") from None
