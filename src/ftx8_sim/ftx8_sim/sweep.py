"""Parameter sweeps beyond the paper: how FA and AA compare when a quantity it fixed (or did not give)
changes.

The paper's robustness study (Section 4.1, Tables 3-4) varies one thing, the beam scaling alpha, over
three values. This module runs the Section 4 scenarios (contact profile s(t), metrics MAE_a,
F_max, F_MA, xi_max of Section 4.1) over a grid

    cases x controllers x alphas x values of one parameter

through the batch runner (:func:`ftx8_sim.batch.run`, the same step functions as the node graph),
on a fork-based process pool.

A parameter is named by a key of :mod:`ftx8_interfaces_py.config_edit`
(``<file>:<node>.<section>[.<sub>...].<name>[<i>]``), e.g. ``control.yaml:observer.observer.K_F``,
``sim.yaml:ftx8_sim.contact.k_c`` or ``scenarios/yb.yaml:/**.scenario.T_approach``.

:func:`override_config` (``ftx8_interfaces_py.config_edit``) writes a full copy of a config directory
with such keys changed: an unknown key is a :class:`~ftx8_interfaces_py.config.ConfigError` naming the file and the keys present (nothing is ever
created), the other files are copied byte for byte, the edited line keeps its comment, and the
result is loaded strictly (every scenario with its plant and chain files) before it is returned.

Plant-model error (``SweepSpec.plant_only``): the plant reads the overridden vehicle/sim files while
the scenario and every controller keep the nominal ones (``batch.run(..., plant_config_dir=...)``),
e.g. the real mass differs from the 0.95 kg of Table 1 that the observer, the position MRAC and the
attitude loop believe. Without ``plant_only`` both read the overridden copy.

Numerical core: standard library and numpy only (matplotlib only in :func:`plot_sweep`).
"""
from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ftx8_interfaces_py import config_edit
from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.config_edit import OverrideKey, parse_key, parse_value
from ftx8_sim.scenario import CASES, CONFIG_DIR

__all__ = ["OverrideKey", "parse_key", "parse_value", "override_config", "validate_config_dir",
           "SweepSpec", "run_sweep", "effective_values", "sweep_markdown", "plot_sweep", "METRICS"]

#: the Section 4.1 metrics, with the unit and the scale used in tables (mm for lengths)
METRICS = {"MAE_a": ("mm", 1e3), "F_max": ("N", 1.0), "F_MA": ("N", 1.0), "xi_max": ("mm", 1e3)}


def validate_config_dir(config_dir) -> None:
    """Load every scenario of ``config_dir/scenarios`` with its vehicle, sim and control files strictly
    (the loaders the batch runner and the nodes use). Raises ConfigError naming file, key and bound."""
    from ftx8_sim.plant import load_plant_params
    from ftx8_sim.scenario import load_scenario

    from ftx8_control.chain import load_chain_params

    config_dir = Path(config_dir)
    scen = sorted((config_dir / "scenarios").glob("*.yaml"))
    if not scen:
        raise ConfigError(f"{config_dir}: no scenarios/*.yaml: not a config directory")
    for path in scen:
        sc = load_scenario(str(path))
        load_plant_params(sc.path("vehicle_file", config_dir), sc.path("sim_file", config_dir),
                          a_b=sc.a_b, alpha=sc.alpha, p_T0=sc.p_T0)
        load_chain_params(sc.path("vehicle_file", config_dir), sc.path("control_file", config_dir), sc.controller)


def override_config(config_dir_src, out_dir, overrides: Mapping[str, Any], *, validate: bool = True) -> Path:
    """:func:`ftx8_interfaces_py.config_edit.override_config`, the copy then loaded strictly with
    :func:`validate_config_dir` (``validate=False``: not loaded)."""
    return config_edit.override_config(config_dir_src, out_dir, overrides,
                                       validate=validate_config_dir if validate else None)


def _lookup(obj, names: Sequence[str]):
    for n in names:
        if not dataclasses.is_dataclass(obj) or not hasattr(obj, n):
            return None
        obj = getattr(obj, n)
    return list(obj) if isinstance(obj, tuple) else obj


