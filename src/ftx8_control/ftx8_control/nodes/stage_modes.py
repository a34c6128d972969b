"""How a controller stage steps in each execution mode: given to ``stages.StageNode`` at start-up.

The stamp rules are the node's step policy (``ftx8_interfaces_py.runtime.steppolicy``); these two
classes are what a controller node does with them (module doc of ``stages``):

* :class:`LockstepStage`: one step per stamp, when every input of that stamp has arrived
  (``timing.StampSync``); a resend of the step computed last republishes the cached outputs; with a
  recorder the first step waits until the outputs have matched their subscribers.
* :class:`FreeStage`: a step on each good trigger sample (``timing.StepClock`` decimates and counts
  the whole periods), a 10 ms wall-clock watchdog and a fallback timer at ``rate_hz`` when the
  trigger is in failsafe, the run start a reference follows (``/ftx8/run/start``), the end the
  simulator announces (``/ftx8/sim/status`` done = 1, figures frozen) and the ``LOOP`` line.

Both offer the same face to the node: ``on_sample``, ``step_time``, ``substeps``, ``run_times``,
``dt_euler``, ``over``, ``run_stats``, ``loop_summary``, ``close``, ``describe``.
"""
from __future__ import annotations

import json
import time
from time import perf_counter as _perf

from std_msgs.msg import Float64MultiArray, Header

from ftx8_interfaces_py import conversions as cv
from ftx8_interfaces_py import qos, topics
from ftx8_interfaces_py.runtime import steppolicy, timing
from ftx8_interfaces_py.runtime.localbus import then_flush
from ftx8_interfaces_py.runtime.node import MATCH_WAIT_S, guarded, unmatched_outputs, wall_clock

from ..jit import loaded_overloads

__all__ = ["LockstepStage", "FreeStage", "STAGE_MODES", "WATCHDOG_S"]

#: s (wall), free-running: period of the watchdog that looks for a trigger input in failsafe
WATCHDOG_S = 0.01


class LockstepStage:
    """Lock-step stepping of a controller stage (module doc)."""

    over = False   # the run's end is the simulator's last step: no figures to freeze

    def __init__(self, node):
        self.node = node
        self.policy = node.policy
        self.sync = timing.StampSync(tuple(node.INPUTS))
        self.t_last = None     # stamp of the step computed last
        self.gate_t0 = None    # wall time of the first input while outputs wait for expected subscribers
        self.gate_open = not node.recorded

    def describe(self) -> str:
        return self.policy.mode

    def on_sample(self, topic, guard, t_ns, vals) -> None:
        """A decoded input (``vals`` None: undecodable, stamp only): judged by the stamp rules, collected
        by stamp, the step run when its last input arrives."""
        if not self.gate_open and not self._open_gate():
            return  # dropped: the simulator resends step 0 until the chain answers
        verdict, reason = self.policy.judge(t_ns, self.t_last)
        if verdict == steppolicy.RESEND:
            if vals is not None:
                reason = guard.check(vals)
                if reason:
                    guard.reject(reason)
                else:
                    self.node.republish()  # a resend of a step already computed
            return
        if verdict != steppolicy.NEXT:
            guard.reject(reason)
            return
        self.sync.put(topic, t_ns, vals)
        ready = self.sync.pop_ready()
        if ready is not None:
            t_run, slot = ready
            for tp, v in slot.items():
                if v is not None:
                    self.node.in_guards[tp].offer(t_run, v)
            self.node.run(t_run)
            self.t_last = t_run

    def _open_gate(self) -> bool:
        """With ``extra_subscribers`` (a recorder): the first step waits, at most MATCH_WAIT_S, until
        every output has matched its expected subscribers, or the recorder would miss this node's
        first steps (DDS delivers only to matched readers)."""
        node, now = self.node, time.monotonic()
        if self.gate_t0 is None:
            self.gate_t0 = now
        short = unmatched_outputs(node, node.rp["extra_subscribers"])
        if short and now - self.gate_t0 < MATCH_WAIT_S:
            return False
        if short:
            node.get_logger().warn(f"starting after {MATCH_WAIT_S} s with {short} short of subscribers: "
                                   "a recorder may miss their first steps")
        self.gate_open = True
        return True

    def step_time(self, t_ns):
        """(k, t) of the step stamped ``t_ns``: t_k = k dt."""
        return self.policy.step_time(t_ns)

    @staticmethod
    def substeps(t):
        """One block step per node step, at t."""
        return (t,)

    @staticmethod
    def run_times(t_ns, t):
        """The reference's time: the step's t_k."""
        return (t,)

    @property
    def dt_euler(self) -> float:
        return self.policy.dt

    def run_stats(self, out: dict) -> dict:
        return out

    def loop_summary(self):
        return None

    def close(self) -> None:
        pass


