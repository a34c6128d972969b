"""scripts/montecarlo.py and ftx8_sim.study: study-file validation (exit 2 naming file, key, value),
sampling, the flags. Studies run for real (tiny studies of short runs: bit-identical tables on 1
worker, 2 workers and a separate Dask scheduler, resume after a kill, a failing sample recorded with
its error) are in test/sim/test_montecarlo_runs.py."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from ftx8_sim.study import sampling, spec
from ftx8_sim.study.runner import flags

from ftx8_sim.cli import montecarlo

ROOT = Path(__file__).resolve().parents[2]

MASS = "vehicle.yaml:/**.vehicle.mass"
NOISE = {"sim.yaml:ftx8_sim.sensor.noise_p": 1e-3, "sim.yaml:ftx8_sim.sensor.noise_w": 2.0}

#: the documented minimal study form (studies/example.yaml), kept exactly
EXAMPLE_FORM = {
    "samples": 16, "sampling": "random", "seed": 7, "cases": ["yb"], "controllers": ["fa", "aa"], "t_end": 12.0,
    "parameters": {"alpha": {"min": 0.5, "max": 2.0},
                   MASS: {"min": 0.8, "max": 1.2, "plant_only": True}},
}


def _write(tmp_path, doc, name="study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_the_example_form_loads_and_samples_deterministically(tmp_path):
    st = spec.load_study(_write(tmp_path, EXAMPLE_FORM))
    assert [p.name for p in st.parameters] == ["alpha", "mass"] and st.param("mass").plant_only
    runs = sampling.runs(st)
    assert len(runs) == 16 * 2 and [r["run"] for r in runs] == list(range(32))
    assert runs == sampling.runs(spec.load_study(_write(tmp_path, EXAMPLE_FORM, "again.yaml")))
    for r in runs:
        assert 0.5 <= r["alpha"] <= 2.0 and r["scenario"] == {} and r["common"] == {}
        assert 0.8 <= r["plant"][MASS] <= 1.2
    # the two controllers of a sample see the same point; another seed gives other points
    assert runs[0]["inputs"] == runs[1]["inputs"] and runs[0]["controller"] != runs[1]["controller"]
    other = sampling.runs(spec.study_from_dict(dict(EXAMPLE_FORM, seed=8), tmp_path / "s8.yaml"))
    assert other[0]["inputs"] != runs[0]["inputs"]


def test_grid_lhs_scale_groups_and_seeds(tmp_path):
    doc = dict(samples=6, sampling="grid", cases=["yb", "zb"], controllers=["aa"], seeds=2,
               parameters={"alpha": {"values": [0.5, 1.0, 2.0]},
                           MASS: {"min": 0.8, "max": 1.3, "n": 2, "scale": True, "plant_only": True},
                           "noise": {"min": 0.0, "max": 2.0, "n": 1, "keys": NOISE}},
               fixed={"sim.yaml:ftx8_sim.sensor.enabled": True})
    st = spec.study_from_dict(doc, tmp_path / "g.yaml")
    runs = sampling.runs(st)
    assert len(runs) == 6 * 2 * 2 * 1
    pts = {(r["inputs"]["alpha"], r["inputs"]["mass"]) for r in runs}
    assert pts == {(a, m) for a in (0.5, 1.0, 2.0) for m in (0.8, 1.3)}
    r = runs[-1]
    assert r["plant"][MASS] == pytest.approx(0.95 * 1.3) and r["common"]["sim.yaml:ftx8_sim.sensor.enabled"] is True
    assert r["common"]["sim.yaml:ftx8_sim.sensor.noise_w"] == pytest.approx(2.0) and r["inputs"]["noise"] == 1.0
    assert {x["seed"] for x in runs} == {1, 2} and runs[0]["common"]["sim.yaml:ftx8_sim.sensor.seed"] == 1
    assert st.param("mass").nominal == 1.0 and st.param("noise").nominal == 0.0 and st.param("alpha").nominal == 1.0
    # Latin hypercube: every one of the n strata of every parameter holds exactly one point
    lhs = spec.study_from_dict(dict(samples=10, sampling="lhs", seed=3, cases=["yb"], controllers=["fa"],
                                    parameters={"alpha": {"min": 0.25, "max": 4.0, "log": True},
                                                MASS: {"min": 0.8, "max": 1.2}}), tmp_path / "l.yaml")
    u = sampling.unit_points(lhs)
    for j in range(2):
        assert sorted(np.floor(u[:, j] * 10).astype(int)) == list(range(10))
    a = [p["alpha"] for p in sampling.points(lhs)]
    assert min(a) >= 0.25 and max(a) <= 4.0
    assert sorted(np.floor(np.log(np.array(a) / 0.25) / np.log(16.0) * 10).astype(int)) == list(range(10))


@pytest.mark.parametrize("change, names", [
    ({"parameters": {"alpha": {"min": 0.5, "max": 2.0}, "beta": {"min": 1, "max": 2}}},
     ["parameters = 'beta'", "unknown parameter"]),
    ({"parameters": {"control.yaml:observer.observer.K_X": {"min": 1, "max": 2}}},
     ["K_X", "unknown parameter", "does not exist"]),
    ({"parameters": {"alpha": {"min": 2.0, "max": 0.5}}}, ["parameters.alpha.min = 2.0", "bad range", "max = 0.5"]),
    ({"parameters": {MASS: {"min": -0.2, "max": 1.2}}}, ["parameters.vehicle.yaml:/**.vehicle.mass = -0.2",
                                                         "bad range", "mass = -0.2: must be > 0"]),
    ({"parameters": {"alpha": {"min": 0.5, "max": 20.0}}}, ["parameters.alpha = 20.0", "bad range", "10"]),
    ({"parameters": {"control.yaml:observer.observer.K_F": {"min": 1, "max": 2, "plant_only": True}}},
     ["plant_only", "control.yaml"]),
    ({"parameters": {"alpha": {"min": 0.5, "max": 2.0, "step": 0.1}}}, ["parameters.alpha.step = 0.1", "unknown key"]),
    ({"sampling": "sobol"}, ["sampling = 'sobol'", "grid", "lhs"]),
    ({"samples": 0}, ["samples = 0"]),
    ({"cases": ["xb"]}, ["cases = 'xb'"]),
    ({"t_end": -1}, ["t_end = -1"]),
    ({"sample": 16}, ["sample = 16", "unknown key"]),
])
def test_bad_study_file_exits_2_naming_file_key_value(tmp_path, capsys, change, names):
    p = _write(tmp_path, {**EXAMPLE_FORM, **change})
    out = tmp_path / "out"
    assert montecarlo.main([str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and str(p) in err, err
    for n in names:
        assert n in err, (n, err)
    assert not out.exists()  # nothing ran, nothing was created


def test_another_study_into_a_results_dir_is_refused(tmp_path, capsys):
    from ftx8_sim.study import store
    st = spec.load_study(_write(tmp_path, EXAMPLE_FORM))
    out = tmp_path / "out"
    store.check_study_dir(out, dict(study="x", digest="0" * 20))
    assert montecarlo.main([str(tmp_path / "study.yaml"), "--out", str(out)]) == 2
    assert "holds another study" in capsys.readouterr().err
    assert st.digest != "0" * 20


def _log(n=1000, dt=1e-3):
    t = np.arange(n) * dt
    p = np.zeros((n, 3))
    return dict(t=t, p_n=p, r=np.zeros((n, 4)), q_sp=np.zeros((n, 4)), eta=np.zeros((n, 3)), omega=np.full((n, 8), 900.0),
                omega_cmd=np.full((n, 8), 900.0), f_T_n=np.zeros((n, 3)))


def test_flags_from_a_log():
    from ftx8_sim.plant import load_plant_params
    from ftx8_sim.scenario import CONFIG_DIR, load_scenario
    sc = load_scenario("yb")
    pp = load_plant_params(sc.path("vehicle_file", CONFIG_DIR), sc.path("sim_file", CONFIG_DIR),
                           a_b=sc.a_b, alpha=1.0, p_T0=sc.p_T0)
    lim = {"diverge_m": 0.5, "tilt_rad": 1.0}
    s0 = SimpleNamespace(dt=1e-3, T_arr=0.5, p_T0=(0.0, 0.0, 0.0), p_start=(1.0, 0.0, 0.0))
    f = flags(_log(), pp, s0, lim)
    assert f["diverged"] is False and f["failsafe"] is False and f["force_limit"] is False and f["rotor_sat_s"] == 0
    L = _log()
    L["omega_cmd"][100:130, 3] = pp.vehicle.w_max       # 30 steps at the upper limit
    L["omega_cmd"][200:210, 0] = pp.vehicle.w_min       # 10 at the lower
    L["f_T_n"][300:305, 1] = pp.contact.F_max_c         # 5 at the contact force limit
    f = flags(L, pp, s0, lim)
    assert f["rotor_sat_s"] == pytest.approx(0.040) and f["force_limit"] and f["force_limit_s"] == pytest.approx(0.005)
    assert f["diverged"] is False and f["failsafe"] is False
    L = _log()
    L["omega_cmd"][500:600, 2] = np.nan                  # 0.1 s invalid: the node's hold, not yet failsafe
    assert flags(L, pp, s0, lim)["failsafe"] is False
    L["omega_cmd"][600, 2] = np.nan                      # 0.101 s
    assert flags(L, pp, s0, lim)["failsafe"] is True
    L = _log()
    L["p_n"][800:, 0] = 0.6                              # after arrival, 0.6 m from the setpoint
    f = flags(L, pp, s0, lim)
    assert f["diverged"] is True and f["e_p_max"] == pytest.approx(0.6) and f["drift_max"] == 0.0
    L["q_sp"][800:, 0] = 0.6                             # the setpoint went with it: drift, not divergence
    f = flags(L, pp, s0, lim)
    assert f["diverged"] is False and f["e_p_max"] == 0.0 and f["drift_max"] == pytest.approx(0.6)
    L = _log()
    L["p_n"][100:200, 0] = 1.4                           # before arrival: within the start ball + 0.5 m
    assert flags(L, pp, s0, lim)["diverged"] is False
    L["p_n"][150, 0] = 1.6                               # and once outside it
    assert flags(L, pp, s0, lim)["diverged"] is True
    L["p_n"][150, 0] = 1.4
    L["eta"][50, 1] = 1.2                                # pitched beyond 1 rad
    assert flags(L, pp, s0, lim)["diverged"] is True


def test_shipped_study_files_are_valid_and_help_names_the_form(capsys):
    ex = spec.load_study(ROOT / "studies" / "example.yaml")
    assert yaml.safe_load((ROOT / "studies" / "example.yaml").read_text()) == EXAMPLE_FORM
    assert len(sampling.runs(ex)) == 32
    rb = spec.load_study(ROOT / "studies" / "robustness.yaml")
    assert rb.samples >= 1000 and set(rb.cases) == {"yb", "zb"} and set(rb.controllers) == {"fa", "aa"}
    assert (rb.param("alpha").lo, rb.param("alpha").hi) == (0.25, 4.0)
    assert (rb.param("mass_scale").lo, rb.param("mass_scale").hi) == (0.8, 1.3) and rb.param("mass_scale").plant_only
    rn = spec.load_study(ROOT / "studies" / "robustness_noise.yaml")
    assert rn.param("noise").kind == "group" and dict(rn.fixed)["sim.yaml:ftx8_sim.sensor.enabled"] is True
    with pytest.raises(SystemExit) as e:
        montecarlo.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "--scheduler" in out and "sampling: random" in out and "samples.parquet" in out


def test_a_second_process_on_the_same_directory_is_refused(tmp_path, capsys):
    from ftx8_sim.study import store
    p = _write(tmp_path, EXAMPLE_FORM)
    out = tmp_path / "out"
    out.mkdir()
    st = spec.load_study(p)
    store.check_study_dir(out, __import__("ftx8_sim.study.driver", fromlist=["x"]).study_meta(st, sampling.runs(st)))
    with store.DirLock(out):
        assert montecarlo.main([str(p), "--out", str(out)]) == 2
    assert "another study process is running" in capsys.readouterr().err
    assert not (out / "runs.jsonl").exists()


def test_a_run_task_loads_each_config_once(tmp_path, monkeypatch):
    """One study task loads its scenario, plant, chain and sensor parameters once (the batch runner
    takes the loaded objects, the flags read the same ones), with the plant-only value in the plant
    and the nominal one in the controllers."""
    from ftx8_control import chain as chain_mod
    from ftx8_sim import batch
    from ftx8_sim import plant as plant_mod
    from ftx8_sim import scenario as scenario_mod
    from ftx8_sim import sensor as sensor_mod
    from ftx8_sim.study import driver, runner
    calls = []

    def counted(mod, name):
        f = getattr(mod, name)
        monkeypatch.setattr(mod, name, lambda *a, **k: (calls.append(name), f(*a, **k))[1])
    for mod, name in ((plant_mod, "load_plant_params"), (chain_mod, "load_chain_params"),
                      (sensor_mod, "load_sensor_params"), (scenario_mod, "load_scenario")):
        counted(mod, name)
    for mod in (runner, batch):  # the modules that import it by name
        monkeypatch.setattr(mod, "load_scenario", scenario_mod.load_scenario)
    doc = dict(samples=1, sampling="grid", cases=["yb"], controllers=["fa"], t_end=0.05,
               parameters={MASS: {"values": [1.1]}})
    st = spec.load_study(_write(tmp_path, dict(doc, parameters={MASS: dict(doc["parameters"][MASS],
                                                                             plant_only=True)})))
    task, = sampling.runs(st)
    ctx = driver.context(st)
    calls.clear()
    res = runner.run_task(task, ctx)
    assert res["record"]["error"] is None
    assert sorted(calls) == ["load_chain_params", "load_plant_params", "load_scenario", "load_sensor_params"]
    assert (res["record"]["mass.plant"], res["record"]["mass.chain"]) == (1.1, 0.95)
    assert res["record"]["sim_s"] == 0.05
