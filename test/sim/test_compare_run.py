"""scripts/compare_run.py: a run's series against the batch run of the same scenario. A batch run
compared with itself leaves it nowhere; a setpoint moved by 1 cm from t = 5 s is the first series
to leave it, at 5 s; a file that is not a run log is named, exit 2."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftx8_sim.batch import run

pytestmark = pytest.mark.sim
ROOT = Path(__file__).resolve().parents[2]
SCRIPT = str(ROOT / "scripts" / "compare_run.py")
KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


@pytest.fixture(scope="module")
def batch_log():
    _, b = run("yb", "aa", 1.0, log=True, t_end=12.0)   # contact from 10.23 s: the metrics exist
    return {k: b[k] for k in KEYS}


def _compare(tmp_path, arrays, *extra):
    p = tmp_path / "log.npz"
    np.savez(p, **arrays)
    out = tmp_path / "c.json"
    r = subprocess.run([sys.executable, SCRIPT, str(p), "--json", str(out), *extra], capture_output=True, text=True,
                       timeout=300)
    return r, (json.loads(out.read_text()) if out.exists() else None)


def test_the_batch_run_against_itself_never_leaves(tmp_path, batch_log):
    r, c = _compare(tmp_path, batch_log)
    assert r.returncode == 0, r.stderr
    assert "first to leave the batch run: none" in r.stdout
    assert all(d["first_over"] is None and d["max"] == 0.0 for d in c["deviations"].values()), c["deviations"]
    assert c["metrics"]["MAE_a"] == c["batch"]["MAE_a"] > 0 and c["metrics"]["t_c"] == c["batch"]["t_c"]


def test_a_setpoint_moved_from_5_s_is_the_first_to_leave_at_5_s(tmp_path, batch_log):
    a = dict(batch_log)
    q = a["q_sp"].copy()
    k5 = int(np.searchsorted(a["t"], 5.0))
    q[k5:, 1] += 0.01
    a["q_sp"] = q
    r, c = _compare(tmp_path, a)
    assert r.returncode == 0, r.stderr
    d = c["deviations"]["q_sp"]
    assert d["first_over"] == pytest.approx(a["t"][k5]) and d["max"] == pytest.approx(0.01)
    assert c["deviations"]["p_n"]["first_over"] is None   # the plant's series are the batch run's
    assert f"first to leave the batch run: q_sp at t = {a['t'][k5]:.3f} s" in r.stdout


def test_not_a_run_log_is_named(tmp_path):
    r = subprocess.run([sys.executable, SCRIPT, str(tmp_path / "missing.npz")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.npz: no such file" in r.stderr, r.stderr
    np.savez(tmp_path / "other.npz", t=np.arange(3.0))
    r = subprocess.run([sys.executable, SCRIPT, str(tmp_path / "other.npz")], capture_output=True, text=True)
    assert r.returncode == 2 and "other.npz: not a run log: no ['p_n'" in r.stderr, r.stderr
    (tmp_path / "junk.npz").write_bytes(b"junk")
    r = subprocess.run([sys.executable, SCRIPT, str(tmp_path / "junk.npz")], capture_output=True, text=True)
    assert r.returncode == 2 and "junk.npz: not a .npz log" in r.stderr, r.stderr
