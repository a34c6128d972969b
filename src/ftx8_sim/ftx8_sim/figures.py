"""The paper's Figures 4 to 11 from run logs (batch ``--log`` arrays or a bag converted to them).

``runs`` maps ``(case, controller, alpha)`` to a log dict with at least ``t``, ``p_n`` (N, 3),
``q_sp`` (N, 4), ``r`` (N, 4), ``f_T_n`` (N, 3), ``xi`` (N, 3), ``a_n`` (N, 3). Figures drawn (alpha = 1,
as in the paper's figures), each only when the runs it needs are present, with FA and AA overlaid
in the same panels, so one run already gives every panel of its figures:

- Fig. 4: y_b case, AA, position components of p_n, r and q_sp over the full task (x, y, z panels).
- Fig. 5 / 9: y_b / z_b case, interaction-axis position a_n^T p_n and setpoint a_n^T q_sp, FA and AA.
- Fig. 6 / 10: beam-tip deformation components xi_x, xi_y, xi_z (one panel each: the component along
  the interaction axis is ten times the others), FA and AA.
- Fig. 7 / 11: interaction-axis contact force a_n^T f_T,n, FA and AA.
- Fig. 8: z_b set-up schematic (arm axis, beam, vehicle) drawn from the scenario geometry.

Publication form: each figure is written in every format of ``formats`` (default PNG at 200 dpi and
vector PDF beside it), labels in mathtext, laid out with constrained layout so no title, label or
annotation is clipped, legends outside the data (below the panels). matplotlib is imported lazily
with the Agg backend (no display needed). Not part of the 1 kHz path.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["paper_figures", "build_figures", "FORMATS", "PANELS"]

_C = {"fa": "tab:blue", "aa": "tab:red"}
#: output formats paper_figures writes by default: raster for viewing, vector for the paper
FORMATS = ("png", "pdf")
DPI = 200
#: figure file stem -> number of panels (axes with data) it has; test_figures.py checks the files
PANELS = {"fig4_yb_positions": 3, "fig5_yb_axis_position": 1, "fig6_yb_deformation": 3,
          "fig7_yb_force": 1, "fig8_zb_setup": 1, "fig9_zb_axis_position": 1,
          "fig10_zb_deformation": 3, "fig11_zb_force": 1}

A_P = r"$\hat{a}_n^\top p_n$"
A_Q = r"$\hat{a}_n^\top q_{sp,n}$"
A_F = r"$\hat{a}_n^\top f_{T,n}$"


def _plt():
    import logging

    import matplotlib

    # fontTools, subsetting the Computer Modern fonts into the PDF, warns that their dates are 0
    logging.getLogger("fontTools").setLevel(logging.ERROR)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"pdf.fonttype": 42, "svg.fonttype": "path", "font.size": 9,
                         "axes.titlesize": 9, "legend.fontsize": 8, "mathtext.fontset": "cm"})
    return plt


def _axis_proj(log, key, n=3):
    return np.einsum("ij,ij->i", log["a_n"], np.asarray(log[key])[:, :n])


def _contact_mask(log, margin=2.0):
    t = log["t"]
    return (t >= 10.0 - margin) & (t <= 36.0 + margin)


def _new(plt, rows=1, figsize=(7, 4), sharex=True):
    fig, axs = plt.subplots(rows, 1, sharex=sharex, figsize=figsize, squeeze=False, layout="constrained")
    return fig, list(axs[:, 0])


def _legend_below(fig, ax, ncol=4):
    """The legend of ``ax``'s lines below the panels (under the x label), clear of the data."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), ncol), frameon=False)


def _save(plt, fig, out: Path, stem: str, formats) -> list[Path]:
    paths = []
    for ext in formats:
        p = out / f"{stem}.{ext}"
        fig.savefig(p, format=ext, dpi=DPI)
        paths.append(p)
    plt.close(fig)
    return paths


def _fig4(plt, log):
    fig, axs = _new(plt, 3, (7, 6.5))
    for i, (ax, lab) in enumerate(zip(axs, ("x", "y", "z"))):
        ax.plot(log["t"], log["r"][:, i], "k--", lw=1, label=r"reference $r_q$")
        ax.plot(log["t"], log["q_sp"][:, i], color="tab:green", lw=1, label=r"setpoint $q_{sp}$")
        ax.plot(log["t"], log["p_n"][:, i], color="tab:red", lw=1.2, label=r"position $p_n$")
        ax.set_ylabel(f"${lab}_n$ (m)")
        ax.grid(alpha=0.3)
    _legend_below(fig, axs[0])
    axs[-1].set_xlabel("time $t$ (s)")
    fig.suptitle(r"Fig. 4: $y_b$ case, AA, position components in $\mathcal{F}_n$")
    return fig


def _fig_axis_position(plt, fa, aa, title):
    fig, (ax,) = _new(plt)
    for name, log in (("FA", fa), ("AA", aa)):
        if log is None:
            continue
        m = _contact_mask(log)
        c = _C[name.lower()]
        ax.plot(log["t"][m], _axis_proj(log, "p_n")[m], color=c, lw=1.2, label=f"{name}: {A_P}")
        ax.plot(log["t"][m], _axis_proj(log, "q_sp")[m], color=c, lw=1, ls="--", label=f"{name}: {A_Q}")
    ax.set_xlabel("time $t$ (s)")
    ax.set_ylabel("interaction-axis position (m)")
    ax.grid(alpha=0.3)
    _legend_below(fig, ax)
    fig.suptitle(title)
    return fig


