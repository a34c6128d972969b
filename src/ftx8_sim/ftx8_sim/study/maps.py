"""Maps of a study: AA/FA ratio of each metric and the stable region over pairs of parameters.

From the table (:mod:`.store`), per case:

* ``ratio_<metric>_<case>.png``: for each parameter pair a heat map of the median AA/FA ratio of the
  metric over the samples in each cell (both runs finished, FA value > 0); blue: AA smaller, red:
  AA larger, white: equal (the boundary where AA's MAE_a advantage vanishes is the white band).
* ``stable_<case>.png``: the fraction of stable runs per cell, one row per controller (stable: no
  error, not diverged, no failsafe; see :mod:`.runner`).

A run without contact (the arm never touched the beam: no T_c, NaN metrics) or whose FA value is 0
has no ratio; the summary counts them ("no contact").

The paper's operating point (every parameter nominal, alpha = 1) is a star; where a pair includes
alpha, the paper's other alphas of that case (Tables 3, 4) are circles. A parameter with few
distinct values (a grid) gets one cell per value, otherwise ``bins`` equal cells (log-spaced for a
``log`` parameter). :func:`summary_markdown` gives the same numbers as tables (one parameter at a
time) for a note.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ftx8_sim.scenario import load_scenario

from .runner import METRICS
from .spec import Study

__all__ = ["write_maps", "summary_markdown", "stable", "pairs_by_sample"]


def stable(row: dict) -> bool:
    return not row.get("error") and row.get("diverged") is False and row.get("failsafe") is False


def _fin(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def pairs_by_sample(rows: Sequence[dict], case: str) -> list[tuple[dict, dict]]:
    """(FA row, AA row) of each sample of ``case`` that has both."""
    by: dict[int, dict] = {}
    for r in rows:
        if r["case"] == case:
            by.setdefault(r["sample"], {})[r["controller"]] = r
    return [(d["fa"], d["aa"]) for _, d in sorted(by.items()) if "fa" in d and "aa" in d]


def ratio(fa: dict, aa: dict, m: str):
    a, f = aa.get(m), fa.get(m)
    if fa.get("error") or aa.get("error") or not (_fin(a) and _fin(f)) or f <= 0:
        return None
    return a / f


def _edges(study: Study, name: str, vals: np.ndarray):
    """Cell edges and whether the axis is log-scaled."""
    p = study.param(name)
    uniq = np.unique(vals[np.isfinite(vals)])
    log = bool(p.log)
    if p.values is not None or p.n is not None or p.lo is None:
        x = np.log(uniq) if log else uniq
        if len(x) == 1:
            e = np.array([x[0] - 0.5, x[0] + 0.5]) if not log else np.array([x[0] - 0.1, x[0] + 0.1])
        else:
            mid = 0.5 * (x[1:] + x[:-1])
            e = np.concatenate(([x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]))
        return (np.exp(e) if log else e), log
    lo = p.lo if p.lo is not None else float(uniq[0])
    hi = p.hi if p.hi is not None else float(uniq[-1])
    e = np.geomspace(lo, hi, study.bins + 1) if log else np.linspace(lo, hi, study.bins + 1)
    return e, log


def _cell(e: np.ndarray, v: np.ndarray) -> np.ndarray:
    i = np.searchsorted(e, v, side="right") - 1
    i[v == e[-1]] = len(e) - 2
    return i


def _grid(study, xs, ys, zs, reduce):
    ex, lx = _edges(study, xs[0], np.asarray(xs[1], float))
    ey, ly = _edges(study, ys[0], np.asarray(ys[1], float))
    ix, iy = _cell(ex, np.asarray(xs[1], float)), _cell(ey, np.asarray(ys[1], float))
    Z = np.full((len(ey) - 1, len(ex) - 1), np.nan)
    cells: dict[tuple[int, int], list] = {}
    for a, b, z in zip(ix, iy, zs):
        if 0 <= a < len(ex) - 1 and 0 <= b < len(ey) - 1 and z is not None:
            cells.setdefault((b, a), []).append(z)
    for (b, a), v in cells.items():
        Z[b, a] = reduce(v)
    return ex, ey, Z, lx, ly


def _marks(study: Study, case: str, px: str, py: str):
    """[(x, y, is_operating_point)] of the paper's points in the (px, py) plane."""
    nom = {p.name: p.nominal for p in study.parameters}
    out = []
    if _fin(nom.get(px)) and _fin(nom.get(py)):
        out.append((nom[px], nom[py], True))
    alpha = next((p.name for p in study.parameters if p.label == "alpha"), None)
    if alpha in (px, py):
        other = py if alpha == px else px
        if _fin(nom.get(other)):
            for a in load_scenario(case, config_dir=study.config_dir).alphas:
                if a != nom[alpha]:
                    out.append((a, nom[other], False) if alpha == px else (nom[other], a, False))
    return out


