"""Running a study: its runs through an engine into a resumable results directory.

:func:`execute` sends runs to an :class:`~.engine.Engine` and hands each finished entry to a
callback (``scripts/sweep.py`` uses it as is); :func:`run_study` adds the results directory
(:mod:`.store`: log, resume, table) and the maps (:mod:`.maps`).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Sequence

from ftx8_interfaces_py.config import ConfigError

from . import configs, sampling, store
from . import maps as maps_mod
from .engine import Engine
from .runner import blank_record, run_task, warm
from .spec import Study

__all__ = ["context", "execute", "run_study", "study_meta", "write_report", "report_only"]


def context(study: Study, effective: Sequence[tuple[str, str]] | None = None) -> dict:
    """What every run of ``study`` shares (sent once to each worker)."""
    if effective is None:
        effective = [(p.label, p.name) for p in study.parameters if p.kind == "key"]
    return dict(files=configs.snapshot(study.config_dir), t_end=study.t_end, flags=dict(study.flags),
                effective=[list(e) for e in effective])


def execute(tasks: Sequence[dict], ctx: dict, engine: Engine, on_entry: Callable[[dict, dict], None]) -> None:
    """Run ``tasks`` on ``engine``; ``on_entry(task, entry)`` per finished run, in finishing order.
    An engine-level failure (a worker that died) becomes the run's ``error``; nothing is raised."""
    for task, res, exc in engine.map_unordered(run_task, tasks, ctx):
        if exc is not None:
            res = dict(run=task["run"], record=blank_record(task, f"engine: {type(exc).__name__}: {exc}"),
                       wall_s=float("nan"), worker="")
        on_entry(task, res)


def study_meta(study: Study, tasks: Sequence[dict]) -> dict:
    return dict(study=study.path, digest=study.digest, runs=len(tasks), samples=study.samples,
                sampling=study.sampling, seed=study.seed, seeds=study.seeds, cases=study.cases,
                controllers=study.controllers, t_end=study.t_end, config_dir=study.config_dir,
                parameters=[dict(name=p.name, label=p.label, kind=p.kind, min=p.lo, max=p.hi, values=p.values,
                                 n=p.n, log=p.log, scale=p.scale, plant_only=p.plant_only, nominal=p.nominal,
                                 targets=p.targets) for p in study.parameters],
                fixed=study.fixed, flags=dict(study.flags))


def run_study(study: Study, out, *, workers: int = 2, scheduler: str | None = None, backend: str = "dask",
              progress: Callable[[int, int, dict, dict], None] | None = None, maps: bool = True) -> dict:
    """Run (or continue) ``study`` into ``out``. Returns a summary: ``runs``, ``done``, ``new`` (run
    this time), ``skipped`` (already in the log), ``failed``, ``resumed``, ``wall_s``, ``engine``,
    ``figures``. ``progress(i, n, task, entry)`` per finished run (i counts this invocation's runs).
    An interruption (KeyboardInterrupt) still writes the table of what finished, then re-raises."""
    out = Path(out)
    tasks = sampling.runs(study)
    resumed = store.check_study_dir(out, study_meta(study, tasks))
    with store.DirLock(out):
        return _run_locked(study, out, tasks, resumed, workers, scheduler, backend, progress, maps)


def _run_locked(study, out, tasks, resumed, workers, scheduler, backend, progress, maps) -> dict:
    log = store.RunLog(out / "runs.jsonl").load()
    todo = [t for t in tasks if t["run"] not in log.done]
    names = [p.name for p in study.parameters]
    t0 = time.perf_counter()
    new = 0
    desc = ""
    try:
        if todo:
            with Engine(workers=workers, scheduler=scheduler, backend=backend,
                        key_prefix=f"ftx8-{study.digest}", warm=warm) as eng:
                desc = eng.describe()
                ctx = context(study)

                def on_entry(task, entry):
                    nonlocal new
                    log.append(entry)
                    new += 1
                    if progress is not None:
                        progress(new, len(todo), task, entry)
                execute(todo, ctx, eng, on_entry)
    finally:
        log.close()
        store.write_table(out / "samples.parquet", tasks, log, names)
    wall = time.perf_counter() - t0
    failed = sum(1 for e in log.done.values() if e["record"].get("error"))
    figs = write_report(study, out) if maps and len(log.done) == len(tasks) else []
    return dict(runs=len(tasks), done=len(log.done), new=new, skipped=len(tasks) - len(todo), failed=failed,
                resumed=resumed, wall_s=wall, engine=desc, figures=figs, duplicates=log.duplicates)


def write_report(study: Study, out) -> list[Path]:
    """Maps and ``summary.md`` from ``out/samples.parquet`` (the runs that finished)."""
    out = Path(out)
    rows = store.read_table(out / "samples.parquet")
    figs = maps_mod.write_maps(study, rows, out)
    (out / "summary.md").write_text(maps_mod.summary_markdown(study, rows))
    return figs


def report_only(study: Study, out) -> dict:
    """Table, maps and summary of the runs already in ``out`` (a study stopped before its end: the
    summary then counts only those); nothing is run."""
    out = Path(out)
    tasks = sampling.runs(study)
    if not (out / "study.json").exists():
        raise ConfigError(f"{out}: no study.json: nothing to report")
    store.check_study_dir(out, study_meta(study, tasks))
    with store.DirLock(out):
        log = store.RunLog(out / "runs.jsonl").load()
        store.write_table(out / "samples.parquet", tasks, log, [p.name for p in study.parameters])
        figs = write_report(study, out)
    failed = sum(1 for e in log.done.values() if e["record"].get("error"))
    return dict(runs=len(tasks), done=len(log.done), new=0, skipped=len(log.done), failed=failed, resumed=True,
                wall_s=0.0, engine="", figures=figs, duplicates=log.duplicates)
