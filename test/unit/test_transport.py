"""No free-running publication may wait for a reader: the transport every free-running node process
gets (ftx8_interfaces_py.runtime.transport; the publisher's loop with a stopped reader is measured
in test/graph/test_nonblocking_publish.py)."""
from ftx8_interfaces_py.runtime.transport import NONBLOCKING_TRANSPORT_ENV, nonblocking_env
from ftx8_sim.launcher.supervise import child_env


def test_free_running_children_talk_over_udp_only_and_lockstep_ones_keep_the_default():
    free = child_env({"PATH": "/bin"}, 17, "free")
    assert free["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4" and free["ROS_DOMAIN_ID"] == "17"
    assert free["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and free["PATH"] == "/bin"
    lock = child_env({"PATH": "/bin"}, 17, "lockstep")
    assert "FASTDDS_BUILTIN_TRANSPORTS" not in lock and lock["ROS_DOMAIN_ID"] == "17"


def test_a_transport_the_user_chose_is_kept():
    assert child_env({"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"}, 3, "free")["FASTDDS_BUILTIN_TRANSPORTS"] == "DEFAULT"
    assert nonblocking_env({}) == NONBLOCKING_TRANSPORT_ENV


def test_the_bridge_template_sets_it_for_itself_before_rclpy_starts(monkeypatch):
    import ftx8_control.nodes.bridge_template as bt
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "-")   # recorded, so the test's change is undone
    monkeypatch.delenv("FASTDDS_BUILTIN_TRANSPORTS")
    seen = {}

    def fake_run_nodes(factories, args=None):
        import os
        seen["transport"] = os.environ.get("FASTDDS_BUILTIN_TRANSPORTS")
        return 0
    monkeypatch.setattr(bt, "run_nodes", fake_run_nodes)
    try:
        bt.main([])
    except SystemExit as exc:
        assert exc.code == 0
    assert seen["transport"] == "UDPv4"
