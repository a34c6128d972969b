"""Namespaces: the nodes use relative topic names, so ``launch.py --namespace NS`` (``-r __ns:=/NS``)
moves the whole graph; /clock stays global. The names in ``topics`` are those of the default
namespace /ftx8."""
from __future__ import annotations

import pytest

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import open_bag
from helpers.graph import run_launch


@pytest.mark.unit
def test_relative_in_namespace_and_canonical_names():
    assert tp.NAMESPACE == "/ftx8" and tp.ODOM == "/ftx8/odom"
    assert tp.relative(tp.ODOM) == "odom" and tp.relative(tp.CONTACT_FORCE) == "contact/force"
    assert tp.relative(tp.CLOCK) == "/clock" and tp.relative("/other/odom") == "/other/odom"
    for ns in ("uav1", "/uav1", "/uav1/"):
        assert tp.in_namespace(tp.ODOM, ns) == "/uav1/odom"
        assert tp.in_namespace("odom", ns) == "/uav1/odom"
        assert tp.canonical("/uav1/odom", ns) == tp.ODOM
    assert tp.in_namespace(tp.CLOCK, "uav1") == "/clock"
    assert tp.in_namespace(tp.ODOM) == tp.ODOM
    assert tp.in_namespace("odom", "") == "/odom" and tp.canonical("/odom", "/") == tp.ODOM
    assert tp.canonical("/rosout", "/uav1") == "/rosout"
    for t in tp.ALL_TOPICS:
        assert tp.canonical(tp.in_namespace(t, "a/b"), "/a/b") == t


@pytest.mark.graph
def test_launch_namespace_moves_every_topic_but_clock(tmp_path, ros_domain):
    """One short recorded run in /uav1: every ftx8 topic is under /uav1 (none under /ftx8), the
    run finishes (lock-step would time out on any topic left behind) and /clock stays global."""
    bag = tmp_path / "ns"
    rc, out, err = run_launch(ros_domain, "--namespace", "uav1", "--t-end", "0.2", "--single-process",
                              "--record", str(bag), "--quiet", timeout=300)
    assert rc == 0, err[-3000:]
    assert "MAE_a" in out
    names = set(open_bag(bag).topics)
    assert {tp.in_namespace(t, "uav1") for t in tp.ALL_TOPICS} <= names, sorted(names)
    assert not [n for n in names if n.startswith(tp.NAMESPACE + "/")], sorted(names)
    assert tp.CLOCK in names
