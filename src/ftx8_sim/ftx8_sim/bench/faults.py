"""Fault injection into a free-running graph (``scripts/bench/bench_faults.py``, whose docstring says
what it measures): each process of a layout stopped in turn (SIGSTOP for ``stop_s``, then SIGCONT)
or killed (SIGKILL) at about sim time ``fault_at``, and per case the world's loop period max, the
record's ``command_lost_s``, ``failsafe_s`` and status, the vehicle's largest excursion from where the
fault began and the peak contact force (from the run's ``--log``)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from ftx8_sim.launcher.run_file import layout_specs

from .machine import load_average

__all__ = ["cases_of", "run_case", "bench_faults", "KINDS"]

KINDS = ("stop", "kill")


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def cases_of(layout: str, bridge: bool, which, kinds, baseline: bool = False) -> list[tuple[str, str, str]]:
    """(process name, the argv text that finds it, kind) of every case: ``which`` names the
    processes (None: every one of the layout), ``kinds`` of :data:`KINDS`; ``baseline``: first a
    run without a fault (``none``), the same figures under the same load."""
    specs = layout_specs(layout, bridge)
    names = [n for n, _ in specs]
    bad = [w for w in (which or []) if w not in names]
    if bad:
        raise ValueError(f"--processes {','.join(bad)}: not a process of layout {layout} (its processes: "
                         f"{', '.join(names)})")
    cases = [(n, " ".join(argv), k) for n, argv in specs if not which or n in which for k in kinds]
    return ([("no", "", "fault")] if baseline else []) + cases


def _find(launcher: subprocess.Popen, needle: str, timeout: float = 60.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and launcher.poll() is None:
        for k in _children(launcher.pid):
            line = _cmdline(k)
            if needle + " " in line + " " and ".nodes." in line:
                return k
        time.sleep(0.1)
    raise RuntimeError(f"no process '{needle}' under the launcher (exit {launcher.poll()})")


def _wait_sim_time(launcher: subprocess.Popen, t_min: float, lines: list) -> float:
    """Read the launcher's stderr until its progress line reports sim time >= t_min; that time."""
    for line in launcher.stderr:
        lines.append(line)
        if line.startswith("t = "):
            t = float(line.split()[2])
            if t >= t_min:
                return t
    raise RuntimeError("the run ended before t = %.1f s: %s" % (t_min, "".join(lines[-5:])))


def _excursion(log: Path, t_fault: float, dt: float):
    """(largest |p_n - p_n(t_fault)| after t_fault, peak |f_T_n| after t_fault), from the --log npz."""
    if not log.exists():
        return float("nan"), float("nan")
    g = np.load(log)
    t = g["t"]
    i0 = int(np.searchsorted(t, t_fault - dt / 2))
    if i0 >= len(t):
        return float("nan"), float("nan")
    dp = np.linalg.norm(g["p_n"][i0:] - g["p_n"][i0], axis=1)
    return float(np.max(dp)), float(np.max(np.linalg.norm(g["f_T_n"][i0:], axis=1)))


