#!/usr/bin/env python3
"""Start the ftx8 node graph for one Section 4 scenario, show progress, print the metrics beside the paper's.

    scripts/launch.py --scenario {yb,zb} --controller {fa,aa} --alpha A [--single-process] [--json PATH]
                      [--mode {lockstep,free}] [--t-end S] [--domain-id N] [--record BAG_DIR]
                      [--telemetry-every N] [--clock-every N] [--hold-s S] [--bridge] [--log NPZ]
                      [--foxglove [PORT]] [--scene]

One process per node by default (ftx8_sim, observer, admittance, position, attitude), or all five in
one process (--single-process). Every run gets its own ROS_DOMAIN_ID (unless --domain-id or
ROS_DOMAIN_ID is given) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The run ends when the simulator
finishes the scenario. Ctrl-C or SIGTERM stops every node cleanly (SIGINT, then SIGTERM, then
SIGKILL after a grace period); a node that dies is named with its exit code, the rest are stopped
and the launcher exits non-zero. Children also get SIGTERM if the launcher itself is killed
(PR_SET_PDEATHSIG), so no process is left behind. --json writes the same record as
scripts/simulate.py.

Rates: the per-step topics (measurement, estimate, setpoint pose, accel and rotor commands) go at
1 kHz, and so does /clock (--clock-every N to thin it); telemetry (internal states, reference,
setpoint twist/accel, ground truth) at 100 Hz unless --record (then every step, so a bag holds the
whole story) or --telemetry-every N.

Live view: --foxglove [PORT] serves the running graph on ws://127.0.0.1:PORT to Foxglove (every
topic, the 3D scene, the internal states' named fields; layout config/foxglove_layout.json);
--record BAG --scene also writes the scene into the bag, so a replay in Foxglove shows it.

Run integrity (ftx8_interfaces_py.runtime.integrity): before starting, the launcher joins the domain for a
moment and refuses (exit 2) where an ftx8 graph already runs in the namespace; during the run every
node stops the run (exit 5, named) when one of its inputs gets a second publisher. Each run has a
run id (in the record and the nodes' logs).

The record (--json, and the summary printed) says how clean the run was: ``failsafe_s``,
``rejected`` (per topic), ``slips`` (every node's, summed; ``sim_slips`` the simulator's own) and
``status`` (``ok`` or what went wrong, ftx8_sim.run_status).

Exit codes: 0 done and clean; 1 a node failed (named, with its exit code's meaning); 2 bad arguments
or configuration (a node's configuration error is printed once), or --record/--json cannot be
written (disk full, unwritable directory: one line naming the path; the bag keeps what was
flushed, for scripts/bag.py recover); 3 the run completed but was not
clean (the summary and the record's status say why); 130/143 interrupted.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = (
    ("ftx8_sim", ["-m", "ftx8_sim.nodes.sim_node"]),
    ("observer", ["-m", "ftx8_control.nodes.stages", "observer"]),
    ("admittance", ["-m", "ftx8_control.nodes.stages", "admittance"]),
    ("position", ["-m", "ftx8_control.nodes.stages", "position"]),
    ("attitude", ["-m", "ftx8_control.nodes.stages", "attitude"]),
)
SINGLE = ("graph", ["-m", "ftx8_sim.nodes.graph"])
CONTROLLERS = ("controllers", ["-m", "ftx8_control.nodes.stages", "controllers"])
from ftx8_interfaces_py.topics import LAYOUTS  # noqa: E402


def layout_specs(layout: str, bridge: bool) -> list:
    """(name, argv) of every process of a layout: ``per-node`` one per node, ``controllers`` the
    simulator (or bridge) beside the four controller nodes in one process, ``single`` all in one.
    The simulator (or bridge) comes first: the run ends when it exits."""
    plant = ("ftx8_standin_bridge", ["-m", "ftx8_sim.nodes.bridge_node"]) if bridge else NODES[0]
    if layout == "single":
        return [("graph", SINGLE[1] + (["--bridge"] if bridge else []))]
    if layout == "controllers":
        return [plant, CONTROLLERS]
    return [plant] + list(NODES[1:])


def format_loop(lp: dict) -> str:
    """One line of a free-running node's LOOP figures (ftx8_control/nodes/stages.py)."""
    per, lat, cmp_ = lp["period"], lp["latency"], lp["compute"]
    return (f"loop {lp['node']:<10} {lp['rate_hz']:.0f} Hz, {lp['steps']} steps: period median "
            f"{per['median_us'] / 1e3:.3f} p99 {per['p99_us'] / 1e3:.3f} max {per['max_us'] / 1e3:.1f} ms; "
            f"compute median {cmp_['median_us']:.0f} p99 {cmp_['p99_us']:.0f} us; latency from the measurement "
            f"median {lat['median_us'] / 1e3:.3f} p99 {lat['p99_us'] / 1e3:.3f} ms; deadline misses "
            f"{lp['deadline_misses']}, slips {lp['slips']}, failsafe steps {lp['failsafe_steps']}"
            + (f"; kernels loaded mid-run (a stall each): {', '.join(lp['kernels_loaded'])}"
               if lp.get("kernels_loaded") else ""))


