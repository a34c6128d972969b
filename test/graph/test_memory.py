"""Bounded memory: the simulator and every node run in constant memory.

The simulator's RSS used to grow about 1.3 MB per simulated second (metric samples of every step,
every latency sample), so a 3600-s run needed about 4.7 GB. Cheap check: all five nodes in one
process (the same node code as one process per node), the RSS read from /proc at sim t = 2 s and at
t = 13 s, across the start of the contact window (whose samples the record keeps, allocated once).
Growth is per simulated second, so a slow machine does not change it.
"""
import pytest

from helpers.graph import cmdline, reap, start_launch, wait_children

pytestmark = pytest.mark.graph


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for {pid}")


def test_graph_process_memory_is_flat_over_the_run(ros_domain):
    p = start_launch(ros_domain, "--single-process", "--t-end", "14")
    (pid,) = [k for k in wait_children(p, 1) if "nodes.graph" in cmdline(k)]
    rss = {}
    seen = []
    for line in p.stderr:
        seen.append(line)
        if line.startswith("t = "):
            t = float(line.split()[2])
            for mark in (2.0, 13.0):
                if t >= mark and mark not in rss:
                    rss[mark] = _rss_mb(pid)
            if 13.0 in rss:
                break
    rc, _out, err = reap(p, 240)
    assert rc == 0, ("".join(seen) + err)[-3000:]
    assert set(rss) == {2.0, 13.0}, rss
    assert rss[13.0] - rss[2.0] < 1.0, rss  # MB over 11 simulated seconds (was about 14)
