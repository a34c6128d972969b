"""The raw-CDR fast path of the node graph (cdr.*_cdr / cdr.*_from_cdr) against rclpy's own
serializer: our bytes deserialise to the message the object writers build, and our decoders read
what rclpy serialises, including foreign frame ids / name lists of other lengths."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import topics

RNG = np.random.default_rng(7)
T_NS = 12 * cv.NS + 345_678_901


def _same(a, b):
    """Deserialised messages equal field by field (numpy array fields compared as lists)."""
    assert type(a) is type(b)
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, "get_fields_and_field_types"):
            _same(x, y)
        else:
            assert list(x) == list(y) if hasattr(x, "__len__") and not isinstance(x, str) else x == y, name


def test_clock():
    m = deserialize_message(cdr.clock_cdr(T_NS), Clock)
    assert cv.stamp_ns(m.clock) == T_NS


def test_odometry_both_ways():
    p, v, w = RNG.normal(size=3), RNG.normal(size=3), RNG.normal(size=3)
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    ours = deserialize_message(cdr.odom_cdr(T_NS, p, q, v, w), Odometry)
    _same(ours, cv.odom_msg(T_NS, p, q, v, w))
    t, vals = cdr.odom_from_cdr(serialize_message(cv.odom_msg(T_NS, p, q, v, w)))
    assert t == T_NS and vals == tuple(np.r_[p, q, v, w])
    foreign = cv.odom_msg(T_NS, p, q, v, w)
    foreign.header.frame_id, foreign.child_frame_id = "map", "a_much_longer_child_frame_name"
    assert cdr.odom_from_cdr(serialize_message(foreign))[1] == tuple(np.r_[p, q, v, w])


@pytest.mark.parametrize("names,n_pos", [(list(topics.ROTOR_NAMES), 0), (["a", "bb", "ccc"], 3), ([], 1)])
def test_joint_state_both_ways(names, n_pos):
    w = RNG.uniform(300, 1800, size=8)
    _same(deserialize_message(cdr.rotor_cdr(T_NS, w), JointState), cv.rotor_msg(T_NS, w))
    m = JointState(name=names, position=list(RNG.normal(size=n_pos)), velocity=list(w[:5]), effort=[1.0])
    m.header.stamp = cv.stamp(T_NS)
    assert cdr.rotor_from_cdr(serialize_message(m)) == (T_NS, tuple(w[:5]))


def test_wrench_pose_accel_both_ways():
    f, tau = RNG.normal(size=3), RNG.normal(size=3)
    for frame in (topics.FRAME_NED, topics.FRAME_BODY, "x"):
        _same(deserialize_message(cdr.wrench_cdr(T_NS, frame, f, tau), WrenchStamped),
              cv.wrench_msg(T_NS, frame, f, tau))
        m = cv.wrench_msg(T_NS, frame, f, tau)
        assert cdr.wrench4_from_cdr(serialize_message(m)) == (T_NS, (f[0], f[1], f[2], tau[2]))
    for psi in (0.0, 0.3, -2.9, math.pi, 1e-17):
        q4 = np.r_[RNG.normal(size=3), psi]
        _same(deserialize_message(cdr.pose4_cdr(T_NS, q4), PoseStamped), cv.pose4_msg(T_NS, q4))
        t, back = cdr.pose4_from_cdr(serialize_message(cv.pose4_msg(T_NS, q4)))
        assert t == T_NS and back == tuple(q4)  # yaw bit for bit (graph == batch needs it)
    a = RNG.normal(size=3)
    _same(deserialize_message(cdr.accel3_cdr(T_NS, a), AccelStamped), cv.accel3_msg(T_NS, a))
    q4 = RNG.normal(size=4)
    _same(deserialize_message(cdr.twist4_cdr(T_NS, q4), TwistStamped), cv.twist4_msg(T_NS, q4))
    _same(deserialize_message(cdr.accel4_cdr(T_NS, q4), AccelStamped), cv.accel4_msg(T_NS, q4))
    assert cdr.accel3_from_cdr(serialize_message(cv.accel3_msg(T_NS, a))) == (T_NS, tuple(a))


@pytest.mark.parametrize("n", [1, 2, 7])
def test_labelled_array(n):
    labels = [f"x{i}" * (i + 1) for i in range(n)]
    vals = RNG.normal(size=n)
    m = deserialize_message(cdr.LabelledCdr(labels)(vals), Float64MultiArray)
    assert cv.labelled_dict(m) == dict(zip(labels, vals.tolist()))
    with pytest.raises(ValueError):
        cdr.LabelledCdr(labels)(np.zeros(n + 1))
    # and the decoder reads ours and rclpy's (the object writer's) bytes alike
    assert cdr.labelled_from_cdr(cdr.LabelledCdr(labels)(vals)) == (tuple(labels), tuple(vals.tolist()))
    assert cdr.labelled_from_cdr(serialize_message(cv.labelled_msg(labels, vals))) == (
        tuple(labels), tuple(vals.tolist()))


def test_truncated_or_garbage_raises_cdr_error():
    good = cdr.odom_cdr(T_NS, [0] * 3, [1, 0, 0, 0], [0] * 3, [0] * 3)
    lab = cdr.LabelledCdr(("t", "K_q1[0]"))((1.0, 2.0))
    with pytest.raises(cdr.CdrError):
        cdr.labelled_from_cdr(lab[:-4])
    for bad in (good[:60], good[:-8], b"", b"\0\1\0\0\xff\xff\xff\xff" * 4):
        with pytest.raises(cdr.CdrError):
            cdr.odom_from_cdr(bad)
    with pytest.raises(cdr.CdrError):
        cdr.rotor_from_cdr(cdr.rotor_cdr(T_NS, np.ones(8))[:80])
    with pytest.raises(cdr.CdrError):
        cdr.pose4_from_cdr(b"\0\1\0\0")
