"""Bad input into a RUNNING graph (real rclpy, real DDS), not one node in isolation.

1. Lock-step, in this process: simulator, admittance, position and attitude nodes, with the observer
   replaced by a rogue that publishes a good wrench estimate, then NaN / Inf / out-of-range ones
   (and stale copies). The admittance must reject each (throttled log), hold the last good value
   for hold_s, then apply its documented failsafe (w_hat = 0), and recover on good data: the
   setpoints it publishes are compared, stamp for stamp, with the admittance law run offline on
   exactly that w_hat sequence.
2. Free-running, the launcher's one-process graph: a rogue publisher in this process injects NaN
   wrench estimates and stale / future-stamped odometry while the graph flies; every kind is
   rejected and logged and the flight is the same as without the attack.
"""
import json
import math
import re
import os
import time

import numpy as np
import pytest

from ftx8_control import admittance as adm_mod
from ftx8_control.batch import run, setup
from ftx8_control.reference import reference_arrays
from ftx8_interfaces_py import conversions as cv
from ftx8_interfaces_py import qos, timing, topics
from graph_helpers import reap, start_launch

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
DT = 0.001
F_GOOD = (0.5, -0.2, 0.3, 0.01)          # N, N, N, N m: a push the admittance visibly yields to
T_BAD, T_RECOVER, HOLD = 0.2, 0.4, 0.05  # s


def _rogue_payload(k):
    """What the rogue 'observer' publishes for step k: (good?, values)."""
    t = k * DT
    if t < T_BAD or t >= T_RECOVER:
        return True, F_GOOD
    bad = ((math.nan, 0.0, 0.0, 0.0), (0.0, math.inf, 0.0, 0.0), (1e6, 0.0, 0.0, 0.0))[k % 3]
    return False, bad


def test_lockstep_graph_bad_wrench_estimate_held_then_failsafe_then_recovers():
    from ftx8_control.nodes.stages import AdmittanceNode, AttitudeNode, PositionNode
    from ftx8_sim.nodes.sim_node import SimNode
    t_end = 0.5
    rclpy.init(domain_id=62)
    nodes = []
    try:
        over = [Parameter("t_end", value=t_end), Parameter("hold_s", value=HOLD)]
        sim = SimNode(parameter_overrides=over)
        adm = AdmittanceNode(parameter_overrides=over)
        nodes = [sim, adm, PositionNode(parameter_overrides=over), AttitudeNode(parameter_overrides=over)]
        rogue = rclpy.create_node("observer")
        nodes.append(rogue)
        pub = rogue.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)

        def on_odom(data):
            t_ns = cv.stamp_from_cdr(data)
            k = timing.step_index(t_ns, DT)
            _good, f = _rogue_payload(k)
            if 0.1 <= k * DT < T_BAD and k > 2:  # a stale copy (two steps old, absurd value) first
                pub.publish(cv.wrench_cdr(timing.t_ns_of(k - 2, DT), topics.FRAME_NED, (9.0, 9, 9), (0, 0, 9.0)))
            pub.publish(cv.wrench_cdr(t_ns, topics.FRAME_NED, f[:3], (0.0, 0.0, f[3])))
        rogue.create_subscription(Odometry, topics.ODOM, on_odom, qos.CONTROL, raw=True)
        from sensor_msgs.msg import JointState  # the observer's other input (the simulator waits for it)
        rogue.create_subscription(JointState, topics.ROTOR_SPEED, lambda d: None, qos.CONTROL, raw=True)
        sp = {}
        rogue.create_subscription(PoseStamped, topics.SETPOINT_POSE,
                                  lambda d: sp.__setitem__(*cv.pose4_from_cdr(d)), qos.CONTROL, raw=True)
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor()
        for n in nodes:
            ex.add_node(n)
        t0 = time.monotonic()
        while sim.stop_code is None and time.monotonic() - t0 < 90:
            ex.spin_once(timeout_sec=0.05)
        assert sim.stop_code == 0, f"simulator stopped with {sim.stop_code}"
        guard = adm.in_guards[topics.WRENCH_ESTIMATE]
        rejected, failsafe_steps = guard.rejected, adm.failsafe_count
        final_status = guard.status(timing.t_ns_of(int(round(t_end / DT)), DT))
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()

    n = int(round(t_end / DT)) + 1
    ks = range(n)
    bad_steps = [k for k in ks if not _rogue_payload(k)[0]]
    stale = [k for k in ks if 0.1 <= k * DT < T_BAD and k > 2]
    # every bad sample rejected: the bad steps, and each stale copy (older than the step computed last)
    assert rejected == len(bad_steps) + len(stale)
    # failsafe exactly where the last good sample is more than hold_s old (the guard's rule)
    k_good = int(round(T_BAD / DT)) - 1
    expect_fs = [k for k in bad_steps if (timing.t_ns_of(k, DT) - timing.t_ns_of(k_good, DT)) * 1e-9 > HOLD]
    assert failsafe_steps == len(expect_fs) > 0
    assert final_status == timing.FRESH  # recovered on good data
    # the setpoints: the admittance law on w_hat = F_GOOD, held F_GOOD, then 0 (failsafe), then F_GOOD
    sc, _pp, cp = setup("yb", "aa", 1.0, t_end=t_end)
    r0, rd0, _ = reference_arrays(0.0, sc)
    st = adm_mod.aa_init(cp.aa, cp.fa, r0, rd0, DT)
    fs = set(expect_fs)
    assert len(sp) == n
    for k in ks:
        w = np.zeros(4) if k in fs else np.array(F_GOOD)
        r, rd, rdd = reference_arrays(k * DT, sc)
        st, a = adm_mod.aa_step(st, adm_mod.AdmittanceInputs(r, rd, rdd, w), cp.aa, DT)
        got = sp[timing.t_ns_of(k, DT)]
        assert all(map(math.isfinite, got)), k
        np.testing.assert_allclose(got, a.q_sp, rtol=1e-12, atol=1e-15, err_msg=f"step {k}")


