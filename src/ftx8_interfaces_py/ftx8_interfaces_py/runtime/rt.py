"""Real-time scheduling for the timing-critical processes (player, free-running nodes).

On a loaded machine a normal-priority process waits for a core whenever other work runs: a 1 kHz
replay was then up to 4-6 ms late (p99) on this 2-core machine, and free-running nodes stalled
past their stale limits. ``SCHED_FIFO`` (POSIX real-time, Linux ``sched(7)``) lets such a process
preempt normal ones as soon as its sleep ends. It needs root or ``CAP_SYS_NICE`` (or an
``RLIMIT_RTPRIO`` of at least the priority); Linux keeps 5 % of each second for normal processes
(``/proc/sys/kernel/sched_rt_runtime_us``), so a busy real-time process cannot lock the machine.

CPU wake-up latency (:class:`CpuLatencyRequest`): a lock-step or 1 kHz graph of several processes
wakes an idle CPU at every hop. An idle CPU in a deep idle state (on a virtual machine: the vCPU
halted, a VM exit and an inter-processor interrupt to wake it) takes tens of microseconds to run
the woken thread. Linux's PM QoS CPU latency request (``/dev/cpu_dma_latency``,
Documentation/power/pm_qos_interface.rst) bounds the exit latency of the idle states cpuidle may
choose while a process holds the device open with its value written; 0 keeps idle CPUs polling.
cyclictest holds it at 0 by default for the same reason. It costs power (idle CPUs spin) and is
released when the request is closed or its process exits.
"""
from __future__ import annotations

import os

import struct

__all__ = ["RealtimeError", "PRIORITY_RANGE", "set_fifo_priority", "CPU_LATENCY_DEVICE", "CPU_LATENCY_RANGE_US",
           "CpuLatencyRequest", "cpu_latency_us"]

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


#: the PM QoS CPU latency device (Linux)
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
#: the values this project requests, in microseconds (Linux takes an s32; 0 = idle CPUs poll)
CPU_LATENCY_RANGE_US = (0, 100_000)


class CpuLatencyRequest:
    """Hold a PM QoS CPU latency request of ``us`` microseconds until :meth:`release` (or the end
    of the ``with`` block, or the process). Raises RealtimeError naming the value, the device and
    the cause when it cannot be made (a bound, no such device, no permission: root by default)."""

    def __init__(self, us: int, device: str = CPU_LATENCY_DEVICE):
        lo, hi = CPU_LATENCY_RANGE_US
        if isinstance(us, bool) or not isinstance(us, int) or not lo <= us <= hi:
            raise RealtimeError(f"CPU latency request = {us!r} us: must be an integer in [{lo}, {hi}]")
        self.us, self.device = us, device
        try:
            self._fd = os.open(device, os.O_WRONLY)
        except FileNotFoundError:
            raise RealtimeError(f"CPU latency request {us} us: no {device} (not Linux, or a kernel "
                                "without PM QoS)") from None
        except PermissionError:
            raise RealtimeError(f"CPU latency request {us} us: {device} refused (needs root, or write "
                                "permission on the device)") from None
        except OSError as exc:
            raise RealtimeError(f"CPU latency request {us} us: {device}: {exc.strerror}") from None
        try:
            os.write(self._fd, struct.pack("i", us))
        except OSError as exc:
            os.close(self._fd)
            raise RealtimeError(f"CPU latency request {us} us: writing {device}: {exc.strerror}") from None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def cpu_latency_us(device: str = CPU_LATENCY_DEVICE):
    """The CPU latency the kernel currently honours (the smallest request held, in us; 2000000000
    when none), or None when it cannot be read."""
    try:
        fd = os.open(device, os.O_RDONLY)
    except OSError:
        return None
    try:
        b = os.read(fd, 4)
    except OSError:
        return None
    finally:
        os.close(fd)
    return struct.unpack("i", b)[0] if len(b) == 4 else None
