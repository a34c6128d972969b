"""Bags we write, read back by independent readers (rosbags, mcap + mcap_ros2), fixtures written by
real ROS tooling read by ours, recovery of a killed recorder's file, and the CLIs on bad input."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import (BagError, BagWriteError, BagWriter, FieldError, get_field,
                                    info_text, open_bag, recover, schema_text, to_plain, to_yaml,
                                    type_hash)
from ftx8_interfaces_py.bag import msgdefs, qos as qosmod
from ftx8_interfaces_py.bag.fmt import parse_field_path

ROOT = Path(__file__).resolve().parents[2]
# Bags written by real ROS tooling (their README says which tool wrote each), copied into the repo so
# that every clone tests against them; a missing fixture is a failure, not a skip.
FIXTURES = ROOT / "test" / "fixtures" / "rosbag2"
PY = sys.executable

QOS = {"history": "keep_last", "depth": 20, "reliability": "reliable", "durability": "volatile"}


def _serialize(msg) -> bytes:
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def _make_messages(n: int, rng):
    """n Odometry, WrenchStamped, JointState and Float64MultiArray messages with random values."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    out = []
    for k in range(n):
        o = Odometry()
        o.header.stamp.sec, o.header.stamp.nanosec = k, 1000 * k
        o.header.frame_id = "ned"
        o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = rng.normal(size=3)
        o.twist.twist.angular.z = float(rng.normal())
        w = WrenchStamped()
        w.wrench.force.y = float(rng.normal())
        j = JointState()
        j.name = [f"rotor_{i}" for i in range(1, 9)]
        j.velocity = rng.uniform(0, 900, size=8).tolist()
        # all three arrays filled: Fast CDR pads after an empty float64[] to 8 bytes, which the
        # strict size check of rosbags rejects (the bytes are what the middleware produced)
        j.position = rng.normal(size=8).tolist()
        j.effort = rng.normal(size=8).tolist()
        f = Float64MultiArray()
        f.data = rng.normal(size=5).tolist()
        out += [(tp.ODOM, "nav_msgs/msg/Odometry", o), (tp.CONTACT_FORCE, "geometry_msgs/msg/WrenchStamped", w),
                (tp.ROTOR_SPEED, "sensor_msgs/msg/JointState", j),
                (tp.ADMITTANCE_STATE, "std_msgs/msg/Float64MultiArray", f)]
    return out


@pytest.fixture()
def written(tmp_path):
    rng = np.random.default_rng(7)
    msgs = _make_messages(50, rng)
    bag = tmp_path / "run1"
    t0 = 1_700_000_000_000_000_000
    times = []
    with BagWriter(bag) as w:
        for i, (topic, typ, m) in enumerate(msgs):
            w.add_topic(topic, typ, [QOS])
            t = t0 + 250_000 * i
            w.write(topic, _serialize(m), t, t - 1000)
            times.append(t)
    return bag, msgs, times


def test_layout_and_metadata(written):
    bag, msgs, times = written
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == len(msgs)
    assert info["starting_time"]["nanoseconds_since_epoch"] == times[0]
    assert info["duration"]["nanoseconds"] == times[-1] - times[0]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {t: 50 for t in (tp.ODOM, tp.CONTACT_FORCE, tp.ROTOR_SPEED, tp.ADMITTANCE_STATE)}


