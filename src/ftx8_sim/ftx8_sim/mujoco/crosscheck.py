"""The cross-check: the twelve runs of Tables 3 and 4 on our plant and on MuJoCo, side by side.

:func:`crosscheck` runs every (case, controller, alpha) of Tables 3/4 (the scenario's ``alphas``)
through :func:`ftx8_sim.batch.run` (our plant) and :func:`ftx8_sim.mujoco.run.run_mujoco` (MuJoCo,
``beam`` tip | elastic) with the same controllers and config, and writes into ``out_dir``:

* ``crosscheck.json``: ``{"beam", "t_end", "runs": [{"case", "controller", "alpha", "ours": {MAE_a,
  F_max, F_MA, xi_max}, "mujoco": {...}, "paper": {...}, "ratio": {metric: mujoco / ours},
  "dyn_ratio": {"ours", "mujoco"}, "observer_hold": {"ours", "mujoco"}}, ...],
  "free_flight_max_dev_m", "free_flight_window_s"}``. ``dyn_ratio`` = F_max / (alpha K_B xi_max) on
  the interaction axis (the paper's AA runs give 1.50 at alpha = 1: the peak force exceeds the static
  spring force of the peak deformation); ``observer_hold`` = the observer's hold-mean estimate of the
  interaction-axis force over the true hold-mean force (both means over the hold
  [T1 + T_ramp, T1 + T_ramp + T_hold] cut to the run; the estimate is of the force on the vehicle,
  -a_n^T w_hat, eq. (9)'s reaction). ``free_flight_max_dev_m``: the largest |p_n ours - p_n MuJoCo|
  before T1 in the y_b AA alpha = 1 run.
* ``crosscheck.md``: the table, ours / MuJoCo / paper and the ratio MuJoCo / ours per metric.
* ``fig5_overlay.png``, ``fig6_overlay.png``, ``fig7_overlay.png``: Figures 5-7 (y_b, alpha = 1,
  FA and AA) from both plants overlaid (ours solid, MuJoCo dashed).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ftx8_sim.batch import run as run_ours, setup
from ftx8_sim.metrics import METRIC_KEYS, PAPER, write_json_atomic
from ftx8_sim.scenario import load_scenario

from .run import run_mujoco

__all__ = ["crosscheck", "table_markdown", "hold_ratio"]


def _axis(L, key):
    return np.einsum("ij,ij->i", L["a_n"], L[key][:, :3])


def hold_ratio(L, arm) -> float:
    """Observer hold-mean estimate / true hold-mean force on the interaction axis (module doc)."""
    t = L["t"]
    t0, t1 = arm.T1 + arm.T_ramp, arm.T1 + arm.T_ramp + arm.T_hold
    sel = (t >= t0) & (t <= t1)
    if not sel.any():
        return float("nan")
    f = _axis(L, "f_T_n")[sel].mean()
    est = -_axis(L, "w_hat")[sel].mean()
    return float(est / f) if f != 0 else float("nan")


def _metrics(rec) -> dict:
    return {k: rec[k] for k in METRIC_KEYS}


def _ratio(a, b):
    return a / b if (b and math.isfinite(a) and math.isfinite(b)) else float("nan")


def crosscheck(out_dir, beam: str = "tip", t_end: float | None = None, config_dir=None, progress=print,
               cases=("yb", "zb"), figures: bool = True) -> dict:
    """Run the cross-check and write its files (module doc); returns the JSON object."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    over = {} if t_end is None else {"t_end": float(t_end)}
    runs, logs, ff = [], {}, None
    for case in cases:
        sc = load_scenario(case, config_dir=config_dir)
        for controller in ("fa", "aa"):
            for alpha in sc.alphas:
                ro, Lo = run_ours(case, controller, alpha, log=True, config_dir=config_dir, log_internals=False,
                                  **over)
                rm, Lm = run_mujoco(case, controller, alpha, beam=beam, log=True, config_dir=config_dir, **over)
                _, pp, _ = setup(case, controller, alpha, config_dir, **over)
                K = float(np.dot(np.abs(pp.a_b), np.array(pp.beam.K_B)))   # K_B on the interaction axis
                entry = dict(case=case, controller=controller, alpha=float(alpha), ours=_metrics(ro),
                             mujoco=_metrics(rm), paper=PAPER.get((case, controller, float(alpha)), {}))
                entry["ratio"] = {k: _ratio(rm[k], ro[k]) for k in METRIC_KEYS}
                entry["dyn_ratio"] = {n: _ratio(r["F_max"], alpha * K * r["xi_max"]) for n, r in
                                      (("ours", ro), ("mujoco", rm))}
                entry["observer_hold"] = {"ours": hold_ratio(Lo, pp.arm), "mujoco": hold_ratio(Lm, pp.arm)}
                entry["wall_s"] = {"ours": ro["wall_s"], "mujoco": rm["wall_s"]}
                runs.append(entry)
                if progress:
                    progress(f"{case} {controller} alpha {alpha:g}: " + ", ".join(
                        f"{k} {ro[k]:.4g}/{rm[k]:.4g}" for k in METRIC_KEYS))
                if case == "yb" and float(alpha) == 1.0:
                    logs[controller] = (Lo, Lm)
                    if controller == "aa":
                        sel = Lo["t"] < pp.arm.T1
                        n = min(len(Lo["t"]), len(Lm["t"]))
                        sel = sel[:n]
                        ff = float(np.abs(Lo["p_n"][:n][sel] - Lm["p_n"][:n][sel]).max())
    res = dict(beam=beam, t_end=t_end, runs=runs, free_flight_max_dev_m=ff, free_flight_window_s=[0.0, 10.0])
    write_json_atomic(out / "crosscheck.json", _clean(res))
    (out / "crosscheck.md").write_text(table_markdown(res))
    if figures and logs:
        _figures(out, logs)
    return res


