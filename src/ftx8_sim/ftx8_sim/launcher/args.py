"""The launcher's command line (``scripts/launch.py``) and its checks: a bad value is an argparse error (exit 2)."""
from __future__ import annotations

import argparse
import os
import resource
from pathlib import Path

from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError
from ftx8_interfaces_py.topics import LAYOUTS

from .live import add_live_args

#: ftx8_sim.scenario.SCENARIOS, written out: importing the scenario module loads the compiled core
#: (numba, seconds), and --help and a bad argument answer at once (test/unit/test_scenario_sysid.py)
SCENARIOS = ("yb", "zb", "sysid")

DESCRIPTION = ("Start the ftx8 node graph for one Section 4 scenario, show progress, print the metrics "
               "beside the paper's.")


def nice_problem(nice: int) -> str:
    """'' when this process may start children at ``nice``, else why not.

    Why nice and not SCHED_FIFO: with the whole node process (Python, its executor and DDS
    threads) under SCHED_FIFO, measured here, the simulator and controllers processes each spun at
    95 % CPU for ten minutes without a step (a lock holder starved by its own process's real-time
    threads). Nice keeps the fair scheduler: a nice -10 process weighs about 9x a nice 0 one."""
    if not -20 <= nice <= 19:
        return "must be in -20..19"
    if nice < 0 and os.geteuid() != 0:
        soft, _hard = resource.getrlimit(resource.RLIMIT_NICE)   # allows nice down to 20 - soft
        if soft != resource.RLIM_INFINITY and 20 - soft > nice:
            return (f"not permitted: the nice limit allows {20 - soft} at best (ulimit -e {soft}); run as root, "
                    "grant CAP_SYS_NICE or raise the limit")
    return ""


def rt_problem(priority: int) -> str:
    """'' when the node processes may put their executor threads under SCHED_FIFO at
    ``priority``, else why not (the nodes check again: runtime.run_nodes)."""
    if not 1 <= priority <= 99:
        return "must be in 1..99 (0: off)"
    if os.geteuid() != 0:
        soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
        if soft != resource.RLIM_INFINITY and soft < priority:
            return (f"not permitted: the real-time priority limit is {soft} (ulimit -r); run as root, "
                    "grant CAP_SYS_NICE or raise the limit")
    return ""


def _run_args(ap) -> None:
    """What runs: scenario, controller, layout, mode, duration, configuration, domain."""
    ap.add_argument("--scenario", choices=SCENARIOS, default="yb",
                    help="contact case yb or zb (default yb), or sysid: the identification flight (docs/sysid.md)")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa", help="admittance (default aa)")
    ap.add_argument("--alpha", type=float, default=1.0, help="beam scaling alpha (default 1.0)")
    ap.add_argument("--layout", choices=LAYOUTS, default=None,
                    help="processes: per-node (one per node, default), controllers (the four controller nodes "
                         "in one process beside the simulator or bridge), single (all in one)")
    ap.add_argument("--single-process", action="store_true", help="all nodes in one process (= --layout single)")
    ap.add_argument("--json", type=Path, help="write the metrics record here (as scripts/simulate.py, plus mode, slips, rtf, latency)")
    ap.add_argument("--mode", choices=("lockstep", "free"), default="lockstep",
                    help="lockstep: sim time, deterministic (default); free: wall clock")
    ap.add_argument("--t-end", type=float, help="override the scenario duration (s)")
    ap.add_argument("--config-dir", type=Path, help="config directory (default: the repo's config/)")
    ap.add_argument("--plant", choices=("ftx8", "mujoco"), default="ftx8",
                    help="the simulated world: ftx8 (our plant, default) or mujoco (MuJoCo integrates and "
                         "gives the contact force: docs/mujoco.md); the controllers are the same")
    ap.add_argument("--beam", choices=("tip", "elastic"), default="tip",
                    help="with --plant mujoco: the paper's lumped tip (default) or an elastic cantilever")
    ap.add_argument("--plant-config-dir", type=Path, help="the simulated plant's own vehicle.yaml and sim.yaml "
                    "(default: --config-dir's); the controllers keep --config-dir")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free id in 1..101 claimed for this run, "
                         "ftx8_interfaces_py.runtime.domains)")
    ap.add_argument("--step-timeout", type=float, default=5.0,
                    help="lock-step: wall seconds before a silent topic stops the run (default 5)")


