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
import re
import time

import numpy as np
import pytest

from ftx8_control import admittance as adm_mod
from ftx8_sim.batch import setup
from ftx8_control.reference import reference_arrays
from ftx8_interfaces_py import cdr, conversions as cv
from ftx8_interfaces_py import qos, timing, topics
from graph_helpers import reap, start_launch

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
        rogue = rclpy.create_node("observer")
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


def test_free_running_graph_rejects_injected_nan_stale_and_future_messages(tmp_path, ros_domain):
    import threading
    t_end = 10.0  # s of flight; the attack ends as soon as every kind is rejected (about 1 s)
    # --hold-s 2: a loaded machine can stall a Python process for a few hundred ms; the default 0.1 s
    # hold then ends the flight in failsafe for reasons unrelated to the injected messages
    p = start_launch(ros_domain, "--mode", "free", "--single-process", "--t-end", str(t_end), "--hold-s", "2.0",
                     "--log", str(tmp_path / "f.npz"), "--json", str(tmp_path / "f.json"))
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stderr.readline, "")), daemon=True)
    reader.start()
    kinds = ("/ftx8/wrench_estimate: rejected (non-finite", "/ftx8/odom: rejected (stale stamp",
             "/ftx8/odom: rejected (stamp ")
    rclpy.init(domain_id=ros_domain)
    node = rclpy.create_node("rogue")
    try:
        pw = node.create_publisher(WrenchStamped, topics.WRENCH_ESTIMATE, qos.CONTROL)
        po = node.create_publisher(Odometry, topics.ODOM, qos.CONTROL)
        t0 = time.monotonic()
        while (pw.get_subscription_count() < 1 or po.get_subscription_count() < 3) and p.poll() is None \
                and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert po.get_subscription_count() >= 3, "graph did not come up: " + "".join(lines[-30:])
        t_attack = time.monotonic()
        while p.poll() is None and not all(any(k in ln for ln in lines) for k in kinds):
            now = node.get_clock().now().nanoseconds
            pw.publish(cdr.wrench_cdr(now, topics.FRAME_NED, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)))
            po.publish(cdr.odom_cdr(now - 2 * cv.NS, (5.0, 5.0, 5.0), (1.0, 0, 0, 0), (0.0,) * 3, (0.0,) * 3))
            po.publish(cdr.odom_cdr(now + 10 * cv.NS, (-5.0, 0, 0), (1.0, 0, 0, 0), (0.0,) * 3, (0.0,) * 3))
            time.sleep(0.01)
        attack_s = time.monotonic() - t_attack
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    rc, _out, _err = reap(p, 120)
    reader.join(10)
    err = "".join(lines)
    assert all(k in err for k in kinds), f"the graph ended (exit {rc}) before rejecting every kind: {err[-3000:]}"
    # the future copies are stamped now + 10 s: a node reads at most 10 s (less by however late it
    # received them, which is the load's business), always more than the 20 ms it tolerates
    ahead = [float(x) for x in re.findall(r"/ftx8/odom: rejected \(stamp (\d+\.\d+) s in the future", err)]
    assert ahead and all(0.02 < x <= 10.001 for x in ahead), (ahead, err[-3000:])
    # throttled: one line per kind of rejection and node per second, not one per message (~100/s)
    assert err.count("/ftx8/wrench_estimate: rejected (non-finite") <= attack_s + 2
    if rc != 0:  # a machine too starved to hold even 2 s: the failsafe must be named
        assert rc == 1 and "failsafe" in err and "node 'graph' died (exit code 4)" in err, err[-3000:]
        return
    g = np.load(tmp_path / "f.npz")
    q_sp = g["q_sp"]
    first = int(np.argmax(np.all(np.isfinite(q_sp), axis=1)))  # NaN = no setpoint received yet
    # the NaN estimates never reached the setpoint, nor any state the plant integrated
    assert np.all(np.isfinite(q_sp[first:])) and np.all(np.isfinite(g["p_n"]))
