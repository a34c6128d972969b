"""The transport of a node process whose publications must never wait for a reader (standard library only).

A producer (the world, a bridge, a controller) never waits for a consumer. With the transports
rmw_fastrtps sets up for ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (shared memory, and UDP on
127.0.0.1) a stopped reader process stalled the free-running simulator's ``publish`` for 2 s, with
best-effort and reliable readers alike: Fast DDS publishes synchronously, through the shared-memory
transport in the caller's thread, and when the stopped reader's port stays full the transport
declares the port broken and re-opens it inside that send, waiting ``healthy_check_timeout_ms``
(1 s) for the stopped process, twice (backtrace of the stalled publisher, Fast DDS 2.14:
``DataWriterImpl::write`` -> ``SharedMemTransport::send`` -> ``cleanup_output_ports`` /
``push_discard`` -> ``find_port`` -> ``open_port_internal``, waiting on a semaphore). That is no
writer QoS: it happens in the transport, whatever the reliability and history.

So every free-running node process talks over UDP only, with non-blocking sends (a datagram that
finds the stopped reader's socket full is dropped, never waited for): :data:`PROFILE_XML`, a Fast
DDS default participant profile (UDPv4 on 127.0.0.1, discovery by unicast to 127.0.0.1, no
shared memory), which rmw_fastrtps applies as it is with ``ROS_AUTOMATIC_DISCOVERY_RANGE=
SYSTEM_DEFAULT`` (with ``LOCALHOST`` it adds its own shared-memory transport again; the
``FASTDDS_BUILTIN_TRANSPORTS`` variable is ignored then too). The graph stays on this host.
:func:`nonblocking_env` gives the environment: the launcher's children in ``--mode free``, and the
bridge template for itself. Participants with the default transports (the tools, a lock-step
graph) still talk to these ones over UDP. Lock-step keeps shared memory: there every node waits
for the chain anyway, and a slow recorder holds the step through the lossless flow control
(``ftx8_interfaces_py.qos.RECORDED_WRITER_DEPTH``, ``ftx8_sim.nodes.recorder_flow``).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["PROFILE_XML", "PROFILE_ENV", "nonblocking_env", "write_profile", "default_profile_dir"]

#: the Fast DDS variable naming the XML profiles file (read when a process creates its participant)
PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILE_NAME = "ftx8_nonblocking.xml"

PROFILE_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- ftx8: UDP only on this host, non-blocking sends (ftx8_interfaces_py/runtime/transport.py) -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ftx8_udp_localhost</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <non_blocking_send>true</non_blocking_send>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="ftx8_nonblocking" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>ftx8_udp_localhost</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def write_profile(directory) -> Path:
    """:data:`PROFILE_XML` written into ``directory`` (created if needed); its path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    path = d / PROFILE_NAME
    tmp = d / f".{PROFILE_NAME}.{os.getpid()}"
    tmp.write_text(PROFILE_XML)
    os.replace(tmp, path)   # atomic: another process may be reading it
    return path


def nonblocking_env(env, directory) -> dict:
    """``env`` (a mapping) for a process whose publications never wait for a reader: the profile
    (written into ``directory``) and the discovery range that lets rmw_fastrtps apply it. Kept as
    it is when ``env`` names a profiles file of its own or another RMW: the user's choice."""
    if env.get(PROFILE_ENV) or env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return dict(env)
    return {**env, PROFILE_ENV: str(write_profile(directory)), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}


def default_profile_dir() -> Path:
    """Where the profile is written: one directory per user in the temporary directory."""
    return Path(tempfile.gettempdir()) / f"ftx8-fastdds-{os.getuid()}"
