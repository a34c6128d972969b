"""Real-time priority (ftx8_interfaces_py.runtime.rt, play.py --priority) (bench_bag.py's main path: test/graph/test_bench_bag.py)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftx8_interfaces_py.runtime.rt import RealtimeError, set_fifo_priority

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


@pytest.mark.parametrize("bad", [0, 100, -5, 1.5, True, "50"])
def test_priority_out_of_range_is_named(bad):
    with pytest.raises(RealtimeError, match=r"must be an integer in \[1, 99\]"):
        set_fifo_priority(bad)


def test_fifo_priority_is_set_on_a_process_or_refused_with_the_cause():
    """As root (CI here) the child runs under SCHED_FIFO at the priority asked; without the right,
    the error says what is missing. The child is a sleeper, so it cannot hog a core."""
    child = subprocess.Popen(["sleep", "5"])
    try:
        if os.geteuid() == 0:
            set_fifo_priority(3, child.pid)
            assert os.sched_getscheduler(child.pid) == os.SCHED_FIFO
            assert os.sched_getparam(child.pid).sched_priority == 3
        else:
            with pytest.raises(RealtimeError, match="CAP_SYS_NICE"):
                set_fifo_priority(3, child.pid)
    finally:
        child.kill()
        child.wait()


def test_play_rejects_a_bad_priority_before_reading_the_bag(tmp_path):
    r = subprocess.run([PY, str(ROOT / "scripts/play.py"), str(tmp_path / "nope"), "--priority", "0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "play.py: error: real-time priority = 0: must be an integer in [1, 99]" in r.stderr
    assert "Traceback" not in r.stderr
