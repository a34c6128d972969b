"""Tables and plots of a parameter sweep (``scripts/sweep.py``): per case, value x alpha rows with FA,
AA and AA/FA of each Section 4.1 metric (markdown), and each metric against the swept value (PNG).

Input: the records of :func:`ftx8_sim.sweep.run_sweep`. Numerical core: standard library only
(matplotlib only in :func:`plot_sweep`).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

__all__ = ["METRICS", "sweep_markdown", "plot_sweep"]

#: the Section 4.1 metrics, with the unit and the scale used in tables (mm for lengths)
METRICS = {"MAE_a": ("mm", 1e3), "F_max": ("N", 1.0), "F_MA": ("N", 1.0), "xi_max": ("mm", 1e3)}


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
    # matplotlib (heavy, optional: a sweep without plots does not need it) only when plotting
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
