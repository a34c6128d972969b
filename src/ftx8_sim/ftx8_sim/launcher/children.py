"""The launcher's child processes: start (own session, die with the launcher), read, stop and reap."""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

#: record.py prints this once its subscriptions to every ftx8 topic exist
READY_MARK = "[record] writing"
RECORDER_READY_S = 30.0
RECORDER_DRAIN_S = 1.0  # s between stopping the nodes and stopping the recorder
RECORDER_ERROR = "record.py: error: "
#: nice of the recorder of a lock-step run with a process per node (launch.py --record). That chain
#: is serial: one node works while the others wait, and a recorder at the nodes' priority takes a
#: core at the moments a node of the chain wakes. At nice 19 it would run in the gaps, losing nothing
#: (the simulator holds the next step while it is 250 steps behind, ftx8_sim.nodes.recorder_flow),
#: but the gain was not shown (recorded/plain 0.87, 0.44, 0.69 per node in three alternated rounds,
#: 0.43-0.79 at nice 0: the load between runs varies it 2x) and a machine at load 23 starved the
#: niced recorder and the run with it (0.054x real time). So 0: the nodes' priority.
RECORDER_NICE_LOCKSTEP = 0


def pdeathsig():
    """In the child: die with SIGTERM when the launcher dies (Linux prctl PR_SET_PDEATHSIG = 1)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


def niced(nice: int):
    """preexec_fn: pdeathsig, then nice ``nice`` for the child (the threads it starts, DDS ones
    included, inherit it)."""
    def pre():
        pdeathsig()
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    return pre


def own_prefix(name: str, line: str):
    """One ``[name]`` prefix per line (the recorder prints its own); None for the recorder's
    per-topic ``recording`` lines (its ``writing`` and ``closed`` lines say what a user needs)."""
    tag = f"[{name}] "
    if not line.startswith(tag):
        return tag + line
    if name == "record" and line.startswith("[record] recording "):
        return None
    return line


class Child:
    """One child process (``python argv``, stdout and stderr merged) whose lines go to ``out(name, line)``."""

    def __init__(self, name, argv, env, out, cwd, nice: int = 0):
        self.name = name
        self.proc = subprocess.Popen([sys.executable, *argv], env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True,
                                     preexec_fn=niced(nice) if nice else pdeathsig,
                                     cwd=str(cwd))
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


def recorder_error(rec: Child) -> str:
    """The recorder's one-line error (record.py prints ``record.py: error: ...`` and exits 2)."""
    rec.thread.join(timeout=2.0)  # its last lines
    return next((ln.split(RECORDER_ERROR, 1)[1] for ln in reversed(rec.tail) if RECORDER_ERROR in ln),
                " | ".join(rec.tail[-3:]))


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


def stop_nodes_then_recorder(children) -> None:
    """The nodes first; the recorder a moment later, so the last steps still in flight reach it."""
    nodes = [c for c in children if c.name != "record"]
    stop_all(nodes)
    if len(nodes) < len(children):
        time.sleep(RECORDER_DRAIN_S)
        stop_all(children)


def start_recorder(record_argv, env, out, cwd, stop_sig, nice: int = 0) -> tuple[Child, int]:
    """Start record.py (at ``nice``) and wait until it subscribes (or the bag misses the first
    steps): the child and 0, or 2 (bad output directory, named) / 1 (it died or is not ready) with
    the reason printed."""
    rec = Child("record", record_argv, env, out, cwd, nice=nice)
    t0 = time.monotonic()
    while not rec.ready.wait(0.05):
        if rec.proc.poll() is not None or time.monotonic() - t0 > RECORDER_READY_S or stop_sig:
            break
    if rec.ready.is_set() or stop_sig:
        return rec, 0
    if rec.proc.poll() is not None and rec.proc.returncode == 2:  # bad output directory
        sys.stderr.write(f"ftx8 launch: error: {recorder_error(rec)}\n")
        return rec, 2
    why = (f"exited with code {rec.proc.returncode}" if rec.proc.poll() is not None
           else f"not ready after {RECORDER_READY_S:.0f} s")
    sys.stderr.write(f"ftx8 launch: recorder {why}: " + " | ".join(rec.tail[-3:]) + "\n")
    return rec, 1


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
