"""In-process delivery between the nodes of one process: ROS 2's intra-process communication, which
rclpy does not have.

With the four controller nodes in one process (``launch.py --layout controllers``, as a component
container on a vehicle, or ``single``), the chain's inner topics (wrench estimate -> admittance,
setpoint -> position and attitude, acceleration command -> attitude) go from the publishing node to
its readers in the same process as the same CDR bytes, without a DDS round trip: no DDS reader, no
executor event, no queue in which a step can wait behind the next one. Every message is still
published on DDS for everything outside the process (the simulator or bridge, a recorder, ``ros2
topic echo``), and what comes from outside (odometry, rotor speeds) still arrives over DDS.

Measured on the 2-core machine (``scripts/bench/bench_graph.py --mode free``, 40-s 1 kHz runs of the
controllers layout, quiet): with every hop over DDS the simulator's failsafe fired 3-19 s in; with
this bus and the other cuts of docs/benchmarks.md, "Free-running figures", the run is clean.

Delivery is breadth first and after the publishing callback has returned (:meth:`LocalBus.flush`
runs at the end of every DDS or timer callback of a participating node), so each node's measured
compute time is its own, and a node's step never runs inside another's. Integrity: a locally
delivered topic has no DDS reader in the process, so a stray publisher on it cannot reach the chain
at all; the nodes' publisher watch (``integrity.PublisherWatch``) still sees it in the graph and
stops the run, naming it.

Inputs from outside the process (odometry and rotor speeds, read by three and two controllers) are
read through ONE DDS subscription per process and fanned out (:meth:`LocalBus.subscribe_dds`).

With the simulator in the process too (layout ``single``) its measurement (odometry, rotor speeds)
goes to the controllers and their answers (rotor command, setpoint) back to it in-process as well:
no DDS hop is left in a step. The simulator takes its inputs one executor turn later (a cancelled
zero-period timer, reset on delivery: 7 us per hop with the EventsExecutor; rclpy's
EventsExecutor has no guard conditions), so a lock-step run is a sequence of steps through the
executor, not one callback: its timers (watchdog, recorder joins) and signals are served.

Only :func:`ftx8_interfaces_py.runtime.run_nodes` turns the bus on (:meth:`LocalBus.start`): it
declares what the node classes of the process publish (their ``OUTPUTS``) before constructing
them, and turns it off at the end; nodes constructed otherwise (tests that build a graph by hand)
use one DDS subscription per node and input, as without the bus.
"""
from __future__ import annotations

from collections import deque

__all__ = ["LocalBus", "BUS", "then_flush"]


class LocalBus:
    """Topic (canonical name, ``topics.*``) -> the raw callbacks of this process's readers."""

    def __init__(self):
        self.active = False
        self.produced: frozenset = frozenset()
        self.readers: dict = {}
        self.dds_readers: dict = {}
        self.dds_subs: dict = {}
        self._queue: deque = deque()
        self._busy = False
        self.delivered = 0

    def start(self, produced=()) -> None:
        """Turn the bus on for this process: ``produced`` = the topics its nodes publish."""
        self.stop()
        self.active = True
        self.produced = frozenset(produced)

    def stop(self) -> None:
        """Off: every node created afterwards subscribes over DDS by itself (as without the bus)."""
        self.active = False
        self.produced = frozenset()
        self.readers, self.dds_readers, self.dds_subs = {}, {}, {}
        self._queue.clear()
        self._busy = False
        self.delivered = 0

    def subscribe_dds(self, node, msg_type, topic: str, callback, qos) -> None:
        """An input from outside the process (odometry, rotor speeds): while the bus is on, ONE DDS
        subscription per topic and process (created on the first reader's node, raw CDR) fans each
        sample out to every local reader, then flushes what they published. Three controllers
        reading odometry cost the writer one delivery instead of three (measured: a raw publish took
        63 us in the simulator with the controllers' five readers), and their process one executor
        event. Bus off: a plain subscription of ``node``, followed by a flush."""
        if not self.active:
            def one(data, cb=callback):
                cb(data)
                self.flush()
            node.create_subscription(msg_type, topic, one, qos, raw=True)
            return
        readers = self.dds_readers.get(topic)
        if readers is None:
            readers = self.dds_readers[topic] = []

            def fan(data, readers=readers):
                for cb in readers:
                    cb(data)
                self.flush()
            self.dds_subs[topic] = node.create_subscription(msg_type, topic, fan, qos, raw=True)
        readers.append(callback)

    def delivers(self, topic: str) -> bool:
        """True when a node of this process publishes ``topic``: read it here, not over DDS."""
        return self.active and topic in self.produced

    def subscribe(self, topic: str, callback) -> None:
        if topic not in self.produced:
            raise ValueError(f"local bus: no node of this process publishes {topic}")
        self.readers.setdefault(topic, []).append(callback)

    def post(self, topic: str, data) -> None:
        """Queue ``data`` (what was just published on ``topic``) for the local readers, if any."""
        readers = self.readers.get(topic)
        if readers:
            self._queue.append((readers, data))

    def flush(self) -> None:
        """Deliver everything queued, including what the readers publish while being delivered to
        (the rest of the chain), in order. Re-entrant calls return at once."""
        if self._busy:
            return
        self._busy = True
        try:
            q = self._queue
            while q:
                readers, data = q.popleft()
                for cb in readers:
                    cb(data)
                    self.delivered += 1
        finally:
            self._busy = False


#: the process's bus (one per process, like the rclpy context)
BUS = LocalBus()


def then_flush(cb):
    """A DDS or timer callback, then the in-process deliveries it caused (:meth:`LocalBus.flush`)."""
    def run(*a):
        cb(*a)
        BUS.flush()
    return run