def run_case(base: list, name: str, needle: str, kind: str, fault_at: float, stop_s: float, tmp: Path) -> dict:
    """One launch.py run (``base``: its command line, free-running, without --json/--log) with the
    fault ``kind`` on process ``name``; the case's figures."""
    rec, log = tmp / f"{name}_{kind}.json", tmp / f"{name}_{kind}.npz"
    for f in (rec, log):
        f.unlink(missing_ok=True)
    p = subprocess.Popen(base + ["--json", str(rec), "--log", str(log)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines: list = []
    out: list = []
    t_out = threading.Thread(target=lambda: out.extend(p.stdout), daemon=True)
    t_out.start()
    t_fault = float("nan")
    try:
        pid = _find(p, needle) if kind != "fault" else None
        t_fault = _wait_sim_time(p, fault_at, lines)
        if kind == "fault":   # the baseline: "no fault"
            pass
        elif kind == "stop":
            os.kill(pid, signal.SIGSTOP)
            time.sleep(stop_s)
            os.kill(pid, signal.SIGCONT)
        else:
            os.kill(pid, signal.SIGKILL)
        lines.extend(p.stderr)
        p.wait(300)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        lines.append(f"bench_faults: {exc}\n")
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    t_out.join(5)
    m = json.loads(rec.read_text()) if rec.exists() else {}
    sim = m.get("loops", {}).get("ftx8_sim") or m.get("loops", {}).get("ftx8_standin_bridge") or {}
    exc, f_peak = _excursion(log, t_fault, 1e-3)
    return dict(process=name, kind=kind, exit=p.returncode, t_fault=t_fault,
                sim_period_max_ms=sim.get("period", {}).get("max_us", float("nan")) / 1e3,
                command_lost_s=m.get("command_lost_s", float("nan")), failsafe_s=m.get("failsafe_s", float("nan")),
                reaction=m.get("command_loss_reaction", "?"), excursion_m=exc, f_peak_N=f_peak,
                MAE_a=m.get("MAE_a", float("nan")), status=m.get("status", "no record: " + "".join(lines[-3:]).strip()))


def _line(r: dict) -> str:
    return (f"  {r['process'] + ' ' + r['kind']:<18} exit {r['exit']!s:>3}  world period max {r['sim_period_max_ms']:7.1f} ms"
            f"  command_lost_s {r['command_lost_s']:6.3f}  failsafe_s {r['failsafe_s']:6.3f}  reaction "
            f"{r['reaction']:<6}  excursion {r['excursion_m'] * 100:6.2f} cm  F peak {r['f_peak_N']:6.3f} N"
            f"  MAE_a {r['MAE_a'] * 1e3:6.3f} mm  status: {r['status']}")


def bench_faults(launch: Path, args) -> dict:
    """Every case of ``args`` (layout, processes, kinds, runs, t_end, fault_at, stop_s), runs
    interleaved case by case; prints a line per run and a summary per case; returns the results."""
    cases = cases_of(args.layout, args.bridge, args.processes, args.kinds, args.baseline)
    base = [sys.executable, str(launch), "--mode", "free", "--layout", args.layout, "--t-end", str(args.t_end)]
    base += (["--bridge"] if args.bridge else []) + (["--config-dir", str(args.config_dir)] if args.config_dir else [])
    print(f"load average (1, 5, 15 min) before: {load_average()} on {os.cpu_count()} cores; layout {args.layout}, "
          f"{args.t_end:g}-s runs, fault at t ~ {args.fault_at:g} s, stop {args.stop_s:g} s, {args.runs} run(s) per case")
    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="ftx8_bench_faults_") as tmp:
        for i in range(args.runs):
            for name, needle, kind in cases:
                r = run_case(base, name, needle, kind, args.fault_at, args.stop_s, Path(tmp))
                results.setdefault(f"{name} {kind}", []).append(r)
                print(f"run {i + 1}" + _line(r), flush=True)
    print("\nper case (max over runs; the targets: world period max <= 10 ms, with hold the excursion "
          "< 5 cm and the contact force < F_max,c = 12 N):")
    for key, rs in results.items():
        def mx(k):
            v = [r[k] for r in rs if r[k] == r[k]]
            return max(v) if v else float("nan")
        print(f"  {key:<18} {len(rs)} run(s): world period max {mx('sim_period_max_ms'):.1f} ms, command_lost_s "
              f"{mx('command_lost_s'):.3f}, failsafe_s {mx('failsafe_s'):.3f}, excursion {mx('excursion_m') * 100:.2f} cm, "
              f"F peak {mx('f_peak_N'):.3f} N; reactions {sorted({r['reaction'] for r in rs})}; exits "
              f"{[r['exit'] for r in rs]}")
    print(f"load average after: {load_average()}")
    return results