def _clean(x):
    """NaN -> None for JSON."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _f(v, fmt="{:.4g}"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def table_markdown(res) -> str:
    """The cross-check table: per run and metric ours, MuJoCo, MuJoCo / ours, paper."""
    lines = [f"Cross-check, beam `{res['beam']}`" + (f", t_end {res['t_end']:g} s" if res.get("t_end") else ""),
             "", "| case | ctrl | alpha | metric | ours | MuJoCo | MuJoCo/ours | paper |",
             "|---|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        for k in METRIC_KEYS:
            lines.append(f"| {r['case']} | {r['controller'].upper()} | {r['alpha']:g} | {k} | {_f(r['ours'][k])} | "
                         f"{_f(r['mujoco'][k])} | {_f(r['ratio'][k], '{:.4f}')} | {_f(r['paper'].get(k))} |")
    lines += ["", "| case | ctrl | alpha | F_max/(alpha K_B xi_max) ours | MuJoCo | observer hold-mean / true, ours "
              "| MuJoCo |", "|---|---|---|---|---|---|---|"]
    for r in res["runs"]:
        lines.append(f"| {r['case']} | {r['controller'].upper()} | {r['alpha']:g} | {_f(r['dyn_ratio']['ours'], '{:.3f}')} "
                     f"| {_f(r['dyn_ratio']['mujoco'], '{:.3f}')} | {_f(r['observer_hold']['ours'], '{:.4f}')} | "
                     f"{_f(r['observer_hold']['mujoco'], '{:.4f}')} |")
    lines += ["", f"Free flight (y_b AA, alpha 1, t < T1): max |p_n ours - p_n MuJoCo| = "
                  f"{_f(res['free_flight_max_dev_m'], '{:.3g}')} m", ""]
    return "\n".join(lines)


def _figures(out: Path, logs) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    col = {"fa": "tab:blue", "aa": "tab:red"}

    def lines(ax, fn, label):
        for c, (Lo, Lm) in logs.items():
            ax.plot(Lo["t"], fn(Lo), color=col[c], lw=1.2, label=f"{c.upper()} ours {label}")
            ax.plot(Lm["t"], fn(Lm), color=col[c], lw=1.2, ls="--", label=f"{c.upper()} MuJoCo {label}")

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    lines(ax, lambda L: _axis(L, "p_n"), r"$a_n^T p_n$")
    for c, (Lo, _) in logs.items():
        ax.plot(Lo["t"], _axis(Lo, "q_sp"), color=col[c], lw=0.8, ls=":", label=f"{c.upper()} ours $a_n^T q_{{sp}}$")
    ax.set(xlabel="t (s)", ylabel="m", title="Fig. 5 overlay: y_b interaction-axis position")
    ax.legend(fontsize=6, ncol=2)
    fig.savefig(out / "fig5_overlay.png", dpi=150)
    plt.close(fig)
    fig, axs = plt.subplots(3, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    for i, a in enumerate(axs):
        lines(a, lambda L, i=i: L["xi"][:, i], "")
        a.set_ylabel(f"$\\xi_{'xyz'[i]}$ (m)")
    axs[0].set_title("Fig. 6 overlay: y_b beam-tip deformation")
    axs[0].legend(fontsize=6, ncol=2)
    axs[-1].set_xlabel("t (s)")
    fig.savefig(out / "fig6_overlay.png", dpi=150)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    lines(ax, lambda L: _axis(L, "f_T_n"), "")
    ax.set(xlabel="t (s)", ylabel=r"$a_n^T f_{T,n}$ (N)", title="Fig. 7 overlay: y_b interaction-axis force")
    ax.legend(fontsize=6, ncol=2)
    fig.savefig(out / "fig7_overlay.png", dpi=150)
    plt.close(fig)
