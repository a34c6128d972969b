"""Replay a bag: republish the recorded CDR bytes with the recorded timing, and ``/clock``.

Each recorded topic gets a publisher with the recorded (offered) QoS (:func:`qos.playback_profile`);
the bytes are published untouched (rclpy's ``Publisher.publish`` accepts ``bytes``). Message ``k`` is
due at ``t0 + (log_time_k - start) / rate``; a read-ahead thread decompresses chunks so the loop only
waits and publishes. ``--clock HZ`` publishes ``rosgraph_msgs/Clock`` with the bag time (replacing a
recorded ``/clock``) for nodes on ``use_sim_time``. The lateness of every publication against its
due time is kept, so :func:`play` reports its percentiles.

Step-locked replay (``step_on``, play.py ``--step-on TOPIC``): instead of the recorded timing, the
messages are published one stamp (header stamp, or a Clock's time) at a time, and the next stamp
waits until ``TOPIC`` has carried a stamp at least as new as the one just published: the nodes
under test (or a recorder's ``/ftx8/record/progress``) acknowledge each step, so a replay into
lock-step nodes gives the same result on any machine at any load, as the lock-step simulator does.
Steps go out in stamp order, not log-time order: a recorder that lagged under load logs step k's
last message after step k + 1's first (seen: a replay then waited forever for a step whose rotor
speeds came later in the file), so the messages pass through a reorder buffer of ``REORDER_N``.
A step not acknowledged within ``RESEND_S`` is published again with the same stamps (a lock-step
node republishes its cached outputs on a repeated stamp, as for the simulator's resend): an output
sent before its subscriber had matched is then delivered too.
"""
from __future__ import annotations

import heapq
import multiprocessing as mp
import queue
import signal
import sys
import threading
import time

import numpy as np

from . import msgdefs, qos as qosmod
from .reader import BagError, open_bag

__all__ = ["play", "StepTimeout"]


class StepTimeout(BagError):
    """Step-locked replay: a step was not acknowledged in time (a run-time failure, not bad input)."""

_END = "__end__"