def test_free_running_graph_rejects_injected_nan_stale_and_future_messages(tmp_path):
    domain, t_end = 63, 6.0  # long enough for this process to discover the graph while it flies
    # --hold-s 0.5: on a loaded 2-core CI machine a Python process can stall for a few hundred ms;
    # the default 0.1 s hold then ends the free-running flight in failsafe (exit 1) for reasons that
    # have nothing to do with the injected messages this test is about (docs/hardware_bridge.md)
    p = start_launch(domain, "--mode", "free", "--single-process", "--t-end", str(t_end), "--hold-s", "0.5",
                     "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"))
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("rogue")
    try:
        pw = node.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)
        po = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        t0 = time.monotonic()
        while (pw.get_subscription_count() < 1 or po.get_subscription_count() < 3) and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        assert po.get_subscription_count() >= 3, "graph did not come up"
        t1 = time.monotonic()
        while time.monotonic() - t1 < 1.0:  # 1 s of attack at ~100 Hz
            now = node.get_clock().now().nanoseconds
            pw.publish(cv.wrench_cdr(now, topics.FRAME_NED, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)))
            po.publish(cv.odom_cdr(now - 2 * cv.NS, (5.0, 5.0, 5.0), (1.0, 0, 0, 0), (0.0,) * 3, (0.0,) * 3))
            po.publish(cv.odom_cdr(now + 10 * cv.NS, (-5.0, 0, 0), (1.0, 0, 0, 0), (0.0,) * 3, (0.0,) * 3))
            time.sleep(0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if p.poll() is not None:
        rc, out, err = reap(p, 30)
        raise AssertionError(f"the graph had finished (exit {rc}) before the attack ended: {err[-3000:]}")
    rc, out, err = reap(p, 90)
    assert rc == 0, err[-3000:]
    assert "/ftx8/wrench_estimate: rejected (non-finite" in err, err[-3000:]
    assert "/ftx8/odom: rejected (stale stamp" in err
    assert re.search(r"/ftx8/odom: rejected \(stamp (9\.9|10\.)\d* s in the future", err), err[-3000:]
    # throttled: one line per kind of rejection and node per second, not one per message (~200/s)
    assert err.count("/ftx8/wrench_estimate: rejected (non-finite") <= 2
    g = np.load(tmp_path / "f.npz")
    _, b = run("yb", "aa", 1.0, log=True, t_end=t_end)
    q_sp = g["q_sp"]
    first = int(np.argmax(np.all(np.isfinite(q_sp), axis=1)))  # NaN = no setpoint received yet
    assert first * DT < 0.5 and np.all(np.isfinite(q_sp[first:])) and np.all(np.isfinite(g["p_n"]))
    # no input reached failsafe, and the flight stayed the batch run's within free-running jitter
    # (about 2 cm without an attack; the flood itself costs CPU, so timers run late). Accepting the
    # stale (5 m away) or future-stamped odometry, or passing NaN on, would be metres or a failsafe.
    assert "failsafe" not in err
    assert np.max(np.abs(g["p_n"] - b["p_n"])) < 0.15
    rec = json.loads((tmp_path / "f.json").read_text())
    assert rec["sim_s"] / rec["wall_s"] > 0.8
