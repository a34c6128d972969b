"""The hardware-bridge template: ftx8_control.bridge (logic) and nodes/bridge_template (shell).

The state machine, deterministic, with a recording plug. The template node flying the simulated
plant on real DDS is in test/graph/test_bridge_template_flight.py.
"""
import math

import numpy as np
import pytest

from ftx8_control.bridge import ARMED, DISARMED, LOST, READY, WAITING, BridgeCore, VehicleIO, VehicleSample

MS = 1_000_000
W_MAX = 1774.0


class Rec(VehicleIO):
    def __init__(self):
        self.sample = VehicleSample(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3),
                                    np.full(8, 900.0))
        self.written, self.events = [], []

    def read(self, now_ns):
        return self.sample

    def write(self, w):
        self.written.append(np.array(w))

    def arm(self):
        self.events.append("arm")

    def disarm(self):
        self.events.append("disarm")

    def on_command_lost(self):
        self.events.append("lost")


def core(**kw):
    io = Rec()
    return io, BridgeCore(io, W_MAX, hold_s=0.1, max_age_s=0.02, min_good=3, log=lambda s: None, **kw)


def feed(c, t_ms, w=900.0):
    return c.command(t_ms * MS, [w] * 8, t_ms * MS)


@pytest.mark.unit
def test_no_write_before_every_input_is_good_then_arm_on_request():
    io, c = core()
    for t in range(5):
        c.tick(t * MS)
    assert c.state == WAITING and not io.written  # no command at all yet
    feed(c, 5)
    feed(c, 6)
    c.tick(6 * MS)
    assert c.state == WAITING and not io.written  # two good commands: not yet a stream
    feed(c, 7)
    c.tick(7 * MS)
    assert c.state == READY and not io.written  # good, but not armed
    assert c.armed_ns is None   # no run start before the first arming
    c.request_arm(True)
    feed(c, 8)
    c.tick(8 * MS)
    assert c.state == ARMED and io.events == ["arm"] and len(io.written) == 1
    assert c.armed_ns == 8 * MS  # the run's t = 0 (the node announces it on run/start)


@pytest.mark.unit
def test_bad_vehicle_sample_keeps_it_waiting():
    io, c = core(arm_on_start=True)
    io.sample.q = np.array([0.5, 0.0, 0.0, 0.0])  # not a unit quaternion
    for t in range(10):
        feed(c, t)
        c.tick(t * MS)
    assert c.state == WAITING and not io.written and c.sample_rejected == 10
    assert "unit quaternion" in c.last_sample_problem


@pytest.mark.unit
@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, W_MAX + 1.0])
def test_nan_and_out_of_range_commands_never_reach_the_vehicle(bad):
    io, c = core(arm_on_start=True)
    for t in range(5):
        feed(c, t)
        c.tick(t * MS)
    assert c.state == ARMED
    for t in range(5, 50):
        assert not feed(c, t, bad)
        c.tick(t * MS)
    assert c.state == ARMED  # held the last good command within max_age_s + hold_s = 120 ms
    assert all(np.all(np.isfinite(w)) and np.all((w >= 0) & (w <= W_MAX)) for w in io.written)
    assert c.guard.rejected == 45


@pytest.mark.unit
def test_loss_of_command_reacts_once_stops_writing_and_latches():
    io, c = core(arm_on_start=True)
    for t in range(5):
        feed(c, t)
        c.tick(t * MS)
    n = len(io.written)
    t = 5
    while c.state == ARMED:
        c.tick(t * MS)
        t += 1
    assert c.state == LOST and io.events == ["arm", "lost"]
    assert 120 <= t - 4 <= 122  # max_age_s + hold_s after the last good command
    written = len(io.written)
    assert written - n == t - 6
    for t2 in range(t, t + 20):  # commands back: latched until a new arm request
        feed(c, t2)
        c.tick(t2 * MS)
    assert c.state == LOST and len(io.written) == written
    first = c.armed_ns
    c.request_arm(True)
    feed(c, t + 20)
    c.tick((t + 20) * MS)
    assert c.state == ARMED and io.events[-1] == "arm"
    assert c.armed_ns == first  # a re-arming after a loss is not a new run start


@pytest.mark.unit
def test_disarm_request_stops_writing():
    io, c = core(arm_on_start=True)
    for t in range(5):
        feed(c, t)
        c.tick(t * MS)
    c.request_arm(False)
    n = len(io.written)
    for t in range(5, 20):
        feed(c, t)
        c.tick(t * MS)
    assert c.state == DISARMED and len(io.written) == n and io.events == ["arm", "disarm"]


@pytest.mark.unit
def test_late_commands_do_not_make_a_good_stream():
    io, c = core(arm_on_start=True)
    for t in range(10):
        c.command(t * MS, [900.0] * 8, (t + 30) * MS)  # each 30 ms old on arrival
        c.tick((t + 30) * MS)
    assert c.state == WAITING and not io.written


@pytest.mark.unit
def test_a_stall_of_the_bridge_itself_is_not_a_loss_of_command():
    io, c = core(arm_on_start=True)
    for t in range(5):
        feed(c, t)
        c.tick(t * MS)
    n = len(io.written)
    c.tick(300 * MS)  # the bridge's own tick 296 ms late: the queued commands come first
    assert c.state == ARMED and c.stalls == 1 and len(io.written) == n
    feed(c, 299)
    c.tick(301 * MS)
    assert c.state == ARMED and len(io.written) == n + 1