def effective_values(key: str, sc, pp, cp) -> tuple[Any, Any]:
    """(value the plant uses, value the controllers use) for ``key``, read from the loaded parameter
    objects of :func:`ftx8_sim.batch.setup` (None where that side does not have it)."""
    k = parse_key(key)
    if k.path[0] == "scenario":
        v = _lookup(sc, k.path[1:])
        plant = chain = v
    else:
        plant, chain = _lookup(pp, k.path), _lookup(cp, k.path)
    if k.index is not None:
        plant = plant[k.index] if isinstance(plant, list) else None
        chain = chain[k.index] if isinstance(chain, list) else None
    return plant, chain


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """One sweep: the grid ``cases x controllers x alphas x values`` of one parameter ``key``.

    ``key`` None sweeps only over ``alphas`` (Section 4.1's beam scaling). ``plant_only``: only the
    plant reads the overridden files (plant-model error). ``t_end`` (s) overrides the scenario
    duration. ``jobs`` worker processes (fork). ``work_dir`` keeps the overridden config copies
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
                from ftx8_sim.scenario import load_scenario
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


def _run_one(job):
    """Worker: one batch run; returns its record with the swept value and the values the plant and
    the controllers actually loaded. An exception is returned as the record's ``error``."""
    from . import batch

    case, ctrl, alpha, key, value, cfg, plant_cfg, t_end = job
    over = {} if t_end is None else {"t_end": t_end}
    base = dict(case=case, controller=ctrl, alpha=float(alpha), param=key, value=value)
    try:
        if key is not None:
            sc, pp, cp = batch.setup(case, ctrl, alpha, cfg, plant_config_dir=plant_cfg, **over)
            v_plant, v_chain = effective_values(key, sc, pp, cp)
        rec, _ = batch.run(case, ctrl, alpha, config_dir=cfg, plant_config_dir=plant_cfg, **over)
    except Exception as exc:  # reported per run, the others go on
        return dict(base, error=f"{type(exc).__name__}: {exc}")
    rec = dict(rec, param=key, value=value)
    if key is not None:
        rec.update(value_plant=v_plant, value_chain=v_chain)
    return rec


def run_sweep(spec: SweepSpec, progress: Callable[[int, int, dict], None] | None = None) -> list[dict]:
    """Run the grid of ``spec``; returns one record per run in grid order (value, case, controller,
    alpha). Each record is :func:`ftx8_sim.batch.run`'s (case, controller, alpha, MAE_a, F_max,
    F_MA, xi_max, t_c, wall_s, sim_s) plus ``param`` (the key), ``value``, ``plant_only`` and, with a
    key, ``value_plant`` / ``value_chain`` (what the plant and the controllers loaded); a failed run
    has ``error`` instead of the metrics. ``progress(i, n, record)`` is called as runs finish.
    Every overridden copy is written and strictly loaded before the first run starts.
    """
    spec.validate()
    tmp = None
    if spec.work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="ftx8-sweep-")
        work = Path(tmp.name)
    else:
        work = Path(spec.work_dir)
        work.mkdir(parents=True, exist_ok=True)
    try:
        dirs = []
        values = list(spec.values) if spec.key is not None else [None]
        for i, v in enumerate(values):
            if spec.key is None:
                dirs.append((str(spec.config_dir), None))
                continue
            d = override_config(spec.config_dir, work / f"value_{i}", {spec.key: v})
            dirs.append((str(spec.config_dir), str(d)) if spec.plant_only else (str(d), None))
        jobs = []
        for i, v in enumerate(values):
            for case in spec.cases:
                for ctrl in spec.controllers:
                    for a in spec.alphas:
                        cfg, plant_cfg = dirs[i]
                        jobs.append((case, ctrl, float(a), spec.key, v, cfg, plant_cfg, spec.t_end))
        order = {(j[4] if not isinstance(j[4], list) else tuple(j[4]), j[0], j[1], j[2]): n
                 for n, j in enumerate(jobs)}
        records = []
        ctx = mp.get_context("fork")
        n_proc = min(spec.jobs, len(jobs))
        if n_proc == 1:
            it = map(_run_one, jobs)
            pool = None
        else:
            pool = ctx.Pool(n_proc)
            it = pool.imap_unordered(_run_one, jobs)
        try:
            for i, rec in enumerate(it, 1):
                rec["plant_only"] = bool(spec.plant_only)
                records.append(rec)
                if progress is not None:
                    progress(i, len(jobs), rec)
        finally:
            if pool is not None:
                pool.close()
                pool.join()

        def _k(r):
            v = r["value"]
            return order[(tuple(v) if isinstance(v, list) else v, r["case"], r["controller"], r["alpha"])]
        records.sort(key=_k)
        return records
    finally:
        if tmp is not None:
            tmp.cleanup()


