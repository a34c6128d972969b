"""Monte Carlo studies run for real (scripts/montecarlo.py on tiny studies): the same table on one and two
workers and on a separate Dask scheduler, resume after a kill, a failing sample recorded."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ftx8_sim.study.store import read_table

from ftx8_sim.cli import montecarlo

ROOT = Path(__file__).resolve().parents[2]

MASS = "vehicle.yaml:/**.vehicle.mass"
NOISE = {"sim.yaml:ftx8_sim.sensor.noise_p": 1e-3, "sim.yaml:ftx8_sim.sensor.noise_w": 2.0}

#: a tiny study (4 runs of 1.2 s): sensor noise on, so the results depend on the seeds they get
TINY = {
    "samples": 2, "sampling": "random", "seed": 11, "cases": ["yb"], "controllers": ["fa", "aa"], "t_end": 1.2,
    "parameters": {"alpha": {"min": 0.5, "max": 2.0},
                   MASS: {"min": 0.85, "max": 1.1, "plant_only": True},
                   "noise": {"min": 0.5, "max": 2.0, "keys": NOISE},
                   "sim.yaml:ftx8_sim.sensor.seed": {"min": 1, "max": 100000, "name": "noise_seed", "map": False}},
    "fixed": {"sim.yaml:ftx8_sim.sensor.enabled": True},
}


def _write(tmp_path, doc, name="study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def _dask(*args):
    exe = Path(sys.executable).with_name("dask")
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "dask", *args]


@pytest.mark.sim
def test_same_table_on_1_and_2_workers_and_a_separate_scheduler(tmp_path, capsys):
    p = _write(tmp_path, TINY)
    assert montecarlo.main([str(p), "--out", str(tmp_path / "w1"), "--workers", "1"]) == 0
    assert montecarlo.main([str(p), "--out", str(tmp_path / "w2"), "--workers", "2"]) == 0
    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen(_dask("scheduler", "--scheduler-file", str(sched_file), "--host", "127.0.0.1",
                                            "--port", "0", "--no-dashboard"),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), "dask scheduler did not start"
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(_dask("worker", address, "--nworkers", "1", "--nthreads", "1",
                                            "--no-dashboard", "--memory-limit", "0"),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
        assert address.startswith("tcp://127.0.0.1:")
        assert montecarlo.main([str(p), "--out", str(tmp_path / "cl"), "--scheduler", address]) == 0
        assert "scheduler tcp://127.0.0.1" in capsys.readouterr().out
    finally:
        for pr in reversed(procs):
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pr.kill()
                pr.wait()
    tables = [(tmp_path / d / "samples.parquet").read_bytes() for d in ("w1", "w2", "cl")]
    assert tables[0] == tables[1] == tables[2]
    rows = read_table(tmp_path / "w1" / "samples.parquet")
    assert [r["run"] for r in rows] == [0, 1, 2, 3] and all(r["error"] is None for r in rows)
    assert {r["mass.plant"] for r in rows} == {r["mass"] for r in rows} and {r["mass.chain"] for r in rows} == {0.95}
    assert all(isinstance(r["noise_seed"], int) for r in rows)
    for col in ("diverged", "force_limit", "rotor_sat_s", "failsafe", "MAE_a", "F_max", "F_MA", "xi_max"):
        assert col in rows[0]
    # the noise reached the loop: the two samples' runs differ, FA and AA of one sample differ
    assert rows[0]["tilt_max"] != rows[2]["tilt_max"] and rows[0]["tilt_max"] != rows[1]["tilt_max"]
    for name in ("stable_yb.png", "ratio_MAE_a_yb.png", "summary.md"):
        assert (tmp_path / "w2" / name).stat().st_size > 500


@pytest.mark.sim
def test_resume_after_a_kill_runs_each_sample_once(tmp_path):
    doc = dict(TINY, samples=5, t_end=0.8)
    p = _write(tmp_path, doc)
    ref = tmp_path / "ref"
    assert montecarlo.main([str(p), "--out", str(ref), "--workers", "2", "--no-maps"]) == 0
    out = tmp_path / "killed"
    log = out / "runs.jsonl"
    cmd = [sys.executable, str(ROOT / "scripts" / "montecarlo.py"), str(p), "--out", str(out), "--workers", "1",
           "--no-maps"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the study finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the study and its LocalCluster workers
        proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    before = [json.loads(x) for x in log.read_text().splitlines() if x.strip().endswith("}")]
    assert 3 <= len(before) < 10
    # the runs that finished can be reported as they are (nothing is run)
    assert montecarlo.main([str(p), "--out", str(out), "--report-only"]) == 0
    assert len(read_table(out / "samples.parquet")) == len(log.read_text().splitlines())
    assert "stopped before its end" in (out / "summary.md").read_text()
    before = [json.loads(x) for x in log.read_text().splitlines()]  # a line cut by the kill is gone now
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    after = [json.loads(x) for x in log.read_text().splitlines()]
    ids = [e["run"] for e in after]
    assert sorted(ids) == list(range(10)) and len(ids) == len(set(ids))  # every run once
    assert after[:len(before)] == before                                  # what was done stays as done
    n_new = 10 - len(before)
    assert f": {n_new} runs in" in res.stdout and f"{len(before)} already done" in res.stdout
    assert (out / "samples.parquet").read_bytes() == (ref / "samples.parquet").read_bytes()


@pytest.mark.sim
def test_a_failing_sample_is_recorded_and_the_study_goes_on(tmp_path, capsys):
    # each range end is valid alone (T_approach < T_arr), two combinations are not: they fail at run time
    doc = dict(samples=4, sampling="grid", cases=["yb"], controllers=["fa"], t_end=0.3,
               parameters={"T_approach": {"values": [3.0, 8.0]}, "T_arr": {"values": [10.0, 6.0]}})
    p = _write(tmp_path, doc)
    out = tmp_path / "out"
    assert montecarlo.main([str(p), "--out", str(out), "--workers", "2"]) == 1  # ran, with an error
    rows = read_table(out / "samples.parquet")
    assert [(r["T_approach"], r["T_arr"]) for r in rows] == [(3.0, 10.0), (3.0, 6.0), (8.0, 10.0), (8.0, 6.0)]
    bad = [r for r in rows if r["error"]]
    assert [(r["T_approach"], r["T_arr"]) for r in bad] == [(8.0, 6.0)]
    assert "ConfigError" in bad[0]["error"] and "T_approach = 8.0 must be < T_arr = 6.0" in bad[0]["error"]
    ok = [r for r in rows if not r["error"]]
    assert all(r["sim_s"] == 0.3 and r["diverged"] is False for r in ok)
    assert "1 with an error" in capsys.readouterr().out
