"""Parameter sweeps beyond the paper: how FA and AA compare when a quantity it fixed (or did not give)
changes.

The paper's robustness study (Section 4.1, Tables 3-4) varies one thing, the beam scaling alpha, over
three values. A sweep runs the Section 4 scenarios (contact profile s(t), metrics MAE_a, F_max, F_MA,
xi_max of Section 4.1) over a grid

    cases x controllers x alphas x values of one parameter

as a grid study of :mod:`ftx8_sim.study` (the engine of ``scripts/montecarlo.py``: each run through
the batch runner :func:`ftx8_sim.batch.run` on a Dask LocalCluster of ``jobs`` worker processes).
This module only turns a :class:`SweepSpec` into that study and its rows back into sweep records;
the pieces it uses are elsewhere:

* config editing by key: :mod:`ftx8_interfaces_py.config.edit` (``<file>:<node>.<section>[.<sub>...].<name>[<i>]``,
  e.g. ``control.yaml:observer.observer.K_F``, ``sim.yaml:ftx8_sim.contact.k_c`` or
  ``scenarios/yb.yaml:/**.scenario.T_approach``);
* strict validation of a copy and the values plant and controllers loaded: :mod:`ftx8_sim.study.configs`;
* the engine (process pool or cluster): :mod:`ftx8_sim.study.engine`;
* tables and plots: :mod:`ftx8_sim.study.sweep_tables`.

Plant-model error (``SweepSpec.plant_only``): the plant reads the overridden vehicle/sim files while
the scenario and every controller keep the nominal ones (``batch.run(..., plant_config_dir=...)``),
e.g. the real mass differs from the 0.95 kg of Table 1 that the observer, the position MRAC and the
attitude loop believe. Without ``plant_only`` both read the overridden copy.
"""
from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path
from typing import Callable

from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.config.edit import parse_key
from ftx8_sim.scenario import CASES, CONFIG_DIR, load_scenario
from ftx8_sim.study import configs, driver, sampling
from ftx8_sim.study.engine import Engine
from ftx8_sim.study.runner import warm
from ftx8_sim.study.spec import Study, study_from_dict
from ftx8_sim.study.sweep_tables import METRICS, plot_sweep, sweep_markdown

__all__ = ["SweepSpec", "run_sweep", "sweep_study", "sweep_markdown", "plot_sweep", "METRICS"]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """One sweep: the grid ``cases x controllers x alphas x values`` of one parameter ``key``.

    ``key`` None sweeps only over ``alphas`` (Section 4.1's beam scaling). ``plant_only``: only the
    plant reads the overridden files (plant-model error). ``t_end`` (s) overrides the scenario
    duration. ``jobs`` worker processes. ``work_dir`` keeps the overridden config copies
    (default: a temporary directory removed afterwards).
    """

    key: str | None = None
    values: tuple = ()
    cases: tuple[str, ...] = ("yb", "zb")
    controllers: tuple[str, ...] = ("fa", "aa")
    alphas: tuple[float, ...] = (1.0,)
    plant_only: bool = False
    t_end: float | None = None
    jobs: int = 2
    config_dir: Path = CONFIG_DIR
    work_dir: Path | None = None

    def validate(self) -> None:
        if self.key is None:
            if self.values:
                raise ConfigError("values given without a parameter key")
            if self.plant_only:
                raise ConfigError("plant_only needs a parameter key")
        else:
            k = parse_key(self.key)
            if not self.values:
                raise ConfigError(f"{self.key}: no values to sweep")
            # scenario keys the run itself sets would be silently overridden: refuse them
            shadowed = {("scenario", "alpha"): "sweep alpha with `alphas` (--alphas)",
                        ("scenario", "controller"): "choose controllers with `controllers` (--controllers)"}
            if self.t_end is not None:
                shadowed[("scenario", "t_end")] = "t_end is also given (--t-end)"
            if k.path in shadowed:
                raise ConfigError(f"{self.key}: not sweepable here: {shadowed[k.path]}")
            if self.plant_only:
                for case in self.cases:
                    sc = load_scenario(case, config_dir=self.config_dir)
                    if k.file not in (sc.vehicle_file, sc.sim_file):
                        raise ConfigError(f"{self.key}: plant-only overrides apply to the plant's files "
                                          f"({sc.vehicle_file}, {sc.sim_file} for case {case}), not {k.file}")
        for c in self.cases:
            if c not in CASES:
                raise ConfigError(f"case {c!r}: must be one of {list(CASES)}")
        for c in self.controllers:
            if c not in ("fa", "aa"):
                raise ConfigError(f"controller {c!r}: must be one of ['fa', 'aa']")
        if not (self.cases and self.controllers and self.alphas):
            raise ConfigError("cases, controllers and alphas must each have at least one entry")
        for a in self.alphas:
            if isinstance(a, bool) or not isinstance(a, (int, float)) or not (math.isfinite(a) and 0 < a <= 10):
                raise ConfigError(f"alpha = {a!r}: must be a number in (0, 10]")
        if self.t_end is not None and not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ConfigError(f"t_end = {self.t_end!r}: must be > 0")
        if self.jobs < 1:
            raise ConfigError(f"jobs = {self.jobs!r}: must be >= 1")


