"""No publication waits for a stopped reader (ftx8_interfaces_py.runtime.transport): a publisher with
the simulator's topics, rates and writer QoS, on the transport every free-running node process gets,
keeps its 1 kHz loop while the process of its reader is stopped (SIGSTOP) three times for 4 s.

With Fast DDS's default transports this loop stalled for about 1 s, or 2 s, in some stops (the
shared-memory transport re-opening the stopped reader's full port inside ``publish``, waiting for its
1-s health check): that is what the bound catches. It is far above what load does to a 1 kHz loop
(tens of ms on the shared 2-core machine), so it holds at any speed."""
import os
import signal
import subprocess
import sys
import time

import pytest

from ftx8_interfaces_py.runtime.transport import nonblocking_env
from helpers.graph import ROOT, env_for

pytestmark = pytest.mark.graph

#: ms: a loop period at or beyond the transport's 1-s health check is a publication that waited
STALL_MS = 900.0
#: stops of the reader, each STOP_S long: the shared-memory stall came in some stops only
STOPS, STOP_S = 3, 4.0


def _start(role, env, *args):
    return subprocess.Popen([sys.executable, "-m", "helpers.stopped_reader", role, *args], env=env,
                            cwd=str(ROOT / "test"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_line(p, mark, limit=60.0):
    t0 = time.monotonic()
    for line in p.stdout:
        if line.startswith(mark):
            return line
        assert time.monotonic() - t0 < limit, mark
    raise AssertionError(f"{mark}: the process ended (exit {p.wait()}): {p.stderr.read()[-2000:]}")


def test_a_stopped_reader_process_never_stalls_the_publisher(ros_domain, tmp_path):
    env = nonblocking_env(dict(env_for(ros_domain), PYTHONPATH=os.pathsep.join(
        [str(ROOT / "test"), os.environ.get("PYTHONPATH", "")])), tmp_path)
    sub = _start("sub", env)
    pub = None
    try:
        _wait_line(sub, "READY")
        pub = _start("pub", env, "22")
        _wait_line(pub, "PUBLISHING")
        for _ in range(STOPS):
            time.sleep(2.0)
            os.kill(sub.pid, signal.SIGSTOP)
            time.sleep(STOP_S)
            os.kill(sub.pid, signal.SIGCONT)
        line = _wait_line(pub, "RESULT", 120.0)
        worst_ms, steps = float(line.split()[1]), int(line.split()[2])
        assert steps >= 20000 and worst_ms < STALL_MS, line
    finally:
        for p in (pub, sub):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGCONT)
                os.killpg(p.pid, signal.SIGKILL)
            if p is not None:
                p.wait()
