"""scripts/reproduce.py's main path on a short run: every table, figure and record it promises is written."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _py(*args, **kw):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, **kw)


@pytest.mark.sim
def test_reproduce_short_run_writes_everything(tmp_path):
    out = tmp_path / "out"
    res = _py(ROOT / "scripts" / "reproduce.py", "--out", out, "--t-end", "11.5")
    assert res.returncode == 0, res.stdout + res.stderr
    results = json.loads((out / "results.json").read_text())
    assert len(results) == 12
    assert {(r["case"], r["controller"], r["alpha"]) for r in results} == {
        (c, k, a) for c, al in (("yb", (0.25, 1.0, 1.25)), ("zb", (0.75, 1.0, 1.25))) for a in al
        for k in ("fa", "aa")}
    for name in ("table3.md", "table4.md", "claims.md"):
        text = (out / name).read_text()
        assert "paper" in text.lower()
    assert res.stdout.count("] ") >= 12           # a progress line per run
    assert len(list(out.glob("fig*.png"))) == 8   # figures 4 to 11