def test_mcap_reader_sees_rosbag2_layout(written):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag, msgs, times = written
    with open(bag / "run1_0.mcap", "rb") as fh:
        r = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        s = r.get_summary()
        for ch in s.channels.values():
            sc = s.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr" and sc.encoding == "ros2msg"
            assert ch.metadata["topic_type_hash"] == type_hash(sc.name)
            assert qosmod.load_profiles(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        assert all(c.compression == "zstd" for c in s.chunk_indexes)
        meta = list(r.iter_metadata())
        assert [m.name for m in meta] == ["rosbag2"]
        assert yaml.safe_load(meta[0].metadata["serialized_metadata"])["message_count"] == len(msgs)
        got = list(r.iter_decoded_messages(log_time_order=True))
    assert len(got) == len(msgs)
    for (sc, ch, m, dec), (topic, _typ, orig), t in zip(got, msgs, times):
        assert ch.topic == topic and m.log_time == t and m.publish_time == t - 1000
        if topic == tp.ODOM:
            assert dec.pose.pose.position.y == orig.pose.pose.position.y
            assert dec.header.stamp.nanosec == orig.header.stamp.nanosec
        if topic == tp.ROTOR_SPEED:
            assert list(dec.velocity) == list(orig.velocity) and dec.name == list(orig.name)


def test_rosbags_reads_with_only_the_bags_definitions(written):
    """rosbags with an EMPTY type store must build every type from our schemas (nested defs)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    bag, msgs, times = written
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as r:
        assert {c.topic: c.msgcount for c in r.connections} == {t: 50 for t in {m[0] for m in msgs}}
        assert r.start_time == times[0] and r.end_time == times[-1] + 1
        got = [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]
    for (topic, t, dec), (otopic, _typ, orig), ot in zip(got, msgs, times):
        assert topic == otopic and t == ot
        if topic == tp.CONTACT_FORCE:
            assert dec.wrench.force.y == orig.wrench.force.y
        if topic == tp.ADMITTANCE_STATE:
            np.testing.assert_array_equal(dec.data, np.asarray(orig.data))


@pytest.mark.parametrize("typ", sorted(set(tp.TOPIC_TYPES.values())))
def test_type_hashes_match_an_independent_computation(typ):
    from rosbags.typesys import Stores, get_typestore
    assert type_hash(typ) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(typ)


def test_schema_has_every_nested_definition_once():
    text = schema_text("nav_msgs/msg/Odometry")
    names = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(names) == len(set(names))
    assert set(names) == {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
                          "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
                          "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"}
    assert ("\n" + "=" * 80 + "\nMSG: ") in text
    with pytest.raises(msgdefs.MsgDefError, match="not installed"):
        schema_text("rosbag2_interfaces/msg/WriteSplitEvent")
    with pytest.raises(msgdefs.MsgDefError, match="not a message type"):
        msgdefs.normalize_type("Odometry")


def test_qos_round_trip_through_rosbags_parser():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2.metadata import parse_qos
    prof = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    d = qosmod.from_rclpy(prof)
    parsed = parse_qos(qosmod.dump_profiles([d]))[0]
    assert parsed.depth == 7 and parsed.reliability.name == "BEST_EFFORT"
    assert parsed.durability.name == "TRANSIENT_LOCAL" and parsed.history.name == "KEEP_LAST"
    back = qosmod.to_rclpy(qosmod.load_profiles(qosmod.dump_profiles([d]))[0])
    assert back.reliability == prof.reliability and back.durability == prof.durability and back.depth == 7
    # version-8 integer spelling (the fixtures) reads the same
    assert qosmod.load_profiles("- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n")[0]["durability"] \
        == "transient_local"
    # a recorder must not ask reliable of a best-effort publisher
    assert qosmod.recording_profile([d, qosmod.from_rclpy(QoSProfile(depth=1))])["reliability"] == "best_effort"
    with pytest.raises(qosmod.QosError):
        qosmod.load_profiles("- history: sometimes\n")


@pytest.mark.parametrize("name,counts", [
    ("only_topics.mcap", {"/parameter_events": 7, "/rosout": 0, "/events/write_split": 0}),
    ("talker.mcap", {"/rosout": 10, "/parameter_events": 0, "/topic": 10}),
])
def test_fixtures_written_by_ros_tools(name, counts):
    bag = open_bag(FIXTURES / name)
    assert {t: i.count for t, i in bag.topics.items()} == counts
    text = info_text(bag)
    for t in counts:
        assert t in text
    n = 0
    for topic, _t, msg in bag.decoded():
        n += 1
        if topic == "/topic":
            assert get_field(msg, "data").startswith("Hello, world! ")
    assert n == sum(counts.values())
    if name == "only_topics.mcap":  # not installed here, but its definition is in the bag
        assert bag.topics["/events/write_split"].decode_problem() is None


def test_field_paths():
    from sensor_msgs.msg import JointState
    j = JointState()
    j.velocity = [1.0, 2.0, 3.0]
    assert parse_field_path("a.b[2].c") == ["a", "b", 2, "c"]
    assert get_field(j, "velocity[1]") == 2.0 and get_field(j, "velocity[-1]") == 3.0
    assert get_field(j, "header.stamp.sec") == 0
    with pytest.raises(FieldError, match=r"known fields: \['effort', 'header', 'name', 'position', 'velocity'\]"):
        get_field(j, "vel")
    with pytest.raises(FieldError, match="out of range"):
        get_field(j, "velocity[3]")
    assert yaml.safe_load(to_yaml(j))["velocity"] == [1.0, 2.0, 3.0]
    assert to_plain(j)["name"] == []


def _write_flushed(bag: Path, batches: int, per: int):
    """A bag whose writer flushes after every batch; returns the file size after each flush."""
    from std_msgs.msg import Float64MultiArray
    w = BagWriter(bag)
    w.add_topic("/x", "std_msgs/msg/Float64MultiArray", [QOS])
    sizes, k = [], 0
    for _b in range(batches):
        for _i in range(per):
            m = Float64MultiArray()
            m.data = [float(k)] * 20
            w.write("/x", _serialize(m), 1_000_000 * (k + 1))
            k += 1
        w.flush()
        sizes.append(w.path.stat().st_size)
    return w, sizes


def test_truncated_bag_is_rejected_then_recovered(tmp_path):
    bag = tmp_path / "killed"
    w, sizes = _write_flushed(bag, 8, 100)
    w._file.close()  # as after SIGKILL: no summary, no metadata.yaml
    mcap = bag / "killed_0.mcap"
    with open(mcap, "r+b") as fh:  # tear the last chunk in the middle
        fh.truncate(sizes[6] + 40)  # 40 bytes into the 8th chunk record
    with pytest.raises(BagError, match="truncated.*bag.py recover"):
        open_bag(bag)
    out, n, why = recover(bag)
    assert n == 700 and why
    b = open_bag(bag)
    assert b.topics["/x"].count == 700
    vals = [m.data[0] for _t, _ts, m in b.decoded()]
    assert vals == [float(k) for k in range(700)]
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as r:
        assert sum(c.msgcount for c in r.connections) == 700


def test_writer_refuses_existing_output(tmp_path):
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(tmp_path)


def _run(*args, **kw):
    return subprocess.run([PY, *map(str, args)], capture_output=True, text=True, timeout=60, cwd=ROOT, **kw)


@pytest.mark.parametrize("script", ["record.py", "bag.py", "play.py", "echo.py", "plot.py", "bench_bag.py", "foxglove.py"])
def test_help(script):
    r = _run(ROOT / "scripts" / ("bench/" + script if script.startswith("bench_") else script), "--help")
    assert r.returncode == 0 and "usage" in r.stdout.lower()


def _assert_clean_error(r, *needles):
    assert r.returncode != 0, r.stdout
    assert "Traceback" not in r.stderr and "error:" in r.stderr, r.stderr
    for n in needles:
        assert n in r.stderr, r.stderr


def test_cli_bad_input(tmp_path, written):
    bag, _msgs, _t = written
    s = ROOT / "scripts"
    _assert_clean_error(_run(s / "bag.py", "info", tmp_path / "missing"), "no such file")
    (tmp_path / "empty").mkdir()
    _assert_clean_error(_run(s / "bag.py", "info", tmp_path / "empty"), "not a bag")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    _assert_clean_error(_run(s / "bag.py", "info", tmp_path / "junk.mcap"), "not an MCAP file")
    _assert_clean_error(_run(s / "echo.py", "/nope", "--bag", bag), "/nope", tp.ODOM)
    _assert_clean_error(_run(s / "echo.py", tp.ODOM, "--bag", bag, "--field", "pose.pos"),
                        "known fields: ['covariance', 'pose']")
    png = tmp_path / "x.png"
    _assert_clean_error(_run(s / "plot.py", bag, f"{tp.ODOM}:pose.pose.position.w", "-o", png),
                        "known fields: ['x', 'y', 'z']")
    _assert_clean_error(_run(s / "plot.py", bag, "/nope:data", "-o", png), "/nope", tp.ODOM)
    assert not png.exists()
    _assert_clean_error(_run(s / "record.py", "--all", "-o", bag), "already exists")
    _assert_clean_error(_run(s / "play.py", bag, "--topics", "/nope"), "/nope")


def test_cli_info_echo_plot(tmp_path, written):
    bag, msgs, _t = written
    s = ROOT / "scripts"
    r = _run(s / "bag.py", "info", bag)
    assert r.returncode == 0 and f"Topic: {tp.ODOM} | Type: nav_msgs/msg/Odometry | Count: 50" in r.stdout
    r = _run(s / "echo.py", tp.ODOM, "--bag", bag)
    docs = [d for d in yaml.safe_load_all(r.stdout) if d is not None]
    odoms = [m for t, _typ, m in msgs if t == tp.ODOM]
    assert len(docs) == 50
    assert [d["pose"]["pose"]["position"]["z"] for d in docs] == [o.pose.pose.position.z for o in odoms]
    r = _run(s / "echo.py", tp.ROTOR_SPEED, "--bag", bag, "--once", "--field", "velocity[3]")
    first = next(m for t, _typ, m in msgs if t == tp.ROTOR_SPEED)
    assert yaml.safe_load(r.stdout.split("---")[0]) == first.velocity[3]
    png = tmp_path / "w.png"
    r = _run(s / "plot.py", bag, f"{tp.ROTOR_SPEED}:velocity", f"{tp.ODOM}:pose.pose.position.z", "-o", png)
    assert r.returncode == 0, r.stderr
    from PIL import Image
    assert Image.open(png).size[0] > 100


def test_cli_on_fixtures():
    s = ROOT / "scripts"
    r = _run(s / "bag.py", "info", FIXTURES / "talker.mcap")
    assert r.returncode == 0 and "Count: 10" in r.stdout
    r = _run(s / "echo.py", "/events/write_split", "--bag", FIXTURES / "only_topics.mcap")
    assert r.returncode == 0
    r = _run(s / "echo.py", "/topic", "--bag", FIXTURES / "talker.mcap", "--once", "--field", "data")
    assert r.returncode == 0 and r.stdout.startswith("Hello, world! 0")
