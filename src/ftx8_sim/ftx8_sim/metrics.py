"""The paper's contact metrics (Section 4.1) and its Tables 3 and 4.

Over the contact interval T_c = [t_c^-, t_c^+]:

    e_a(t)   = a_n(t)^T (p_n(t) - q_sp,n(t))                    (interaction-axis tracking error)
    MAE_a    = 1/|T_c| int_{T_c} |e_a| dt
    F_max    = max_{T_c} |a_n^T f_T,n|,   F_MA = 1/|T_c| int_{T_c} |a_n^T f_T,n| dt
    xi_max   = max_{T_c} |a_n^T xi|

**T_c is not defined by the paper** (docs/paper-notes.md, note 11). We define it as the span from the first to
the last sample inside the prescribed-motion window [T1, T1 + 2 T_ramp + T_hold] at which the
interaction-axis contact force |a_n^T f_T,n| exceeds ``F_THRESHOLD`` = 1 mN. If the force never
exceeds it, T_c is empty and every metric is NaN (reported, not hidden). Integrals use the trapezoid
rule on the samples in T_c. Numpy; the per-sample loops compiled (numba, ``ftx8_control.jit``).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ftx8_control.jit import njit

__all__ = ["F_THRESHOLD", "contact_window", "contact_interval", "compute_metrics", "PAPER", "METRIC_KEYS", "RECORD_KEYS",
           "format_comparison", "write_json_atomic"]

F_THRESHOLD = 1e-3  # N
METRIC_KEYS = ("MAE_a", "F_max", "F_MA", "xi_max")
#: the run record of ``simulate.py --json`` and ``launch.py --json``, SI units
RECORD_KEYS = ("case", "controller", "alpha", *METRIC_KEYS, "t_c", "wall_s", "sim_s")

#: Tables 3 (yb) and 4 (zb): PAPER[(case, controller, alpha)] = {metric: value} in SI units.
PAPER = {}
_T3 = {0.25: ((6.46e-4, 0.0718, 0.0267, 1.78e-2), (5.51e-4, 0.0810, 0.0467, 2.01e-2)),
       1.00: ((1.50e-3, 0.205, 0.0449, 1.27e-2), (9.66e-4, 0.317, 0.183, 1.96e-2)),
       1.25: ((1.82e-3, 0.237, 0.0486, 1.17e-2), (1.13e-3, 0.394, 0.227, 1.95e-2))}
_T4 = {0.75: ((1.26e-3, 0.152, 0.0596, 1.25e-2), (1.25e-4, 0.242, 0.142, 1.99e-2)),
       1.00: ((1.71e-3, 0.184, 0.0654, 1.13e-2), (1.34e-4, 0.322, 0.189, 1.97e-2)),
       1.25: ((2.29e-3, 0.210, 0.0697, 1.04e-2), (1.43e-4, 0.397, 0.233, 1.96e-2))}
for _case, _tab in (("yb", _T3), ("zb", _T4)):
    for _alpha, (_fa, _aa) in _tab.items():
        PAPER[(_case, "fa", _alpha)] = dict(zip(METRIC_KEYS, _fa))
        PAPER[(_case, "aa", _alpha)] = dict(zip(METRIC_KEYS, _aa))


def contact_window(arm) -> tuple[float, float]:
    """The prescribed-motion window [T1, T1 + 2 T_ramp + T_hold] that contains T_c."""
    return arm.T1, arm.T1 + 2.0 * arm.T_ramp + arm.T_hold


@njit
def _axis_projections(a_n, p_n, q_sp, f_T_n, xi):
    """Per sample: e_a = a_n^T (p_n - q_sp[:3]), f_a = a_n^T f_T,n, xi_a = a_n^T xi (Section 4.1)."""
    n = a_n.shape[0]
    e_a, f_a, xi_a = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        e_a[i] = (a_n[i, 0] * (p_n[i, 0] - q_sp[i, 0]) + a_n[i, 1] * (p_n[i, 1] - q_sp[i, 1])
                  + a_n[i, 2] * (p_n[i, 2] - q_sp[i, 2]))
        f_a[i] = a_n[i, 0] * f_T_n[i, 0] + a_n[i, 1] * f_T_n[i, 1] + a_n[i, 2] * f_T_n[i, 2]
        xi_a[i] = a_n[i, 0] * xi[i, 0] + a_n[i, 1] * xi[i, 1] + a_n[i, 2] * xi[i, 2]
    return e_a, f_a, xi_a


@njit
def _interval(t, f_a, w0, w1, threshold):
    """(i0, i1) of the first and last sample in [w0, w1] with |f_a| > threshold; (-1, -1) if none."""
    i0, i1 = -1, -1
    for i in range(t.shape[0]):
        if t[i] >= w0 and t[i] <= w1 and abs(f_a[i]) > threshold:
            if i0 < 0:
                i0 = i
            i1 = i
    return i0, i1


@njit
def _mean_abs(x, t, i0, i1):
    """1/|T_c| int_{T_c} |x| dt by the trapezoid rule on samples i0..i1 (|x[i0]| if T_c is one sample)."""
    dur = t[i1] - t[i0]
    if dur <= 0:
        return abs(x[i0])
    acc = 0.0
    for i in range(i0, i1):
        acc += 0.5 * (abs(x[i + 1]) + abs(x[i])) * (t[i + 1] - t[i])
    return acc / dur


@njit
def _max_abs(x, i0, i1):
    m = 0.0
    for i in range(i0, i1 + 1):
        v = abs(x[i])
        if v > m:
            m = v
    return m


def contact_interval(t, f_a, window: tuple[float, float], threshold: float = F_THRESHOLD):
    """(i0, i1) sample indices (inclusive) of T_c, or None when no sample exceeds ``threshold``."""
    i0, i1 = _interval(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(f_a, dtype=float),
                       float(window[0]), float(window[1]), float(threshold))
    return None if i0 < 0 else (int(i0), int(i1))


def compute_metrics(t, a_n, p_n, q_sp, f_T_n, xi, window, threshold: float = F_THRESHOLD) -> dict:
    """MAE_a, F_max, F_MA, xi_max and t_c = [t_c^-, t_c^+] (Section 4.1), SI units.

    Arrays: ``t`` (N,), ``a_n``, ``p_n``, ``f_T_n``, ``xi`` (N, 3), ``q_sp`` (N, 3 or 4; the first three
    are the translational setpoint). ``window`` is (T1, T1 + 2 T_ramp + T_hold) or an ArmParams.
    The per-sample loops are compiled (:func:`_axis_projections`, :func:`_mean_abs`, ...).
    """
    if hasattr(window, "T1"):
        window = contact_window(window)
    arrs = {name: np.ascontiguousarray(v, dtype=float) for name, v in
            (("t", t), ("a_n", a_n), ("p_n", p_n), ("q_sp", q_sp), ("f_T_n", f_T_n), ("xi", xi))}
    t = arrs["t"]
    for name in ("a_n", "p_n", "f_T_n", "xi", "q_sp"):
        if arrs[name].shape[0] != t.shape[0]:
            raise ValueError(f"compute_metrics: {name} has {arrs[name].shape[0]} samples, t has {t.shape[0]}")
    e_a, f_a, xi_a = _axis_projections(arrs["a_n"], arrs["p_n"], arrs["q_sp"], arrs["f_T_n"], arrs["xi"])
    span = contact_interval(t, f_a, window, threshold)
    if span is None:
        nan = math.nan
        return dict(MAE_a=nan, F_max=nan, F_MA=nan, xi_max=nan, t_c=[nan, nan])
    i0, i1 = span
    return dict(
        MAE_a=float(_mean_abs(e_a, t, i0, i1)),
        F_max=float(_max_abs(f_a, i0, i1)),
        F_MA=float(_mean_abs(f_a, t, i0, i1)),
        xi_max=float(_max_abs(xi_a, i0, i1)),
        t_c=[float(t[i0]), float(t[i1])],
    )


def format_comparison(record: dict) -> str:
    """A small table of one run's metrics beside the paper's (and the ratio ours / paper)."""
    key = (record["case"], record["controller"], float(record["alpha"]))
    paper = PAPER.get(key)
    lines = [f"case {key[0]}  controller {key[1].upper()}  alpha {key[2]:g}   "
             f"T_c = [{record['t_c'][0]:.3f}, {record['t_c'][1]:.3f}] s",
             f"{'metric':<10}{'ours':>12}{'paper':>12}{'ratio':>9}"]
    units = dict(MAE_a="m", F_max="N", F_MA="N", xi_max="m")
    for k in METRIC_KEYS:
        ours = record[k]
        if paper is None:
            lines.append(f"{k + ' (' + units[k] + ')':<10}{ours:>12.4g}{'-':>12}{'-':>9}")
        else:
            lines.append(f"{k + ' (' + units[k] + ')':<10}{ours:>12.4g}{paper[k]:>12.4g}"
                         f"{ours / paper[k]:>9.3f}")
    return "\n".join(lines)


def write_json_atomic(path, obj) -> None:
    """Write ``obj`` as indented JSON to ``path`` through a temporary file, so a reader never sees a
    half-written record."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)
