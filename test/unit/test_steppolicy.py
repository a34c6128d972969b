"""runtime.steppolicy: each execution mode's stamp rules, without middleware."""
import numpy as np
import pytest

from ftx8_interfaces_py.runtime import steppolicy, timing
from ftx8_interfaces_py.runtime.params import RUN_PARAMS

pytestmark = pytest.mark.unit

RP = {name: default for name, (default, _desc, _rng) in RUN_PARAMS.items()}
MS = timing.NS // 1000


def _rp(**kw):
    return dict(RP, **kw)


def test_the_run_parameter_mode_picks_the_policy_and_its_node_period():
    lock = steppolicy.policy_for(_rp(mode="lockstep", dt=0.002, rate_hz=250.0))
    free = steppolicy.policy_for(_rp(mode="free", dt=0.002, rate_hz=250.0))
    assert isinstance(lock, steppolicy.LockstepPolicy) and lock.dt == 0.002       # the simulator's step
    assert isinstance(free, steppolicy.FreePolicy) and free.dt == pytest.approx(1 / 250.0)   # its own rate
    # the simulator gives its scenario's dt in either mode
    assert steppolicy.policy_for(_rp(mode="free"), dt=0.001).dt == 0.001
    assert lock.lossless and not free.lossless


def test_lockstep_accepts_only_the_next_step_and_names_stale_and_ahead_stamps():
    p = steppolicy.policy_for(_rp(mode="lockstep", dt=0.001))
    assert p.judge(0, None) == (steppolicy.NEXT, "")                   # step 0 before any
    assert p.judge(3 * MS, None)[0] == steppolicy.AHEAD
    assert p.judge(5 * MS, 4 * MS) == (steppolicy.NEXT, "")
    assert p.judge(4 * MS, 4 * MS) == (steppolicy.RESEND, "")
    verdict, reason = p.judge(3 * MS, 4 * MS)
    assert verdict == steppolicy.STALE and "stale stamp 0.003000 s" in reason
    verdict, reason = p.judge(6 * MS, 4 * MS)
    assert verdict == steppolicy.AHEAD and "ahead of the current step 0.005000 s" in reason
    # the simulator's rule for an answer: nothing after the step it published last
    assert p.ahead_of(5 * MS, 4 * MS) and not p.ahead_of(4 * MS, 4 * MS) and not p.ahead_of(5 * MS, None)
    # step times are the batch runner's floats, stamps its integer ns; the node's clock is not read
    assert p.step_time(timing.t_ns_of(123, 0.001)) == (123, 123 * 0.001)
    assert p.stamp(7, None) == 7 * MS
    assert p.telemetry_index(40, 3) == 40


def test_lockstep_guards_never_age_and_free_guards_age_refuse_the_future_and_add_the_grace():
    lock = steppolicy.policy_for(_rp(mode="lockstep", hold_s=0.1))
    free = steppolicy.policy_for(_rp(mode="free", hold_s=0.1, max_age_s=0.02, future_tol_s=0.002))
    gl = lock.guard("x", 1, 0.0, 1.0, log=lambda _l: None, grace_s=0.25)
    gf = free.guard("x", 1, 0.0, 1.0, log=lambda _l: None, grace_s=0.25)
    assert (gl.max_age_s, gl.hold_s) == (0.0, 0.1)
    assert (gf.max_age_s, gf.hold_s) == (0.02, pytest.approx(0.35))
    now = 1000 * MS
    # free-running: a stamp 5 ms ahead of the receiver's clock is refused, lock-step has no clock
    assert not gf.offer(now + 5 * MS, [0.5], now_ns=free.clock_for_offer(now))
    assert "in the future" in gf.last_reason
    assert lock.clock_for_offer(now) is None and gl.offer(now + 5 * MS, [0.5], now_ns=lock.clock_for_offer(now))
    assert free.late(now - 21 * MS, now) and not free.late(now - 20 * MS, now)
    assert free.stamp(3, lambda: 42) == 42 and free.telemetry_index(40, 3) == 3


def test_the_free_step_clock_integrates_at_most_max_age_s():
    p = steppolicy.policy_for(_rp(mode="free", rate_hz=500.0, max_age_s=0.02))
    c = p.step_clock()
    assert (c.dt, c.max_periods) == (pytest.approx(0.002), 10)
    c.advance(0)
    n, dt = c.advance(100 * MS)
    assert n == 10 and dt == pytest.approx(0.02) and c.slips == 1
    assert c.dropped_ns == 80 * MS and np.isclose(c.t, 0.1)   # the rest dropped, re-anchored on the stamp
