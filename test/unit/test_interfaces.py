"""Interfaces: topic table, conversions round trips (exact), labelled arrays, input guard, stamp sync."""
import math

import numpy as np
import pytest

from ftx8_interfaces_py import conversions as cv
from ftx8_interfaces_py.quaternion import yaw_from_xyzw, yaw_quat_xyzw
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.runtime import timing
from ftx8_control.rotation import quat_from_euler


def test_topic_table_types_resolve_to_standard_messages():
    import importlib
    for name, tp in topics.TOPIC_TYPES.items():
        pkg, _, cls = tp.split("/")
        assert pkg in {"rosgraph_msgs", "nav_msgs", "sensor_msgs", "geometry_msgs", "std_msgs"}
        assert hasattr(importlib.import_module(f"{pkg}.msg"), cls), tp
        assert name.startswith("/")
    assert len(set(topics.ALL_TOPICS)) == len(topics.ALL_TOPICS)
    for topic, _node in topics.LOCKSTEP_CHAIN:
        assert topic in topics.TOPIC_TYPES


def test_odom_round_trip_is_exact_and_framed():
    rng = np.random.default_rng(1)
    p, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    q = quat_from_euler(0.1, -0.2, 2.5)
    m = cv.odom_msg(12_345_678_901, p, q, v, w)
    assert (m.header.frame_id, m.child_frame_id) == (topics.FRAME_NED, topics.FRAME_BODY)
    t, p2, q2, v2, w2 = cv.odom_arrays(m)
    assert t == 12_345_678_901
    for a, b in ((p, p2), (q, q2), (v, v2), (w, w2)):
        assert np.array_equal(a, b)
    # ROS stores (x, y, z, w): the scalar part must land in .w
    assert m.pose.pose.orientation.w == q[0]


def test_stamp_split_and_step_index():
    s = cv.stamp(3 * cv.NS + 7)
    assert (s.sec, s.nanosec) == (3, 7) and cv.stamp_ns(s) == 3 * cv.NS + 7
    for k in (0, 1, 999, 10_000, 40_000):
        assert timing.step_index(timing.t_ns_of(k, 0.001), 0.001) == k


@pytest.mark.parametrize("psi", [0.0, 0.3, -1.2, 3.0, -3.1])
def test_yaw_channel_round_trip(psi):
    q4 = np.array([1.0, -2.0, 0.5, psi])
    _, back = cv.pose4_arrays(cv.pose4_msg(5, q4))
    assert np.array_equal(back, q4)  # bit-exact: lock-step must equal the batch run
    _, d = cv.twist4_arrays(cv.twist4_msg(5, q4))
    assert np.array_equal(d, q4)
    _, dd = cv.accel4_arrays(cv.accel4_msg(5, q4))
    assert np.array_equal(dd, q4)


def test_yaw_round_trip_bit_exact_for_many_small_angles():
    rng = np.random.default_rng(0)
    for psi in np.r_[rng.normal(0, 1e-3, 3000), rng.uniform(-3.1, 3.1, 1000)]:
        x, y, z, w = yaw_quat_xyzw(psi)
        assert yaw_from_xyzw(x, y, z, w) == psi
        assert abs(z * z + w * w - 1.0) < 1e-14


def test_rotor_wrench_tip_and_reuse_in_place():
    w = np.linspace(350.0, 1774.0, 8)
    m = cv.rotor_msg(1, w)
    assert list(m.name) == list(topics.ROTOR_NAMES)
    m2 = cv.rotor_msg(2, w[::-1], m)
    assert m2 is m and np.array_equal(cv.rotor_arrays(m)[1], w[::-1])
    wm = cv.wrench_msg(9, topics.FRAME_NED, [1, 2, 3], [4, 5, 6])
    t, f, tau = cv.wrench_arrays(wm)
    assert t == 9 and f.tolist() == [1, 2, 3] and tau.tolist() == [4, 5, 6]
    t, xi, xid = cv.tip_arrays(cv.tip_msg(4, [0.01, 0.02, 0.03], [1, 2, 3]))
    assert xi.tolist() == [0.01, 0.02, 0.03] and xid.tolist() == [1, 2, 3]


def test_labelled_array_round_trip_and_mismatch():
    m = cv.labelled_msg(("t", "V", "M_hat"), [1.0, 2.0, 3.0])
    assert cv.labelled_dict(m) == {"t": 1.0, "V": 2.0, "M_hat": 3.0}
    with pytest.raises(ValueError):
        cv.labelled_msg(("a", "b"), [1.0])


