"""launch.py --record --scene on real DDS: the Foxglove 3D scene and the named internal states are in the bag."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PUBLISHER = (ROOT / "test" / "graph" / "test_foxglove.py").read_text().split('PUBLISHER = r"""')[1].split('"""')[0]
# here the recorder runs first: the publisher waits (60 s at most) until the recorder's readers of the
# two topics the test reads are matched before it says READY. Under load, one writer of the same
# process matched seconds after another, and the test's 3 s of publishing could end before it did
MATCHED_FIRST = """
_t0 = time.monotonic()
while (min(pubs[t].get_subscription_count() for t in (topics.ODOM, topics.ADMITTANCE_STATE)) < 1
       and time.monotonic() - _t0 < 60):
    time.sleep(0.05)
print("READY", flush=True)
"""
assert 'print("READY", flush=True)' in PUBLISHER
PUBLISHER_AFTER_RECORDER = PUBLISHER.replace('print("READY", flush=True)', MATCHED_FIRST, 1)


@pytest.mark.graph
@pytest.mark.parallel
def test_record_scene_writes_scene_and_named_states_into_the_bag(ros_domain, tmp_path):
    import os
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    bag = tmp_path / "bag"
    rec = subprocess.Popen([sys.executable, str(ROOT / "scripts/record.py"), "--all", "--scene", "-o", str(bag)],
                           env=env, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    pub = None
    try:
        t0 = time.monotonic()
        while "writing" not in (rec.stderr.readline() or "") and time.monotonic() - t0 < 60:
            pass
        pub = subprocess.Popen([sys.executable, "-c", PUBLISHER_AFTER_RECORDER], env=env, stdout=subprocess.PIPE,
                               text=True, cwd=ROOT)
        assert pub.stdout.readline().strip() == "READY"
        time.sleep(3.0)  # 3 s of a 100 Hz publisher: some hundred messages (the test counts what arrived)
    finally:
        if pub is not None:
            pub.terminate()
            pub.wait(timeout=20)
        rec.terminate()
        assert rec.wait(timeout=60) == 0
    from mcap.reader import make_reader
    with open(next(bag.glob("*.mcap")), "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        chans = {c.topic: c for c in summ.channels.values()}
        counts = {chans_id: n for chans_id, n in summ.statistics.channel_message_counts.items()}
        by_topic = {c.topic: counts.get(cid, 0) for cid, c in summ.channels.items()}
        assert chans["/ftx8/scene"].message_encoding == "protobuf"
        assert summ.schemas[chans["/ftx8/scene"].schema_id].name == "foxglove.SceneUpdate"
        assert chans["/ftx8/tf"].message_encoding == "protobuf"
        assert chans["/ftx8/admittance/state/named"].message_encoding == "json"
        assert by_topic["/ftx8/scene"] > 0 and by_topic["/ftx8/admittance/state/named"] > 0
        assert by_topic["/ftx8/odom"] > by_topic["/ftx8/scene"]
        for _s, ch, m in r.iter_messages(topics=["/ftx8/admittance/state/named"]):
            assert json.loads(m.data)["K_q1"] == [2.5, 2.25, 2.0, 1.75]
            break
    from ftx8_interfaces_py.bag import info_text, open_bag
    text = info_text(open_bag(bag))  # bag.py info lists the ROS topics; metadata.yaml has no scene
    assert "/ftx8/odom" in text
    meta = (bag / "metadata.yaml").read_text()
    assert "/ftx8/odom" in meta and "/ftx8/scene" not in meta
