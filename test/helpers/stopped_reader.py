"""Processes of test/graph/test_nonblocking_publish.py (``python -m helpers.stopped_reader ROLE``, the
environment the free-running launcher gives its children: ``transport.nonblocking_env``).

``sub``: a controller's readers of the simulator's topics (the two per-step topics on the
free-running reader QoS, the simulator's status reliable), ``READY`` once matched.
``pub SECONDS``: the simulator's publications at 1 kHz on its writer QoS (two per-step topics, four
telemetry topics every 10th step, the status every 1000th), raw CDR as the node sends them (all of
them rotor-speed messages: the sizes do not matter here); prints ``PUBLISHING`` once its reader matched, then ``RESULT <max loop period in ms> <steps>``.
"""
import sys
import time

import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftx8_interfaces_py import cdr, qos, topics


def sub() -> None:
    n = rclpy.create_node("stopped_reader")
    for tp in (topics.ODOM, topics.ROTOR_SPEED):
        n.create_subscription(JointState, tp, lambda _m: None, qos.control_reader(False), raw=True)
    n.create_subscription(Float64MultiArray, topics.SIM_STATUS, lambda _m: None, qos.TELEMETRY, raw=True)
    print("READY", flush=True)
    rclpy.spin(n)


def pub(seconds: float) -> None:
    n = rclpy.create_node("publisher")
    step = [n.create_publisher(JointState, tp, qos.CONTROL) for tp in (topics.ODOM, topics.ROTOR_SPEED)]
    tele = [n.create_publisher(JointState, f"{topics.ROTOR_SPEED}_t{i}", qos.TELEMETRY) for i in range(4)]
    status = n.create_publisher(Float64MultiArray, topics.SIM_STATUS, qos.TELEMETRY)
    while step[0].get_subscription_count() < 1 or status.get_subscription_count() < 1:
        time.sleep(0.01)
    w = cdr.rotor_cdr(0, [900.0] * 8)
    st = rclpy.serialization.serialize_message(Float64MultiArray(data=[0.0, 1.0, 1.0, 0.0]))
    print("PUBLISHING", flush=True)
    t0 = last = time.perf_counter()
    worst, k = 0.0, 0
    while last - t0 < seconds:
        k += 1
        while time.perf_counter() < t0 + k * 1e-3:
            time.sleep(2e-4)
        step[0].publish(w)
        step[1].publish(w)
        if k % 10 == 0:
            for p in tele:
                p.publish(w)
        if k % 1000 == 0:
            status.publish(st)
        now = time.perf_counter()
        worst, last = max(worst, now - last), now
    print(f"RESULT {worst * 1e3:.1f} {k}", flush=True)


if __name__ == "__main__":
    import rclpy.serialization  # noqa: F401
    rclpy.init()
    try:
        sub() if sys.argv[1] == "sub" else pub(float(sys.argv[2]))
    finally:
        rclpy.try_shutdown()
