"""Live view: scripts/foxglove.py joins a running graph and serves it over the Foxglove WebSocket
protocol; an independent client (the `websockets` package, speaking the protocol: foxglove.sdk.v1,
the successor of foxglove.websocket.v1) gets the
advertised channels, subscribes, and decodes a ROS message (ros2msg schema, CDR) and a Foxglove
scene message (protobuf, decoded from the advertised FileDescriptorSet) and a named-state message."""
from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.graph

PUBLISHER = r"""
import sys, time, rclpy
from ftx8_interfaces_py import cdr, qos, topics
from nav_msgs.msg import Odometry
from geometry_msgs.msg import WrenchStamped, PoseStamped
from std_msgs.msg import Float64MultiArray
rclpy.init()
n = rclpy.create_node("fake_graph")
pubs = {t: n.create_publisher(c, t, qos.TELEMETRY) for t, c in (
    (topics.ODOM, Odometry), (topics.CONTACT_FORCE, WrenchStamped), (topics.SETPOINT_POSE, PoseStamped),
    (topics.ADMITTANCE_STATE, Float64MultiArray), (topics.CONTACT_STATE, Float64MultiArray))}
adm = cdr.LabelledCdr(("t", "failsafe", "K_q1[0]", "K_q1[1]", "K_q1[2]", "K_q1[3]"))
cs = cdr.LabelledCdr(("t", "s", "s_dot", "delta", "delta_dot", "a_n[0]", "a_n[1]", "a_n[2]"))
print("READY", flush=True)
k = 0
while True:
    t_ns = k * 10_000_000
    pubs[topics.ODOM].publish(cdr.odom_cdr(t_ns, [1.0, 1.0, -1.0], [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3))
    pubs[topics.CONTACT_FORCE].publish(cdr.wrench_cdr(t_ns, topics.FRAME_NED, [0.0, 0.2, 0.0], [0.0] * 3))
    pubs[topics.SETPOINT_POSE].publish(cdr.pose4_cdr(t_ns, [1.0, 1.01, -1.0, 0.0]))
    pubs[topics.ADMITTANCE_STATE].publish(adm((t_ns * 1e-9, 0.0, 2.5, 2.25, 2.0, 1.75)))
    pubs[topics.CONTACT_STATE].publish(cs((t_ns * 1e-9, 0.02, 0.0, 0.001, 0.0, 0.0, 1.0, 0.0)))
    k += 1
    time.sleep(0.01)
"""


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def _wait_line(p, pattern, timeout=60.0, seen=None):
    """The first line of ``p``'s stderr matching ``pattern``, among the lines already in ``seen``
    (a list the caller keeps) or read from now on (appended to it)."""
    seen = [] if seen is None else seen
    for line in seen:
        m = re.search(pattern, line)
        if m:
            return m
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = p.stderr.readline() if p.stderr else ""
        if not line and p.poll() is not None:
            break
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no {pattern!r} in {''.join(seen)[-2000:]}")


async def _client(port, want, n_each=3, timeout=60.0):
    """Connect, subscribe to the channels whose topics are in ``want``, collect n_each messages each."""
    import websockets
    got: dict[str, list[bytes]] = {t: [] for t in want}
    channels: dict[int, dict] = {}
    sub_of: dict[int, str] = {}
    events: list = []
    # foxglove-sdk 0.30 speaks foxglove.sdk.v1, the successor of foxglove.websocket.v1 (same
    # operations and binary framing); offer both, as the Foxglove app does
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  max_size=None) as ws:
        assert ws.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
        t_end = time.monotonic() + timeout
        next_id = 1
        while time.monotonic() < t_end and any(len(v) < n_each for v in got.values()):
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except asyncio.TimeoutError:
                continue
            if isinstance(raw, str):
                msg = json.loads(raw)
                # (a status message says why the server refused something: keep its text)
                events.append(msg.get("op") if msg.get("op") != "status" else f"status: {msg.get('message')}")
                if msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:  # every advertised channel of a wanted topic (also re-advertised)
                        channels[ch["id"]] = ch
                        if ch["topic"] in want:
                            sub_of[next_id] = ch["topic"]
                            subs.append({"id": next_id, "channelId": ch["id"]})
                            next_id += 1
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg.get("op") == "unadvertise":
                    for cid in msg.get("channelIds", []):
                        channels.pop(cid, None)
                continue
            op = raw[0]
            if op != 0x01:  # message data: opcode, uint32 subscription id, uint64 log time, payload
                continue
            sub_id, _t = struct.unpack_from("<IQ", raw, 1)
            got[sub_of[sub_id]].append(raw[13:])
    by_topic = {ch["topic"]: ch for ch in channels.values()}
    by_topic["_events"] = events
    by_topic["_subs"] = sub_of
    return got, by_topic


