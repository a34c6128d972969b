"""The process main loop of ftx8 nodes (``run_nodes``) and what runs at its end.

``run_nodes`` spins with ``spin_once`` (the EventsExecutor's ``spin`` ignores shutdown and SIGTERM in
rclpy 7.1.6), never lets a callback exception escape (EventsExecutor would busy-loop), and returns
the process exit code (``ftx8_interfaces_py.runtime.exits``). At exit each node with a
``run_stats()`` method writes them (rejected inputs per topic, time in failsafe, slips) to
``<stats_dir>/<node>.json`` when the run parameter ``stats_dir`` is set; the launcher merges them
into the run's record.
"""
from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time
import traceback

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.runtime.exits import EXIT_CONFIG, EXIT_ERROR, EXIT_OK
from ftx8_interfaces_py.runtime.localbus import BUS
from ftx8_interfaces_py.runtime.node import ftx8_publishers
from ftx8_interfaces_py.runtime.params import check_unknown_overrides


#: s (wall): longest a recorded process waits at exit for its writers' samples to be acknowledged.
#: Above Fast DDS's default heartbeat period (3 s), after which a reader asks for a lost sample again;
#: below the launcher's SIGINT grace (5 s).
DRAIN_S = 20.0  # s: at most, at exit, for a recorder to acknowledge (only a dead recorder takes it)


#: s: at most, at exit, for the readers of a node that no recorder listens to (echo, a tool that
#: joined the run) to acknowledge its last samples; a reader that keeps up has them already
DRAIN_OTHERS_S = 1.0


def drain_recorded_writers(nodes, budget_s: float = DRAIN_S, others_s: float = DRAIN_OTHERS_S) -> bool:
    """Before a node exits: wait until every reader has acknowledged every sample of its ftx8
    publishers, at most ``budget_s`` in total for recorded nodes (``extra_subscribers`` > 0) and
    ``others_s`` for the rest.

    A reliable reader delivers in order, so one sample lost under load holds back every later one
    until the writer repairs it; a writer destroyed before then takes them all with it (a recording
    lost the last 457 of 501 steps that way; ``echo.py`` on a lock-step run its last 250 ms). Returns
    True when everything was acknowledged.
    """
    if not rclpy.ok():
        return True
    ok = True
    for recorded, budget in ((True, budget_s), (False, others_s)):
        pubs = [p for n in nodes if bool(getattr(n, "recorded", False)) is recorded for p in ftx8_publishers(n)]
        t_end = time.monotonic() + budget
        for p in pubs:
            left = t_end - time.monotonic()
            try:
                acked = p.wait_for_all_acked(Duration(nanoseconds=max(0, int(left * 1e9))))
            except Exception:  # noqa: BLE001 - a publisher already gone: nothing left to deliver
                continue
            if acked:
                continue
            if recorded:
                ok = False
                print(f"[ftx8] {p.topic_name}: samples still unacknowledged after {budget} s at exit; "
                      "a recorder may miss the last steps", file=sys.stderr, flush=True)
            else:   # a listener (echo.py, a plot) that fell behind: said, not waited for any longer
                print(f"[ftx8] {p.topic_name}: a reader had not acknowledged the last samples after {budget} s "
                      "at exit; it may miss them", file=sys.stderr, flush=True)
    return ok


def quiet_gc() -> None:
    """Keep the garbage collector out of the 1 kHz loop: one full collection after start-up, then
    ``gc.freeze()`` moves every object that exists (modules, numba's dispatchers, rclpy, the
    nodes: some 10^5 objects) to the permanent generation, which no later collection traverses.
    Without it a full (generation 2) collection walked all of them in the middle of a run: measured
    25-57 ms pauses per process in a 15-s free-running run, and stalls of 160 ms in the four
    controllers' process, past max_age_s + hold_s, i.e. a failsafe. Collections of what the loop
    allocates afterwards stay automatic (they cost microseconds). CPython's gc.freeze: "move them
    to a permanent generation and ignore them in all the future collections"."""
    gc.collect()
    gc.freeze()


