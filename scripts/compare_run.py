#!/usr/bin/env python3
"""Compare a run's metric time series with the batch runner's run of the same scenario: where and
when a free-running (or any) run left the reference flight.

    scripts/compare_run.py LOG.npz [--scenario yb] [--controller aa] [--alpha A] [--tol-m M] [--tol-n N] [--json F]

``LOG.npz``: the series ``launch.py --log`` or ``simulate.py --log`` writes (t, p_n, q_sp, f_T_n,
xi, a_n on the 1 ms grid; ``bench_graph.py --mode free --logs DIR`` keeps one per run). The batch
run (``ftx8_sim.batch.run``, the same step functions, lock-step by construction) is computed for
the log's duration. Printed per series: the largest deviation and when, and the first time the
deviation exceeds the tolerance (``--tol-m`` metres for positions and deflections, default 5 mm;
``--tol-n`` newtons for the contact force, default 0.05 N), then both runs' metrics (Tables 3-4).
The first of those times says which part of the flight went first: a setpoint (``q_sp``, the
admittance) before the position (``p_n``, position control and plant), or the contact force first.
A lock-step run gives "none" everywhere (it is the batch run, bit for bit).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

KEYS = ("t", "p_n", "q_sp", "f_T_n", "xi", "a_n")


def load_log(path: Path) -> dict:
    """The log's arrays; raises ValueError naming the file and what is wrong."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a .npz log ({exc})") from None
    missing = [k for k in KEYS if k not in arrays]
    if missing:
        raise ValueError(f"{path}: not a run log: no {missing} (expected {list(KEYS)})")
    t = arrays["t"]
    if t.ndim != 1 or len(t) < 2 or any(len(arrays[k]) != len(t) for k in KEYS):
        raise ValueError(f"{path}: the series have different lengths or fewer than 2 samples")
    return arrays


def deviations(log: dict, ref: dict, tol: dict) -> dict:
    """Per series: max deviation (norm over components, NaN samples skipped), its time, and the
    first time the deviation exceeds ``tol[key]`` (None: never)."""
    out = {}
    t = log["t"]
    n = min(len(t), len(ref["t"]))
    for key in ("p_n", "q_sp", "xi", "f_T_n"):
        a, b = log[key][:n], ref[key][:n]
        if key == "q_sp":   # position part: yaw is compared in its own unit elsewhere
            a, b = a[:, :3], b[:, :3]
        d = np.linalg.norm(np.asarray(a, float) - np.asarray(b, float), axis=1)
        d = np.where(np.isfinite(d), d, 0.0)   # q_sp is NaN before the first setpoint
        over = np.flatnonzero(d > tol[key])
        out[key] = dict(max=float(d.max()), t_max=float(t[int(np.argmax(d))]),
                        first_over=None if over.size == 0 else float(t[over[0]]), tol=tol[key])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", type=Path, help="a run's .npz log (launch.py --log, simulate.py --log)")
    ap.add_argument("--scenario", choices=("yb", "zb"), default="yb")
    ap.add_argument("--controller", choices=("fa", "aa"), default="aa")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--tol-m", type=float, default=0.005, help="m, positions and deflection (default 0.005)")
    ap.add_argument("--tol-n", type=float, default=0.05, help="N, contact force (default 0.05)")
    ap.add_argument("--json", type=Path, help="write the comparison here")
    args = ap.parse_args(argv)
    for flag, v in (("--tol-m", args.tol_m), ("--tol-n", args.tol_n)):
        if not v > 0:
            ap.error(f"{flag} {v}: must be > 0")
    if not 0 < args.alpha <= 10:
        ap.error(f"--alpha {args.alpha}: must be in (0, 10]")
    try:
        log = load_log(args.log)
    except ValueError as exc:
        print(f"compare_run.py: error: {exc}", file=sys.stderr)
        return 2
    from ftx8_sim.batch import run, setup
    from ftx8_sim.metrics import compute_metrics
    t_end = float(log["t"][-1])
    rec_b, ref = run(args.scenario, args.controller, args.alpha, log=True, t_end=t_end)
    _sc, pp, _cp = setup(args.scenario, args.controller, args.alpha)
    m_log = compute_metrics(log["t"], log["a_n"], log["p_n"], log["q_sp"], log["f_T_n"], log["xi"], pp.arm)
    tol = dict(p_n=args.tol_m, q_sp=args.tol_m, xi=args.tol_m, f_T_n=args.tol_n)
    dev = deviations(log, ref, tol)
    print(f"{args.log}: {len(log['t'])} samples, {t_end:.3f} s, against the batch run of {args.scenario} "
          f"{args.controller} alpha={args.alpha:g}")
    for key, d in dev.items():
        unit = "N" if key == "f_T_n" else "m"
        first = "never" if d["first_over"] is None else f"from t = {d['first_over']:.3f} s"
        print(f"  {key:<6} max deviation {d['max']:.4g} {unit} at t = {d['t_max']:.3f} s; over {d['tol']:g} {unit}: {first}")
    firsts = [(d["first_over"], k) for k, d in dev.items() if d["first_over"] is not None]
    print("  first to leave the batch run: " + (f"{min(firsts)[1]} at t = {min(firsts)[0]:.3f} s" if firsts
                                                 else "none (within the tolerances throughout)"))
    for k in ("MAE_a", "F_max", "F_MA", "xi_max"):
        b = rec_b[k]
        print(f"  {k:<7} this run {m_log[k]:.4g}, batch {b:.4g}" + (f" ({m_log[k] / b - 1:+.1%})" if b else ""))
    print(f"  t_c     this run {m_log['t_c']}, batch {rec_b['t_c']}")
    if args.json:
        args.json.write_text(json.dumps(dict(deviations=dev, metrics=m_log,
                                             batch={k: rec_b[k] for k in ("MAE_a", "F_max", "F_MA", "xi_max", "t_c")}),
                                        indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
