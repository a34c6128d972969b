"""The hardware-bridge template node with the simulator's plant as its vehicle
(``ftx8_sim.nodes.plant_io.PlantIO``, the plug), the four unchanged controller nodes free-running in
one process beside it: nothing is written before the controllers' command stream is good, the
unchanged controllers arm it and fly the plant through it, NaN and out-of-range commands never reach
the vehicle, and when the controllers go silent the loss-of-command reaction runs once and writing
stops. What is asserted holds at any speed (the waits are for events, bounded only against a broken
graph)."""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ftx8_control.bridge import ARMED, LOST, WAITING

W_MAX = 1774.0


@pytest.mark.graph
def test_template_flies_the_plant_with_the_unchanged_controllers(ros_domain):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from ftx8_control.nodes.bridge_template import BridgeTemplateNode
    from ftx8_interfaces_py import conversions as cv
    from ftx8_interfaces_py import cdr
    from ftx8_interfaces_py import qos, topics
    from ftx8_sim.nodes.plant_io import PlantIO
    from helpers.graph import ROOT, env_for

    rclpy.init(domain_id=ros_domain)
    io = PlantIO()
    br = BridgeTemplateNode(io=io, namespace="ftx8", parameter_overrides=[
        Parameter("mode", value="free"), Parameter("arm_on_start", value=True), Parameter("hold_s", value=1.0)])
    rogue = rclpy.create_node("rogue", namespace="ftx8")
    pub = rogue.create_publisher(JointState, topics.relative(topics.ROTOR_CMD), qos.CONTROL)
    from std_msgs.msg import Header
    starts = []
    rogue.create_subscription(Header, topics.relative(topics.RUN_START), lambda m: starts.append(cv.run_start_of(m)),
                              qos.LATCHED)
    ex = SingleThreadedExecutor()
    ex.add_node(br)
    ex.add_node(rogue)
    proc = None

    def spin_until(cond, what, limit=90.0):
        t0 = time.monotonic()
        while not cond():
            ex.spin_once(timeout_sec=0.005)
            assert time.monotonic() - t0 < limit, f"{what}: not within {limit} s (state {br.core.state})"

    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.5:  # the vehicle alone: measurements out, nothing written
            ex.spin_once(timeout_sec=0.005)
        assert io.reads > 0 and io.writes == 0 and br.core.state == WAITING
        proc = subprocess.Popen([sys.executable, "-m", "ftx8_control.nodes.stages", "controllers", "--ros-args",
                                 "-r", "__ns:=/ftx8", "-p", "mode:=free", "-p", "hold_s:=2.0"],
                                env=env_for(ros_domain), cwd=str(ROOT), stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        spin_until(lambda: io.writes > 200, "controllers flying the plant through the bridge")
        assert io.first_write_ns >= io.armed_ns and br.core.state == ARMED
        spin_until(lambda: starts, "the run start announced")
        assert starts == [(br.core.armed_ns, topics.NODE_BRIDGE)]   # once, at the first arming
        # NaN and out-of-range commands in the stream: rejected, never written
        rej0 = br.core.guard.rejected
        for w in (math.nan, W_MAX * 2):
            for _ in range(5):
                pub.publish(cdr.rotor_cdr(time.time_ns(), [w] * 8))
                ex.spin_once(timeout_sec=0.002)
        spin_until(lambda: br.core.guard.rejected >= rej0 + 10, "the bad commands rejected", 30)
        assert math.isfinite(io.w_lo) and math.isfinite(io.w_hi) and 0 <= io.w_lo and io.w_hi <= W_MAX
        # the controllers go silent: one loss reaction, then no more writes
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        spin_until(lambda: br.core.state == LOST, "the loss-of-command reaction", 30)
        assert io.lost_ns is not None and not io.armed and br.core.lost_events == 1
        n = io.writes
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.3:
            ex.spin_once(timeout_sec=0.005)
        assert io.writes == n
        assert np.all(np.isfinite(io.x.p_n))
    finally:
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        br.destroy_node()
        rogue.destroy_node()
        rclpy.try_shutdown()
