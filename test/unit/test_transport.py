"""No free-running publication may wait for a reader: the transport every free-running node process
gets (ftx8_interfaces_py.runtime.transport; the publisher's loop with a stopped reader is measured
in test/graph/test_nonblocking_publish.py)."""
import xml.etree.ElementTree as ET

from ftx8_interfaces_py.runtime.transport import PROFILE_ENV, PROFILE_XML, nonblocking_env
from ftx8_sim.launcher.supervise import child_env

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_is_udp_only_on_this_host_with_non_blocking_sends():
    root = ET.fromstring(PROFILE_XML)
    (t,) = root.findall(".//f:transport_descriptor", NS)
    assert t.find("f:type", NS).text == "UDPv4" and t.find("f:non_blocking_send", NS).text == "true"
    assert [a.text for a in t.findall("f:interfaceWhiteList/f:address", NS)] == ["127.0.0.1"]
    (p,) = root.findall(".//f:participant", NS)
    assert p.get("is_default_profile") == "true"
    assert p.find("f:rtps/f:useBuiltinTransports", NS).text == "false"
    assert {a.text for a in p.findall(".//f:address", NS)} == {"127.0.0.1"}


def test_free_running_children_get_the_profile_and_lockstep_ones_the_default(tmp_path, monkeypatch):
    monkeypatch.setattr("ftx8_sim.launcher.supervise.default_profile_dir", lambda: tmp_path)
    free = child_env({"PATH": "/bin"}, 17, "free")
    assert free[PROFILE_ENV] == str(tmp_path / "ftx8_nonblocking.xml")
    assert (tmp_path / "ftx8_nonblocking.xml").read_text() == PROFILE_XML
    assert free["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"   # so that rmw_fastrtps applies it
    assert free["ROS_DOMAIN_ID"] == "17" and free["PATH"] == "/bin"
    lock = child_env({"PATH": "/bin"}, 17, "lockstep")
    assert PROFILE_ENV not in lock and lock["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_a_profile_or_rmw_the_user_chose_is_kept(tmp_path):
    mine = {PROFILE_ENV: "/etc/my.xml", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert nonblocking_env(mine, tmp_path) == mine
    other = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert nonblocking_env(other, tmp_path) == other and not list(tmp_path.iterdir())


def test_the_bridge_template_sets_it_for_itself_before_rclpy_starts(monkeypatch, tmp_path):
    import ftx8_control.nodes.bridge_template as bt
    for k in (PROFILE_ENV, "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
        monkeypatch.setenv(k, "-")   # recorded, so that the test's changes are undone
        monkeypatch.delenv(k)
    monkeypatch.setattr(bt, "default_profile_dir", lambda: tmp_path)
    seen = {}

    def fake_run_nodes(factories, args=None):
        import os
        seen.update({k: os.environ.get(k) for k in (PROFILE_ENV, "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        return 0
    monkeypatch.setattr(bt, "run_nodes", fake_run_nodes)
    try:
        bt.main([])
    except SystemExit as exc:
        assert exc.code == 0
    assert seen == {PROFILE_ENV: str(tmp_path / "ftx8_nonblocking.xml"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}
