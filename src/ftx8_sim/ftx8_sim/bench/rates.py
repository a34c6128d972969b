"""The free-running controllers at other rates (``scripts/bench/bench_rates.py``, whose docstring says
what is flown and printed): the four controller nodes in one process with a driver node that owns
the plant, on the plant's time (/clock), against the batch run."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from ftx8_control.nodes.stages import NODE_CLASSES
from ftx8_interfaces_py import cdr, conversions as cv, qos, topics
from ftx8_interfaces_py.runtime import timing
from ftx8_sim import plant
from ftx8_sim.batch import run, setup
from ftx8_sim.launcher.run_file import write_reference_file
from ftx8_sim.metrics import METRIC_KEYS, compute_metrics
from ftx8_sim.scenario import load_scenario

SETTLE_S = 1.0  # s (wall) after every link of the chain is matched, before step 0
NAMESPACE = "ftx8"


class Driver:
    """The plant side: /clock, odometry, rotor speeds and the run start out; rotor commands (by
    stamp) and the setpoint in."""

    def __init__(self):
        self.node = drv = Node("rates_driver", namespace=NAMESPACE)
        self.clock = drv.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.odom = drv.create_publisher(Odometry, topics.relative(topics.ODOM), qos.CONTROL)
        self.w = drv.create_publisher(JointState, topics.relative(topics.ROTOR_SPEED), qos.CONTROL)
        self.start = drv.create_publisher(Header, topics.relative(topics.RUN_START), qos.LATCHED)
        self.got = {}
        self.q_sp = np.full(4, np.nan)
        drv.create_subscription(JointState, topics.relative(topics.ROTOR_CMD), self._on_cmd, qos.CONTROL, raw=True)
        drv.create_subscription(PoseStamped, topics.relative(topics.SETPOINT_POSE), self._on_sp, qos.CONTROL,
                                raw=True)

    def _on_cmd(self, data):
        t_ns, w = cdr.rotor_from_cdr(data)
        self.got[t_ns] = w

    def _on_sp(self, data):
        self.q_sp = np.array(cdr.pose4_from_cdr(data)[1])


def _controller_nodes(controller: str, rate_hz: float, ref_file: Path) -> list:
    params = [Parameter("mode", value="free"), Parameter("rate_hz", value=float(rate_hz)),
              Parameter("use_sim_time", value=True), Parameter("controller", value=controller),
              Parameter("telemetry_every", value=100000)]
    nodes = []
    for cls in NODE_CLASSES.values():
        extra = [Parameter("reference_file", value=str(ref_file))] if "reference_file" in cls.EXTRA else []
        nodes.append(cls(namespace=NAMESPACE, parameter_overrides=params + extra))
    return nodes


def _connect(ex, nodes, drv: Driver, dt: float, timeout_s: float) -> None:
    """Every link of the chain matched, discovery settled, the run start in at the admittance."""
    obs, adm, pos, att = nodes
    # every link of the chain matched before step 0 (a sample sent before would be lost)
    links = [(drv.odom, 3), (drv.w, 2), (obs.pub, 1), (adm.pubs["sp"], 3), (pos.pub, 1), (att.pub, 1)]
    t0 = time.monotonic()
    while any(p.get_subscription_count() < k for p, k in links):
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() - t0 > timeout_s:
            raise RuntimeError(f"graph not connected after {timeout_s} s")
    # a writer can count a reader matched before the reader has matched the writer (it would drop
    # step 0, and a free-running node does not take a repeated stamp): let discovery settle
    t0 = time.monotonic()
    while time.monotonic() - t0 < SETTLE_S:
        ex.spin_once(timeout_sec=0.01)
    # the run starts at plant time 0, announced as any plant side does (docs/hardware_bridge.md,
    # "Run start"); the admittance's reference waits for it, so step 0 waits until it is in
    drv.start.publish(cv.run_start_msg(timing.t_ns_of(0, dt), drv.node.get_name()))
    t0 = time.monotonic()
    while adm.run_start_ns is None:
        ex.spin_once(timeout_sec=0.01)
        if time.monotonic() - t0 > timeout_s:
            raise RuntimeError(f"the admittance did not get the run start within {timeout_s} s")


def _steps(ex, drv: Driver, sc, pp, n: int, ctrl_every: int, odom_every: int, timeout_s: float) -> dict:
    """The plant stepped n times, each controller step's command held to the next (zero-order hold)."""
    dt = sc.dt
    x = plant.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    w_cmd = np.array(x.w, float)
    rows = {k: [] for k in ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")}
    for k in range(n):
        t_ns = timing.t_ns_of(k, dt)
        drv.clock.publish(cdr.clock_cdr(t_ns))
        if k % odom_every == 0:
            drv.odom.publish(cdr.odom_cdr(t_ns, x.p_n.tolist(), x.q.tolist(), x.v_b.tolist(), x.omega_b.tolist()))
        drv.w.publish(cdr.rotor_cdr(t_ns, np.asarray(x.w, float).tolist()))
        if k % ctrl_every == 0:
            tw = time.monotonic()
            while t_ns not in drv.got:
                ex.spin_once(timeout_sec=0.01)
                if time.monotonic() - tw > timeout_s:
                    raise RuntimeError(f"no rotor command for t = {k * dt:.3f} s after {timeout_s} s")
            w_cmd = np.asarray(drv.got.pop(t_ns), float)
        else:
            ex.spin_once(timeout_sec=0.0)
        f_T_n, a_n = plant.contact_truth(x, pp)
        for key, v in (("t", k * dt), ("p_n", x.p_n), ("q_sp", drv.q_sp), ("f_T_n", f_T_n),
                       ("xi", x.xi), ("a_n", a_n)):
            rows[key].append(np.array(v, float))
        if k < n - 1:
            x = plant.step(x, w_cmd, pp, dt)
    return {k: np.array(v) for k, v in rows.items()}


def fly(scenario: str, controller: str, t_end: float, rate_hz: float, odom_hz: float, ref_file: Path,
        timeout_s: float = 30.0) -> dict:
    """One flight of the four free-running controller nodes against the plant (module doc)."""
    sc, pp, _ = setup(scenario, controller, None, None, t_end=t_end)
    dt = sc.dt
    ctrl_every = int(round(1.0 / (rate_hz * dt)))
    odom_every = int(round(1.0 / (odom_hz * dt)))
    if abs(ctrl_every * rate_hz * dt - 1) > 1e-9 or abs(odom_every * odom_hz * dt - 1) > 1e-9:
        raise SystemExit(f"bench_rates.py: rate {rate_hz} Hz and odometry {odom_hz} Hz must divide "
                         f"the plant rate {1 / dt:.0f} Hz")
    n = int(round(sc.t_end / dt)) + 1
    rclpy.init()
    nodes, drv = [], None
    try:
        nodes = _controller_nodes(controller, rate_hz, ref_file)
        drv = Driver()
        ex = EventsExecutor()  # as run_nodes: about 3x less overhead per callback than the SingleThreaded one
        for nd in nodes + [drv.node]:
            ex.add_node(nd)
        _connect(ex, nodes, drv, dt, timeout_s)
        wall0 = time.monotonic()
        A = _steps(ex, drv, sc, pp, n, ctrl_every, odom_every, timeout_s)
        wall = time.monotonic() - wall0
        m = compute_metrics(A["t"], A["a_n"], A["p_n"], A["q_sp"], A["f_T_n"], A["xi"], pp.arm)
        summ = {nd.get_name(): nd.loop_summary() for nd in nodes}
        return dict(rate_hz=rate_hz, odom_hz=odom_hz, wall_s=wall, metrics=m, log=A,
                    steps={k: v["steps"] for k, v in summ.items()},
                    slips={k: v["slips"] for k, v in summ.items()},
                    failsafe_steps={k: v["failsafe_steps"] for k, v in summ.items()})
    finally:
        for nd in nodes:
            try:
                nd.mode.skip_loop_line()  # these figures are the plant's time, not the wall's
                nd.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        if drv is not None:
            # now, in this flight's context: the driver's callbacks refer to it, so the garbage
            # collector would otherwise destroy its node at some moment of the next flight
            drv.node.destroy_node()
        rclpy.try_shutdown()


def _against_batch(r: dict, b: dict, mb: dict) -> None:
    """Differences of a flight ``r`` to the batch run ``b`` (metrics ``mb``), into ``r``."""
    A = r.pop("log")
    dp = float(np.max(np.abs(A["p_n"] - b["p_n"])))
    ok = np.all(np.isfinite(A["q_sp"]), axis=1)
    dq = float(np.max(np.abs(A["q_sp"][ok, :3] - b["q_sp"][ok, :3])))
    m = r["metrics"]
    rel = {k: (m[k] / mb[k] - 1.0) if mb[k] else float("nan") for k in METRIC_KEYS}
    r.update(max_dp_m=dp, max_dq_sp_m=dq, rel=rel, first_setpoint_s=float(A["t"][np.argmax(ok)]))


def compare_rates(scenario: str, controller: str, t_end: float, rates, odom_hz: float) -> dict:
    """The batch run, then a flight per controller rate, each line printed; the figures."""
    sc = load_scenario(scenario)
    _, b = run(scenario, controller, None, log=True, t_end=t_end)
    _, pp, _ = setup(scenario, controller, None, None, t_end=t_end)
    mb = compute_metrics(b["t"], b["a_n"], b["p_n"], b["q_sp"], b["f_T_n"], b["xi"], pp.arm)
    out = dict(batch=mb, runs=[])
    with tempfile.TemporaryDirectory(prefix="ftx8_rates_") as tmp:
        ref = Path(tmp) / "reference.yaml"
        write_reference_file(ref, sc.reference)
        print("batch (all 1 kHz): " + "  ".join(f"{k} {mb[k]:.4g}" for k in METRIC_KEYS))
        for rate in rates:
            r = fly(scenario, controller, t_end, rate, odom_hz, ref)
            _against_batch(r, b, mb)
            out["runs"].append(r)
            m, rel = r["metrics"], r["rel"]
            print(f"control {rate:g} Hz, odometry {odom_hz:g} Hz: "
                  + "  ".join(f"{k} {m[k]:.4g} ({rel[k]:+.1%})" for k in METRIC_KEYS)
                  + f"; max |p_n - batch| {r['max_dp_m'] * 1e3:.2f} mm, max |q_sp - batch| "
                  f"{r['max_dq_sp_m'] * 1e3:.2f} mm; "
                  f"steps {r['steps']}, slips {sum(r['slips'].values())}, wall {r['wall_s']:.1f} s")
    return out