def thread_cpu(children, seen: dict) -> dict:
    """CPU seconds (user + system) of every thread of every live child, by thread name (/proc);
    merged into ``seen`` (the last reading of a process that has exited stays)."""
    tick = os.sysconf("SC_CLK_TCK")
    for c in children:
        by = {}
        for task in Path(f"/proc/{c.proc.pid}/task").glob("*"):
            try:
                comm = (task / "comm").read_text().strip()
                f = (task / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            by[comm] = by.get(comm, 0.0) + (int(f[11]) + int(f[12])) / tick
        if by:
            seen[c.name] = by
    return seen


def write_thread_cpu(seen: dict, path: Path) -> None:
    lines = [f"{name}: {sum(by.values()):.2f} s CPU: " + ", ".join(
        f"{k} {v:.2f}" for k, v in sorted(by.items(), key=lambda kv: -kv[1]) if v > 0) for name, by in seen.items()]
    path.write_text("\n".join(lines) + "\n")


def _pdeathsig():
    """In the child: die with SIGTERM when the launcher dies (Linux prctl PR_SET_PDEATHSIG = 1)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


def nice_problem(nice: int) -> str:
    """'' when this process may start children at ``nice``, else why not.

    Why nice and not SCHED_FIFO: with the whole node process (Python, its executor and DDS
    threads) under SCHED_FIFO, measured here, the simulator and controllers processes each spun at
    95 % CPU for ten minutes without a step (a lock holder starved by its own process's real-time
    threads). Nice keeps the fair scheduler: a nice -10 process weighs about 9x a nice 0 one."""
    if not -20 <= nice <= 19:
        return "must be in -20..19"
    if nice < 0 and os.geteuid() != 0:
        import resource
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
        import resource
        soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
        if soft != resource.RLIM_INFINITY and soft < priority:
            return (f"not permitted: the real-time priority limit is {soft} (ulimit -r); run as root, "
                    "grant CAP_SYS_NICE or raise the limit")
    return ""


def _niced(nice: int):
    """preexec_fn: _pdeathsig, then nice ``nice`` for the child (the threads it starts, DDS ones
    included, inherit it)."""
    def pre():
        _pdeathsig()
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    return pre


def write_run_params(path: Path, args, metrics_json: Path) -> None:
    """The run file every node reads (``--params-file``), and beside it ``reference.yaml``: the
    scenario's reference for the admittance node, so the controllers fly what the plant starts from."""
    import yaml

    from ftx8_interfaces_py.config import to_dict
    from ftx8_sim.scenario import load_scenario
    sc = load_scenario(args.scenario, config_dir=args.config_dir)
    ref_file = path.parent / "reference.yaml"
    ref_file.write_text(yaml.safe_dump({"admittance": {"ros__parameters": {"reference": to_dict(sc.reference)}}}))
    tele = args.telemetry_every if args.telemetry_every is not None else (1 if args.record else 10)
    common = dict(controller=args.controller, dt=float(sc.dt), run_id=args.run_id,
                  stats_dir=str(path.parent / "stats"),
                  config_dir=str(args.config_dir or ""), mode=args.mode,
                  use_sim_time=args.mode == "lockstep", telemetry_every=int(tele),
                  extra_subscribers=1 if args.record else 0, layout=args.layout)
    if args.hold_s is not None:
        common["hold_s"] = float(args.hold_s)
    if args.rt_priority:
        common["rt_priority"] = int(args.rt_priority)
    sim = dict(scenario=args.scenario, alpha=float(args.alpha), t_end=float(args.t_end) if args.t_end is not None else 0.0,
               metrics_json=str(metrics_json), step_timeout_s=float(args.step_timeout),
               log_npz=str(args.log.resolve()) if args.log else "",
               clock_every=int(args.clock_every if args.clock_every is not None else 1),
               recorder_max_lag=RECORDER_MAX_LAG if args.record else 0)
    if args.recorder_timeout is not None:
        sim["recorder_timeout_s"] = float(args.recorder_timeout)
    # "/**/<node>": the node in any namespace (a plain "<node>" key matches it only in "/")
    doc = {"/**": {"ros__parameters": common}, "/**/ftx8_sim": {"ros__parameters": sim},
           "/**/admittance": {"ros__parameters": {"reference_file": str(ref_file)}}}
    if args.bridge:
        doc["/**/ftx8_standin_bridge"] = {"ros__parameters": dict(sim, fault=args.bridge_fault)}
    # rcl's YAML reads a bare nan as a double: the string parameter fault = "nan" is quoted
    path.write_text(yaml.safe_dump(doc).replace("fault: nan\n", "fault: 'nan'\n"))


# record.py prints this once its subscriptions to every ftx8 topic exist
READY_MARK = "[record] writing"
RECORDER_READY_S = 30.0
#: steps the recorder may fall behind before the lock-step simulator holds the next step (its
#: readers keep 1000 per topic; the telemetry topics may trail the stamped ones by a few steps)
RECORDER_MAX_LAG = 250
RECORDER_DRAIN_S = 1.0  # s between stopping the nodes and stopping the recorder


def _own_prefix(name: str, line: str):
    """One ``[name]`` prefix per line (the recorder prints its own); None for the recorder's
    per-topic ``recording`` lines (its ``writing`` and ``closed`` lines say what a user needs)."""
    tag = f"[{name}] "
    if not line.startswith(tag):
        return tag + line
    if name == "record" and line.startswith("[record] recording "):
        return None
    return line


def _recorder_error(rec) -> str:
    """The recorder's one-line error (record.py prints ``record.py: error: ...`` and exits 2)."""
    rec.thread.join(timeout=2.0)  # its last lines
    return next((ln.split("record.py: error: ", 1)[1] for ln in reversed(rec.tail) if "record.py: error: " in ln),
                " | ".join(rec.tail[-3:]))


class Child:
    def __init__(self, name, argv, env, out, nice: int = 0):
        self.name = name
        self.proc = subprocess.Popen([sys.executable, *argv], env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True,
                                     preexec_fn=_niced(nice) if nice else _pdeathsig,
                                     cwd=str(ROOT))
        self.tail: list[str] = []
        self.ready = threading.Event()  # set when the child prints READY_MARK (the recorder)
        self.thread = threading.Thread(target=self._pump, args=(out,), daemon=True)
        self.thread.start()

    def _pump(self, out):
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.tail = (self.tail + [line])[-20:]
            if READY_MARK in line:
                self.ready.set()
            out(self.name, line)

    def signal(self, sig):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass


def stop_all(children, grace=5.0):
    """SIGINT every live child, then SIGTERM, then SIGKILL; wait for each (no zombies, no orphans)."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
        live = [c for c in children if c.proc.poll() is None]
        if not live:
            break
        for c in live:
            c.signal(sig)
            c.signal(signal.SIGCONT)  # a stopped (SIGSTOP / Ctrl-Z) node acts on the signal at once
        t0 = time.monotonic()
        while time.monotonic() - t0 < wait and any(c.proc.poll() is None for c in live):
            time.sleep(0.02)
    for c in children:
        try:
            c.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass
        c.thread.join(timeout=5.0)   # the last lines (LOOP figures) of a process that just exited


# -- live view: --foxglove [PORT], --scene ------------------------------------------------
def add_live_args(ap) -> None:
    ap.add_argument("--foxglove", type=int, nargs="?", const=8765, metavar="PORT",
                    help="serve the graph live to Foxglove on ws://127.0.0.1:PORT (default 8765; scripts/foxglove.py)")
    ap.add_argument("--scene", action="store_true",
                    help="with --record: also write the Foxglove 3D scene and the named internal states into the bag")
    ap.add_argument("--record-wall-time", action="store_true",
                    help="with --record in lock-step: log times in wall time (default: sim time, from /clock)")


def live_children(args, env, out) -> list:
    """The Foxglove server beside the graph (``--foxglove``), started before the nodes."""
    if args.foxglove is None:
        return []
    return [Child("foxglove", ["-m", "ftx8_sim.nodes.foxglove_node", "--port", str(args.foxglove),
                               "--namespace", args.namespace], env, out)]


def announce_run(args, domain: int):
    """Record the running graph for ``--run latest`` (ftx8_interfaces_py.runtime.runs) and say how to join."""
    from ftx8_interfaces_py.runtime.runs import register
    path = register(args.run_id, domain, args.namespace, args.record, scenario=args.scenario,
                    controller=args.controller, mode=args.mode)
    if not args.quiet:
        sys.stderr.write(f"ftx8 launch: join this run from another terminal with --run latest (or --run {args.run_id}), "
                         f"e.g. .venv/bin/python scripts/echo.py odom --run latest; or ROS_DOMAIN_ID={domain} "
                         f"and namespace /{args.namespace.strip('/')}\n")
    return path


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb", help="contact case (default yb)")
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
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free id in 1..101 claimed for this run, "
                         "ftx8_interfaces_py.runtime.domains)")
    ap.add_argument("--step-timeout", type=float, default=5.0,
                    help="lock-step: wall seconds before a silent topic stops the run (default 5)")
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
    add_live_args(ap)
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
    args = ap.parse_args(argv)
    if args.nice:
        problem = nice_problem(args.nice)
        if problem:
            ap.error(f"--nice {args.nice}: {problem}")
    if args.rt_priority:
        problem = rt_problem(args.rt_priority)
        if problem:
            ap.error(f"--rt-priority {args.rt_priority}: {problem}")
    if args.cpu_latency_us is not None:
        from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest, RealtimeError
        try:
            CpuLatencyRequest(args.cpu_latency_us).release()   # can it be made? (held in main)
        except RealtimeError as exc:
            ap.error(f"--cpu-latency-us {args.cpu_latency_us}: {exc}")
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
    if args.t_end is not None and not 0 < args.t_end <= 3600:
        # 0 is not "the scenario's duration" here: leave --t-end out for that (the simulator's run
        # parameter t_end keeps 0 = the scenario file's value, which is what the launcher passes then)
        ap.error(f"--t-end {args.t_end:g}: must be in (0, 3600] s (leave it out for the scenario file's duration)")
    if not 0 < args.alpha <= 10:
        ap.error(f"--alpha {args.alpha}: must be in (0, 10]")
    if args.recorder_timeout is not None and not 0.1 <= args.recorder_timeout <= 600:
        ap.error(f"--recorder-timeout {args.recorder_timeout:g}: must be in [0.1, 600] s")
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    for name in ("telemetry_every", "clock_every"):
        v = getattr(args, name)
        if v is not None and not 1 <= v <= 1000:
            ap.error(f"--{name.replace('_', '-')} {v}: must be in 1..1000")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    args.run_id = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    cpu_latency = None   # held until the launcher exits (the kernel drops it with the process too)
    if args.cpu_latency_us is not None:
        from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest
        cpu_latency = CpuLatencyRequest(args.cpu_latency_us)  # noqa: F841 - held by reference
    claim = None  # held until the launcher exits: no other run or test suite takes this domain
    if args.domain_id is not None:
        domain = args.domain_id
    elif os.environ.get("ROS_DOMAIN_ID", "").strip():
        raw = os.environ["ROS_DOMAIN_ID"].strip()
        if not raw.isdigit() or not 0 <= int(raw) <= 232:
            sys.stderr.write(f"launch.py: error: ROS_DOMAIN_ID={raw!r} in the environment: must be an integer "
                             "in 0..232 (or unset it for a per-run domain)\n")
            return 2
        domain = int(raw)
    else:
        from ftx8_interfaces_py.runtime.domains import DomainError, claim_domain
        try:
            claim = claim_domain()
        except DomainError as e:
            sys.stderr.write(f"launch.py: error: {e}\n")
            return 2
        domain = claim.id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    tty = sys.stderr.isatty()
    state = {"progress": ""}
    lock = threading.Lock()

    loops = state["loops"] = []
    seen_config = set()

    def out(name, line):
        with lock:
            if line.startswith("LOOP "):  # a free-running node's loop figures, at exit
                loops.append(json.loads(line[5:]))
                return
            if "invalid parameter, stopping:" in line:  # every process of the run says the same once
                what = line.split("invalid parameter, stopping:", 1)[1].strip()
                what = what.split(": ", 1)[1] if what.startswith("node ") and ": " in what else what
                if what in seen_config:
                    return
                seen_config.add(what)
            if line.startswith("PROGRESS "):
                kv = dict(p.split("=") for p in line.split()[1:])
                msg = f"t = {float(kv['t']):7.2f} / {float(kv['t_end']):.2f} s   real-time factor {float(kv['rtf']):.3f}"
                if tty:
                    sys.stderr.write("\r" + msg)
                elif not args.quiet:
                    sys.stderr.write(msg + "\n")
                state["progress"] = msg
                return
            if args.quiet and not any(w in line for w in ("ERROR", "FATAL", "invalid", "Traceback")):
                return
            if name == "record" and ("record.py: error: " in line or "cannot write (" in line):
                return  # a storage error: the launcher reports it itself, once
            line = _own_prefix(name, line)
            if line is None:
                return
            sys.stderr.write(("\n" if tty and state["progress"] else "") + line + "\n")

    stop_sig = []

    def on_signal(sig, _frame):
        stop_sig.append(sig)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    with tempfile.TemporaryDirectory(prefix="ftx8_launch_") as tmp:
        tmp = Path(tmp)
        metrics = tmp / "metrics.json"
        params = tmp / "run.yaml"
        (tmp / "stats").mkdir()
        write_run_params(params, args, metrics)
        # a run the launchers of this machine registered on the same domain and namespace
        # (ftx8_interfaces_py.runtime.runs): look longer for its nodes (discovery under load can take more
        # than the usual 0.8 s), and refuse even if they are not seen
        from ftx8_interfaces_py.runtime.runs import live_runs
        ns = "/" + args.namespace.strip("/")
        known = [r for r in live_runs() if r.get("domain") == domain and "/" + str(r.get("namespace", "")).strip("/") == ns]
        others = existing_graph(env, args.namespace, 3.0 if known else 0.8)
        if known and not others:
            others = [f"run {r.get('run_id')} (launcher pid {r.get('pid')})" for r in known]
        if others:
            sys.stderr.write(f"launch.py: error: an ftx8 graph already runs on ROS_DOMAIN_ID={domain} in namespace "
                             f"/{args.namespace.strip('/')} (nodes {others}); choose another --domain-id or "
                             "--namespace, or stop it\n")
            return 2
        ros = ["--ros-args", "--params-file", str(params)]
        graph = ROOT / "config" / "graph.yaml"
        if graph.exists():
            ros = ["--ros-args", "--params-file", str(graph), "--params-file", str(params)]
        ros += ["-r", f"__ns:=/{args.namespace.strip('/')}"]  # the nodes' topic names are relative
        specs = layout_specs(args.layout, args.bridge)
        sys.stderr.write(f"ftx8 launch: {args.scenario} {args.controller} alpha={args.alpha:g} mode={args.mode} "
                         f"layout {args.layout} ({len(specs)} process{'es' if len(specs) > 1 else ''}) "
                         f"ROS_DOMAIN_ID={domain} run {args.run_id}"
                         + (f" cpu-latency {args.cpu_latency_us} us" if args.cpu_latency_us is not None else "")
                         + "\n")
        children = []
        rc = 0
        run_file = announce_run(args, domain)
        cpu_seen = {}
        try:
            if args.record:
                rec = Child("record", [str(ROOT / "scripts" / "record.py"), "--all", "--progress", "-o",
                                       str(args.record), "--namespace", args.namespace]
                            + (["--scene"] if args.scene else [])
                            + (["--use-sim-time"] if args.mode == "lockstep" and not args.record_wall_time else []),
                            env, out)
                children.append(rec)
                # start the nodes only once the recorder subscribes, or the bag misses the first steps
                t0 = time.monotonic()
                while not rec.ready.wait(0.05):
                    if rec.proc.poll() is not None or time.monotonic() - t0 > RECORDER_READY_S or stop_sig:
                        break
                if not rec.ready.is_set() and not stop_sig:
                    if rec.proc.poll() is not None and rec.proc.returncode == 2:  # bad output directory
                        sys.stderr.write(f"ftx8 launch: error: {_recorder_error(rec)}\n")
                        rc = 2
                    else:
                        why = (f"exited with code {rec.proc.returncode}" if rec.proc.poll() is not None
                               else f"not ready after {RECORDER_READY_S:.0f} s")
                        sys.stderr.write(f"ftx8 launch: recorder {why}: " + " | ".join(rec.tail[-3:]) + "\n")
                        rc = 1
            if rc == 0:
                children += live_children(args, env, out)
                for name, argv_ in specs:
                    if args.profile:
                        args.profile.mkdir(parents=True, exist_ok=True)
                        argv_ = ["-m", "cProfile", "-o", str(args.profile / f"{name}.prof"), *argv_]
                    children.append(Child(name, argv_ + ros, env, out, nice=args.nice))
            main_name = specs[0][0]
            cpu_seen, t_cpu = {}, 0.0
            while rc == 0:
                if args.profile and time.monotonic() - t_cpu > 0.5:
                    t_cpu = time.monotonic()
                    thread_cpu(children, cpu_seen)
                if stop_sig:
                    sys.stderr.write(f"\nftx8 launch: {signal.Signals(stop_sig[0]).name}, stopping all nodes\n")
                    rc = 128 + stop_sig[0]
                    break
                dead = [c for c in children if c.proc.poll() is not None]
                main_child = next(c for c in children if c.name == main_name)
                if main_child in dead and main_child.proc.returncode == 0:
                    break  # the scenario is over
                failed = [c for c in dead if c is not main_child or c.proc.returncode != 0]
                if failed:
                    c = failed[0]
                    code = c.proc.returncode
                    if c.name == "record" and code == 2:  # a storage error (disk full): named, exit 2
                        sys.stderr.write(f"\nftx8 launch: error: {_recorder_error(c)}; stopping the nodes\n")
                        rc = 2
                        break
                    from ftx8_interfaces_py.runtime.exits import EXIT_CONFIG, EXIT_MEANING
                    how = (f"signal {signal.Signals(-code).name}" if code < 0
                           else f"exit code {code}" + (f": {EXIT_MEANING[code]}" if code in EXIT_MEANING else ""))
                    sys.stderr.write(f"\nftx8 launch: node '{c.name}' died ({how}); stopping the others\n")
                    rc = 2 if code == EXIT_CONFIG else 1
                    break
                time.sleep(0.05)
        finally:
            from ftx8_interfaces_py.runtime.runs import unregister
            unregister(run_file)
            if args.profile:
                write_thread_cpu(thread_cpu(children, cpu_seen), args.profile / "threads.txt")
            # the nodes first; the recorder a moment later, so the last steps still in flight reach it
            nodes = [c for c in children if c.name != "record"]
            stop_all(nodes)
            if len(nodes) < len(children):
                time.sleep(RECORDER_DRAIN_S)
                stop_all(children)
        if tty and state["progress"]:
            sys.stderr.write("\n")
        if rc != 0:
            return rc
        if not metrics.exists():
            sys.stderr.write("ftx8 launch: the simulator wrote no metrics\n")
            return 1
        rec_all = json.loads(metrics.read_text())
        stats = {p.stem: json.loads(p.read_text()) for p in sorted((tmp / "stats").glob("*.json"))}
    from ftx8_sim.metrics import RECORD_KEYS, format_comparison, write_json_atomic
    from ftx8_sim import run_status
    record = {k: rec_all[k] for k in RECORD_KEYS}
    record["run_id"] = args.run_id
    record.update(run_status.merge_stats(stats))
    # per node: its process's thread count and real-time threads ([name, priority]; --rt-priority)
    record["sched"] = {name: st["sched"] for name, st in stats.items() if "sched" in st}
    # the nodes of the run whatever the layout (stats are written per node, not per process)
    expected = {"ftx8_standin_bridge" if args.bridge else "ftx8_sim", "observer", "admittance", "position", "attitude"}
    record["status"] = run_status.status_of(record, missing=expected - set(stats))
    for line in run_status.notes(record, rec_all.get("contact_window")):
        print(line)
    print(format_comparison(record))
    lat = rec_all.get("latency", {})
    print(f"real-time factor {rec_all.get('rtf', float('nan')):.3f}; step latency median "
          f"{lat.get('median_us', float('nan')):.0f} us, p99 {lat.get('p99_us', float('nan')):.0f} us"
          + (f"; slips {record['slips']} (real time dropped), the simulator's {rec_all.get('slips', 0)}"
             if args.mode == "free" else ""))
    for lp in loops:
        print(format_loop(lp))
    # the graph's own figures beside simulate.py's record: how the run went, not only what it gave
    # (``slips`` stays the graph's, every node's summed as the status counts them; the simulator's own
    # is ``sim_slips``: a controller's slip is real time dropped too)
    record.update({k: rec_all[k] for k in ("mode", "rtf", "latency", "start_wait_s") if k in rec_all})
    record["sim_slips"] = int(rec_all.get("slips", 0))
    record["cpu_latency_us"] = args.cpu_latency_us   # the PM QoS request held during the run (None: none)
    if loops:
        record["loops"] = {lp["node"]: lp for lp in loops}
    if args.json is not None:
        try:
            write_json_atomic(args.json, record)
        except OSError as exc:
            sys.stderr.write(f"launch.py: error: {args.json}: cannot write ({exc.strerror})\n")
            return 2
    return 0 if record["status"] == "ok" else run_status.EXIT_UNCLEAN


def existing_graph(env, namespace: str, wait_s: float = 0.8) -> list:
    """ftx8 graph nodes already in ``namespace`` on the run's domain (ftx8_interfaces_py.runtime.integrity),
    looked for up to ``wait_s``."""
    p = subprocess.run([sys.executable, "-m", "ftx8_interfaces_py.runtime.integrity", namespace.strip("/"), str(wait_s)],
                       env=env, capture_output=True, text=True, timeout=60, cwd=str(ROOT))
    try:
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        sys.stderr.write(f"ftx8 launch: warning: could not look for another graph on the domain: {p.stderr[-300:]}\n")
        return []


if __name__ == "__main__":
    sys.exit(main())
