"""Run integrity: one run, one graph. Who may publish a node's inputs, and whether another
ftx8 graph shares the domain and namespace.

Every control input of the graph has exactly one publisher in a run: the simulator (or bridge) for
odometry and rotor speeds, one controller node for each of the others (``topics.LOCKSTEP_CHAIN``).
DDS gives a subscriber no publisher identity per message (rclpy 7.1.6's MessageInfo carries source
time and sequence number only), so a second publisher cannot be filtered message by message.
Instead each node checks, on a wall-clock timer, the publishers of each of its inputs
(:class:`PublisherWatch`): a second one, or one that is not the expected node, stops the run with an
error that names it (exit code ``EXIT_INTEGRITY``). Between two checks the stamp rules of
``timing`` hold: nothing a stray stream sends can make the genuine one look stale. ``launch.py``
refuses to start (exit 2) where an ftx8 graph already runs on the domain and namespace
(:func:`graph_nodes`).
"""
from __future__ import annotations

import time

from ftx8_interfaces_py import topics

__all__ = ["EXPECTED_PUBLISHER", "PublisherWatch", "graph_nodes", "WATCH_PERIOD_S"]

#: s (wall) between two checks of an input's publishers (a graph query: a few tens of us per topic)
WATCH_PERIOD_S = 0.2
#: s (wall): how long a second publisher whose node discovery has not yet named is given before the
#: run stops anyway (so the error can name it; discovery names a node within a few hundred ms)
NAME_GRACE_S = 2.0
#: the node expected to publish each control input (None: the plant side, simulator or any bridge)
EXPECTED_PUBLISHER = {topics.ODOM: None, topics.ROTOR_SPEED: None, topics.RUN_START: None,
                      **{tp: node for tp, node in topics.LOCKSTEP_CHAIN}}
_GRAPH_NAMES = (topics.NODE_SIM, topics.NODE_STANDIN_BRIDGE, topics.NODE_BRIDGE, *topics.CONTROL_NODES)


def _full(ns: str, name: str) -> str:
    return (ns.rstrip("/") + "/" + name) if ns not in ("", "/") else "/" + name


class PublisherWatch:
    """Checks that each watched input (canonical topic names) has at most one publisher, and the
    expected one. :meth:`check` returns '' or the problem, naming every publisher of the topic."""

    def __init__(self, node, inputs, period_s: float = WATCH_PERIOD_S):
        self.node = node
        self.inputs = tuple(tp for tp in inputs if tp in EXPECTED_PUBLISHER)
        self.period_s = period_s
        self.t_next = 0.0
        self.unnamed_since: dict[str, float] = {}

    def _describe(self, topic: str) -> list[str]:
        infos = self.node.get_publishers_info_by_topic(self.node.resolve_topic_name(topics.relative(topic)))
        return [_full(i.node_namespace, i.node_name) for i in infos]

    def check(self, now: float | None = None) -> str:
        now = time.monotonic() if now is None else now
        if now < self.t_next:
            return ""
        self.t_next = now + self.period_s
        ns = self.node.get_namespace()
        for tp in self.inputs:
            n = self.node.count_publishers(topics.relative(tp))
            if n <= 1 and EXPECTED_PUBLISHER[tp] is None:
                continue
            names = self._describe(tp) if n else []
            want = EXPECTED_PUBLISHER[tp]
            # discovery can report a publisher before its node's name ("_NODE_NAME_UNKNOWN_"):
            # such a one counts (n) but is named only once it is known
            foreign = [p for p in names if want is not None and p != _full(ns, want) and "_UNKNOWN_" not in p]
            if n > 1 and not foreign and any("_UNKNOWN_" in p for p in names):
                first = self.unnamed_since.setdefault(tp, now)
                if now - first < NAME_GRACE_S:
                    continue  # wait for discovery to name it, then stop naming it
            if n > 1 or foreign:
                return (f"foreign publisher on {self.node.resolve_topic_name(topics.relative(tp))}: "
                        f"{len(names)} publishers {names}"
                        + (f", expected only {_full(ns, want)}" if want else ", expected one (the simulator or bridge)")
                        + "; another graph or a stray node shares this domain and namespace")
        return ""


def graph_nodes(node, namespace: str) -> list[str]:
    """Full names of ftx8 graph nodes (simulator, bridge, controllers) already in ``namespace``."""
    ns = "/" + namespace.strip("/")
    return sorted(_full(n_ns, name) for name, n_ns in node.get_node_names_and_namespaces()
                  if n_ns == ns and name in _GRAPH_NAMES)


def probe(namespace: str, wait_s: float = 0.8) -> list[str]:
    """Join the domain (``ROS_DOMAIN_ID`` of the environment) for up to ``wait_s`` and list the ftx8
    graph nodes already in ``namespace`` (what ``launch.py`` checks before it starts a graph); returns
    as soon as one is seen."""
    import os

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node(f"ftx8_probe_{os.getpid()}", context=ctx, start_parameter_services=False,
                                 enable_rosout=False)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t_end = time.monotonic() + wait_s
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
            found = graph_nodes(node, namespace)
            if found:
                return found
        return graph_nodes(node, namespace)
    finally:
        rclpy.try_shutdown(context=ctx)


if __name__ == "__main__":  # python -m ftx8_interfaces_py.runtime.integrity NAMESPACE [WAIT_S]: JSON list
    import json
    import sys
    print(json.dumps(probe(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 0.8)))
