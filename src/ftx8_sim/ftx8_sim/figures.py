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

``scripts/plot.py``'s two jobs are here too: :func:`plot_fields` (fields of recorded topics against
time, one panel per unit) and :func:`plot_paper` (the figures of one recorded run: the bag converted
into the log dict of ``scripts/simulate.py --log``, then :func:`paper_figures`).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ftx8_interfaces_py.bag import BagError, open_bag
from ftx8_interfaces_py.bag.fmt import to_plain
from ftx8_interfaces_py.bag.series import detect_case, field_series, has_header, parse_spec, run_log, run_params
from ftx8_interfaces_py.bag.units import quantity_unit

__all__ = ["paper_figures", "build_figures", "plot_fields", "plot_paper", "output_format", "FORMATS",
           "ALL_FORMATS", "PANELS"]

_C = {"fa": "tab:blue", "aa": "tab:red"}
#: output formats paper_figures writes by default: raster for viewing, vector for the paper
FORMATS = ("png", "pdf")
#: every format a figure may be written in (the extension of plot_fields' output)
ALL_FORMATS = ("png", "pdf", "svg")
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
    """``fig`` in each of ``formats``; the constrained layout is solved for the first and kept for
    the others (solving it is most of a save: text extents of every tick label, twice over)."""
    paths = []
    for i, ext in enumerate(formats):
        p = out / f"{stem}.{ext}"
        fig.savefig(p, format=ext, dpi=DPI)
        if i == 0:
            fig.set_layout_engine("none")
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
    bad = [f for f in formats if f not in ALL_FORMATS]
    if bad or not formats:
        raise ValueError(f"paper_figures: formats {tuple(formats)}: expected png, pdf or svg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    written: list[Path] = []
    for stem, fig in build_figures(runs, alpha).items():
        written += _save(plt, fig, out, stem, formats)
    return sorted(written)


def output_format(out) -> str:
    """The file format ``out``'s extension names (png, pdf, svg); else a BagError naming them."""
    ext = Path(out).suffix.lower().lstrip(".")
    if ext not in ALL_FORMATS:
        raise BagError(f"-o {out}: extension {Path(out).suffix or '(none)'!r}: expected .png, .pdf or .svg")
    return ext


def _element_names(bag, topic, field, labels):
    """Columns ``data[i]`` of a labelled array (ftx8 internal states) renamed to the element names."""
    if not all(lab.startswith("data[") for lab in labels):
        return labels
    decode = bag.decoder(topic)
    for _t, _tl, _pt, data in bag.messages([topic]):
        plain = to_plain(decode(data))
        dims = plain.get("layout", {}).get("dim") if isinstance(plain, dict) else None
        names = dims[0]["label"].split(",") if dims else []
        if len(names) == len(plain.get("data", ())):
            idx = [int(lab[5:].split("]")[0]) for lab in labels]
            return [names[i] for i in idx]
        break
    return labels


def _field_columns(bag, parsed, x):
    """(unit, quantity, line label, t, values) of every plotted line."""
    columns = []
    for topic, field in parsed:
        t, vals, labels = field_series(bag, topic, field, x)
        names = _element_names(bag, topic, field, labels)
        msg_type = bag.topics[topic].type
        for j, (lab, name) in enumerate(zip(labels, names)):
            q, u = quantity_unit(msg_type, name)
            columns.append((u, q, f"{topic}:{name}", t, vals[:, j]))
    return columns


def _save_atomic(plt, fig, out: Path, fmt: str) -> None:
    """Write ``fig`` to ``out`` through a temporary file beside it (no half-written figure)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{os.getpid()}{out.suffix}")
    try:
        fig.savefig(tmp, format=fmt, dpi=150)
        os.replace(tmp, out)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)


def plot_fields(bag_path, specs, out, x="auto", title=None) -> Path:
    """Each ``TOPIC:field`` against time, one panel per unit (quantity and unit on its y axis),
    written in the format ``out``'s extension names."""
    fmt = output_format(out)
    bag = open_bag(bag_path)
    parsed = [parse_spec(s) for s in specs]
    bag.check_topics([t for t, _f in parsed])
    if x == "auto":  # one clock for all lines: stamps only if every topic has a header
        x = "stamp" if all(has_header(bag, t) for t, _f in parsed) else "log"
    columns = _field_columns(bag, parsed, x)
    units = list(dict.fromkeys(c[0] for c in columns))
    # matplotlib lazily (module doc), with matplotlib's own style: not the paper figures' _plt()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t0 = min(c[3][0] for c in columns)
    fig, axs = plt.subplots(len(units), 1, sharex=True, squeeze=False, layout="constrained",
                            figsize=(8, 2.2 + 2.3 * len(units)))
    for ax, unit in zip(axs[:, 0], units):
        mine = [c for c in columns if c[0] == unit]
        for _u, _q, lab, t, v in mine:
            ax.plot(t - t0, v, lw=1, label=lab)
        quantities = ", ".join(dict.fromkeys(c[1] for c in mine))
        ax.set_ylabel(f"{quantities} ({unit})" if unit != "-" else f"{quantities} (-)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
                  ncol=1 if len(mine) <= 12 else 2)
    clock = "message stamps" if x == "stamp" else "log (receive) time"
    axs[-1, 0].set_xlabel(f"time t (s), {clock}, from the first message")
    fig.suptitle(title or Path(bag_path).name)
    out = Path(out)
    _save_atomic(plt, fig, out, fmt)
    return out


def _run_alpha(alpha, recorded, case: str) -> float:
    """alpha given, else the recorded node parameter, else (0 = the scenario file's value) the
    scenario's, else 1 (no config at hand: the paper's figures are for alpha = 1)."""
    if alpha is not None:
        return alpha
    alpha = recorded or 0.0
    if alpha == 0.0:
        # here, not at the top: the scenario module loads the compiled core (numba, seconds), which
        # scripts/plot.py needs for nothing else
        from ftx8_sim.scenario import load_scenario
        try:
            alpha = float(load_scenario(case).alpha)
        except Exception:  # no config at hand: the paper's figures are for alpha = 1
            alpha = 1.0
    return alpha


def plot_paper(bag_path, out_dir, case=None, controller=None, alpha=None) -> tuple:
    """Figures of the run in ``bag_path``; case/controller/alpha default to the recorded node
    parameters (``/parameter_events``), then to the arm axis a_n (case), ``aa`` and 1."""
    bag = open_bag(bag_path)
    log = run_log(bag)
    rp = run_params(bag)
    case = case or rp.get("scenario") or detect_case(np.mean(log["a_n"], axis=0))
    controller = controller or rp.get("controller") or "aa"
    alpha = _run_alpha(alpha, rp.get("alpha"), case)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".plot_", dir=out_dir))
    try:
        written = paper_figures({(case, controller, alpha): log}, tmp, alpha=alpha)
        final = []
        for p in written:
            os.replace(p, out_dir / p.name)
            final.append(out_dir / p.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return case, controller, alpha, final