class FreeStage:
    """Free-running stepping of a controller stage (module doc; ``stages`` module doc for the rules)."""

    def __init__(self, node):
        self.node = node
        self.policy = policy = node.policy
        self.clock = policy.step_clock()
        self.stats = timing.LoopStats(policy.dt)
        self.n_sub, self.dt_meas = 1, policy.dt
        self.late = 0           # triggers older than max_age_s on arrival: not stepped on
        self.running = False    # every input has delivered a good sample
        self.kernels0 = None    # jit.loaded_overloads() when the node started stepping
        # the end of the run, as the simulator announces it (done = 1): this node's figures end
        # there; its inputs then stop and it falls into its failsafe, which is after the run and
        # not counted in it (a bridge sends no end: a flight's figures run to the node's exit)
        self.final = None
        self._loop_printed = False
        self.fallback = False
        wall = wall_clock()
        node.create_timer(WATCHDOG_S, then_flush(guarded(node, self._watchdog)), clock=wall)
        self.fallback_timer = node.create_timer(policy.dt, then_flush(guarded(node, self._on_fallback)),
                                                clock=wall)
        self.fallback_timer.cancel()
        node.create_subscription(Float64MultiArray, topics.SIM_STATUS, guarded(node, self._on_sim_status),
                                 qos.TELEMETRY)
        self.run_start = RunStart(node) if node.FOLLOWS_RUN_START else None

    def describe(self) -> str:
        return f"{self.policy.mode}, {1.0 / self.policy.dt:.0f} Hz, stepping on {self.node.TRIGGER}"

    @property
    def over(self) -> bool:
        """The simulator announced the end: what follows is not part of the run."""
        return self.final is not None

    def on_sample(self, topic, guard, t_ns, vals) -> None:
        """A decoded input: offered at once (future stamps refused); a good trigger steps the node
        unless it was already older than max_age_s on arrival (``late``: the value is kept, the
        newest good one, but a step on it would be a step on a missing input; skipping also drains
        a backlog queued during a stall at once instead of stepping through it)."""
        if vals is None:
            return
        now = self.node.now_ns()
        if guard.offer(t_ns, vals, now_ns=self.policy.clock_for_offer(now)) and topic == self.node.TRIGGER:
            if self.policy.late(t_ns, now):
                self.late += 1
                return
            self._on_trigger(t_ns)

    def _ready(self) -> bool:
        """A node starts once every input has delivered a good sample (until then the simulator or
        bridge holds its initial rotor speeds)."""
        if not self.running:
            node = self.node
            if node.t0_ns is None or any(g.t_good_ns is None for g in node.in_guards.values()):
                return False
            self.running = True
            self.kernels0 = loaded_overloads()
        return True

    def _on_trigger(self, t_ns):
        if self.fallback:
            self.fallback = False
            self.fallback_timer.cancel()
            self.node.get_logger().info(f"{self.node.TRIGGER} back: stepping on it again")
        if self._ready():
            self._step(t_ns)

    def _step(self, t_ns):
        n, dt_meas = self.clock.advance(t_ns)
        if n == 0:
            return
        t0 = _perf()
        self.n_sub, self.dt_meas = n, dt_meas
        self.node.run(t_ns)
        self.stats.add(t0, _perf(), (self.node.now_ns() - t_ns) * 1e-9)

    def _watchdog(self):
        """Every WATCHDOG_S of wall time: when the trigger input is in failsafe (its upstream node
        silent for max_age_s + hold_s), step on a fallback timer at rate_hz."""
        if not self.running or self.fallback:
            return
        node = self.node
        g = node.in_guards[node.TRIGGER]
        if g.status(node.now_ns()) == timing.FAILSAFE:
            self.fallback = True
            if self.final is None:   # else the run is over: the simulator stopped publishing
                node.get_logger().error(f"failsafe: no good {node.TRIGGER} for {g.max_age_s + g.hold_s:.3f} s; "
                                        f"stepping on the clock at {1.0 / self.policy.dt:.0f} Hz")
            self.fallback_timer.reset()

    def _on_fallback(self):
        if self.fallback:
            self._step(self.node.now_ns())

    def _on_sim_status(self, msg):
        """``/ftx8/sim/status`` [t, k, rtf, done]: at done, freeze this node's run figures."""
        d = msg.data
        if self.final is None and self.running and len(d) >= 4 and d[3] >= 1.0:
            self.final = (self.node.run_stats(), self.loop_summary())
            self.print_loop()   # now, while the process runs: its exit under load may be cut short
            self.node.get_logger().info("run over (the simulator is done): figures frozen; what follows "
                                        "is not part of the run")

    def step_time(self, t_ns):
        """(None, t): the internal time of this step (whole periods since the first)."""
        return None, self.clock.t

    def substeps(self, t):
        """The n whole periods the StepClock counted, ending at t (a block with a fixed-dt
        discretisation steps n times with dt, inputs held)."""
        n, dt = self.n_sub, self.policy.dt
        return (t,) if n == 1 else tuple(t - (n - 1 - i) * dt for i in range(n))

    def run_times(self, t_ns, t):
        """The reference's time: the trigger's stamp less the run start (``RunStart``)."""
        return self.run_start.times(t_ns, self.n_sub, self.policy.dt)

    @property
    def dt_euler(self) -> float:
        """The measured, bounded time since the last step."""
        return self.dt_meas

    def kernels_loaded_midrun(self) -> list:
        """Compiled kernels this process loaded or compiled after this node started stepping (each
        such load stalls the loop for 0.1-0.2 s; ``stages.warm_core`` exists to make this empty)."""
        if self.kernels0 is None:
            return []
        now = loaded_overloads()   # the controllers' kernels (the simulator of a single-process
        # graph loads its metric kernels at the end of the run: not this node's)
        return sorted(k for k, v in now.items() if k.startswith("ftx8_control.") and v > self.kernels0.get(k, 0))

    def run_stats(self, out: dict) -> dict:
        """``out`` with the gaps beyond max_age_s whose time was dropped (StepClock) and the run-start
        figures; frozen at the run's end."""
        if self.final is not None:
            return self.final[0]
        out["slips"] = self.clock.slips
        if self.run_start is not None:
            out = self.run_start.stats(out)
        return out

    def loop_summary(self) -> dict:
        """The ``LOOP`` figures of this node, up to the run's end when the simulator announced it."""
        if self.final is not None:
            return self.final[1]
        node, clock = self.node, self.clock
        out = dict(node=node.get_name(), rate_hz=1.0 / self.policy.dt, steps=node.n_steps, **self.stats.summary(),
                   slips=clock.slips, dropped_s=clock.dropped_ns * 1e-9, decimated=clock.decimated,
                   late=self.late, failsafe_steps=node.failsafe_count)
        out["rejected"] = {tp: g.rejected for tp, g in node.in_guards.items()}
        out["kernels_loaded"] = self.kernels_loaded_midrun()
        out["in_process"] = list(node.local_inputs)   # inputs delivered in-process (localbus)
        return out

    def print_loop(self):
        """The node's ``LOOP`` line (once): when the simulator announces the end, or at exit."""
        if self.node.n_steps and not self._loop_printed:
            self._loop_printed = True
            print("LOOP " + json.dumps(self.loop_summary()), flush=True)

    def skip_loop_line(self) -> None:
        """No ``LOOP`` line at exit: for a driver whose figures are in another clock (the plant's)."""
        self._loop_printed = True

    def close(self) -> None:
        self.print_loop()


