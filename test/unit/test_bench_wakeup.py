"""scripts/bench/bench_wakeup.py, its main path: both probe threads report (or the real-time one says why
it could not run), the figures are consistent with one another, bad arguments exit 2. How late
this machine wakes a thread is its capacity: printed by the script, not asserted here."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bench" / "bench_wakeup.py"


def test_bench_wakeup_reports_both_threads(tmp_path):
    out = tmp_path / "w.json"
    r = subprocess.run([sys.executable, str(SCRIPT), "--duration", "0.3", "--busy", "0", "--rt-priority", "3",
                        "--json", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    rec = json.loads(out.read_text())
    assert set(rec["threads"]) == {"fair", "fifo3"} and rec["busy"] == 0
    fair = rec["threads"]["fair"]
    # a 1 ms sleep never returns early: every gap is at least 1 ms, so 0.3 s holds at most 300
    assert 0 < fair["n"] <= 300 and 1.0 <= fair["median_ms"] <= fair["p99_ms"] <= fair["max_ms"]
    assert fair["over_max_age"] <= fair["over_5ms"] <= fair["n"]
    fifo = rec["threads"]["fifo3"]
    assert "error" in fifo or (0 < fifo["n"] <= 300 and fifo["median_ms"] >= 1.0), fifo
    assert "fair    gaps median" in r.stdout and "steal over the run" in r.stdout


def test_bench_wakeup_rejects_bad_arguments():
    for args, text in ((["--duration", "0"], "--duration 0"), (["--rt-priority", "0"], "--rt-priority 0"),
                       (["--busy", "-1"], "--busy -1")):
        r = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and text in r.stderr, (args, r.stderr)
