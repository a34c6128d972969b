"""scripts/bench/bench_plant.py: --help, bad arguments, and the main path (a short run prints a cost)."""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bench" / "bench_plant.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120)


def test_help():
    r = _run("--help")
    assert r.returncode == 0 and "--steps" in r.stdout and "--repeats" in r.stdout


def test_bad_argument_is_an_error():
    r = _run("--steps", "0")
    assert r.returncode == 2 and "--steps" in r.stderr


def test_short_run_reports_cost_per_step_in_contact():
    r = _run("--steps", "200", "--repeats", "1", "--case", "zb")
    assert r.returncode == 0, r.stderr
    m = re.search(r"plant step: ([0-9.]+) us per 1 ms step", r.stdout)
    assert m and float(m.group(1)) > 0.0  # a figure, printed; how large is the machine's business
    contact = re.search(r"contact .*\(in contact (\d+)% of steps\)", r.stdout)
    assert contact and int(contact.group(1)) > 50  # the benchmark does exercise the contact path
