"""The bag reader through the files' indexes (``bag/chunks.py``) returns exactly what the ``mcap``
package's reader returns, message for message and in the same order: on bags written by real ROS
tooling, on a run bag, on one whose chunks overlap in time (log times out of order, ties), for
every topic alone and all together; a file without message indexes is read the ``mcap`` way."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import BagError, BagWriter, open_bag
from ftx8_interfaces_py.bag import chunks as chunkmod
from helpers.bag_read import assert_reads_as_mcap, mcap_messages
from helpers.run_bag import QOS, run_signals, write_run_bag

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "rosbag2"


@pytest.mark.parametrize("name", ["talker.mcap", "only_topics.mcap"])
def test_fixtures_written_by_ros_tools(name):
    assert_reads_as_mcap(FIXTURES / name)


def test_run_bag(tmp_path):
    path = tmp_path / "run"
    write_run_bag(path, run_signals("yb", n=401))
    assert assert_reads_as_mcap(path) == 6 * 401


def _overlapping_bag(path: Path, n: int, chunk_size: int, seed: int = 3):
    """Five topics, log times jittered out of order with ties, payloads of random length."""
    rng = np.random.default_rng(seed)
    names = [tp.ODOM, tp.CONTACT_FORCE, tp.ROTOR_SPEED, tp.CONTACT_STATE, "/other"]
    with BagWriter(path, chunk_size=chunk_size) as w:
        for name in names:
            w.add_topic(name, tp.TOPIC_TYPES.get(name, "std_msgs/msg/String"), [QOS])
        for k in range(n):
            name = names[int(rng.integers(len(names)))]
            t = 10_000_000 + 1_000_000 * k + int(rng.integers(-5, 6)) * 400_000  # back over ~4 messages
            if rng.random() < 0.2:
                t = 10_000_000 + 1_000_000 * (k - k % 3)  # equal log times, within and across chunks
            data = bytes(rng.integers(0, 256, size=int(rng.integers(0, 300)), dtype=np.uint8))
            w.write(name, data, t, t + int(rng.integers(0, 1000)), sequence=k)


@pytest.mark.parametrize("chunk_size", [300, 5000, 1 << 20])
def test_chunks_overlapping_in_time(tmp_path, chunk_size):
    path = tmp_path / "b"
    _overlapping_bag(path, 3000, chunk_size)
    bag = open_bag(path)
    assert len(bag._summaries[bag.files[0]].chunk_indexes) > (1 if chunk_size < 10000 else 0)
    assert assert_reads_as_mcap(path) == 3000
    pair = [tp.ODOM, "/other"]
    assert list(bag.messages(pair)) == mcap_messages(bag, pair)


def test_file_without_message_indexes_is_read_the_mcap_way(tmp_path):
    path = tmp_path / "noindex.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=400, compression=CompressionType.LZ4, index_types=IndexType.CHUNK)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        for k in range(50):
            w.add_message(cid, log_time=10 * (50 - k), publish_time=k, data=b"\0\1\0\0" + bytes(k))
        w.finish()
    bag = open_bag(path)
    assert not chunkmod.indexed(bag._summaries[path])
    assert assert_reads_as_mcap(path) == 50
    got = []
    for idx, log, pub, blob, ends in bag.batches(size=7):
        got += [("/chatter", t, p, blob[a:b]) for t, p, a, b in
                zip(log.tolist(), pub.tolist(), [0] + ends[:-1].tolist(), ends.tolist())]
        assert idx.tolist() == [0] * len(log)
    assert got == list(bag.messages())


def test_lz4_and_uncompressed_chunks(tmp_path):
    for comp in (CompressionType.LZ4, CompressionType.NONE):
        path = tmp_path / f"{comp.name}.mcap"
        with open(path, "wb") as fh:
            w = Writer(fh, chunk_size=300, compression=comp)
            w.start(profile="ros2", library="test")
            sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
            a, b = w.register_channel("/a", "cdr", sid), w.register_channel("/b", "cdr", sid)
            for k in range(200):
                w.add_message(a if k % 3 else b, log_time=k // 2, publish_time=k, data=bytes([k % 256]) * k)
            w.finish()
        assert chunkmod.indexed(open_bag(path)._summaries[path])
        assert assert_reads_as_mcap(path) == 200


def test_an_index_that_does_not_match_its_chunk_is_a_bag_error(tmp_path):
    path = tmp_path / "b"
    _overlapping_bag(path, 400, 1 << 20)
    f = next(path.glob("*.mcap"))
    ci = open_bag(path)._summaries[f].chunk_indexes[0]
    raw = bytearray(f.read_bytes())
    at = next(iter(ci.message_index_offsets.values())) + 15 + 8  # the first message's offset
    raw[at:at + 8] = (ci.uncompressed_size + 5).to_bytes(8, "little")
    f.write_bytes(bytes(raw))
    with pytest.raises(BagError, match=r"points outside its chunk.*bag\.py recover"):
        list(open_bag(path).messages())


def test_whole_topic_decoders_equal_the_per_message_ones(tmp_path):
    """cdr.*_rows (every message of a topic at once) = the per-message codecs, value for value; rows
    whose strings differ (another frame id of the same length) are left to the per-message path."""
    from ftx8_interfaces_py import cdr
    path = tmp_path / "run"
    write_run_bag(path, run_signals("zb", n=101))
    bag = open_bag(path)
    data = bag.topic_data([tp.ODOM, tp.BEAM_TIP, tp.SETPOINT_POSE, tp.CONTACT_FORCE, tp.CONTACT_STATE])
    for topic, rows_decode, one in ((tp.ODOM, cdr.odom_rows, cdr.odom_from_cdr),
                                    (tp.BEAM_TIP, cdr.odom_rows, cdr.odom_from_cdr),
                                    (tp.SETPOINT_POSE, cdr.pose4_rows, cdr.pose4_from_cdr),
                                    (tp.CONTACT_FORCE, cdr.wrench4_rows, cdr.wrench4_from_cdr),
                                    (tp.CONTACT_STATE, cdr.labelled_rows, cdr.labelled_from_cdr)):
        d = data[topic]
        assert d.rows is not None and d.rows.shape[0] == 101, topic
        a, b = rows_decode(d.rows)
        each = [one(m) for m in d.data]
        if topic == tp.CONTACT_STATE:
            assert all(e[0] == a for e in each) and b.tolist() == [list(e[1]) for e in each]
        else:
            assert a.tolist() == [e[0] for e in each] and b.tolist() == [list(e[1]) for e in each], topic
    rows = data[tp.CONTACT_FORCE].rows.copy()
    frame = cdr.wrench_cdr(0, tp.FRAME_NED, (0, 0, 0), (0, 0, 0)).index(b"ned")
    rows[5, frame:frame + 3] = np.frombuffer(b"abc", np.uint8)
    assert cdr.wrench4_rows(rows) is None


def test_run_log_from_rows_and_message_by_message_agree(tmp_path):
    """A run whose odometry changes frame id mid-run (one layout no longer) is decoded message by
    message, to the same values as the whole-topic path."""
    from ftx8_interfaces_py.bag.series import run_log
    from ftx8_interfaces_py.cdr import odom_cdr
    a, b = tmp_path / "a", tmp_path / "b"
    log = run_signals("yb", n=51)
    write_run_bag(a, log)
    ref = run_log(open_bag(a))
    src = open_bag(a)
    with BagWriter(b) as w:
        for name, info in src.topics.items():
            w.add_topic(name, info.type, info.offered_qos_profiles)
        for k, (topic, t, pt, data) in enumerate(src.messages()):
            if topic == tp.ODOM and k % 2:
                d = dict(zip(("t", "v"), __import__("ftx8_interfaces_py.cdr", fromlist=["x"]).odom_from_cdr(data)))
                v = d["v"]
                data = odom_cdr(d["t"], v[:3], v[3:7], v[7:10], v[10:13]).replace(b"ned\0", b"NED\0", 1)
            w.write(topic, data, t, pt)
    assert open_bag(b).topic_data([tp.ODOM])[tp.ODOM].rows is not None  # same length, another layout
    got = run_log(open_bag(b))
    for key in ref:
        assert np.array_equal(got[key], ref[key]), key


def test_run_log_needs_no_rclpy(tmp_path):
    """plot.py --paper's bag -> log conversion decodes with the raw-CDR codecs: rclpy blocked, the
    same arrays."""
    import subprocess
    import sys
    from ftx8_interfaces_py.bag.series import run_log
    path = tmp_path / "run"
    write_run_bag(path, run_signals("yb", n=51))
    np.savez(tmp_path / "ref.npz", **run_log(open_bag(path)))
    code = ("import sys, numpy as np\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'rclpy' or name.startswith('rclpy.'):\n"
            "            raise ImportError('rclpy is blocked')\n"
            "sys.meta_path.insert(0, Block())\n"
            "from ftx8_interfaces_py.bag import open_bag\n"
            "from ftx8_interfaces_py.bag.series import run_log\n"
            f"got = run_log(open_bag({str(path)!r}))\n"
            f"ref = np.load({str(tmp_path / 'ref.npz')!r})\n"
            "assert sorted(got) == sorted(ref.files) and all(np.array_equal(got[k], ref[k]) for k in got)\n"
            "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout + r.stderr


def _slow_field_series(monkeypatch, bag, topic, field, x):
    from ftx8_interfaces_py.bag import series
    with monkeypatch.context() as m:
        m.setattr(series, "_columns", lambda *a: None)
        return series.field_series(bag, topic, field, x)


@pytest.mark.parametrize("x", ["auto", "log", "stamp"])
def test_field_columns_equal_the_message_by_message_series(tmp_path, monkeypatch, x):
    """plot.py's fields read as columns of the topic's bytes (bag/layout.py) = decoded message by
    message: times, values (bit for bit) and labels; whole sub-messages, arrays, named elements of a
    labelled array, and a JointState whose names change length (decoded message by message)."""
    from sensor_msgs.msg import JointState
    from rclpy.serialization import serialize_message
    from ftx8_interfaces_py.bag import series
    path = tmp_path / "run"
    write_run_bag(path, run_signals("yb", n=61))
    bag = open_bag(path)
    specs = [(tp.ODOM, "pose.pose.position.z"), (tp.ODOM, "pose"), (tp.ODOM, "header.stamp"),
             (tp.CONTACT_FORCE, "wrench.force"), (tp.SETPOINT_POSE, "pose.orientation.w")]
    if x != "stamp":
        specs += [(tp.CONTACT_STATE, "a_n_y"), (tp.CONTACT_STATE, "s"), (tp.CONTACT_STATE, "t"),
                  (tp.CONTACT_STATE, "data"), (tp.CONTACT_STATE, "layout.dim[0].size")]
    for topic, field in specs:
        fast = series._columns(bag, topic, field, x)
        slow = _slow_field_series(monkeypatch, bag, topic, field, x)
        assert fast is not None, (topic, field)
        assert fast[0].tolist() == slow[0].tolist() and fast[1].tolist() == slow[1].tolist(), (topic, field)
        assert fast[2] == slow[2] and fast[1].dtype == slow[1].dtype, (topic, field)
    var = tmp_path / "var"
    with BagWriter(var) as w:
        w.add_topic(tp.ROTOR_SPEED, tp.TOPIC_TYPES[tp.ROTOR_SPEED], [QOS])
        for k in range(20):
            j = JointState()
            j.header.stamp.sec = k
            j.name = ["r" * (1 + k % 3)]
            j.velocity = [float(k)]
            w.write(tp.ROTOR_SPEED, serialize_message(j), 10**9 * k)
    bag = open_bag(var)
    assert series._columns(bag, tp.ROTOR_SPEED, "velocity", x) is None
    t, v, labels = series.field_series(bag, tp.ROTOR_SPEED, "velocity", x)
    assert t.tolist() == [float(k) if x != "log" else 10**9 * k * 1e-9 for k in range(20)]
    assert v[:, 0].tolist() == [float(k) for k in range(20)]


@pytest.mark.parametrize("chunk_size", [300, 1 << 20])
def test_batches_are_the_messages(tmp_path, chunk_size):
    """BagReader.batches (what play.py's read-ahead process sends) = messages(), in order."""
    path = tmp_path / "b"
    _overlapping_bag(path, 1500, chunk_size)
    bag = open_bag(path)
    for topics in (None, [tp.ODOM, "/other"]):
        names = topics or sorted(bag.topics)
        got = []
        for idx, log, pub, blob, ends in bag.batches(topics, size=100):
            starts = np.r_[0, ends[:-1]]
            got += [(names[i], t, p, blob[a:b]) for i, t, p, a, b in
                    zip(idx.tolist(), log.tolist(), pub.tolist(), starts.tolist(), ends.tolist())]
        assert got == list(bag.messages(topics))