def _fmt(v, scale=1.0):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "nan"
    return f"{v * scale:.4g}"


def _vlabel(v) -> str:
    return "-" if v is None else (f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v))


def sweep_markdown(records: Sequence[dict], title: str = "") -> str:
    """Tables per case: rows (value, alpha), columns FA, AA and AA/FA for each Section 4.1 metric."""
    ok = [r for r in records if "error" not in r]
    key = next((r.get("param") for r in records), None)
    plant_only = any(r.get("plant_only") for r in records)
    lines = [f"# {title or 'Parameter sweep'}", ""]
    if key is not None:
        lines.append(f"Swept `{key}`" + (" in the plant only (the controllers keep the nominal files)"
                                         if plant_only else " (plant and controllers read it)") + ".")
    else:
        lines.append("Swept the beam scaling alpha (Section 4.1) only.")
    lines += ["MAE_a and xi_max in mm, forces in N; AA/FA = AA value / FA value (< 1: AA smaller).", ""]
    head = "| value | alpha | " + " | ".join(f"{m} FA | {m} AA | AA/FA" for m in METRICS) + " | T_c FA / AA (s) |"
    for case in dict.fromkeys(r["case"] for r in records):
        lines += [f"## case {case}", "", head, "|" + "---|" * (3 * len(METRICS) + 3)]
        keys = dict.fromkeys((_vlabel(r["value"]), r["alpha"]) for r in records if r["case"] == case)
        for vl, a in keys:
            by = {r["controller"]: r for r in ok if r["case"] == case and _vlabel(r["value"]) == vl
                  and r["alpha"] == a}
            cells = [vl, f"{a:g}"]
            for m, (_, scale) in METRICS.items():
                fa, aa = by.get("fa", {}).get(m), by.get("aa", {}).get(m)
                ratio = aa / fa if (fa not in (None, 0.0) and aa is not None) else None
                cells += [_fmt(fa, scale), _fmt(aa, scale), _fmt(ratio)]
            cells.append(" / ".join(f"[{_fmt(by[c]['t_c'][0])}, {_fmt(by[c]['t_c'][1])}]"
                                    for c in ("fa", "aa") if c in by and by[c].get("t_c")) or "-")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    bad = [r for r in records if "error" in r]
    if bad:
        lines += ["## failed runs", ""] + [f"- {r['case']} {r['controller']} alpha {r['alpha']:g} value "
                                           f"{_vlabel(r['value'])}: {r['error']}" for r in bad] + [""]
    return "\n".join(lines)


def plot_sweep(records: Sequence[dict], out_dir, prefix: str = "sweep") -> list[Path]:
    """``<prefix>_<metric>.png`` per metric: the metric against the swept value (or alpha), one line
    per case x controller (x alpha when several)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in records if "error" not in r]
    key = next((r.get("param") for r in records), None)
    numeric = key is not None and all(isinstance(r["value"], (int, float)) and not isinstance(r["value"], bool)
                                      for r in ok)
    alphas = sorted({r["alpha"] for r in ok})
    cases = list(dict.fromkeys(r["case"] for r in ok))
    out = []
    for m, (unit, scale) in METRICS.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        groups = dict.fromkeys((r["case"], r["controller"]) + ((r["alpha"],) if key is not None else ())
                               for r in ok)
        for g in groups:
            rs = [r for r in ok if (r["case"], r["controller"]) == g[:2] and (key is None or r["alpha"] == g[2])]
            if key is None:
                xs = [r["alpha"] for r in rs]
            elif numeric:
                xs = [r["value"] for r in rs]
            else:
                xs = list(range(len(rs)))
            ys = [r[m] * scale for r in rs]
            label = f"{g[0]} {g[1].upper()}" + (f" alpha {g[2]:g}" if key is not None and len(alphas) > 1 else "")
            color = f"C{cases.index(g[0]) * max(1, len(alphas) if key is not None else 1) + (alphas.index(g[2]) if key is not None else 0)}"
            ax.plot(xs, ys, "o-" if g[1] == "aa" else "s--", color=color, label=label)
        xs_all = [r["alpha"] if key is None else r["value"] for r in ok]
        if (key is None or numeric) and xs_all and min(xs_all) > 0 and max(xs_all) / min(xs_all) > 8:
            ax.set_xscale("log")
        ax.set_xlabel("alpha (beam scaling)" if key is None else key.split(":")[-1])
        ax.set_ylabel(f"{m} ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = Path(out_dir) / f"{prefix}_{m}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        out.append(p)
    return out