def _put(out: queue.Queue, item, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            out.put(item, timeout=0.1)
            return
        except queue.Full:
            continue


def _reader_proc(path, topics, out, stop, loop: bool, batch=2000):
    """Read messages in a child process and hand them over in batches (:meth:`BagReader.batches`:
    a few numpy arrays and one bytes object each, so the player unpickles four objects, not a
    tuple per message).

    Reading is Python and numpy code: in a thread of the player it would hold the GIL for
    milliseconds at a time and make publications late; in a process the player only unpickles.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        bag = open_bag(path)
        while not stop.is_set():
            for item in bag.batches(topics, size=batch):
                _put(out, item, stop)
                if stop.is_set():
                    break
            if not loop:
                break
            _put(out, "__loop__", stop)
    except BaseException as exc:  # surfaced by the main loop
        out.put(("__error__", f"{type(exc).__name__}: {exc}"))
    finally:
        out.put(_END)


def _unbatch(item, topics):
    """The ``(topic, log_ns, publish_ns, data)`` of one batch of :func:`_reader_proc`."""
    idx, log, _pub, blob, ends = item
    starts = [0] + ends[:-1].tolist()
    for i, t, a, b in zip(idx.tolist(), log.tolist(), starts, ends.tolist()):
        yield topics[i], t, None, blob[a:b]


#: s (wall) a step-locked replay waits for an acknowledgement before publishing the step again
RESEND_S = 1.0
#: step-locked replay: messages held to put them in stamp order (a recorder trails by at most its
#: 1000-sample queues per topic, launch.py --record holds the run at 250 steps behind)
REORDER_N = 20000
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


def _timed_batch(item, topics, pubs, base: float, start: int, rate: float, spin_s: float, stop) -> list:
    """Publish one batch of :func:`_reader_proc` on schedule (message k due at ``base + (log_k -
    start) / rate``); returns the lateness (s) of each message published (fewer on a stop). The
    loop of a timed replay: due times computed for the batch at once, publishers looked up by index,
    one clock reading per message that is already due."""
    idx, log, _pub, blob, ends = item
    due = (base + (log - start) / (rate * 1e9)).tolist()
    publish = [pubs[t].publish for t in topics]
    starts = [0] + ends[:-1].tolist()
    late = []
    clock = time.perf_counter
    for i, d, a, b in zip(idx.tolist(), due, starts, ends.tolist()):
        now = clock()
        if now < d:
            if stop.is_set():
                break
            now = _sleep_until(d, spin_s)
        late.append(now - d)
        publish[i](blob[a:b])
    return late


def _stamp_of(cls):
    """A function giving the stamp (ns) of a raw message of ``cls``, or None if it carries none."""
    from ..cdr import stamp_from_cdr
    fields = list(cls.get_fields_and_field_types().items())
    if cls.__name__ == "Clock" and fields and fields[0][0] == "clock":
        return stamp_from_cdr  # rosgraph_msgs/Clock: a builtin_interfaces/Time first, as a Header
    if fields and fields[0] == ("header", "std_msgs/Header"):
        return stamp_from_cdr
    return None


def play(bag_path, rate: float = 1.0, topics=None, loop: bool = False, clock_hz: float | None = None,
         fast: bool = False, delay: float = 1.0, wait_subscribers: float = 0.0, log=None,
         spin_s: float = SPIN_S, step_on: str | None = None, step_timeout: float = 30.0) -> dict:
    """Replay ``bag_path``; returns stats (published, lateness percentiles in ms, skipped topics,
    ``scheduled_span_s``: last due time minus first, ``late_min_ms`` >= 0: never early).

    ``spin_s``: see :func:`_sleep_until` (play.py --priority passes 0).
    ``step_on``: step-locked replay (module docstring); ``step_timeout`` s without the
    acknowledgement of a step is an error (BagError naming the topic and stamp).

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
        if bag.topics[t].message_encoding != "cdr":  # a Foxglove scene / named-state channel
            skipped[t] = f"message encoding {bag.topics[t].message_encoding!r} is not a ROS message"
            continue
        try:
            classes[t] = msgdefs.message_class(bag.topics[t].type)
        except msgdefs.MsgDefError as exc:
            skipped[t] = str(exc)
            log(f"[play] not playing {t}: {exc}")
    selected = [t for t in selected if t in classes]
    if step_on is not None:
        if loop or fast or clock_hz is not None:
            raise BagError("--step-on paces the replay itself: not with --loop, --fast or --clock")
        if not (step_timeout > 0 and np.isfinite(step_timeout)):
            raise BagError(f"--step-timeout {step_timeout!r}: must be a finite number > 0 (s)")
        stamps = {t: _stamp_of(classes[t]) for t in selected}
        if not any(stamps.values()):
            raise BagError(f"--step-on: none of the played topics {selected} carries a stamp to step on")
    stop = threading.Event()
    # the read-ahead process is forked before rclpy exists in this process
    ctx = mp.get_context("fork")
    q = ctx.Queue(maxsize=10)  # batches of 2000 messages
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
        acked = {"ns": -1}
        spin = None
        if step_on is not None:
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rclpy.executors import SingleThreadedExecutor
            from ..cdr import stamp_from_cdr
            from .. import topics as ftx8_topics
            ack_type = ftx8_topics.TOPIC_TYPES.get(step_on, "rosgraph_msgs/msg/Clock")
            if step_on == ftx8_topics.RECORD_PROGRESS:
                ack_type = "rosgraph_msgs/msg/Clock"

            def on_ack(data):
                acked["ns"] = max(acked["ns"], stamp_from_cdr(data))
            node.create_subscription(msgdefs.message_class(ack_type), step_on, on_ack,
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True)
            spin = SingleThreadedExecutor()
            spin.add_node(node)
        t_w = time.monotonic() + wait_subscribers
        while wait_subscribers > 0 and time.monotonic() < t_w and not stop.is_set() and \
                any(p.get_subscription_count() == 0 for p in pubs.values()):
            time.sleep(0.02)
        if wait_subscribers > 0:
            alone = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if alone:
                log(f"[play] after {wait_subscribers:g} s, no subscriber on {alone}: their messages go nowhere")
        if delay > 0:
            stop.wait(delay)

        resent = [0]

        def wait_ack(ns: int, msgs) -> None:
            """Step-locked replay: spin until ``step_on`` carried a stamp >= ns; republish the step's
            messages ``msgs`` every RESEND_S meanwhile."""
            t_give_up = time.monotonic() + step_timeout
            t_resend = time.monotonic() + RESEND_S
            while acked["ns"] < ns and not stop.is_set():
                if time.monotonic() > t_resend:
                    for t, d in msgs:
                        pubs[t].publish(d)
                    resent[0] += 1
                    t_resend = time.monotonic() + RESEND_S
                if time.monotonic() > t_give_up:
                    raise StepTimeout(f"--step-on {step_on}: no stamp >= {ns} ns (the step just published) "
                                   f"within {step_timeout:g} s; newest seen: {acked['ns']} ns")
                spin.spin_once(timeout_sec=0.01)
        if not selected and clock_pub is None:
            raise BagError(f"{bag.path}: nothing to play (no playable topics)")
        if not selected:
            q.put(_END)
        start = bag.start_ns
        t0 = time.perf_counter()
        clock_period = None if clock_pub is None else 1.0 / clock_hz
        next_clock, tick = t0, 0

        def publish_clock(upto: float):
            """Ticks i = 0, 1, ... at wall t0 + i / clock_hz carry bag time start + i * rate / clock_hz
            (computed from the tick index, so no rounding accumulates)."""
            nonlocal next_clock, tick
            while clock_pub is not None and next_clock <= upto + 1e-12:
                ns = start + round(tick * rate * 1e9 / clock_hz)
                clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
                clock_pub.publish(clock_msg)
                tick += 1
                next_clock = t0 + tick * clock_period

        offset = 0.0
        last_due = t0
        first_due = None
        step_ns = None  # step-locked: the stamp being published, and its messages
        step_msgs = []
        held, n_held, late_stamps = [], 0, [0]

        def release(ns, _seq, topic, data):
            """Step-locked: publish a message of stamp ns, first waiting for the previous stamp's ack."""
            nonlocal step_ns, step_msgs, published
            if step_ns is not None and ns > step_ns:
                wait_ack(step_ns, step_msgs)  # the previous step has been acknowledged
                step_msgs = []
            elif step_ns is not None and ns < step_ns and not late_stamps[0]:
                late_stamps[0] = 1
                log(f"[play] a message stamped {ns} ns came more than {REORDER_N} messages after "
                    f"stamp {step_ns} ns: published out of order (the nodes will call it stale)")
            step_ns = ns if step_ns is None else max(step_ns, ns)
            step_msgs.append((topic, data))
            pubs[topic].publish(data)
            published += 1
        items = iter(())
        while not stop.is_set():
            item = next(items, None)
            if item is None:
                got = q.get()
                if isinstance(got, str) and got == _END:
                    break
                if isinstance(got, str):  # "__loop__"
                    offset = last_due - t0 + 1e-3
                    continue
                if isinstance(got[0], str):  # ("__error__", why)
                    raise BagError(f"{bag.path}: reading failed: {got[1]}")
                if step_on is None and not fast and clock_pub is None:
                    late_batch = _timed_batch(got, selected, pubs, t0 + offset, start, rate, spin_s, stop)
                    late += late_batch
                    published += len(late_batch)
                    if late_batch:
                        last_due = t0 + offset + (int(got[1][len(late_batch) - 1]) - start) / (rate * 1e9)
                        first_due = (t0 + offset + (int(got[1][0]) - start) / (rate * 1e9)
                                     if first_due is None else first_due)
                    continue
                items = _unbatch(got, selected)
                continue
            topic, t_ns, _pt, data = item
            due = t0 + offset + (t_ns - start) / (rate * 1e9)
            last_due = due
            first_due = due if first_due is None else first_due
            if step_on is not None:
                get = stamps[topic]
                ns = get(data) if get is not None else None
                if ns is not None:  # into stamp order; unstamped messages go out as they come
                    heapq.heappush(held, (ns, n_held, topic, data))
                    n_held += 1
                    if len(held) > REORDER_N:
                        release(*heapq.heappop(held))
                    continue
            elif not fast:
                if clock_pub is not None:
                    while next_clock < due and not stop.is_set():
                        _sleep_until(next_clock, spin_s)
                        publish_clock(next_clock)
                now = _sleep_until(due, spin_s)
                late.append(now - due)
            pubs[topic].publish(data)
            published += 1
        while step_on is not None and held and not stop.is_set():
            release(*heapq.heappop(held))
        if step_on is not None and step_ns is not None and not stop.is_set():
            wait_ack(step_ns, step_msgs)
        if clock_pub is not None and not fast and not stop.is_set():
            publish_clock(last_due)  # bag time up to the last message, however late the player ran
        # reliable delivery of the last messages to every matched reader, not a guessed pause
        from rclpy.duration import Duration
        for t, p in pubs.items():
            if not p.wait_for_all_acked(Duration(seconds=10)):
                log(f"[play] {t}: not every subscriber acknowledged the last messages within 10 s")
        if clock_pub is not None:
            clock_pub.wait_for_all_acked(Duration(seconds=10))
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
             "scheduled_span_s": float(last_due - first_due) if first_due is not None else 0.0,
             "resent_steps": resent[0] if step_on is not None else 0,
             "late_min_ms": float(lat.min()) if lat.size else 0.0,
             "late_p50_ms": float(np.percentile(lat, 50)) if lat.size else 0.0,
             "late_p99_ms": float(np.percentile(lat, 99)) if lat.size else 0.0,
             "late_max_ms": float(lat.max()) if lat.size else 0.0}
    return stats