def _io_args(ap) -> None:
    """What the run writes and how often: bag, telemetry and /clock rates, bridge, log, namespace."""
    ap.add_argument("--record", type=Path, metavar="BAG_DIR",
                    help="also record every topic (scripts/record.py); telemetry and /clock then every step")
    ap.add_argument("--recorder-timeout", type=float, metavar="S",
                    help="lock-step: wall seconds the simulator holds for a recorder (record.py --progress) "
                         "whose progress has stopped before the run stops (default 10; 0.1..600)")
    ap.add_argument("--telemetry-every", type=int, metavar="N",
                    help="steps between telemetry messages (internal states, reference, ground truth); "
                         "default 10 (100 Hz), 1 with --record")
    ap.add_argument("--clock-every", type=int, metavar="N",
                    help="lock-step: steps between /clock messages; default 1 (every step); 10 is ~10%% faster")
    ap.add_argument("--hold-s", type=float, metavar="S",
                    help="how long a node holds a rejected/missing input before its failsafe (default 0.1)")
    ap.add_argument("--bridge", action="store_true",
                    help="replace the simulator by the stand-in hardware bridge (latency + noise)")
    ap.add_argument("--bridge-fault", choices=("none", "latency", "nan", "drop", "frame"), default="none",
                    help="with --bridge --mode free: a contract violation of the stand-in bridge for "
                         "scripts/check_bridge.py to name (ftx8_sim/nodes/bridge_node.py)")
    ap.add_argument("--log", type=Path, help="write the metric time series (t, p_n, q_sp, f_T_n, xi, a_n) .npz")
    ap.add_argument("--namespace", default="ftx8", metavar="NS",
                    help="ROS namespace of every node and topic (default ftx8: /ftx8/odom, ...); /clock stays global")
    ap.add_argument("--quiet", action="store_true", help="no node output except errors and the result")


def _sched_args(ap) -> None:
    """How the node processes run: profiling, nice, SCHED_FIFO, the PM QoS CPU latency request."""
    ap.add_argument("--profile", type=Path, metavar="DIR",
                    help="profile every process: cProfile of its Python thread into DIR/<process>.prof, and "
                         "the CPU seconds of each of its threads (DDS ones included) into DIR/threads.txt at the end")
    ap.add_argument("--nice", type=int, default=0, metavar="N",
                    help="run the node processes (all their threads) at nice N, -20..19; negative puts the "
                         "control loop ahead of other CPU load on the machine, as a flight computer would "
                         "(needs root, CAP_SYS_NICE or a nice limit, ulimit -e). Default 0")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="P",
                    help="run the thread that spins each node process's executor (every callback) under "
                         "SCHED_FIFO at priority P, 1..99, its middleware threads staying at the fair "
                         "scheduler, as a flight computer runs its control loop "
                         "(runtime.executor_thread_realtime; needs root, CAP_SYS_NICE or ulimit -r P). Default 0: off")
    ap.add_argument("--cpu-latency-us", type=int, metavar="US",
                    help="hold a PM QoS CPU latency request of US microseconds (0..100000) while the graph runs "
                         "(/dev/cpu_dma_latency, ftx8_interfaces_py.runtime.rt.CpuLatencyRequest): idle CPUs stay in idle "
                         "states that wake within US, 0 = polling, as cyclictest does; every hop of the graph wakes "
                         "a CPU. Costs power; needs root. Default: no request")