class RunStart:
    """Free-running: the run's t = 0 a reference r_q(t) follows, from ``/ftx8/run/start`` (latched,
    from the simulator or bridge: the chain's first answer), and how late this node stepped with it
    known (``start_lag_s``; beyond ``max_age_s + hold_s``, how long any input may be missing and held
    before its failsafe, the run is not clean)."""

    def __init__(self, node):
        self.node = node
        self.t_ns = None         # the run's t = 0 (ns)
        self.lag_ns = None       # stamp of the first step taken with it known, less it
        self.rejected = 0
        node.create_subscription(Header, topics.RUN_START, guarded(node, self._on_run_start), qos.LATCHED)

    def _on_run_start(self, msg):
        """A stamp ahead of this node's clock (beyond ``future_tol_s``), or a second, different run
        start, is rejected (counted in ``rejected``: the run is not clean)."""
        t_ns, by = cv.run_start_of(msg)
        log = self.node.get_logger()
        if self.t_ns is not None:
            if t_ns != self.t_ns:
                self.rejected += 1
                log.error(f"a second run start {t_ns * 1e-9:.6f} s from {by!r} ignored: this run "
                          f"started at {self.t_ns * 1e-9:.6f} s")
            return
        ahead = (t_ns - self.node.now_ns()) * 1e-9
        if ahead > self.node.policy.future_tol_s:
            self.rejected += 1
            log.error(f"run start from {by!r} rejected: stamped {ahead:.3f} s ahead of this node's clock")
            return
        self.t_ns = t_ns
        log.info(f"run start from {by!r} at {t_ns * 1e-9:.6f} s: the reference runs from it")

    def times(self, t_ns, n, dt):
        """The run's time at the n block steps (``timing.run_times``: r_q(0) until the start is known)."""
        if self.lag_ns is None and self.t_ns is not None:
            self.lag_ns = max(0, t_ns - self.t_ns)
        return timing.run_times(t_ns, self.t_ns, n, dt)

    def stats(self, out: dict) -> dict:
        rp = self.node.rp
        return dict(out, rejected=dict(out["rejected"], **{topics.RUN_START: self.rejected}),
                    start_lag_s=None if self.lag_ns is None else self.lag_ns * 1e-9,
                    start_lag_limit_s=rp["max_age_s"] + rp["hold_s"])


STAGE_MODES = {steppolicy.LockstepPolicy.mode: LockstepStage, steppolicy.FreePolicy.mode: FreeStage}
