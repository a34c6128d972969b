"""Helpers for the node-graph integration tests: run scripts/launch.py in its own session, always reaped."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "scripts" / "launch.py"


def env_for(domain: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def start_launch(domain: int, *args, extra_env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(LAUNCH), "--domain-id", str(domain), *args],
                            env=dict(env_for(domain), **(extra_env or {})), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=str(ROOT))


def free_outcome(rc, err):
    """A free-running launch's end: 'complete' (exit 0 clean, or 3: completed but not clean, e.g.
    slips) or 'failsafe' (reported); anything else fails the test."""
    if rc in (0, 3):
        return "complete"
    assert rc == 1 and "failsafe" in err and "died (exit code 4: failsafe stop)" in err, err[-3000:]
    return "failsafe"


def reap(p: subprocess.Popen, timeout: float):
    """Wait for the launcher; on timeout kill its whole session. Returns (rc, stdout, stderr)."""
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        raise AssertionError(f"launcher did not finish in {timeout} s:\n{err[-3000:]}")
    return p.returncode, out, err


def run_launch(domain: int, *args, timeout: float = 120.0):
    return reap(start_launch(domain, *args), timeout)


def children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    st = Path(f"/proc/{pid}/stat")
    try:
        return st.read_text().split()[2] != "Z"
    except OSError:
        return False


def wait_children(p: subprocess.Popen, n: int, timeout: float = 30.0) -> list[int]:
    """The launcher's node (and recorder) processes, once exec'd: not its short-lived check for
    another graph on the domain, nor a child forked but still showing the launcher's command line."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        kids = [k for k in children_of(p.pid) if any(m in cmdline(k) for m in (".nodes.", "record.py"))]
        if len(kids) >= n:
            return kids
        time.sleep(0.1)
    raise AssertionError(f"expected {n} node processes, found {children_of(p.pid)}")


def wait_progress(p: subprocess.Popen, t_min: float, seen: list | None = None) -> list[str]:
    """Read the launcher's stderr until its progress line reports sim time >= t_min (the run is under
    way: every node stepping), whatever the machine's speed. Returns the lines read; raises if the
    launcher ends first. Needs a launcher started without --quiet."""
    seen = [] if seen is None else seen
    for line in p.stderr:
        seen.append(line)
        if line.startswith("t = ") and float(line.split()[2]) >= t_min:
            return seen
    raise AssertionError("the launcher ended before its run reached t = %.2f s:\n%s" % (t_min, "".join(seen[-30:])))