def test_guard_rejects_nan_inf_range_stale_then_holds_then_failsafe():
    logs = []
    g = timing.InputGuard("odom", 3, lo=-10, hi=10, hold_s=0.05, log=logs.append, log_period_s=0.0)
    assert g.offer(0, [1, 2, 3]) and g.get(0)[1] == timing.FRESH
    assert not g.offer(1_000_000, [math.nan, 0, 0])
    assert not g.offer(1_000_000, [math.inf, 0, 0])
    assert not g.offer(1_000_000, [11, 0, 0])
    assert not g.offer(1_000_000, [1, 2])
    assert len(logs) == 4 and "non-finite" in logs[0] and "outside" in logs[2]
    v, st = g.get(1_000_000)
    assert st == timing.HELD and v.tolist() == [1, 2, 3]
    v, st = g.get(60_000_000, failsafe_value=[0, 0, 0])
    assert st == timing.FAILSAFE and v.tolist() == [0, 0, 0]
    assert g.offer(70_000_000, [4, 5, 6]) and g.get(70_000_000)[1] == timing.FRESH
    assert not g.offer(69_000_000, [1, 1, 1]) and "stale" in g.last_reason


def test_a_command_is_aged_from_the_first_measurement_it_has_not_answered():
    """timing.answer_age_now_ns: the plant judges its command by what the controllers could answer."""
    from collections import deque
    ms = 1_000_000
    g = timing.InputGuard("rotor_cmd", 1, hold_s=0.1, max_age_s=0.02)
    assert g.offer(100 * ms, [1.0])                      # the command answering measurement 100 ms
    pub = deque([98 * ms, 99 * ms, 100 * ms])
    # every published measurement is answered: age 0 however long this process was not run
    assert timing.answer_age_now_ns(400 * ms, g.t_good_ns, pub) == 100 * ms
    assert g.status(timing.answer_age_now_ns(400 * ms, g.t_good_ns, pub)) == timing.FRESH
    # measurements 101..103 unanswered: aged from 101 ms, i.e. 400 - 101 = 299 ms: failsafe
    pub.extend([101 * ms, 102 * ms, 103 * ms])
    now = timing.answer_age_now_ns(400 * ms, g.t_good_ns, pub)
    assert now == 400 * ms - ms and g.status(now) == timing.FAILSAFE
    # 30 ms after the first unanswered one: held (beyond max_age_s, within hold_s)
    assert g.status(timing.answer_age_now_ns(131 * ms, g.t_good_ns, pub)) == timing.HELD
    # the plant's own loop not run for 250 ms just before: excused (the answer may be in its queue):
    # aged 400 - 101 - 250 = 49 ms
    assert g.status(timing.answer_age_now_ns(400 * ms, g.t_good_ns, pub, own_gap_ns=250 * ms)) == timing.HELD
    assert timing.answer_age_now_ns(400 * ms, g.t_good_ns, pub, own_gap_ns=-5) == 400 * ms - ms
    # no command yet, or nothing published: the clock as it is
    assert timing.answer_age_now_ns(5 * ms, None, pub) == 5 * ms
    assert timing.answer_age_now_ns(5 * ms, 3 * ms, deque()) == 5 * ms


def test_guard_log_is_throttled_per_kind_of_reason_and_counts_the_rest():
    logs = []
    g = timing.InputGuard("w", 2, lo=-1, hi=1, log=logs.append, log_period_s=60.0)
    assert g.offer(0, [0.0, 0.0])
    for i in range(50):  # a NaN flood: one line, not fifty
        assert not g.offer(i + 1, [math.nan, 0.0])
    assert not g.offer(100, [5.0, 0.0])            # another kind still gets its line
    assert not g.offer(101, [0.0], now_ns=0)         # and another (length)
    assert not g.offer(10**12, [0.0, 0.0], now_ns=0)  # future stamp (free-running): rejected
    assert g.rejected == 53 and len(logs) == 4
    assert "non-finite" in logs[0] and "outside" in logs[1] and "expected 2" in logs[2]
    assert "in the future" in logs[3] and g.t_good_ns == 0
    g.log_period_s = 0.0
    g.offer(102, [math.nan, 0.0])
    assert "[49 similar rejections since the last line]" in logs[-1]


def test_stamp_sync_steps_once_per_complete_stamp():
    s = timing.StampSync(("a", "b"))
    s.put("a", 1, "a1")
    assert s.pop_ready() is None and s.missing(1) == ["b"]
    s.put("a", 2, "a2")
    s.put("b", 2, "b2")
    t, slot = s.pop_ready()
    assert t == 2 and slot == {"a": "a2", "b": "b2"}
    assert s.pop_ready() is None  # stamp 1 can never complete after 2: dropped


def test_qos_profiles():
    assert qos.describe(qos.CONTROL).startswith("reliable")
    assert qos.describe(qos.SENSOR).startswith("best_effort")


def test_recorded_writer_keeps_one_second_and_the_rest_of_the_profile():
    """While recorded, a writer keeps 1 s at 1 kHz (a starved recorder can still be repaired); the
    reliability, durability and the profile used by the readers are unchanged."""
    for prof in (qos.CONTROL, qos.TELEMETRY, qos.CLOCK, qos.SENSOR):
        w = qos.recorded_writer(prof)
        assert w.depth == qos.RECORDED_WRITER_DEPTH == 1000
        assert (w.history, w.reliability, w.durability) == (prof.history, prof.reliability, prof.durability)
    assert qos.CONTROL.depth == 20 and qos.CLOCK.depth == 1  # readers' profiles untouched