def _fig_deformation(plt, fa, aa, title):
    fig, axs = _new(plt, 3, (7, 6.5))
    for name, log in (("FA", fa), ("AA", aa)):
        if log is None:
            continue
        m = _contact_mask(log)
        for i, ax in enumerate(axs):
            ax.plot(log["t"][m], log["xi"][m, i] * 1e3, color=_C[name.lower()], lw=1.1, label=name)
    for ax, lab in zip(axs, ("x", "y", "z")):
        ax.set_ylabel(rf"$\xi_{lab}$ (mm)")
        ax.grid(alpha=0.3)
    axs[-1].set_xlabel("time $t$ (s)")
    _legend_below(fig, axs[0])
    fig.suptitle(title)
    return fig


def _fig_force(plt, fa, aa, title):
    fig, (ax,) = _new(plt)
    for name, log in (("FA", fa), ("AA", aa)):
        if log is None:
            continue
        m = _contact_mask(log)
        ax.plot(log["t"][m], _axis_proj(log, "f_T_n")[m], color=_C[name.lower()], lw=1.2, label=name)
    ax.set_xlabel("time $t$ (s)")
    ax.set_ylabel(f"contact force {A_F} (N)")
    ax.grid(alpha=0.3)
    _legend_below(fig, ax)
    fig.suptitle(title)
    return fig


def _fig8(plt, p_T0=(1.0, 1.0, -1.0), L_B=1.0):
    """z_b set-up: side view (x_n right, altitude up = -z_n) of the beam, vehicle and downward arm."""
    fig, (ax,) = _new(plt, 1, (6.5, 4.8))
    x0, z0 = p_T0[0], -p_T0[2]
    ax.plot([x0 - L_B, x0], [z0, z0], color="saddlebrown", lw=4, label=r"cantilever beam (along $\hat{x}_n$)")
    ax.add_patch(plt.Rectangle((x0 - L_B - 0.05, z0 - 0.15), 0.05, 0.3, color="gray", label="beam mount"))
    ax.plot([x0 - 0.15, x0 + 0.15], [z0 + 0.03, z0 + 0.03], color="k", lw=6, label="FT-X8 (CoM above the tip)")
    ax.annotate("", xy=(x0, z0 + 0.01), xytext=(x0, z0 + 0.03),
                arrowprops=dict(arrowstyle="->", color="tab:red", lw=2))
    ax.annotate(r"contact arm $\hat{a}_b = \hat{z}_b$ (down), $s(t) \leq 20$ mm", xy=(x0, z0 + 0.01),
                xytext=(0.42, 0.3), color="tab:red", fontsize=8,
                arrowprops=dict(arrowstyle="-", color="tab:red", lw=0.8))
    ax.plot([0.0], [0.0], "o", color="tab:green", label=r"start $p_n(0)$")
    ax.plot([0.0, x0], [0.0, z0 + 0.03], ":", color="tab:green", lw=1, label="approach (from below)")
    ax.set_xlabel(r"$x_n$ (m)")
    ax.set_ylabel(r"altitude $-z_n$ (m)")
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, x0 + 0.4)
    ax.set_ylim(-0.2, z0 + 0.4)
    ax.grid(alpha=0.3)
    _legend_below(fig, ax, ncol=2)
    fig.suptitle(r"Fig. 8: $z_b$-axis contact arm approaching the cantilever beam")
    return fig


def build_figures(runs: dict, alpha: float = 1.0) -> dict:
    """The matplotlib figures of Figures 4-11 that ``runs`` supports, by file stem (``PANELS``)."""
    plt = _plt()

    def get(case, ctrl):
        for (c, k, a), log in runs.items():
            if c == case and k == ctrl and abs(float(a) - alpha) < 1e-9:
                return log
        return None

    figs = {}
    yb_fa, yb_aa, zb_fa, zb_aa = get("yb", "fa"), get("yb", "aa"), get("zb", "fa"), get("zb", "aa")
    if yb_aa is not None and "r" in yb_aa:
        figs["fig4_yb_positions"] = _fig4(plt, yb_aa)
    for case, fa, aa, nums in (("y_b", yb_fa, yb_aa, (5, 6, 7)), ("z_b", zb_fa, zb_aa, (9, 10, 11))):
        if fa is None and aa is None:
            continue
        tag, tex = case.replace("_", ""), f"${case}$"
        figs[f"fig{nums[0]}_{tag}_axis_position"] = _fig_axis_position(
            plt, fa, aa, f"Fig. {nums[0]}: {tex} case, interaction-axis position and setpoint")
        figs[f"fig{nums[1]}_{tag}_deformation"] = _fig_deformation(
            plt, fa, aa, f"Fig. {nums[1]}: {tex} case, beam-tip deformation components")
        figs[f"fig{nums[2]}_{tag}_force"] = _fig_force(
            plt, fa, aa, f"Fig. {nums[2]}: {tex} case, interaction-axis contact force")
        if case == "z_b":
            figs["fig8_zb_setup"] = _fig8(plt)
    return figs


def paper_figures(runs: dict, out_dir, alpha: float = 1.0, formats=FORMATS) -> list[Path]:
    """Draw Figures 4-11 that ``runs`` supports into ``out_dir``, each in every format of
    ``formats`` (``png``, ``pdf``, ``svg``); returns the written paths, sorted."""
    bad = [f for f in formats if f not in ("png", "pdf", "svg")]
    if bad or not formats:
        raise ValueError(f"paper_figures: formats {tuple(formats)}: expected png, pdf or svg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    written: list[Path] = []
    for stem, fig in build_figures(runs, alpha).items():
        written += _save(plt, fig, out, stem, formats)
    return sorted(written)
