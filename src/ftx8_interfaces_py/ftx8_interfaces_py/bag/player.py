"""Replay a bag: republish the recorded CDR bytes with the recorded timing, and ``/clock``.

Each recorded topic gets a publisher with the recorded (offered) QoS (:func:`qos.playback_profile`);
the bytes are published untouched (rclpy's ``Publisher.publish`` accepts ``bytes``). Message ``k`` is
due at ``t0 + (log_time_k - start) / rate``; a read-ahead thread decompresses chunks so the loop only
waits and publishes. ``--clock HZ`` publishes ``rosgraph_msgs/Clock`` with the bag time (replacing a
recorded ``/clock``) for nodes on ``use_sim_time``. The lateness of every publication against its
due time is kept, so :func:`play` reports its percentiles.
"""
from __future__ import annotations

import multiprocessing as mp
import queue
import signal
import sys
import threading
import time

import numpy as np

from . import msgdefs, qos as qosmod
from .reader import BagError, open_bag

__all__ = ["play"]

_END = "__end__"


def _put(out: queue.Queue, item, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            out.put(item, timeout=0.1)
            return
        except queue.Full:
            continue


def _reader_proc(path, topics, out, stop, loop: bool, batch=500):
    """Read messages in a child process and hand them over in batches.

    Parsing MCAP records is Python code: in a thread of the player it would hold the GIL for
    milliseconds at a time and make publications late; in a process the player only unpickles.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        bag = open_bag(path)
        while not stop.is_set():
            buf = []
            for item in bag.messages(topics):
                buf.append(item)
                if len(buf) >= batch:
                    _put(out, buf, stop)
                    buf = []
                if stop.is_set():
                    break
            if buf:
                _put(out, buf, stop)
            if not loop:
                break
            _put(out, [("__loop__", None, None, None)], stop)
    except BaseException as exc:  # surfaced by the main loop
        out.put([("__error__", f"{type(exc).__name__}: {exc}", None, None)])
    finally:
        out.put([_END])


#: s: the last part of each wait is spent spinning, as a normal-priority sleep may overshoot
SPIN_S = 0.0003


def _sleep_until(target: float, spin_s: float = SPIN_S) -> float:
    """Wait until perf_counter() >= target: sleep, then spin the last ``spin_s`` (0: sleep only,
    enough under SCHED_FIFO, where a sleep ends within some 0.05 ms)."""
    while True:
        now = time.perf_counter()
        dt = target - now
        if dt <= 0:
            return now
        if spin_s <= 0.0:
            time.sleep(dt)
        else:
            time.sleep(dt - spin_s if dt > spin_s + 0.0005 else 0)


def play(bag_path, rate: float = 1.0, topics=None, loop: bool = False, clock_hz: float | None = None,
         fast: bool = False, delay: float = 1.0, wait_subscribers: float = 0.0, log=None,
         spin_s: float = SPIN_S) -> dict:
    """Replay ``bag_path``; returns stats (published, lateness percentiles in ms, skipped topics).

    ``spin_s``: see :func:`_sleep_until` (play.py --priority passes 0).

    Stops early and cleanly on SIGINT/SIGTERM. ``rate`` scales time (2 = twice as fast); ``fast``
    publishes without waiting; ``wait_subscribers`` s: wait (at most) until every publisher has a
    subscriber; ``delay`` s: pause after creating publishers so discovery can complete.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    if not (rate > 0 and np.isfinite(rate)):
        raise BagError(f"--rate {rate!r}: must be a finite number > 0")
    if clock_hz is not None and not (clock_hz > 0 and np.isfinite(clock_hz)):
        raise BagError(f"--clock {clock_hz!r}: must be a finite number > 0 (Hz)")
    bag = open_bag(bag_path)
    selected = bag.check_topics(topics) if topics else sorted(bag.topics)
    if clock_hz is not None and "/clock" in selected:
        selected.remove("/clock")
        log("[play] --clock given: not republishing the recorded /clock")
    skipped = {}
    classes = {}
    for t in selected:
        try:
            classes[t] = msgdefs.message_class(bag.topics[t].type)
        except msgdefs.MsgDefError as exc:
            skipped[t] = str(exc)
            log(f"[play] not playing {t}: {exc}")
    selected = [t for t in selected if t in classes]
    stop = threading.Event()
    # the read-ahead process is forked before rclpy exists in this process
    ctx = mp.get_context("fork")
    q = ctx.Queue(maxsize=40)  # batches of 500 messages
    child_stop = ctx.Event()
    reader = None
    if selected:
        reader = ctx.Process(target=_reader_proc, args=(str(bag.path), selected, q, child_stop, loop),
                             daemon=True)
        reader.start()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    late = []
    published = 0
    try:
        node = rclpy.create_node("ftx8_player", enable_rosout=False, start_parameter_services=False)
        pubs = {t: node.create_publisher(classes[t], t, qosmod.to_rclpy(
            qosmod.playback_profile(bag.topics[t].offered_qos_profiles))) for t in selected}
        clock_pub = None
        if clock_hz is not None:
            from rosgraph_msgs.msg import Clock
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE))
            clock_msg = Clock()
        t_w = time.monotonic() + wait_subscribers
        while wait_subscribers > 0 and time.monotonic() < t_w and not stop.is_set() and \
                any(p.get_subscription_count() == 0 for p in pubs.values()):
            time.sleep(0.02)
        if delay > 0:
            stop.wait(delay)
        if not selected and clock_pub is None:
            raise BagError(f"{bag.path}: nothing to play (no playable topics)")
        if not selected:
            q.put([_END])
        start = bag.start_ns
        t0 = time.perf_counter()
        clock_period = None if clock_pub is None else 1.0 / clock_hz
        next_clock = t0

        def publish_clock(upto: float):
            nonlocal next_clock
            while clock_pub is not None and next_clock <= upto:
                ns = start + int((next_clock - t0) * rate * 1e9)
                clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
                clock_pub.publish(clock_msg)
                next_clock += clock_period

        offset = 0.0
        last_due = t0
        items = iter(())
        while not stop.is_set():
            item = next(items, None)
            if item is None:
                items = iter(q.get())
                continue
            if item == _END:
                break
            topic, t_ns, _pt, data = item
            if topic == "__error__":
                raise BagError(f"{bag.path}: reading failed: {t_ns}")
            if topic == "__loop__":
                offset = last_due - t0 + 1e-3
                continue
            due = t0 + offset + (t_ns - start) / (rate * 1e9)
            last_due = due
            if not fast:
                if clock_pub is not None:
                    while next_clock < due and not stop.is_set():
                        _sleep_until(next_clock, spin_s)
                        publish_clock(next_clock)
                now = _sleep_until(due, spin_s)
                late.append(now - due)
            pubs[topic].publish(data)
            published += 1
        if clock_pub is not None and not fast:
            publish_clock(time.perf_counter())
        time.sleep(0.2)  # let reliable delivery of the last messages complete
    finally:
        stop.set()
        child_stop.set()
        if reader is not None:
            reader.join(timeout=1.0)
            if reader.is_alive():
                reader.terminate()
                reader.join()
        q.cancel_join_thread()
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    lat = np.asarray(late) * 1e3
    stats = {"published": published, "topics": selected, "skipped": skipped,
             "late_p50_ms": float(np.percentile(lat, 50)) if lat.size else 0.0,
             "late_p99_ms": float(np.percentile(lat, 99)) if lat.size else 0.0,
             "late_max_ms": float(lat.max()) if lat.size else 0.0}
    return stats
