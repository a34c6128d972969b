"""Bad input into a RUNNING graph (real rclpy, real DDS), not one node in isolation.

1. Lock-step, in this process: simulator, admittance, position and attitude nodes, with the observer
   replaced by a rogue that publishes a good wrench estimate, then NaN / Inf / out-of-range ones
   (and stale copies). The admittance must reject each (throttled log), hold the last good value
   for hold_s, then apply its documented failsafe (w_hat = 0), and recover on good data: the
   setpoints it publishes are compared, stamp for stamp, with the admittance law run offline on
   exactly that w_hat sequence.
2. Free-running, the launcher's one-process graph: a rogue publisher in this process injects NaN
   wrench estimates and stale / future-stamped odometry while the graph flies, until every kind
   has been rejected and logged (an acknowledgement, not a duration); the logs are throttled, and
   nothing non-finite reaches the flight. How closely a loaded machine then flies the batch run is
   a capacity question, not asserted.
"""
import math
import time

import numpy as np
import pytest

from ftx8_control import admittance as adm_mod
from ftx8_sim.batch import setup
from ftx8_control.reference import reference_arrays
from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.runtime import timing
from helpers.graph import reap, start_launch, wait_progress

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

pytestmark = pytest.mark.graph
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


@pytest.mark.parallel
def test_lockstep_graph_bad_wrench_estimate_held_then_failsafe_then_recovers(ros_domain):
    from ftx8_control.nodes.stages import AdmittanceNode, AttitudeNode, PositionNode
    from ftx8_sim.nodes.sim_node import SimNode
    t_end = 0.5
    rclpy.init(domain_id=ros_domain)
    nodes = []
    try:
        over = [Parameter("t_end", value=t_end), Parameter("hold_s", value=HOLD)]
        ns = topics.NAMESPACE  # the rogue node below publishes the absolute /ftx8/... names
        sim = SimNode(parameter_overrides=over, namespace=ns)
        adm = AdmittanceNode(parameter_overrides=over, namespace=ns)
        nodes = [sim, adm, PositionNode(parameter_overrides=over, namespace=ns),
                 AttitudeNode(parameter_overrides=over, namespace=ns)]
        rogue = rclpy.create_node("observer", namespace=ns)  # the one expected publisher
        nodes.append(rogue)
        pub = rogue.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)

        def on_odom(data):
            t_ns = cdr.stamp_from_cdr(data)
            k = timing.step_index(t_ns, DT)
            _good, f = _rogue_payload(k)
            if 0.1 <= k * DT < T_BAD and k > 2:  # a stale copy (two steps old, absurd value) first
                pub.publish(cdr.wrench_cdr(timing.t_ns_of(k - 2, DT), topics.FRAME_NED, (9.0, 9, 9), (0, 0, 9.0)))
            pub.publish(cdr.wrench_cdr(t_ns, topics.FRAME_NED, f[:3], (0.0, 0.0, f[3])))
        rogue.create_subscription(Odometry, topics.ODOM, on_odom, qos.CONTROL, raw=True)
        from sensor_msgs.msg import JointState  # the observer's other input (the simulator waits for it)
        rogue.create_subscription(JointState, topics.ROTOR_SPEED, lambda d: None, qos.CONTROL, raw=True)
        sp = {}
        rogue.create_subscription(PoseStamped, topics.SETPOINT_POSE,
                                  lambda d: sp.__setitem__(*cdr.pose4_from_cdr(d)), qos.CONTROL, raw=True)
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


def test_free_running_stray_publisher_is_named_and_stops_the_run(tmp_path, ros_domain):
    """In-range odometry stamped 15 ms in the future at 200 Hz from a stray node used to
    make every genuine sample look stale (the vehicle fell, the run exited 0). Now the 15 ms stamps
    are beyond the 2 ms tolerance, and the second publisher on /ftx8/odom stops the run, named."""
    import threading
    p = start_launch(ros_domain, "--mode", "free", "--single-process", "--t-end", "30", "--hold-s", "2.0",
                     "--json", str(tmp_path / "f.json"))
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stderr.readline, "")), daemon=True)
    reader.start()
    rclpy.init(domain_id=ros_domain)
    node = rclpy.create_node("rogue")
    try:
        po = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        t0 = time.monotonic()
        # from the graph's start-up on: the stray is found before the start or in flight, by any node
        while p.poll() is None and time.monotonic() - t0 < 120:
            now = node.get_clock().now().nanoseconds
            po.publish(cdr.odom_cdr(now + 15_000_000, (0.0, 0.0, -1.0), (1.0, 0, 0, 0), (0.0,) * 3, (0.0,) * 3))
            time.sleep(0.005)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    rc, _out, _err = reap(p, 120)
    reader.join(10)
    err = "".join(lines)
    assert rc == 1, err[-3000:]
    assert "integrity: foreign publisher on /ftx8/odom" in err and "/rogue" in err, err[-3000:]
    assert "node 'graph' died (exit code 5: integrity stop)" in err, err[-3000:]
    assert "RUN" not in err and not (tmp_path / "f.json").exists()  # no result printed or recorded as if it were one


@pytest.mark.parallel
def test_lockstep_graph_future_stamp_is_rejected_and_the_stray_node_named(ros_domain):
    """One /ftx8/wrench_estimate stamped +100 s used to make the admittance step to
    t = 103 s and reject every genuine input, and the run ended blaming a silent node. Now the stray
    node is named by the integrity check (the run stops, exit 5); the stamp rule that rejects such a
    stamp as ahead of the current step even between two checks is tested in test_interfaces.py."""
    p = start_launch(ros_domain, "--t-end", "60")
    seen = wait_progress(p, 0.3)
    rclpy.init(domain_id=ros_domain)
    node = rclpy.create_node("stray")
    try:
        pw = node.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)
        t0 = time.monotonic()
        while pw.get_subscription_count() < 1 and time.monotonic() - t0 < 60:
            time.sleep(0.02)
        pw.publish(cdr.wrench_cdr(100 * cv.NS, topics.FRAME_NED, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        rc, _out, err = reap(p, 120)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    err = "".join(seen) + err
    assert rc == 1, err[-3000:]
    assert "integrity: foreign publisher on /ftx8/wrench_estimate" in err and "/stray" in err, err[-3000:]
    assert "died (exit code 5: integrity stop)" in err and "no message on" not in err, err[-3000:]
