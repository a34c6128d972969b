"""Topic names in a namespace: relative names and their canonical forms."""
from __future__ import annotations

import pytest

from ftx8_interfaces_py import topics as tp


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