def sweep_study(spec: SweepSpec) -> Study:
    """The grid study of ``spec``: parameter ``value`` (the key; first) x ``alpha``."""
    params: dict = {}
    if spec.key is not None:
        params[spec.key] = dict(values=[list(v) if isinstance(v, tuple) else v for v in spec.values],
                                plant_only=bool(spec.plant_only), name="value")
    params["alpha"] = dict(values=[float(a) for a in spec.alphas])
    doc = dict(sampling="grid", seed=0, cases=list(spec.cases), controllers=list(spec.controllers),
               parameters=params)
    if spec.t_end is not None:
        doc["t_end"] = float(spec.t_end)
    try:
        return study_from_dict(doc, "sweep", config_dir=spec.config_dir)
    except ConfigError as exc:  # the study's "sweep: parameters.KEY..." prefix says nothing to a sweep user
        raise ConfigError(str(exc).removeprefix("sweep: ")) from None


def _record(spec: SweepSpec, task: dict, entry: dict) -> dict:
    """A study row back in the sweep's record form (the batch record plus param, value, ...)."""
    r = entry["record"]
    value = task["inputs"].get("value") if spec.key is not None else None
    if isinstance(value, tuple):
        value = list(value)
    base = dict(case=task["case"], controller=task["controller"], alpha=float(task["inputs"]["alpha"]),
                param=spec.key, value=value)
    if r.get("error"):
        return dict(base, error=r["error"])
    rec = dict(base, MAE_a=r["MAE_a"], F_max=r["F_max"], F_MA=r["F_MA"], xi_max=r["xi_max"],
               t_c=[r["t_c_start"], r["t_c_end"]], wall_s=float(entry["wall_s"]), sim_s=r["sim_s"])
    if spec.key is not None:
        rec.update(value_plant=r.get("value.plant"), value_chain=r.get("value.chain"))
    for f in ("diverged", "force_limit", "force_limit_s", "rotor_sat_s", "failsafe"):
        rec[f] = r.get(f)
    return rec


def run_sweep(spec: SweepSpec, progress: Callable[[int, int, dict], None] | None = None) -> list[dict]:
    """Run the grid of ``spec``; returns one record per run in grid order (value, case, controller,
    alpha). Each record has :func:`ftx8_sim.batch.run`'s fields (case, controller, alpha, MAE_a,
    F_max, F_MA, xi_max, t_c, wall_s, sim_s), the study flags (diverged, force_limit, rotor_sat_s,
    failsafe; :mod:`ftx8_sim.study.runner`), ``param`` (the key), ``value``, ``plant_only`` and,
    with a key, ``value_plant`` / ``value_chain`` (what the plant and the controllers loaded); a
    failed run has ``error`` instead of the metrics. ``progress(i, n, record)`` is called as runs
    finish. Every overridden copy is written (into ``work_dir/value_<i>``) and strictly loaded before
    the first run starts.
    """
    spec.validate()
    study = sweep_study(spec)
    tmp = None
    if spec.work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="ftx8-sweep-")
        work = Path(tmp.name)
    else:
        work = Path(spec.work_dir)
        work.mkdir(parents=True, exist_ok=True)
    try:
        if spec.key is not None:
            for i, v in enumerate(spec.values):
                configs.override_validated(spec.config_dir, work / f"value_{i}", {spec.key: v})
        tasks = sampling.runs(study)
        ctx = driver.context(study, effective=[(spec.key, "value")] if spec.key is not None else [])
        records = []

        def on_entry(task, entry):
            rec = _record(spec, task, entry)
            rec["plant_only"] = bool(spec.plant_only)
            records.append((task, rec))
            if progress is not None:
                progress(len(records), len(tasks), rec)
        with Engine(workers=min(spec.jobs, len(tasks)), warm=warm) as eng:
            driver.execute(tasks, ctx, eng, on_entry)
        n_alpha, n_ctrl = len(spec.alphas), len(spec.controllers)

        def order(tr):  # tasks run point (value, alpha) x case x controller; the sweep lists value, case, controller, alpha
            t = tr[0]
            vi, ai = divmod(t["point"], n_alpha)
            ci, ki = divmod(t["run"] % (len(spec.cases) * n_ctrl), n_ctrl)
            return (vi, ci, ki, ai)
        return [rec for _, rec in sorted(records, key=order)]
    finally:
        if tmp is not None:
            tmp.cleanup()
