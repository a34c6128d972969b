"""One launcher run from start to exit code: its domain, the refusal of a second graph, the
children started in order, watched until the simulator finishes or one dies, and stopped."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ftx8_interfaces_py.runtime.domains import DomainError, claim_domain
from ftx8_interfaces_py.runtime.exits import EXIT_CONFIG, EXIT_MEANING
from ftx8_interfaces_py.runtime.rt import CpuLatencyRequest
from ftx8_interfaces_py.runtime.transport import default_profile_dir, nonblocking_env
from ftx8_interfaces_py.runtime.runs import live_runs, unregister

from .children import (RECORDER_NICE_LOCKSTEP, Child, recorder_error, start_recorder, stop_nodes_then_recorder,
                       thread_cpu, write_thread_cpu)
from .live import announce_run, live_children
from .output import NodeOutput
from .record import report
from .run_file import layout_specs, ros_args, write_run_params

POLL_S = 0.05      # s between looks at the children
PROFILE_S = 0.5    # s between readings of the children's thread CPU times (--profile)


def pick_domain(args):
    """(domain, claim): --domain-id, else $ROS_DOMAIN_ID, else a free id claimed for the run (the
    claim is held until the launcher exits: no other run or test suite takes it); (None, None)
    after printing why not."""
    if args.domain_id is not None:
        return args.domain_id, None
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if raw:
        if not raw.isdigit() or not 0 <= int(raw) <= 232:
            sys.stderr.write(f"launch.py: error: ROS_DOMAIN_ID={raw!r} in the environment: must be an integer "
                             "in 0..232 (or unset it for a per-run domain)\n")
            return None, None
        return int(raw), None
    try:
        claim = claim_domain()
    except DomainError as e:
        sys.stderr.write(f"launch.py: error: {e}\n")
        return None, None
    return claim.id, claim


def child_env(base, domain: int, mode: str) -> dict:
    """The environment of every child: ``base`` on the run's domain, localhost only, unbuffered;
    free-running also on UDP only, so that no publication waits for a stopped reader
    (``ftx8_interfaces_py.runtime.transport``; a profiles file or RMW set in ``base`` is kept)."""
    env = dict(base, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return nonblocking_env(env, default_profile_dir()) if mode == "free" else env


def existing_graph(env, namespace: str, cwd, wait_s: float = 0.8) -> list:
    """ftx8 graph nodes already in ``namespace`` on the run's domain (ftx8_interfaces_py.runtime.integrity),
    looked for up to ``wait_s``."""
    p = subprocess.run([sys.executable, "-m", "ftx8_interfaces_py.runtime.integrity", namespace.strip("/"), str(wait_s)],
                       env=env, capture_output=True, text=True, timeout=60, cwd=str(cwd))
    try:
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        sys.stderr.write(f"ftx8 launch: warning: could not look for another graph on the domain: {p.stderr[-300:]}\n")
        return []


def another_graph(args, env, domain: int, cwd) -> bool:
    """True (said why) where an ftx8 graph already runs on the domain in the namespace. A run the
    launchers of this machine registered there (ftx8_interfaces_py.runtime.runs) is looked for
    longer (discovery under load can take more than the usual 0.8 s) and refused even unseen."""
    ns = "/" + args.namespace.strip("/")
    known = [r for r in live_runs() if r.get("domain") == domain and "/" + str(r.get("namespace", "")).strip("/") == ns]
    others = existing_graph(env, args.namespace, cwd, 3.0 if known else 0.8)
    if known and not others:
        others = [f"run {r.get('run_id')} (launcher pid {r.get('pid')})" for r in known]
    if others:
        sys.stderr.write(f"launch.py: error: an ftx8 graph already runs on ROS_DOMAIN_ID={domain} in namespace "
                         f"/{args.namespace.strip('/')} (nodes {others}); choose another --domain-id or "
                         "--namespace, or stop it\n")
    return bool(others)


def recorder_argv(args, root: Path) -> list[str]:
    return ([str(root / "scripts" / "record.py"), "--all", "--progress", "-o", str(args.record),
             "--namespace", args.namespace]
            + (["--scene"] if args.scene else [])
            + (["--use-sim-time"] if args.mode == "lockstep" and not args.record_wall_time else []))


def start_nodes(specs, ros, args, env, out, cwd) -> list:
    nodes = []
    for name, argv_ in specs:
        if args.profile:
            args.profile.mkdir(parents=True, exist_ok=True)
            argv_ = ["-m", "cProfile", "-o", str(args.profile / f"{name}.prof"), *argv_]
        nodes.append(Child(name, argv_ + ros, env, out, cwd, nice=args.nice))
    return nodes


def _failure(c) -> int:
    """Say why child ``c`` ended the run; the launcher's exit code."""
    code = c.proc.returncode
    if c.name == "record" and code == 2:  # a storage error (disk full): named, exit 2
        sys.stderr.write(f"\nftx8 launch: error: {recorder_error(c)}; stopping the nodes\n")
        return 2
    how = (f"signal {signal.Signals(-code).name}" if code < 0
           else f"exit code {code}" + (f": {EXIT_MEANING[code]}" if code in EXIT_MEANING else ""))
    sys.stderr.write(f"\nftx8 launch: node '{c.name}' died ({how}); stopping the others\n")
    return 2 if code == EXIT_CONFIG else 1