def _decode_protobuf(schema_b64: str, name: str, data: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    return cls.FromString(data)


def test_foxglove_serves_graph_topics_scene_and_named_states(ros_domain):
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=_env(ros_domain), stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    fox = subprocess.Popen([sys.executable, str(ROOT / "scripts/foxglove.py"), "--port", "0"], env=_env(ros_domain),
                           stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT)
    try:
        assert pub.stdout.readline().strip() == "READY"
        lines: list[str] = []
        port = int(_wait_line(fox, r"serving ws://127\.0\.0\.1:(\d+)", seen=lines).group(1))
        want = ["/ftx8/odom", "/ftx8/scene", "/ftx8/tf", "/ftx8/admittance/state/named"]
        # connect once the server has its channels: a channel the SDK creates while a client is
        # connecting can stay silent for that client (foxglove-sdk 0.30.3; seen twice in full test
        # runs here, odom once, the named state once; docs/foxglove.md)
        for topic in ("/ftx8/odom", "/ftx8/contact/force", "/ftx8/setpoint/pose", "/ftx8/admittance/state",
                      "/ftx8/admittance/state/named"):
            _wait_line(fox, rf"\[foxglove\] channel {re.escape(topic)} \(", seen=lines)
        got, chans = asyncio.run(_client(port, want))
        for t in want:
            assert len(got[t]) >= 3, (t, {k: len(v) for k, v in got.items()}, sorted(chans), chans["_events"][:40],
                                      chans.get("_subs"))
        # every graph topic is advertised, ROS ones with their ros2msg schema
        for t in ("/ftx8/odom", "/ftx8/contact/force", "/ftx8/setpoint/pose", "/ftx8/admittance/state"):
            assert chans[t]["encoding"] == "cdr" and chans[t]["schemaEncoding"] == "ros2msg", chans[t]
        assert chans["/ftx8/odom"]["schemaName"] == "nav_msgs/msg/Odometry"
        assert "geometry_msgs/Pose" in chans["/ftx8/odom"]["schema"]  # nested definitions, rosbag2 style
        # kind 1: a ROS message, CDR as published
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message
        odom = deserialize_message(got["/ftx8/odom"][-1], Odometry)
        assert (odom.pose.pose.position.x, odom.pose.pose.position.z) == (1.0, -1.0)
        # kind 2: Foxglove protobuf scene and transforms, decoded from the advertised descriptors
        sc = chans["/ftx8/scene"]
        assert sc["encoding"] == "protobuf" and sc["schemaName"] == "foxglove.SceneUpdate"
        upd = _decode_protobuf(sc["schema"], "foxglove.SceneUpdate", got["/ftx8/scene"][-1])
        frames = {e.frame_id for e in upd.entities}
        assert {"base_link_frd", "ned"} <= frames
        body = next(e for e in upd.entities if e.frame_id == "base_link_frd")
        assert len(body.cylinders) == 8 and len(body.cubes) == 1          # eight rotors, the body
        ned = next(e for e in upd.entities if e.frame_id == "ned")
        assert len(ned.arrows) == 1                                       # the contact force
        arrow = ned.arrows[0]
        assert arrow.shaft_length + arrow.head_length == pytest.approx(0.2)  # 0.2 N at 1 m/N
        assert len(ned.lines) == 1 and len(ned.lines[0].points) == 21     # the beam
        assert len(ned.spheres) == 1                                      # the setpoint (no reference here)
        tf = _decode_protobuf(chans["/ftx8/tf"]["schema"], "foxglove.FrameTransforms", got["/ftx8/tf"][-1])
        pairs = {(t.parent_frame_id, t.child_frame_id) for t in tf.transforms}
        assert {("world", "ned"), ("ned", "base_link_frd"), ("ned", "beam_tip0"), ("beam_tip0", "beam_tip")} == pairs
        body_tf = next(t for t in tf.transforms if t.child_frame_id == "base_link_frd")
        assert (body_tf.translation.x, body_tf.translation.y, body_tf.translation.z) == (1.0, 1.0, -1.0)
        # named fields of an internal state (JSON)
        named = json.loads(got["/ftx8/admittance/state/named"][-1])
        assert named["K_q1"] == [2.5, 2.25, 2.0, 1.75] and named["failsafe"] == 0.0
        assert chans["/ftx8/admittance/state/named"]["encoding"] == "json"
    finally:
        for p in (fox, pub):
            p.terminate()
        assert fox.wait(timeout=20) == 0
        pub.wait(timeout=20)