def _panel(ax, study, case, px, py, ex, ey, Z, lx, ly, **kw):
    # matplotlib is imported where a figure is drawn: a study run without maps does not need it
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter
    m = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), shading="flat", **kw)
    for log, axis, set_scale in ((lx, ax.xaxis, ax.set_xscale), (ly, ax.yaxis, ax.set_yscale)):
        if log:
            set_scale("log")
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())
    for x, y, op in _marks(study, case, px, py):
        ax.plot([x], [y], marker="*" if op else "o", ms=14 if op else 8, mfc="white" if op else "none",
                mec="black", mew=1.5, ls="none", label="operating point" if op else "paper's alphas")
    ax.set_xlabel(px)
    ax.set_ylabel(py)
    return m


def write_maps(study: Study, rows: Sequence[dict], out) -> list[Path]:
    # matplotlib (heavy, optional for a study without maps) only when maps are drawn
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    out = Path(out)
    figs: list[Path] = []
    pairs = list(study.pairs)
    if not pairs:
        return figs
    nc = min(3, len(pairs))
    nr = math.ceil(len(pairs) / nc)
    for case in study.cases:
        both = pairs_by_sample(rows, case)
        if both and set(study.controllers) >= {"fa", "aa"}:
            for met in METRICS:
                fig, axes = plt.subplots(nr, nc, figsize=(4.6 * nc, 3.8 * nr), squeeze=False, layout="constrained")
                rs = [ratio(fa, aa, met) for fa, aa in both]
                ok = [r for r in rs if r is not None]
                if ok:
                    lo, hi = min(min(ok), 0.999), max(max(ok), 1.001)
                    for k, (px, py) in enumerate(pairs):
                        ax = axes[k // nc][k % nc]
                        ex, ey, Z, lx, ly = _grid(study, (px, [fa[px] for fa, _ in both]),
                                                  (py, [fa[py] for fa, _ in both]), rs, np.median)
                        mesh = _panel(ax, study, case, px, py, ex, ey, Z, lx, ly, cmap="RdBu_r",
                                      norm=TwoSlopeNorm(vcenter=1.0, vmin=lo, vmax=hi))
                        fig.colorbar(mesh, ax=ax, label=f"median AA/FA {met}")
                for k in range(len(pairs), nr * nc):
                    axes[k // nc][k % nc].axis("off")
                fig.suptitle(f"{case}: AA/FA ratio of {met} ({len(ok)} of {len(both)} sample pairs with a ratio)")
                p = out / f"ratio_{met}_{case}.png"
                fig.savefig(p, dpi=90)
                plt.close(fig)
                figs.append(p)
        ctrls = list(study.controllers)
        fig, axes = plt.subplots(len(ctrls), len(pairs), figsize=(4.4 * len(pairs), 3.6 * len(ctrls)), squeeze=False,
                                 layout="constrained")
        for i, c in enumerate(ctrls):
            rc = [r for r in rows if r["case"] == case and r["controller"] == c]
            for k, (px, py) in enumerate(pairs):
                ax = axes[i][k]
                ex, ey, Z, lx, ly = _grid(study, (px, [r[px] for r in rc]), (py, [r[py] for r in rc]),
                                          [1.0 if stable(r) else 0.0 for r in rc], np.mean)
                mesh = _panel(ax, study, case, px, py, ex, ey, Z, lx, ly, cmap="viridis", vmin=0.0, vmax=1.0)
                ax.set_title(f"{c.upper()}: stable fraction", fontsize=9)
            fig.colorbar(mesh, ax=list(axes[i]), label="stable fraction")
        fig.suptitle(f"{case}: stable region (no error, not diverged, no failsafe)")
        p = out / f"stable_{case}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        figs.append(p)
    return figs


def _bins_1d(study: Study, name: str, vals):
    e, _ = _edges(study, name, np.asarray(vals, float))
    return e, _cell(e, np.asarray(vals, float))


def _pct(k, n) -> str:
    return "-" if n == 0 else f"{100.0 * k / n:.0f} %"


def _med(v) -> str:
    v = [x for x in v if x is not None]
    return "-" if not v else f"{float(np.median(v)):.3g}"


def _unit(p, v):
    """Position of ``v`` in the range of ``p`` (0..1; log-scaled for a log parameter)."""
    if p.lo is None or not _fin(v):
        return None
    if p.log:
        return (math.log(v) - math.log(p.lo)) / (math.log(p.hi) - math.log(p.lo))
    return (v - p.lo) / (p.hi - p.lo)


#: half-width of the neighbourhood of a paper point, as a fraction of each parameter's range
NEAR = 0.2


def _near_paper(study: Study, rows: Sequence[dict]) -> list[str]:
    """Per case and paper alpha (the others nominal): the sample pairs within NEAR of it in every
    ranged parameter, their stable share and median AA/FA ratios."""
    ranged = [p for p in study.parameters if p.lo is not None and p.mapped]
    alpha = next((p for p in ranged if p.label == "alpha"), None)
    if alpha is None or not set(study.controllers) >= {"fa", "aa"} or any(not _fin(p.nominal) for p in ranged):
        return []
    out = [f"## near the paper's points (every parameter within {NEAR:.0%} of its range of the point; "
           "the others at their nominal values)", "",
           "| case | alpha | pairs | FA stable | AA stable | " + " | ".join(f"{m} AA/FA" for m in METRICS) + " |",
           "|---|---|---|---|---|" + "---|" * len(METRICS)]
    for case in study.cases:
        both = pairs_by_sample(rows, case)
        for a in load_scenario(case, config_dir=study.config_dir).alphas:
            centre = {p.name: (a if p is alpha else p.nominal) for p in ranged}
            sel = [(f, g) for f, g in both
                   if all(_unit(p, f[p.name]) is not None and abs(_unit(p, f[p.name]) - _unit(p, centre[p.name])) <= NEAR
                          for p in ranged)]
            st = [(f, g) for f, g in sel if stable(f) and stable(g)]
            cells = [_med([ratio(f, g, m) for f, g in st]) for m in METRICS]
            out.append(f"| {case} | {a:g} | {len(sel)} | {_pct(sum(stable(f) for f, _ in sel), len(sel))} | "
                       f"{_pct(sum(stable(g) for _, g in sel), len(sel))} | " + " | ".join(cells) + " |")
    return out + [""]


def summary_markdown(study: Study, rows: Sequence[dict]) -> str:
    """Counts, stable fractions and AA/FA ratios overall and binned by one parameter at a time."""
    n_all = study.samples * len(study.seeds or (None,)) * len(study.cases) * len(study.controllers)
    lines = [f"# {study.title or 'Study'}: summary", "",
             f"{len(rows)} runs" + (f" of the study's {n_all} (stopped before its end: runs 0..{len(rows) - 1}, "
                                    f"the first {len(rows) // (len(study.cases) * len(study.controllers))} points "
                                    "in id order)" if len(rows) < n_all else "") +
             f" ({study.samples} points x {len(study.seeds or (None,))} seeds x "
             f"{len(study.cases)} cases x {len(study.controllers)} controllers), sampling {study.sampling}, "
             f"seed {study.seed}, t_end {study.t_end or 'scenario'} s.", ""]
    errs = [r for r in rows if r.get("error")]
    lines += [f"Runs with an error: {len(errs)} (of which diverged: "
              f"{sum(1 for r in errs if r.get('diverged'))}).", "",
              "| case | controller | runs | stable | diverged | failsafe | no contact | force limit | "
              "rotor sat. > 0 | setpoint drift > 0.1 m |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for case in study.cases:
        for c in study.controllers:
            rc = [r for r in rows if r["case"] == case and r["controller"] == c]
            lines.append(f"| {case} | {c.upper()} | {len(rc)} | {_pct(sum(map(stable, rc)), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if r.get('diverged')), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if r.get('failsafe')), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if not r.get('error') and not _fin(r.get('MAE_a'))), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if r.get('force_limit')), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if (r.get('rotor_sat_s') or 0) > 0), len(rc))} | "
                         f"{_pct(sum(1 for r in rc if _fin(r.get('drift_max')) and r['drift_max'] > 0.1), len(rc))} |")
    lines.append("")
    if set(study.controllers) >= {"fa", "aa"}:
        lines += ["AA/FA ratios over the sample pairs where both runs finished and are stable (median; "
                  "share with AA/FA < 1):", "",
                  "| case | pairs | " + " | ".join(f"{m} median | {m} < 1" for m in METRICS) + " |",
                  "|---|---|" + "---|---|" * len(METRICS)]
        for case in study.cases:
            both = [(f, a) for f, a in pairs_by_sample(rows, case) if stable(f) and stable(a)]
            cells = []
            for m in METRICS:
                rs = [ratio(f, a, m) for f, a in both]
                rs = [x for x in rs if x is not None]
                cells += [_med(rs), _pct(sum(1 for x in rs if x < 1), len(rs))]
            lines.append(f"| {case} | {len(both)} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += _near_paper(study, rows)
    for p in study.parameters:
        if not p.mapped or (p.values is not None and not all(_fin(v) for v in p.values)):
            continue
        lines += [f"## by {p.name}" + (f" (nominal {p.nominal:g})" if _fin(p.nominal) else ""), ""]
        head = "| case | " + p.name + " cell | pairs | FA stable | AA stable | MAE_a AA/FA | AA better (MAE_a) |"
        lines += [head, "|---|---|---|---|---|---|---|"]
        for case in study.cases:
            both = pairs_by_sample(rows, case) if set(study.controllers) >= {"fa", "aa"} else []
            if not both:
                continue
            e, idx = _bins_1d(study, p.name, [f[p.name] for f, _ in both])
            for b in range(len(e) - 1):
                sel = [both[i] for i in range(len(both)) if idx[i] == b]
                if not sel:
                    continue
                st = [(f, a) for f, a in sel if stable(f) and stable(a)]
                rs = [ratio(f, a, "MAE_a") for f, a in st]
                rs = [x for x in rs if x is not None]
                lines.append(f"| {case} | [{e[b]:.3g}, {e[b + 1]:.3g}] | {len(sel)} | "
                             f"{_pct(sum(stable(f) for f, _ in sel), len(sel))} | "
                             f"{_pct(sum(stable(a) for _, a in sel), len(sel))} | {_med(rs)} | "
                             f"{_pct(sum(1 for x in rs if x < 1), len(rs))} |")
        lines.append("")
    return "\n".join(lines)
