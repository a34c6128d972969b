"""QoS profiles of the ftx8 graph (one place; nodes and tools import these).

* ``CONTROL``: the per-step data flow (measurements, estimate, setpoint, commands). Reliable and
  volatile, keep-last 20: in lock-step no step may be lost; in free-running 20 ms of backlog at
  1 kHz is the most a slow subscriber may see (stale data is rejected by the receiver anyway).
* ``TELEMETRY``: ground truth, reference and internal states. Reliable, keep-last 50 so a recorder
  in another process loses nothing at 1 kHz.
* ``CLOCK``: /clock. Reliable keep-last 1 publisher; rclpy's time source subscribes best-effort,
  which a reliable publisher serves.
* ``LATCHED``: a message published once that a late reader must still get (``/ftx8/run/start``).
  Reliable, transient local, keep-last 1; its readers must be transient local too.
* ``SENSOR``: best-effort keep-last 5, for a hardware bridge that prefers dropping to queuing
  (free-running mode only; lock-step needs ``CONTROL``).

While a run is recorded (``launch.py --record``), every publisher keeps ``RECORDED_WRITER_DEPTH``
samples (:func:`recorded_writer`): a reliable keep-last writer drops a sample its readers have not
acknowledged once ``depth`` newer ones exist, so a recorder process starved for more than 20 ms
(1 ms for /clock) lost samples under load. Readers keep their own depth, so a slow controller
still sees at most 20 samples of backlog.

No publication may wait for a reader, and no QoS here can make that so: a stopped reader process
stalled the free-running simulator's ``publish`` for 2 s with best-effort and reliable readers
alike, inside Fast DDS's shared-memory transport. The cause and the fix (UDP only for free-running
node processes) are in ``runtime/transport.py``. The writers' QoS stays: a reliable keep-last writer
did not block on a stopped reliable reader (keep-last 20, 4000 samples in a 4-s stop, over UDP
and shared memory: a full history drops its oldest sample), and ``RECORDED_WRITER_DEPTH``
applies with a recorder or in lock-step, where the recorder's lossless flow control holds a step.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["CONTROL", "CONTROL_FREE", "control_reader", "TELEMETRY", "CLOCK", "LATCHED", "SENSOR", "RECORDED_WRITER_DEPTH", "recorded_writer", "describe"]

CONTROL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
TELEMETRY = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: free-running readers of the per-step data flow: best effort, keep-last 1. A free-running
#: controller wants the newest sample, never a queue of old ones: with keep-last 20 a reader that
#: fell behind worked through up to 20 ms of backlog, and the chain's latency p99 sat at 17-19 ms
#: against the 20 ms age limit (40-s 1 kHz runs, controllers layout, quiet machine); with keep-last
#: 1 it is 1.7-3.7 ms. Best effort: a reliable reader delivers in order, holding later samples while
#: a lost one is repaired; at 1 kHz a lost sample is better skipped (the next comes 1 ms later, and
#: the receivers' age checks judge what they get). Writers stay reliable (CONTROL), so a recorder
#: still reads them reliably and losslessly.
CONTROL_FREE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SENSOR = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)


#: writer history while a recorder listens: 1 s at 1 kHz
RECORDED_WRITER_DEPTH = 1000


def recorded_writer(profile: QoSProfile) -> QoSProfile:
    """``profile`` for a publisher whose topic is recorded: keep-last depth raised to
    RECORDED_WRITER_DEPTH (reliability, durability and the readers' depth unchanged)."""
    if profile.history != HistoryPolicy.KEEP_LAST or profile.depth >= RECORDED_WRITER_DEPTH:
        return profile
    return QoSProfile(history=profile.history, depth=RECORDED_WRITER_DEPTH,
                      reliability=profile.reliability, durability=profile.durability)


def control_reader(lockstep: bool) -> QoSProfile:
    """The QoS of a subscription to the per-step data flow: ``CONTROL`` in lock-step (no step may
    be lost), ``CONTROL_FREE`` free-running."""
    return CONTROL if lockstep else CONTROL_FREE


def describe(profile: QoSProfile) -> str:
    """One-line text of a profile for docs and logs, e.g. 'reliable, volatile, keep_last(20)'."""
    return (f"{profile.reliability.name.lower()}, {profile.durability.name.lower()}, "
            f"{profile.history.name.lower()}({profile.depth})")
