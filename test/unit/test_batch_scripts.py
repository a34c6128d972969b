"""scripts/simulate.py's main path and bad input (reproduce.py's: test/sim/test_reproduce_script.py), and the claim checks on known inputs."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _py(*args, **kw):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, **kw)


def test_simulate_writes_record_and_log(tmp_path):
    js, lg = tmp_path / "r.json", tmp_path / "r.npz"
    res = _py(ROOT / "scripts" / "simulate.py", "--scenario", "yb", "--controller", "aa", "--alpha", "1.0",
              "--t-end", "12.0", "--json", js, "--log", lg, "--quiet")
    assert res.returncode == 0, res.stderr
    rec = json.loads(js.read_text())
    assert set(rec) >= {"case", "controller", "alpha", "MAE_a", "F_max", "F_MA", "xi_max", "t_c", "wall_s",
                        "sim_s"}
    from ftx8_sim.metrics import RECORD_KEYS  # what launch.py --json writes: the same keys
    from ftx8_sim.run_status import INTEGRITY_KEYS
    assert set(RECORD_KEYS) | set(INTEGRITY_KEYS) == set(rec)
    assert rec["status"] == "ok" and rec["failsafe_s"] == 0 and rec["rejected"] == {} and rec["slips"] == 0
    assert not (tmp_path / "r.json.tmp").exists()
    assert rec["case"] == "yb" and rec["controller"] == "aa" and rec["alpha"] == 1.0 and rec["sim_s"] == 12.0
    # contact starts at T1 = 10 s: T_c starts there (within one sample of the threshold crossing)
    assert 10.0 <= rec["t_c"][0] < 11.0 and rec["t_c"][1] <= 12.0
    assert 0.0 < rec["F_max"] < 12.0
    log = np.load(lg)
    n = 12001
    for key, shape in (("t", (n,)), ("p_n", (n, 3)), ("eta", (n, 3)), ("q_sp", (n, 4)), ("r", (n, 4)),
                       ("f_T_n", (n, 3)), ("w_hat", (n, 4)), ("xi", (n, 3)), ("s", (n,)), ("delta", (n,)),
                       ("a_n", (n, 3)), ("omega", (n, 8)), ("omega_cmd", (n, 8))):
        assert log[key].shape == shape, key
    assert np.all(np.isfinite(log["p_n"]))
    assert "MAE_a" in res.stdout and "paper" in res.stdout


def test_simulate_bad_input_is_a_clear_error(tmp_path):
    res = _py(ROOT / "scripts" / "simulate.py", "--alpha", "-1", "--quiet")
    assert res.returncode == 2 and "alpha = -1.0: must be > 0.0" in res.stderr
    assert "Traceback" not in res.stderr
    res = _py(ROOT / "scripts" / "simulate.py", "--json", tmp_path / "nodir" / "x.json", "--quiet")
    assert res.returncode == 2 and "does not exist" in res.stderr


def test_claims_on_known_results():
    from ftx8_sim import reproduction
    from ftx8_sim.metrics import PAPER

    # the paper's own numbers satisfy every claim and every closeness check
    results = [dict(case=c, controller=k, alpha=a, t_c=[10.0, 36.0], **v) for (c, k, a), v in PAPER.items()]
    rows = reproduction.claims(results)
    assert rows and all(s == "PASS" for _, s, _ in rows), [r for r in rows if r[1] != "PASS"]
    # swap FA and AA MAE for one case: exactly that claim fails
    bad = [dict(r) for r in results]
    for r in bad:
        if r["case"] == "yb" and r["alpha"] == 1.0:
            r["MAE_a"] = PAPER[("yb", "fa" if r["controller"] == "aa" else "aa", 1.0)]["MAE_a"]
    failed = [c for c, s, _ in reproduction.claims(bad) if s == "FAIL"]
    assert "y_b, alpha 1: AA gives lower MAE_a than FA" in failed
    assert any("within a factor 2" not in c and "lower MAE_a" in c for c in failed)
    # a force above 0.4 N fails the 0.4 N claim but not the 12 N one
    big = [dict(r) for r in results]
    big[0]["F_max"] = 0.5
    status = {c: s for c, s, _ in reproduction.claims(big)}
    assert status["every peak force below F_max,c = 12 N"] == "PASS"
    assert status["every peak force below 0.4 N (as in the paper: <= 0.394 / 0.397 N)"] == "FAIL"
    assert math.isclose(results[0]["F_max"], PAPER[(results[0]["case"], results[0]["controller"],
                                                     results[0]["alpha"])]["F_max"])


def test_bench_scenario_main_path_prints_real_time_factor():
    res = _py(ROOT / "scripts" / "bench" / "bench_scenario.py", "--no-reproduce", "--t-end", "1.0")
    assert res.returncode == 0, res.stderr
    lines = [l for l in res.stdout.splitlines() if "real time" in l]
    assert len(lines) == 2  # without and with the full log
    for line in lines:
        rtf = float(line.split("->")[1].split("x real time")[0])
        assert rtf > 0.0


def test_log_without_internals_is_the_same_run_with_fewer_keys():
    """log_internals=False (reproduce.py) drops the adapted parameters and errors from the log only:
    the record and every logged key are identical to the full log's."""
    from ftx8_sim.batch import LOG_DOC, run

    rec_full, full = run("zb", "aa", 1.0, log=True, t_end=10.4)
    rec_lean, lean = run("zb", "aa", 1.0, log=True, log_internals=False, t_end=10.4)
    assert set(lean) == set(LOG_DOC) and set(lean) < set(full)
    assert {"K_q1", "M_hat", "Theta", "V_m"} <= set(full) - set(lean)
    for k in lean:
        np.testing.assert_array_equal(lean[k], full[k], err_msg=k)
    assert {k: v for k, v in rec_lean.items() if k != "wall_s"} == {k: v for k, v in rec_full.items() if k != "wall_s"}


def test_typed_entry_point_is_the_same_run():
    """batch.run(names) is batch.simulate(batch.load(names)); params_for takes a scenario already
    loaded (what a study task holds): the three give the same record and log, bit for bit."""
    from ftx8_sim import batch
    from ftx8_sim.scenario import load_scenario
    r0, L0 = batch.run("zb", "aa", 1.0, log=True, t_end=0.2)
    rp = batch.load("zb", "aa", 1.0, t_end=0.2)
    assert (rp.scenario.name, rp.chain.controller, rp.scenario.t_end) == ("zb", "aa", 0.2)
    sc, pp, cp = batch.setup("zb", "aa", 1.0, t_end=0.2)
    assert sc == rp.scenario and cp.controller == "aa" and pp.vehicle == rp.plant.vehicle
    for params in (rp, batch.params_for(load_scenario("zb", alpha=1.0, t_end=0.2), "aa")):
        r, L = batch.simulate(params, log=True)
        same = [json.dumps({k: v for k, v in x.items() if k != "wall_s"}, sort_keys=True) for x in (r, r0)]
        assert same[0] == same[1]      # as text: the metrics of a run this short are NaN (no contact yet)
        assert set(L) == set(L0)
        for k in L0:
            assert np.array_equal(L[k], L0[k], equal_nan=True), k
