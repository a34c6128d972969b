"""The compiled numerical core: one source, compiled or interpreted, same results.

* A 12-s run through the batch runner (the fused compiled loop) gives the same metrics and the same
  log, within 1e-12 relative, as the same source run by CPython (``NUMBA_DISABLE_JIT=1``, in a
  subprocess: numba reads the switch at import).
* Tables 3 and 4 (all twelve 40-s runs) are unchanged by the compilation, within 1e-9 relative, against
  ``test/fixtures/tables_pre_jit.json``: the values the pre-compilation code (pure CPython core)
  produced, labelled in the file with the commit that computed them.
* The step functions the nodes call run the same kernels as the fused loop: test/unit/test_jit_kernels.py.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

_CHILD = """
import json, sys
import numpy as np
from ftx8_control.jit import JIT_ENABLED
from ftx8_sim import batch
assert JIT_ENABLED == (sys.argv[3] == "jit"), JIT_ENABLED
rec, log = batch.run(sys.argv[1], "aa", 1.0, log=True, t_end=12.0)
np.savez(sys.argv[2], **log)
print(json.dumps(rec))
"""


def _run_child(case: str, out: Path, jit: bool) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_DISABLE_JIT", None)
    if not jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    p = subprocess.run([sys.executable, "-c", _CHILD, case, str(out), "jit" if jit else "nojit"], env=env,
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _assert_same(a, b, rtol, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    fin = ~np.isnan(a)
    scale = float(np.max(np.abs(b[fin]))) if np.any(fin) else 0.0
    np.testing.assert_allclose(a[fin], b[fin], rtol=rtol, atol=rtol * scale, err_msg=what)


@pytest.mark.sim
@pytest.mark.parametrize("case", ["yb", "zb"])
def test_compiled_and_interpreted_12s_run_agree(tmp_path, case):
    rec_c = _run_child(case, tmp_path / "jit.npz", jit=True)
    rec_i = _run_child(case, tmp_path / "nojit.npz", jit=False)
    for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
        assert np.isfinite(rec_c[k]), k          # 12 s includes the first 2 s of contact
        assert rec_c[k] == pytest.approx(rec_i[k], rel=1e-12, abs=0.0), k
    assert rec_c["t_c"] == rec_i["t_c"]
    lc, li = np.load(tmp_path / "jit.npz"), np.load(tmp_path / "nojit.npz")
    assert sorted(lc.files) == sorted(li.files)
    assert len(lc.files) > 30                     # the full log, internals included
    for k in lc.files:
        _assert_same(lc[k], li[k], 1e-12, k)


@pytest.mark.sim
def test_tables_3_and_4_unchanged_by_the_compilation():
    from ftx8_sim.batch import run
    ref = json.loads((ROOT / "test" / "fixtures" / "tables_pre_jit.json").read_text())["runs"]
    assert len(ref) == 12
    for r in ref:
        rec, _ = run(r["case"], r["controller"], r["alpha"])
        for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
            assert rec[k] == pytest.approx(r[k], rel=1e-9, abs=0.0), (r["case"], r["controller"], r["alpha"], k)
        assert rec["t_c"] == pytest.approx(r["t_c"], rel=1e-12), (r["case"], r["controller"], r["alpha"])
