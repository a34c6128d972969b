"""The reference reading of a bag: every message through the ``mcap`` package's own reader
(``iter_messages(log_time_order=True)``, file by file), what ``BagReader.messages`` read before it
went through the indexes; and the check that both give the same, topic by topic and all together."""
from __future__ import annotations

from mcap.reader import make_reader

from ftx8_interfaces_py.bag import open_bag


def mcap_messages(bag, topics=None) -> list:
    """``(topic, log_time, publish_time, data)`` of ``bag`` (a :class:`BagReader`) through ``mcap``."""
    out = []
    for f in bag.files:
        with open(f, "rb") as fh:
            for _sc, ch, m in make_reader(fh).iter_messages(topics=topics, log_time_order=True):
                out.append((ch.topic, m.log_time, m.publish_time, m.data))
    return out


def assert_reads_as_mcap(path) -> int:
    """``open_bag(path).messages()`` = the ``mcap`` reader's messages, for all topics at once and for
    each topic alone, and ``raw`` = each topic's messages; returns the number of messages compared."""
    bag = open_bag(path)
    want = mcap_messages(bag)
    got = list(bag.messages())
    assert len(got) == len(want) == bag.message_count
    assert got == want
    for topic in bag.topics:
        one = mcap_messages(bag, [topic])
        assert list(bag.messages([topic])) == one, topic
        log, pub, data = bag.raw(topic)
        assert (log.tolist(), pub.tolist(), data) == ([m[1] for m in one], [m[2] for m in one],
                                                      [m[3] for m in one]), topic
    return len(got)
