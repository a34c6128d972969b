"""The transport of a node process whose publications must never wait for a reader (standard library only).

A producer (the world, a bridge, a controller) never waits for a consumer. With Fast DDS's default
transports a stopped reader process stalled the free-running simulator's ``publish`` for 2 s,
whatever the QoS: Fast DDS publishes synchronously, through the shared-memory transport in the
caller's thread, and when the stopped reader's port stays full the transport declares the port
broken and re-opens it inside that send, waiting ``healthy_check_timeout_ms`` (1 s) for the
stopped process each time (backtrace of the stalled publisher: ``DataWriterImpl::write`` ->
``SharedMemTransport::send`` -> ``push_discard`` -> ``find_port`` -> ``open_port_internal``,
waiting on a semaphore; ``cleanup_output_ports`` -> ``Port::~Port``). UDP cannot block a sender on
a receiver (a full socket buffer drops the datagram), so every free-running node process talks
over UDP only: :data:`NONBLOCKING_TRANSPORT_ENV`, set by the launcher for its children in
``--mode free`` and by the bridge template for itself (:func:`nonblocking_env`). Lock-step keeps
shared memory: there every node waits for the chain anyway, and a slow recorder holds the step
through the lossless flow control (``ftx8_interfaces_py.qos.RECORDED_WRITER_DEPTH``,
``ftx8_sim.nodes.recorder_flow``).
"""
from __future__ import annotations

__all__ = ["NONBLOCKING_TRANSPORT_ENV", "nonblocking_env"]

#: Fast DDS's built-in transports limited to UDPv4 (no shared memory); read when a process creates
#: its participant, so it must be in the environment before ``rclpy.init``
NONBLOCKING_TRANSPORT_ENV = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def nonblocking_env(env) -> dict:
    """``env`` (a mapping) with :data:`NONBLOCKING_TRANSPORT_ENV` where it sets none of its own: a
    user's explicit transport choice is kept."""
    return {**NONBLOCKING_TRANSPORT_ENV, **env}
