"""Namespaces: the nodes use relative topic names, so ``launch.py --namespace NS`` (``-r __ns:=/NS``)
moves the whole graph; /clock stays global. The names in ``topics`` are those of the default
namespace /ftx8."""
from __future__ import annotations

import pytest

from ftx8_interfaces_py import topics as tp
from ftx8_interfaces_py.bag import open_bag
from helpers.graph import run_launch


@pytest.mark.graph
@pytest.mark.parallel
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