def executor_thread_realtime(priority: int) -> None:
    """Put the calling thread, the one that spins the executor (every callback of the process's
    nodes runs in it), under SCHED_FIFO at ``priority`` (1..99); the middleware's threads, started
    earlier by rclpy.init and the nodes, stay at SCHED_OTHER. Linux: ``sched_setscheduler(0, ...)``
    sets the calling thread only. Threads this thread starts later inherit the policy, so
    ``run_nodes`` calls it after the executor's first turn (the EventsExecutor starts eight
    helper threads there).

    Why this thread only: with the whole node process under SCHED_FIFO (its DDS threads
    included), measured here, the simulator and controllers processes spun at 95 % CPU for ten
    minutes without a step (launch.py ``nice_problem``). With only the executor thread real-time a
    CPU-bound process beside no longer delays a step past the fair scheduler's share; the kernel's
    real-time throttling (sched_rt_runtime_us, 95 % of each second by default) still bounds it.
    This is how flight stacks run their control loops on Linux (PX4's work queues are SCHED_FIFO
    threads)."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))


def run_nodes(factories, args=None, executor: str = "events") -> int:
    """Create the nodes (``factories``: callables returning a Node), spin until one stops, clean up.

    Each node may set ``node.stop_code`` (int) to end the process; a ConfigError during construction
    gives exit code 2 with the message on stderr.
    """



    # our own SIGINT/SIGTERM handling: rclpy's would shut the context down at once, and a recorded
    # node must first let its writers' last samples reach the recorder (drain_recorded_writers)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # what this process's nodes publish is read here, in-process (localbus); only run_nodes turns it on
    BUS.start(t for make in factories for t in getattr(make, "OUTPUTS", ()))
    stop_sig = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda num, _frame: stop_sig.append(num))
    nodes, code = [], EXIT_OK
    try:
        try:
            for make in factories:
                nodes.append(make())
            for n in nodes:  # a parameter given to a node that it never declared is a typo, not a no-op
                check_unknown_overrides(n, args)
        except ConfigError as exc:
            print(f"[ftx8] invalid parameter, stopping: {exc}", file=sys.stderr, flush=True)
            return EXIT_CONFIG
        quiet_gc()
        if executor == "events":
            ex = EventsExecutor()
        else:
            ex = SingleThreadedExecutor()
        for n in nodes:
            ex.add_node(n)
        prio = max((int((getattr(n, "rp", None) or {}).get("rt_priority", 0)) for n in nodes), default=0)
        if prio:
            try:  # permitted? (then back to the fair scheduler until the executor's threads exist)
                executor_thread_realtime(prio)
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError as exc:
                print(f"[ftx8] invalid parameter, stopping: rt_priority = {prio}: SCHED_FIFO not permitted "
                      f"({exc.strerror}); needs root, CAP_SYS_NICE or an rtprio limit (ulimit -r)",
                      file=sys.stderr, flush=True)
                return EXIT_CONFIG
        done = Future()
        for n in nodes:
            n.stop_future = done  # guarded() completes it when a node sets its stop_code
        try:
            while rclpy.ok():
                # events for up to 0.1 s per call (one spin_once per event cost ~10 us of Python);
                # the loop then looks at shutdown (SIGINT/SIGTERM) and the nodes' stop codes
                if executor == "events":
                    ex.spin_until_future_complete(done, timeout_sec=0.1)
                else:
                    ex.spin_once(timeout_sec=0.05)
                if prio:  # after the first turn: the threads the executor starts in it stay fair
                    executor_thread_realtime(prio)
                    prio = 0
                stops = [n.stop_code for n in nodes if getattr(n, "stop_code", None) is not None]
                if stops:
                    code = max(stops)
                    break
                if stop_sig:
                    break
        except ExternalShutdownException:  # SIGINT/SIGTERM are ours (stop_sig), not KeyboardInterrupt
            code = EXIT_OK
        drain_recorded_writers(nodes)
        write_run_stats(nodes, code)
        return code
    except Exception:  # noqa: BLE001
        traceback.print_exc()
        return EXIT_ERROR
    finally:
        for n in nodes:
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        rclpy.try_shutdown()
        BUS.stop()


def thread_scheduling() -> dict:
    """How this process's threads are scheduled, from /proc/self/task/*/stat (Linux): the number of
    threads, and the name and priority of each one under a real-time policy (SCHED_FIFO or SCHED_RR),
    e.g. ``{"threads": 26, "realtime": [["python", 10]]}`` for ``rt_priority`` 10: the record says what
    the loop actually ran under."""
    out = {"threads": 0, "realtime": []}
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tasks:
        try:
            with open(f"/proc/self/task/{tid}/stat") as fh:
                text = fh.read()
        except OSError:
            continue  # the thread ended meanwhile
        comm = text[text.index("(") + 1:text.rindex(")")]
        fields = text[text.rindex(")") + 2:].split()   # fields[0] is stat field 3 (state)
        out["threads"] += 1
        rt_prio, policy = int(fields[37]), int(fields[38])  # stat fields 40 and 41
        if policy in (os.SCHED_FIFO, os.SCHED_RR):
            out["realtime"].append([comm, rt_prio])
    return out


def write_run_stats(nodes, code: int) -> None:
    """Each node's ``run_stats()`` (plus its exit code and its process's thread scheduling,
    :func:`thread_scheduling`) into ``<stats_dir>/<node name>.json``."""
    sched = thread_scheduling()
    for n in nodes:
        rp = getattr(n, "rp", None) or {}
        d = rp.get("stats_dir", "")
        if not d or not hasattr(n, "run_stats"):
            continue
        try:
            stats = dict(n.run_stats(), exit_code=int(getattr(n, "stop_code", None) or code), sched=sched)
            path = os.path.join(d, f"{n.get_name()}.json")
            with open(path + ".tmp", "w") as fh:
                json.dump(stats, fh)
            os.replace(path + ".tmp", path)
        except Exception as exc:  # noqa: BLE001 - statistics must not turn a clean exit into a crash
            print(f"[ftx8] {n.get_name()}: could not write run statistics: {exc}", file=sys.stderr, flush=True)
