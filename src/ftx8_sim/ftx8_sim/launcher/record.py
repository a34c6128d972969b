"""The run record of a launcher run: the simulator's metrics merged with every node's stats, the
summary printed, the record written (``--json``: simulate.py's keys plus the graph's figures)."""
from __future__ import annotations

import sys

from ftx8_interfaces_py import topics as tp
from ftx8_sim import run_status
from ftx8_sim.metrics import RECORD_KEYS, format_comparison, write_json_atomic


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


def run_record(rec_all: dict, stats: dict, run_id: str, bridge: bool) -> dict:
    """simulate.py's record keys, the run id, the nodes' integrity counts and the status."""
    record = {k: rec_all[k] for k in RECORD_KEYS}
    record["run_id"] = run_id
    record.update(run_status.merge_stats(stats))
    # per node: its process's thread count and real-time threads ([name, priority]; --rt-priority)
    record["sched"] = {name: st["sched"] for name, st in stats.items() if "sched" in st}
    # the nodes of the run whatever the layout (stats are written per node, not per process)
    expected = {tp.NODE_STANDIN_BRIDGE if bridge else tp.NODE_SIM, *tp.CONTROL_NODES}
    record["status"] = run_status.status_of(record, missing=expected - set(stats))
    return record


def print_summary(record: dict, rec_all: dict, loops: list, mode: str) -> None:
    for line in run_status.notes(record, rec_all.get("contact_window")):
        print(line)
    print(format_comparison(record))
    lat = rec_all.get("latency", {})
    print(f"real-time factor {rec_all.get('rtf', float('nan')):.3f}; step latency median "
          f"{lat.get('median_us', float('nan')):.0f} us, p99 {lat.get('p99_us', float('nan')):.0f} us"
          + (f"; slips {record['slips']} (real time dropped), the simulator's {rec_all.get('slips', 0)}"
             if mode == "free" else ""))
    for lp in loops:
        print(format_loop(lp))


def add_graph_figures(record: dict, rec_all: dict, loops: list, cpu_latency_us) -> None:
    """The graph's own figures beside simulate.py's record: how the run went, not only what it gave
    (``slips`` stays the graph's, every node's summed as the status counts them; the simulator's own
    is ``sim_slips``: a controller's slip is real time dropped too)."""
    record.update({k: rec_all[k] for k in ("mode", "rtf", "latency", "start_wait_s") if k in rec_all})
    record["sim_slips"] = int(rec_all.get("slips", 0))
    record["cpu_latency_us"] = cpu_latency_us   # the PM QoS request held during the run (None: none)
    if loops:
        record["loops"] = {lp["node"]: lp for lp in loops}


def report(args, rec_all: dict, stats: dict, loops: list) -> int:
    """Merge, print and write the record; the exit code (0 clean, 3 not clean, 2 unwritable --json)."""
    record = run_record(rec_all, stats, args.run_id, args.bridge)
    print_summary(record, rec_all, loops, args.mode)
    add_graph_figures(record, rec_all, loops, args.cpu_latency_us)
    if getattr(args, "plant", "ftx8") == "mujoco":   # as simulate.py --plant mujoco's record
        record.update(plant="mujoco", beam=args.beam)
    if args.json is not None:
        try:
            write_json_atomic(args.json, record)
        except OSError as exc:
            sys.stderr.write(f"launch.py: error: {args.json}: cannot write ({exc.strerror})\n")
            return 2
    return 0 if record["status"] == "ok" else run_status.EXIT_UNCLEAN
