"""The bag tools' speed on a recorded run (``scripts/bench/bench_bag.py --read/--record-cost/--replay``):
reading (every message, the figures' topics, ``plot.py --paper``), the recording cost of a lock-step
run as the ratio of real-time factors with and without ``--record`` (runs alternated, per process
layout), and the replay lateness of a whole bag at several rates, alone and with ``echo.py``
listening to one of its topics."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PY = sys.executable


def _cpu_wall(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def read_figures(bag_path, root: Path) -> dict:
    """Times (wall s, CPU s) to read a bag: open, every message (and the ``mcap`` reader's time for the
    same, the reference), the six topics of ``run_log`` as arrays, and ``plot.py --paper`` end to end
    (a child process: imports, reading, drawing)."""
    from mcap.reader import make_reader

    from ftx8_interfaces_py.bag import open_bag
    from ftx8_interfaces_py.bag.series import run_log
    bag, t_open, _c = _cpu_wall(lambda: open_bag(bag_path))
    n, t_all, c_all = _cpu_wall(lambda: sum(1 for _ in bag.messages()))

    def mcap_all():
        k = 0
        for f in bag.files:
            with open(f, "rb") as fh:
                k += sum(1 for _ in make_reader(fh).iter_messages(log_time_order=True))
        return k
    n_ref, t_ref, c_ref = _cpu_wall(mcap_all)
    log, t_log, c_log = _cpu_wall(lambda: run_log(open_bag(bag_path)))
    out = Path(tempfile.mkdtemp(prefix="ftx8_bench_plot_"))
    try:
        t = time.perf_counter()
        r = subprocess.run([PY, str(root / "scripts/plot.py"), str(bag_path), "--paper", "-o", str(out / "f")],
                           capture_output=True, text=True, timeout=600)
        t_plot = time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return dict(bag=str(bag_path), topics=len(bag.topics), messages=n, messages_mcap=n_ref, open_s=t_open,
                all_s=t_all, all_cpu_s=c_all, mcap_all_s=t_ref, mcap_all_cpu_s=c_ref, run_log_s=t_log,
                run_log_cpu_s=c_log, run_log_samples=len(log["t"]), plot_paper_s=t_plot, plot_paper_rc=r.returncode)


_RTF = re.compile(r"real-time factor ([0-9.]+)")


def _launch_rtf(root: Path, env: dict, layout: str, t_end: float, record: Path | None, scenario: str) -> float:
    cmd = [PY, str(root / "scripts/launch.py"), "--scenario", scenario, "--controller", "aa", "--alpha", "1.0",
           "--t-end", str(t_end), "--quiet", "--layout", layout]
    if record is not None:
        cmd += ["--record", str(record)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60 + 40 * t_end, cwd=str(root))
    m = _RTF.findall(r.stdout + r.stderr)
    if r.returncode != 0 or not m:
        raise RuntimeError(f"launch.py {' '.join(cmd[2:])} failed ({r.returncode}): {(r.stderr or r.stdout)[-800:]}")
    return float(m[-1])


def read_in(tree_env: dict, bag_path, root: Path) -> dict:
    """:func:`read_figures` in a child process whose packages are those of ``tree_env`` (``--before``)."""
    code = ("import importlib.util, json, sys\nfrom pathlib import Path\n"
            f"spec = importlib.util.spec_from_file_location('bagspeed_probe', {str(Path(__file__).resolve())!r})\n"
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
            f"print(json.dumps(m.read_figures({str(bag_path)!r}, Path({str(root)!r}))))\n")
    r = subprocess.run([PY, "-c", code], capture_output=True, text=True, env=tree_env, timeout=1800)
    if r.returncode != 0:
        raise RuntimeError(f"reading {bag_path} in {root} failed: {r.stderr[-800:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def record_cost(trees, layouts, t_end: float, repeat: int, scenario: str = "yb", log=print) -> dict:
    """Per tree (``(label, root, env)``: this checkout, ``--before``'s) and layout: ``repeat`` pairs of
    lock-step runs without and with ``--record``, every run of a round alternated (the order turned
    every round), the real-time factors and the ratio with/without of each pair."""
    out = {}
    work = Path(tempfile.mkdtemp(prefix="ftx8_bench_rec_"))
    try:
        for layout in layouts:
            for i in range(repeat):
                runs = [(t, rec) for t in trees for rec in (False, True)]
                runs = runs[i % len(runs):] + runs[:i % len(runs)]
                got = {}
                for (label, root, env), rec in runs:
                    bag = work / f"{label}_{layout}_{i}" if rec else None
                    got[(label, rec)] = _launch_rtf(root, env, layout, t_end, bag, scenario)
                    if bag is not None:
                        from ftx8_interfaces_py.bag import open_bag
                        got[(label, "n")] = open_bag(bag).message_count
                        shutil.rmtree(bag, ignore_errors=True)
                for label, _root, _env in trees:
                    plain, recd = got[(label, False)], got[(label, True)]
                    out.setdefault(label, {}).setdefault(layout, []).append(
                        dict(rtf_plain=plain, rtf_record=recd, ratio=recd / plain, messages=got[(label, "n")]))
                    log(f"  {label:<6} {layout:<9} round {i + 1}: {plain:.3f}x without, {recd:.3f}x with --record "
                        f"({got[(label, 'n')]} messages): ratio {recd / plain:.3f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def replay(trees, bag_path, rates, listen_topic: str | None, priority: int | None = None, log=print) -> list:
    """``play.py --stats`` of the whole bag at each rate, alone and (``listen_topic``) with ``echo.py
    --rate 1`` on that topic, for each tree (``(label, root, env)``) in turn (``priority``: under
    ``play.py --priority``, SCHED_FIFO); lateness p50/p99/max (ms) and the messages the listener
    received."""
    rows = []
    log(f"replay of {bag_path}" + (f" under SCHED_FIFO {priority}" if priority is not None else "") + ":")
    for rate, listen, (label, root, env) in [(r, li, t) for r in rates
                                              for li in ([False, True] if listen_topic else [False])
                                              for t in trees]:
        if True:
            echo = None
            if listen:
                echo = subprocess.Popen([PY, str(root / "scripts/echo.py"), listen_topic, "--rate", "1",
                                         "--timeout", "60"], env=env, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True)
                time.sleep(2.0)  # its process up; play.py's --delay lets it match
            try:
                cmd = [PY, str(root / "scripts/play.py"), str(bag_path), "--rate", str(rate), "--stats"]
                if listen:
                    cmd += ["--delay", "2"]
                if priority is not None:
                    cmd += ["--priority", str(priority)]
                r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120 + 100 / rate)
            finally:
                got = None
                if echo is not None:
                    echo.send_signal(2)
                    try:
                        err = echo.communicate(timeout=20)[1]
                    except subprocess.TimeoutExpired:
                        echo.kill()
                        err = echo.communicate()[1]
                    m = re.search(r"(\d+) messages received", err or "")
                    got = int(m.group(1)) if m else None
            stats = next((json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")), None)
            if stats is None:
                log(f"  replay {rate:g}x{' with a listener' if listen else ''} failed: {r.stderr[-500:]}")
                continue
            row = dict(tree=label, rate=rate, listener=listen, p50_ms=stats["late_p50_ms"], p99_ms=stats["late_p99_ms"],
                       max_ms=stats["late_max_ms"], published=stats["published"], listener_received=got)
            rows.append(row)
            log(f"  {label:<6} replay {rate:g}x {'with echo.py on ' + listen_topic if listen else 'alone':<32} lateness p50 "
                f"{row['p50_ms']:.3f} p99 {row['p99_ms']:.3f} max {row['max_ms']:.3f} ms, {row['published']} "
                f"messages" + (f"; the listener received {got}" if listen else ""))
    return rows
