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
    def __init__(self, arm, log_npz: str = "", metrics_json: str = ""):
        self.arm = arm
        self.window = metrics.contact_window(arm)
        self.log_npz = log_npz
        self.metrics_json = metrics_json
        self.win = {k: [] for k in SERIES}     # samples inside the window (the metrics')
        self.full = {k: [] for k in SERIES} if log_npz else None
        self.n = 0

    def add(self, t: float, p_n, q_sp, f_T_n, xi, a_n) -> None:
        """The metric sample of one step (ground truth, and the setpoint the controllers used)."""
        self.n += 1
        row = (t, p_n, q_sp, f_T_n, xi, a_n)
        if self.window[0] <= t <= self.window[1]:
            for k, v in zip(SERIES, row):
                self.win[k].append(v)
        if self.full is not None:
            for k, v in zip(SERIES, row):
                self.full[k].append(v)

    def _arrays(self, rows) -> dict:
        out = {}
        for k in SERIES:
            if rows[k]:
                out[k] = np.array(rows[k], dtype=float)
            else:
                out[k] = np.zeros((0,) if k == "t" else (0, 4 if k == "q_sp" else 3))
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
