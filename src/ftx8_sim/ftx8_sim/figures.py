"""The paper's Figures 4 to 11 from run logs (batch ``--log`` arrays or a bag converted to them).

``runs`` maps ``(case, controller, alpha)`` to a log dict with at least ``t``, ``p_n`` (N, 3),
``q_sp`` (N, 4), ``r`` (N, 4), ``f_T_n`` (N, 3), ``xi`` (N, 3), ``a_n`` (N, 3). Figures drawn (alpha = 1,
as in the paper's figures), each only when the runs it needs are present:

- Fig. 4: y_b case, AA, position components of p_n, r and q_sp over the full task.
- Fig. 5 / 9: y_b / z_b case, interaction-axis position a_n^T p_n and setpoint a_n^T q_sp, FA and AA.
- Fig. 6 / 10: beam-tip deformation components xi, (a) FA and (b) AA.
- Fig. 7 / 11: interaction-axis contact force a_n^T f_T,n, FA and AA.
- Fig. 8: z_b set-up schematic (arm axis, beam, vehicle) drawn from the scenario geometry.

matplotlib is imported lazily with the Agg backend (no display needed). Not part of the 1 kHz path.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["paper_figures"]

_C = {"fa": "tab:blue", "aa": "tab:red"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axis_proj(log, key, n=3):
    return np.einsum("ij,ij->i", log["a_n"], np.asarray(log[key])[:, :n])


def _contact_mask(log, margin=2.0):
    t = log["t"]
    return (t >= 10.0 - margin) & (t <= 36.0 + margin)


def _fig4(plt, log, path):
    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    for i, (ax, lab) in enumerate(zip(axs, ("x_n", "y_n", "z_n"))):
        ax.plot(log["t"], log["r"][:, i], "k--", lw=1, label="reference r")
        ax.plot(log["t"], log["q_sp"][:, i], color="tab:green", lw=1, label="setpoint q_sp")
        ax.plot(log["t"], log["p_n"][:, i], color="tab:red", lw=1.2, label="position p_n")
        ax.set_ylabel(f"{lab} (m)")
        ax.grid(alpha=0.3)
    axs[0].legend(loc="lower right", fontsize=8)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle("Fig. 4: y_b case, AA, position components in F_n")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_axis_position(plt, fa, aa, path, title):
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, log in (("FA", fa), ("AA", aa)):
        if log is None:
            continue
        m = _contact_mask(log)
        c = _C[name.lower()]
        ax.plot(log["t"][m], _axis_proj(log, "p_n")[m], color=c, lw=1.2, label=f"{name}: a_n^T p_n")
        ax.plot(log["t"][m], _axis_proj(log, "q_sp")[m], color=c, lw=1, ls="--", label=f"{name}: a_n^T q_sp")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("interaction-axis position (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_deformation(plt, fa, aa, path, title):
    logs = [(n, l) for n, l in (("(a) Fixed Admittance", fa), ("(b) Adaptive Admittance", aa)) if l is not None]
    fig, axs = plt.subplots(len(logs), 1, sharex=True, figsize=(7, 3 * len(logs)), squeeze=False)
    for ax, (name, log) in zip(axs[:, 0], logs):
        m = _contact_mask(log)
        for i, lab in enumerate(("xi_x", "xi_y", "xi_z")):
            ax.plot(log["t"][m], log["xi"][m, i] * 1e3, lw=1, label=lab)
        ax.set_ylabel("deformation (mm)")
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axs[-1, 0].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig_force(plt, fa, aa, path, title):
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, log in (("FA", fa), ("AA", aa)):
        if log is None:
            continue
        m = _contact_mask(log)
        ax.plot(log["t"][m], _axis_proj(log, "f_T_n")[m], color=_C[name.lower()], lw=1.2, label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("a_n^T f_T,n (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fig8(plt, path, p_T0=(1.0, 1.0, -1.0), L_B=1.0):
    """z_b set-up: side view (x_n right, altitude up = -z_n) of the beam, vehicle and downward arm."""
    fig, ax = plt.subplots(figsize=(6, 4))
    x0, z0 = p_T0[0], -p_T0[2]
    ax.plot([x0 - L_B, x0], [z0, z0], color="saddlebrown", lw=4, label="cantilever beam (x_n)")
    ax.add_patch(plt.Rectangle((x0 - L_B - 0.05, z0 - 0.15), 0.05, 0.3, color="gray"))
    ax.plot([x0 - 0.15, x0 + 0.15], [z0 + 0.03, z0 + 0.03], color="k", lw=6, label="FT-X8 (CoM at the tip)")
    ax.annotate("", xy=(x0, z0 - 0.02 + 0.03), xytext=(x0, z0 + 0.03),
                arrowprops=dict(arrowstyle="->", color="tab:red", lw=2))
    ax.text(x0 + 0.02, z0 - 0.06, "contact arm a_b = z_b (down), s(t) <= 20 mm", color="tab:red", fontsize=8)
    ax.plot([0.0], [0.0], "o", color="tab:green", label="start p_n(0)")
    ax.plot([0.0, x0], [0.0, z0 + 0.03], ":", color="tab:green", lw=1, label="approach (from below)")
    ax.set_xlabel("x_n (m)")
    ax.set_ylabel("altitude -z_n (m)")
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, x0 + 0.4)
    ax.set_ylim(-0.2, z0 + 0.4)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Fig. 8: z_b-axis contact arm approaching the cantilever beam")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def paper_figures(runs: dict, out_dir, alpha: float = 1.0) -> list[Path]:
    """Draw Figures 4-11 that ``runs`` supports into ``out_dir``; returns the written paths."""
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def get(case, ctrl):
        for (c, k, a), log in runs.items():
            if c == case and k == ctrl and abs(float(a) - alpha) < 1e-9:
                return log
        return None

    yb_fa, yb_aa, zb_fa, zb_aa = get("yb", "fa"), get("yb", "aa"), get("zb", "fa"), get("zb", "aa")
    if yb_aa is not None and "r" in yb_aa:
        _fig4(plt, yb_aa, out / "fig4_yb_positions.png")
        written.append(out / "fig4_yb_positions.png")
    for case, fa, aa, nums in (("y_b", yb_fa, yb_aa, (5, 6, 7)), ("z_b", zb_fa, zb_aa, (9, 10, 11))):
        if fa is None and aa is None:
            continue
        tag = case.replace("_", "")
        p = out / f"fig{nums[0]}_{tag}_axis_position.png"
        _fig_axis_position(plt, fa, aa, p, f"Fig. {nums[0]}: {case} case, interaction-axis position and setpoint")
        p2 = out / f"fig{nums[1]}_{tag}_deformation.png"
        _fig_deformation(plt, fa, aa, p2, f"Fig. {nums[1]}: {case} case, beam-tip deformation components")
        p3 = out / f"fig{nums[2]}_{tag}_force.png"
        _fig_force(plt, fa, aa, p3, f"Fig. {nums[2]}: {case} case, interaction-axis contact force")
        written += [p, p2, p3]
        if case == "z_b":
            _fig8(plt, out / "fig8_zb_setup.png")
            written.append(out / "fig8_zb_setup.png")
    return sorted(written)
