"""Bad input into running nodes (real rclpy + DDS): NaN/Inf/out-of-range/stale messages are rejected,
the last good value is held for hold_s, then the documented failsafe applies; nothing NaN goes out."""
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402

from ftx8_sim.batch import measure, setup  # noqa: E402
from ftx8_control.nodes.stages import PositionNode  # noqa: E402
from ftx8_interfaces_py import conversions as cv, qos, topics
from ftx8_interfaces_py.runtime import timing  # noqa: E402
from ftx8_sim import plant  # noqa: E402

DT = 0.001
pytestmark = pytest.mark.graph


@pytest.fixture()
def graph(ros_domain):
    rclpy.init(domain_id=ros_domain)
    from rclpy.executors import SingleThreadedExecutor
    node = PositionNode(parameter_overrides=[Parameter("hold_s", value=0.005)], namespace=topics.NAMESPACE)
    drv = rclpy.create_node("robustness_driver")  # the plant side (any one publisher of odom/rotor_speed)
    # the setpoint comes from the node the graph expects to publish it (the integrity check)
    adm = rclpy.create_node(topics.NODE_ADMITTANCE, namespace=topics.NAMESPACE)
    from geometry_msgs.msg import AccelStamped, PoseStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    got = {}
    drv.create_subscription(AccelStamped, topics.ACCEL_CMD, lambda m: got.__setitem__(*cv.accel3_arrays(m)),
                            qos.CONTROL)
    pubs = dict(odom=drv.create_publisher(Odometry, topics.ODOM, qos.CONTROL),
                w=drv.create_publisher(JointState, topics.ROTOR_SPEED, qos.CONTROL),
                sp=adm.create_publisher(PoseStamped, topics.SETPOINT_POSE, qos.CONTROL))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(drv)
    ex.add_node(adm)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10 and not (pubs["odom"].get_subscription_count() and
                                               drv.count_publishers(topics.ACCEL_CMD)):
        ex.spin_once(timeout_sec=0.05)
    yield node, pubs, got, ex
    assert node.stop_code is None, "the position node stopped (integrity or error)"
    node.destroy_node()
    drv.destroy_node()
    adm.destroy_node()
    rclpy.try_shutdown()


def _send_step(pubs, ex, got, k, x, p_override=None):
    t_ns = timing.t_ns_of(k, DT)
    p = x.p_n if p_override is None else p_override
    pubs["sp"].publish(cv.pose4_msg(t_ns, [0.5, 0.0, 0.0, 0.0]))  # 0.5 m away: a_cmd != 0
    pubs["w"].publish(cv.rotor_msg(t_ns, x.w))
    pubs["odom"].publish(cv.odom_msg(t_ns, p, x.q, x.v_b, x.omega_b))
    t0 = time.monotonic()
    while t_ns not in got and time.monotonic() - t0 < 5:
        ex.spin_once(timeout_sec=0.05)
    assert t_ns in got, f"no accel_cmd for step {k}"
    return got[t_ns]


def test_nan_inf_range_and_stale_odometry_are_rejected_held_then_failsafe(graph):
    node, pubs, got, ex = graph
    sc, pp, _ = setup("yb", "aa", 1.0)
    x = plant.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    good = [_send_step(pubs, ex, got, k, x) for k in range(3)]
    assert all(np.all(np.isfinite(a)) for a in good)
    guard = node.in_guards[topics.ODOM]
    # bad samples within hold_s = 5 ms: rejected, last good held, output finite and not the failsafe
    for k, bad in ((3, [np.nan, 0, 0]), (4, [np.inf, 0, 0]), (5, [1e6, 0, 0])):
        a = _send_step(pubs, ex, got, k, x, p_override=np.array(bad, float))
        assert np.all(np.isfinite(a)) and not np.array_equal(a, np.zeros(3))  # held, not failsafe
    assert guard.rejected == 3 and "outside" in guard.last_reason
    # keep sending NaN: beyond hold_s the documented failsafe a_cmd = 0 applies
    for k in range(6, 14):
        a = _send_step(pubs, ex, got, k, x, p_override=np.array([np.nan, 0, 0]))
    assert np.array_equal(a, np.zeros(3)) and node.failsafe_count > 0
    # a good sample again: recovers
    a = _send_step(pubs, ex, got, 14, x)
    assert np.all(np.isfinite(a)) and not np.array_equal(a, np.zeros(3))
    # a stale (older) sample is rejected by the guard
    assert not guard.offer(timing.t_ns_of(2, DT), np.r_[x.p_n, x.q, x.v_b, x.omega_b])
    assert "stale" in guard.last_reason