def watch(children, main_name: str, stop_sig: list, profile, cpu_seen: dict) -> int:
    """Until the simulator (``main_name``) exits 0: 0; a signal: 128 + it; a child that dies: _failure."""
    t_cpu = 0.0
    main_child = next(c for c in children if c.name == main_name)
    while True:
        if profile and time.monotonic() - t_cpu > PROFILE_S:
            t_cpu = time.monotonic()
            thread_cpu(children, cpu_seen)
        if stop_sig:
            sys.stderr.write(f"\nftx8 launch: {signal.Signals(stop_sig[0]).name}, stopping all nodes\n")
            return 128 + stop_sig[0]
        dead = [c for c in children if c.proc.poll() is not None]
        if main_child in dead and main_child.proc.returncode == 0:
            return 0  # the scenario is over
        failed = [c for c in dead if c is not main_child or c.proc.returncode != 0]
        if failed:
            return _failure(failed[0])
        time.sleep(POLL_S)


def run_children(args, specs, ros, env, out, stop_sig, root: Path, domain: int) -> int:
    """Recorder (``--record``), live view, nodes; watched; then every child stopped and reaped."""
    children, rc = [], 0
    run_file = announce_run(args, domain)
    cpu_seen: dict = {}
    try:
        if args.record:
            rec, rc = start_recorder(recorder_argv(args, root), env, out, root, stop_sig,
                                     nice=RECORDER_NICE_LOCKSTEP if args.mode == "lockstep"
                                     and args.layout != "single" else 0)
            children.append(rec)
        if rc == 0:
            children += live_children(args, env, out, root)
            children += start_nodes(specs, ros, args, env, out, root)
            rc = watch(children, specs[0][0], stop_sig, args.profile, cpu_seen)
    finally:
        unregister(run_file)
        if args.profile:
            write_thread_cpu(thread_cpu(children, cpu_seen), args.profile / "threads.txt")
        stop_nodes_then_recorder(children)
    return rc


def _banner(args, specs, domain: int) -> str:
    return (f"ftx8 launch: {args.scenario} {args.controller} alpha={args.alpha:g} mode={args.mode} "
            f"layout {args.layout} ({len(specs)} process{'es' if len(specs) > 1 else ''}) "
            f"ROS_DOMAIN_ID={domain} run {args.run_id}"
            + (f" cpu-latency {args.cpu_latency_us} us" if args.cpu_latency_us is not None else "")
            + "\n")


def run(args, root: Path) -> int:
    """The launcher's run for parsed ``args`` (args.parse); ``root`` holds config/ and scripts/."""
    args.run_id = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    # held until the launcher exits (the kernel drops it with the process too)
    cpu_latency = CpuLatencyRequest(args.cpu_latency_us) if args.cpu_latency_us is not None else None  # noqa: F841
    domain, claim = pick_domain(args)  # noqa: F841 - the claim is held by reference
    if domain is None:
        return 2
    env = child_env(os.environ, domain, args.mode)
    out = NodeOutput(args.quiet)
    stop_sig: list = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda s, _frame: stop_sig.append(s))
    with tempfile.TemporaryDirectory(prefix="ftx8_launch_") as tmp:
        tmp = Path(tmp)
        metrics = tmp / "metrics.json"
        params = tmp / "run.yaml"
        (tmp / "stats").mkdir()
        write_run_params(params, args, metrics)
        if another_graph(args, env, domain, root):
            return 2
        specs = layout_specs(args.layout, args.bridge)
        sys.stderr.write(_banner(args, specs, domain))
        rc = run_children(args, specs, ros_args(params, root, args.namespace), env, out, stop_sig, root, domain)
        out.end_progress()
        if rc != 0:
            return rc
        if not metrics.exists():
            sys.stderr.write("ftx8 launch: the simulator wrote no metrics\n")
            return 1
        rec_all = json.loads(metrics.read_text())
        stats = {p.stem: json.loads(p.read_text()) for p in sorted((tmp / "stats").glob("*.json"))}
    return report(args, rec_all, stats, out.loops)