def test_cdr_codecs_live_in_their_own_module_without_rclpy():
    """The CDR codecs are ``cdr`` (struct only), the rclpy-message conversions ``conversions``; no
    codec is re-exported by conversions, and cdr, quaternion and the attitude stage load no rclpy."""
    import subprocess
    import sys
    from ftx8_interfaces_py import cdr
    for name in cdr.__all__:
        if name != "NS":
            assert not hasattr(cv, name), f"conversions still exports {name}"
    code = ("import sys, ftx8_interfaces_py.cdr, ftx8_interfaces_py.quaternion, ftx8_control.attitude; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', 'geometry_msgs')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_one_yaw_from_quaternion_for_conversions_cdr_and_attitude():
    import ast
    from pathlib import Path
    import ftx8_control
    import ftx8_interfaces_py
    # the formula atan2(2(wz + xy), ...) is written once, in quaternion.py
    hits = []
    for pkg in (ftx8_interfaces_py, ftx8_control):
        for f in Path(pkg.__file__).parent.rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) \
                        in ("atan2", "_atan2") and len(node.args) == 2 and "w * z + x * y" in ast.unparse(node.args[0]):
                    hits.append(f.name)
    assert hits == ["quaternion.py"], hits
    import math
    from ftx8_control.rotation import R9_from_quat, euler_from_R
    from ftx8_interfaces_py.quaternion import yaw_from_xyzw
    rng = np.random.default_rng(3)
    for _ in range(200):  # the ZYX yaw of R_b^n (rotation.py's R and its Euler angles) agrees
        w, x, y, z = rng.normal(size=4) / 1.0
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        R = np.array(R9_from_quat(w, x, y, z)).reshape(3, 3)
        assert abs(yaw_from_xyzw(x, y, z, w) - euler_from_R(R)[2]) < 1e-12


def test_lockstep_next_step_rule_and_free_running_future_tolerance():
    """Stamp rules: lock-step accepts only the next step as new; free-running a stamp more
    than future_tol_s ahead is rejected, and an accepted one locks genuine samples out for at most
    that long (so a stray stream cannot make the genuine one look stale)."""
    dt = 0.001
    assert timing.next_step_ns(None, dt) == 0
    assert timing.next_step_ns(timing.t_ns_of(41, dt), dt) == timing.t_ns_of(42, dt)
    g = timing.InputGuard("odom", 1, hold_s=0.1, max_age_s=0.02, log=lambda m: None)
    now = 5 * timing.NS
    assert not g.offer(now + 15_000_000, [0.0], now_ns=now)          # 15 ms ahead: rejected
    assert "in the future" in g.last_reason and g.t_good_ns is None
    assert g.offer(now + 1_900_000, [1.0], now_ns=now)                # 1.9 ms ahead: tolerated
    assert not g.offer(now + 1_000_000, [2.0], now_ns=now + 1_000_000)  # genuine, older: out of order
    assert g.offer(now + 2_000_000, [3.0], now_ns=now + 2_000_000)    # 2 ms later: accepted again
    assert g.status(now + 2_000_000) == timing.FRESH
    assert not g.offer(now + 2_000_000, [3.0], now_ns=now + 2_000_000)  # a repeated stamp
    assert timing.FUTURE_TOL_S < 0.02  # the tolerance stays below the default max_age_s


def test_rate_meter_quantiles_within_a_bin_in_constant_memory():
    rng = np.random.default_rng(1)
    x = rng.lognormal(mean=math.log(800e-6), sigma=0.6, size=20_000)
    m = timing.RateMeter()
    size = m.counts.nbytes
    for v in x:
        m.add(float(v))
    s = m.summary()
    assert s["n"] == x.size and m.counts.nbytes == size
    assert s["median_us"] == pytest.approx(np.median(x) * 1e6, rel=0.012)
    assert s["p99_us"] == pytest.approx(np.percentile(x, 99) * 1e6, rel=0.012)
    assert math.isnan(timing.RateMeter().summary()["median_us"])


def test_cpu_latency_request_names_a_bad_value_and_a_missing_device(tmp_path):
    from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError, cpu_latency_us
    for bad in (-1, 100_001, 1.5, True):
        with pytest.raises(RealtimeError, match=r"must be an integer in \[0, 100000\]"):
            CpuLatencyRequest(bad)
    missing = str(tmp_path / "no_such_device")
    with pytest.raises(RealtimeError, match="no_such_device"):
        CpuLatencyRequest(0, device=missing)
    assert cpu_latency_us(missing) is None
    # a file standing in for the device: the request writes the value as the kernel's s32
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    with CpuLatencyRequest(7, device=str(dev)):
        assert cpu_latency_us(str(dev)) == 7