def build_parser(description: str = DESCRIPTION) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    _run_args(ap)
    _io_args(ap)
    add_live_args(ap)
    _sched_args(ap)
    return ap


def _check_sched(ap, args) -> None:
    if args.nice:
        problem = nice_problem(args.nice)
        if problem:
            ap.error(f"--nice {args.nice}: {problem}")
    if args.rt_priority:
        problem = rt_problem(args.rt_priority)
        if problem:
            ap.error(f"--rt-priority {args.rt_priority}: {problem}")
    if args.cpu_latency_us is not None:
        try:
            CpuLatencyRequest(args.cpu_latency_us).release()   # can it be made? (held in the run)
        except RealtimeError as exc:
            ap.error(f"--cpu-latency-us {args.cpu_latency_us}: {exc}")


def _check_run(ap, args) -> None:
    if args.scene and not args.record:
        ap.error("--scene writes the 3D scene into the --record bag: give --record BAG_DIR too")
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        ap.error(f"--foxglove {args.foxglove}: port must be in 0..65535")
    if args.single_process and args.layout not in (None, "single"):
        ap.error(f"--single-process is --layout single; it contradicts --layout {args.layout}")
    args.layout = "single" if args.single_process else (args.layout or "per-node")
    if args.bridge_fault != "none" and not (args.bridge and args.mode == "free"):
        ap.error(f"--bridge-fault {args.bridge_fault} needs --bridge --mode free")
    args.single_process = args.layout == "single"
    if not all(part.isidentifier() for part in args.namespace.strip("/").split("/")):
        ap.error(f"--namespace {args.namespace!r}: expected names of letters, digits and _ separated by /")


def _check_values(ap, args) -> None:
    if args.t_end is not None and not 0 < args.t_end <= 3600:
        # 0 is not "the scenario's duration" here: leave --t-end out for that (the simulator's run
        # parameter t_end keeps 0 = the scenario file's value, which is what the launcher passes then)
        ap.error(f"--t-end {args.t_end:g}: must be in (0, 3600] s (leave it out for the scenario file's duration)")
    if not 0 < args.alpha <= 10:
        ap.error(f"--alpha {args.alpha}: must be in (0, 10]")
    if args.plant == "mujoco" and args.bridge:
        ap.error("--plant mujoco with --bridge: the stand-in bridge flies our plant (the bridge template "
                 "flies MuJoCo through its plug: docs/mujoco.md)")
    if args.plant == "mujoco" and args.scenario == "sysid":
        ap.error("--plant mujoco --scenario sysid: the MuJoCo world is built for the Section 4 cases (yb, zb)")
    if args.plant == "mujoco" and args.plant_config_dir is not None:
        ap.error("--plant-config-dir is our plant's; the MuJoCo model is generated from --config-dir")
    if args.beam != "tip" and args.plant != "mujoco":
        ap.error(f"--beam {args.beam}: only with --plant mujoco")
    if args.plant_config_dir is not None and not args.plant_config_dir.is_dir():
        ap.error(f"--plant-config-dir {args.plant_config_dir}: not a directory")
    if args.recorder_timeout is not None and not 0.1 <= args.recorder_timeout <= 600:
        ap.error(f"--recorder-timeout {args.recorder_timeout:g}: must be in [0.1, 600] s")
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    for name in ("telemetry_every", "clock_every"):
        v = getattr(args, name)
        if v is not None and not 1 <= v <= 1000:
            ap.error(f"--{name.replace('_', '-')} {v}: must be in 1..1000")


def parse(argv=None, description: str = DESCRIPTION) -> argparse.Namespace:
    """The launcher's arguments, checked (``ap.error``: exit 2 naming the flag and its bound)."""
    ap = build_parser(description)
    args = ap.parse_args(argv)
    _check_sched(ap, args)
    _check_run(ap, args)
    _check_values(ap, args)
    return args
