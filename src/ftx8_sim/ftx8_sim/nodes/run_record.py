"""The simulator node's output: metric samples of every step, and at the end the run's JSON record
(``metrics_json``) and time series (``log_npz``).

The metrics are the batch runner's (``ftx8_sim.metrics.compute_metrics``, Section 4.1) on the same
samples. Only samples inside the prescribed-motion window can belong to T_c, so the record keeps
those (bounded by the window, whatever ``t_end``); the full series is kept only when ``log_npz``
asks for it.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ftx8_sim import metrics

__all__ = ["RunRecord", "SERIES"]

#: the series of ``log_npz`` and of the metrics, in ``add``'s order
SERIES = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


class RunRecord:
    """``dt``: the step, to size the window's arrays once (constant memory whatever ``t_end``)."""

    WIDTH = dict(t=1, p_n=3, q_sp=4, f_T_n=3, xi=3, a_n=3)

    def __init__(self, arm, dt: float, log_npz: str = "", metrics_json: str = ""):
        self.arm = arm
        self.window = metrics.contact_window(arm)
        self.log_npz = log_npz
        self.metrics_json = metrics_json
        n_win = int((self.window[1] - self.window[0]) / dt) + 3
        # the metrics' samples, allocated and touched once (NaN-filled): the RSS stays flat in the window
        self.win = {k: np.full((n_win, w), np.nan) for k, w in self.WIDTH.items()}
        self.n_win = 0
        self.full = {k: [] for k in SERIES} if log_npz else None
        self.n = 0

    def add(self, t: float, p_n, q_sp, f_T_n, xi, a_n) -> None:
        """The metric sample of one step (ground truth, and the setpoint the controllers used)."""
        self.n += 1
        row = (t, p_n, q_sp, f_T_n, xi, a_n)
        if self.window[0] <= t <= self.window[1]:
            i = self.n_win
            if i == len(self.win["t"]):  # more steps in the window than dt said (not expected)
                self.win = {k: np.concatenate([v, np.empty_like(v)]) for k, v in self.win.items()}
            for k, v in zip(SERIES, row):
                self.win[k][i] = v
            self.n_win = i + 1
        if self.full is not None:
            for k, v in zip(SERIES, row):
                self.full[k].append(v)

    def _arrays(self, rows) -> dict:
        if rows is self.win:
            return {k: (v[:self.n_win, 0] if k == "t" else v[:self.n_win]) for k, v in rows.items()}
        out = {}
        for k in SERIES:
            if rows[k]:
                out[k] = np.array(rows[k], dtype=float)
            else:
                out[k] = np.zeros((0,) if k == "t" else (0, self.WIDTH[k]))
        return out

    def finish(self, **fields) -> dict:
        """The record: case, controller, alpha, the metrics, then ``fields`` (wall_s, sim_s, ...);
        written to ``metrics_json`` (and the series to ``log_npz``) when set."""
        A = self._arrays(self.win)
        m = metrics.compute_metrics(A["t"], A["a_n"], A["p_n"], A["q_sp"], A["f_T_n"], A["xi"], self.window)
        head = {k: fields.pop(k) for k in ("case", "controller", "alpha") if k in fields}
        rec = dict(**head, **m, **fields, contact_window=list(self.window))
        for key in metrics.METRIC_KEYS:
            if not math.isfinite(rec[key]):
                rec[key] = float("nan")
        if self.full is not None:
            np.savez(self.log_npz, **self._arrays(self.full))
        if self.metrics_json:
            with open(self.metrics_json, "w") as fh:
                json.dump(rec, fh, indent=1)
        return rec
