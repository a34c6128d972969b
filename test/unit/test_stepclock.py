"""timing.StepClock and LoopStats: the free-running nodes' measured time."""
import pytest

from ftx8_interfaces_py.runtime.timing import NS, LoopStats, StepClock

MS = NS // 1000


def test_on_time_samples_step_once_with_their_period():
    c = StepClock(1e-3, 20)
    assert c.advance(5 * MS) == (1, 1e-3)  # the first sample anchors the clock
    for k in range(6, 20):
        n, dt = c.advance(k * MS)
        assert n == 1 and dt == pytest.approx(1e-3)
    assert c.t == pytest.approx(14e-3) and c.slips == 0


def test_a_late_sample_integrates_the_time_that_passed_and_an_early_one_is_decimated():
    c = StepClock(1e-3, 20)
    c.advance(0)
    n, dt = c.advance(4 * MS + 100_000)  # 4.1 ms later: four whole periods, 4.1 ms measured
    assert n == 4 and dt == pytest.approx(4.1e-3)
    assert c.advance(4 * MS + 600_000) == (0, 0.0)  # 0.5 ms after the last step: decimated
    assert c.decimated == 1
    n, dt = c.advance(5 * MS + 100_000)
    assert n == 1 and dt == pytest.approx(1e-3)
    assert c.t == pytest.approx(5e-3)  # internal time stays on the stamps (within half a period)


def test_a_faster_source_is_decimated_to_the_node_rate():
    c = StepClock(2e-3, 10)  # a 500 Hz node on a 1 kHz source
    steps = [c.advance(k * MS)[0] for k in range(101)]
    assert steps == [1, 0] * 50 + [1]
    assert c.t == pytest.approx(0.1)


def test_jittered_samples_keep_the_internal_time_on_the_stamps():
    import random
    rnd = random.Random(1)
    c = StepClock(1e-3, 20)
    t = 0
    for _ in range(5000):
        t += int(rnd.uniform(0.8, 1.2) * MS)
        c.advance(t)
        assert abs(c.t_ns_int - t) <= MS // 2 + 1


def test_a_gap_beyond_the_bound_integrates_the_bound_and_counts_a_slip():
    c = StepClock(1e-3, 20)
    c.advance(0)
    n, dt = c.advance(100 * MS)
    assert (n, dt) == (20, pytest.approx(20e-3))
    assert c.slips == 1 and c.dropped_ns == 80 * MS
    assert c.advance(101 * MS)[0] == 1  # re-anchored on the stamp: on time again


def test_stamps_going_backwards_do_not_step():
    c = StepClock(1e-3, 20)
    c.advance(10 * MS)
    assert c.advance(5 * MS) == (0, 0.0)


def test_bad_construction_is_refused():
    with pytest.raises(ValueError):
        StepClock(0.0, 1)
    with pytest.raises(ValueError):
        StepClock(1e-3, 0)


def test_loop_stats_count_deadline_misses():
    s = LoopStats(1e-3)
    t = 0.0
    for gap in (1e-3, 1e-3, 2e-3, 1.4e-3, 5e-3):
        t += gap
        s.add(t, t + 1e-5, 2e-4)
    out = s.summary()
    assert out["deadline_misses"] == 2  # the 2 ms and 5 ms periods (> 1.5 periods)
    assert out["period"]["n"] == 4 and out["period"]["max_us"] == pytest.approx(5000.0)
    assert out["latency"]["median_us"] == pytest.approx(200.0)


def test_run_times_follow_the_stamps_from_the_run_start_and_wait_at_zero_before():
    """timing.run_times: the admittance's reference time (free-running) is the trigger's stamp less
    the run start, each earlier block step one period before, never below 0; before the run start
    is known, 0 (the reference waits at r_q(0))."""
    from ftx8_interfaces_py.runtime.timing import run_times
    t0 = 1_700_000_000 * NS
    assert run_times(t0 + 5 * NS, None, 3, 1e-3) == (0.0, 0.0, 0.0)
    got = run_times(t0 + 2_500_000_000, t0, 3, 1e-3)
    assert got == pytest.approx((2.498, 2.499, 2.5), abs=1e-12)
    assert run_times(t0 + 1_000_000, t0, 3, 1e-3) == pytest.approx((0.0, 0.0, 0.001), abs=1e-12)
    assert run_times(t0 - 4_000_000, t0, 1, 1e-3) == (0.0,)   # a measurement from before the start
