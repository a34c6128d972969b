"""The simulator node's pieces without DDS: run record (metrics on the window's samples only),
recorder flow control and the lock-step conductor (ftx8_sim/nodes/{run_record,recorder_flow,lockstep}.py)."""
from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.runtime import timing
from ftx8_interfaces_py.runtime.exits import EXIT_TIMEOUT, GraphStop
from ftx8_sim import metrics
from ftx8_sim.nodes.lockstep import START_RESENDS, LockstepConductor
from ftx8_sim.nodes.recorder_flow import RecorderFlow
from ftx8_sim.nodes.run_record import RunRecord

ARM = SimpleNamespace(T1=1.0, T_ramp=0.5, T_hold=1.0)  # window [1, 3] s
DT = 0.01


def _series(n=500, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    a_n = np.tile([0.0, 1.0, 0.0], (n, 1))
    p_n = rng.normal(size=(n, 3)) * 1e-3
    q_sp = np.concatenate([rng.normal(size=(n, 3)) * 1e-3, np.zeros((n, 1))], axis=1)
    f = np.where((t > 1.2) & (t < 2.7), 0.3 * np.sin(3 * t) + 0.4, 0.0)
    f_T_n = np.stack([np.zeros(n), f, np.zeros(n)], axis=1)
    xi = rng.normal(size=(n, 3)) * 1e-2
    return t, p_n, q_sp, f_T_n, xi, a_n


def test_record_metrics_equal_the_full_series_and_keep_only_the_window(tmp_path):
    t, p_n, q_sp, f_T_n, xi, a_n = _series()
    out = tmp_path / "m.json"
    rec = RunRecord(ARM, DT, metrics_json=str(out))
    for i in range(t.size):
        rec.add(float(t[i]), p_n[i], q_sp[i], f_T_n[i], xi[i], a_n[i])
    assert rec.full is None and rec.n_win == np.count_nonzero((t >= 1.0) & (t <= 3.0))
    size = {k: v.nbytes for k, v in rec.win.items()}
    for i in range(100_000):  # a long run after the window: the record does not grow
        rec.add(5.0 + i * DT, p_n[0], q_sp[0], f_T_n[0], xi[0], a_n[0])
    assert {k: v.nbytes for k, v in rec.win.items()} == size and rec.full is None
    r = rec.finish(case="yb", controller="aa", alpha=1.0, wall_s=1.0, sim_s=5.0)
    ref = metrics.compute_metrics(t, a_n, p_n, q_sp, f_T_n, xi, ARM)
    assert np.isfinite(ref["MAE_a"])
    for k in metrics.METRIC_KEYS:
        assert r[k] == ref[k]
    assert r["t_c"] == ref["t_c"]
    assert list(r)[:3] == ["case", "controller", "alpha"] and r["sim_s"] == 5.0
    assert json.loads(out.read_text())["F_max"] == ref["F_max"]


def test_record_without_contact_is_nan_and_log_npz_keeps_everything(tmp_path):
    npz = tmp_path / "log.npz"
    rec = RunRecord(ARM, DT, log_npz=str(npz))
    for i in range(50):  # 0.5 s: never reaches the window
        rec.add(i * DT, np.zeros(3), np.zeros(4), np.zeros(3), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    r = rec.finish(case="yb", controller="fa", alpha=1.0)
    assert all(np.isnan(r[k]) for k in metrics.METRIC_KEYS)
    with np.load(npz) as z:
        assert z["t"].shape == (50,) and z["q_sp"].shape == (50, 4)


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, m):
        self.lines.append(("info", m))

    def warn(self, m):
        self.lines.append(("warn", m))


def _progress(ns):
    return cdr.clock_cdr(ns)


def test_flow_off_never_holds():
    f = RecorderFlow(DT, 1, 0, 1.0, _Log())
    assert not f.active and not f.behind("step", 10 ** 6) and not f.behind("finish", 10 ** 6)


def test_flow_holds_beyond_the_lag_and_releases_on_progress():
    f = RecorderFlow(DT, 2, 10, 1.0, _Log())  # lag 10 steps + decimation 2
    assert f.active
    # nothing recorded yet (rec_ns = -1): step 11 is within 12 steps, step 12 is 1 ns beyond
    assert not f.behind("step", 11) and f.behind("step", 12)
    f.hold("step")
    assert f.progress(_progress(timing.t_ns_of(0, DT)), 13) is None  # 13 steps behind: held
    assert f.held == "step"
    assert f.progress(_progress(timing.t_ns_of(1, DT)), 13) == "step" and f.held is None
    # the end: the recorder must have the last step every stamped topic carries (k // 2 * 2)
    assert f.behind("finish", 21) and not f.progress(_progress(timing.t_ns_of(19, DT)), 21)
    f.hold("finish")
    assert f.progress(_progress(timing.t_ns_of(20, DT)), 21) == "finish"


def test_flow_watchdog_reports_then_stops_a_silent_recorder():
    log = _Log()
    f = RecorderFlow(DT, 1, 5, 2.0, log)
    f.hold("step")
    now = time.monotonic()
    f.t_hold = f.t_rec = now - 1.0
    assert f.watchdog(now, 100) is False
    assert [k for k, _ in log.lines] == ["info"] and "holding for the recorder" in log.lines[0][1]
    f.t_hold = f.t_rec = now - 3.0
    with pytest.raises(GraphStop) as e:
        f.watchdog(now, 100)
    assert e.value.code == EXIT_TIMEOUT and topics.RECORD_PROGRESS in str(e.value)
    f.hold("finish")
    f.t_hold = f.t_rec = now - 3.0
    assert f.watchdog(now, 100) is True and f.held is None and log.lines[-1][0] == "warn"


class _Node:
    def __init__(self):
        self.subs = []

    def create_subscription(self, typ, topic, cb, qos_profile, raw=False):
        self.subs.append((topic, cb))
        return object()

    def count_publishers(self, topic):
        return 0


def test_conductor_completes_a_step_with_its_command_and_setpoint():
    c = LockstepConductor(_Node(), 1.0, 0.5)
    t0, t1 = timing.t_ns_of(3, DT), timing.t_ns_of(4, DT)
    assert not c.command(t0 - 10, t0) and not c.complete(t0)   # an old stamp does not count
    assert c.command(t0, t0) and not c.complete(t0)            # no setpoint yet
    assert not c.command(t0, t0)                               # a repeat (after a resend) is not new
    c.setpoint(t0 - 1, np.ones(4))
    c.setpoint(t0, np.full(4, 2.0))
    c.setpoint(t1, np.full(4, 3.0))
    assert c.complete(t0)
    assert (c.take_setpoint(t0, None) == 2.0).all()
    assert list(c.q_sp) == [t1] and c.cmd_at is None and not c.complete(t1)
    c.setpoint(t1 + 5, np.array([np.nan, 0, 0, 0]))            # a NaN setpoint is not kept
    assert t1 + 5 not in c.q_sp and c.last[topics.SETPOINT_POSE] == t1 + 5


def test_conductor_resends_step0_then_names_the_first_silent_topic():
    node = _Node()
    c = LockstepConductor(node, 1.0, 0.5)
    calls = {"pub": 0, "resend": 0}
    pub = lambda: calls.__setitem__("pub", calls["pub"] + 1)        # noqa: E731
    res = lambda: calls.__setitem__("resend", calls["resend"] + 1)  # noqa: E731
    t_pub = 100.0
    c.watchdog(t_pub + 0.6, 0, 0, t_pub, DT, pub, res)
    assert calls["pub"] == 1
    for _ in range(3 * START_RESENDS):
        c.watchdog(t_pub + 0.9, 0, 0, t_pub, DT, pub, res)
    assert calls["pub"] == 1                     # one resend per 0.5 s of waiting
    t_k = timing.t_ns_of(7, DT)
    c.watchdog(t_pub + 0.9, 7, t_k, t_pub, DT, pub, res)
    assert calls["resend"] == 0                 # not yet timed out
    c.watchdog(t_pub + 1.5, 7, t_k, t_pub, DT, pub, res)
    assert calls["resend"] == 1 and len(node.subs) == 2    # the probe monitors the chain
    # the observer answered t_k, the admittance did not
    dict(node.subs)[topics.WRENCH_ESTIMATE](cdr.wrench_cdr(t_k, topics.FRAME_NED, (0, 0, 0), (0, 0, 0)))
    with pytest.raises(GraphStop) as e:
        c.watchdog(t_pub + 2.1, 7, t_k, t_pub, DT, pub, res)
    assert e.value.code == EXIT_TIMEOUT
    first_silent = [tp for tp, _ in topics.LOCKSTEP_CHAIN if tp != topics.WRENCH_ESTIMATE][0]
    assert f"no message on {first_silent}" in str(e.value)


def test_flow_joined_recorders_hold_from_when_they_appear_and_release_when_they_leave():
    f = RecorderFlow(DT, 1, 0, 1.0, _Log(), joined_lag=5)  # no launch.py recorder, one joins
    assert not f.behind("step", 100)
    f.join("/ftx8/record/progress/r1", timing.t_ns_of(100, DT))
    assert not f.behind("step", 106) and f.behind("step", 107)  # 5 steps + decimation 1 from step 100
    f.hold("step")
    assert f.progress(_progress(timing.t_ns_of(101, DT)), 107, "/ftx8/record/progress/r1") == "step"
    f.join("/ftx8/record/progress/r2", timing.t_ns_of(90, DT))  # a second, slower one
    assert f.behind("step", 107)
    f.hold("step")
    assert f.progress(_progress(timing.t_ns_of(105, DT)), 107, "/ftx8/record/progress/r1") is None  # r2 holds
    assert f.leave("/ftx8/record/progress/r2", 107) == "step"  # r2 has gone: released
    assert f.behind("finish", 107)  # the end waits for r1's last step
    f.hold("finish")
    assert f.progress(_progress(timing.t_ns_of(107, DT)), 107, "/ftx8/record/progress/r1") == "finish"
    assert f.leave("/ftx8/record/progress/none", 107) is None
