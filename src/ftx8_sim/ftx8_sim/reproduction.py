"""Reproduce the paper's Tables 3 and 4 and Figures 4-11: all twelve runs, and each claim of the
paper checked on them (Section 4.1, Tables 3-4; ``scripts/reproduce.py`` is the command line).

:func:`reproduce` writes DIR/results.json (list of simulate.py --json records), DIR/table3.md,
DIR/table4.md (ours beside the paper's, with ratios), DIR/claims.md (each claim of the paper
PASS/FAIL with numbers), DIR/fig*.png (Figures 4-11) and DIR/logs/*.npz (the alpha = 1 time series
behind the figures).
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Callable

import numpy as np

from ftx8_interfaces_py.config import load_section
from ftx8_sim.batch import run
from ftx8_sim.figures import paper_figures
from ftx8_sim.metrics import PAPER
from ftx8_sim.plant import BeamParams
from ftx8_sim.scenario import load_scenario

__all__ = ["TOL_XI_AA", "TOL_FACTOR", "runs_list", "table_md", "claims", "consistency_md", "claims_md",
           "NOTES", "reproduce", "run_line"]

TOL_XI_AA = 0.05   # the reproduction's goal: AA xi_max within 5 percent of the paper
TOL_FACTOR = 2.0   # every other metric within a factor of 2


def runs_list():
    out = []
    for case in ("yb", "zb"):
        for alpha in load_scenario(case).alphas:
            for ctrl in ("fa", "aa"):
                out.append((case, ctrl, float(alpha)))
    return out


def _one(job):
    case, ctrl, alpha, out_dir, overrides = job
    keep_log = abs(alpha - 1.0) < 1e-12
    try:
        rec, log = run(case, ctrl, alpha, log=keep_log, log_internals=False, **overrides)
    except Exception as exc:  # reported per run, the others go on
        return dict(case=case, controller=ctrl, alpha=alpha, error=f"{type(exc).__name__}: {exc}")
    if keep_log:
        keys = ("t", "p_n", "q_sp", "r", "f_T_n", "xi", "a_n", "s", "delta", "w_hat")
        np.savez_compressed(Path(out_dir) / "logs" / f"{case}_{ctrl}_{alpha:g}.npz",
                            **{k: log[k] for k in keys if k in log})
    return rec


def _case_figures(job):
    """Figures of one case (``yb``: 4-7, ``zb``: 8-11) from its alpha = 1 logs in ``out/logs``, in a
    worker: the two cases' figures are drawn in parallel, each as soon as its logged runs are done."""
    out, case = job
    runs = {}
    for f in sorted((Path(out) / "logs").glob(f"{case}_*.npz")):
        c, ctrl, alpha = f.stem.split("_")
        runs[(c, ctrl, float(alpha))] = dict(np.load(f))
    return [str(p) for p in paper_figures(runs, out)]


def _fmt(v):
    return "nan" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4g}"


def table_md(results, case, number):
    units = dict(MAE_a="m", F_max="N", F_MA="N", xi_max="m")
    rows = [f"# Table {number}: {case[0]}_{case[1]}-axis case, robustness under parameter scaling",
            "", "Ours (this implementation, batch runner) beside the paper's; ratio = ours / paper.", "",
            "| alpha | metric | FA ours | FA paper | FA ratio | AA ours | AA paper | AA ratio |",
            "|---|---|---|---|---|---|---|---|"]
    alphas = sorted({r["alpha"] for r in results if r["case"] == case})
    for a in alphas:
        rec = {r["controller"]: r for r in results if r["case"] == case and r["alpha"] == a}
        for m in ("MAE_a", "F_max", "F_MA", "xi_max"):
            cells = [f"{a:g}", f"{m} ({units[m]})"]
            for ctrl in ("fa", "aa"):
                ours = rec.get(ctrl, {}).get(m, float("nan"))
                paper = PAPER[(case, ctrl, a)][m]
                cells += [_fmt(ours), _fmt(paper), _fmt(ours / paper)]
            rows.append("| " + " | ".join(cells) + " |")
    t_c = {(r["controller"], r["alpha"]): r.get("t_c") for r in results if r["case"] == case}
    rows += ["", "Contact interval T_c (s) per run: " +
             ", ".join(f"{c.upper()} alpha {a:g}: [{_fmt(v[0])}, {_fmt(v[1])}]"
                       for (c, a), v in sorted(t_c.items()) if v)]
    return "\n".join(rows) + "\n"


def claims(results):
    """[(claim text, PASS/FAIL, detail)] for each claim of the paper, checked on ``results``."""
    by = {(r["case"], r["controller"], r["alpha"]): r for r in results}
    out = []
    for case, name in (("yb", "y_b"), ("zb", "z_b")):
        alphas = sorted({r["alpha"] for r in results if r["case"] == case})
        for metric, text, cmp in (
                ("MAE_a", "AA gives lower MAE_a than FA", lambda aa, fa: aa < fa),
                ("xi_max", "AA gives larger xi_max than FA", lambda aa, fa: aa > fa),
                ("F_max", "higher peak force accompanies it (AA F_max > FA F_max)", lambda aa, fa: aa > fa),
                ("F_MA", "higher mean force accompanies it (AA F_MA > FA F_MA)", lambda aa, fa: aa > fa)):
            for a in alphas:
                aa, fa = by[(case, "aa", a)][metric], by[(case, "fa", a)][metric]
                ok = cmp(aa, fa)
                out.append((f"{name}, alpha {a:g}: {text}", "PASS" if ok else "FAIL",
                            f"AA {_fmt(aa)} vs FA {_fmt(fa)}"))
    peak = max(results, key=lambda r: r["F_max"] if not math.isnan(r["F_max"]) else -1)
    out.append(("every peak force below F_max,c = 12 N", "PASS" if all(r["F_max"] < 12.0 for r in results)
                else "FAIL", f"largest {_fmt(peak['F_max'])} N ({peak['case']} {peak['controller']} "
                             f"alpha {peak['alpha']:g})"))
    out.append(("every peak force below 0.4 N (as in the paper: <= 0.394 / 0.397 N)",
                "PASS" if all(r["F_max"] < 0.4 for r in results) else "FAIL",
                f"largest {_fmt(peak['F_max'])} N"))
    # closeness to the paper's numbers (the reproduction's goal)
    for r in results:
        p = PAPER[(r["case"], r["controller"], r["alpha"])]
        for m in ("MAE_a", "F_max", "F_MA", "xi_max"):
            ratio = r[m] / p[m]
            if m == "xi_max" and r["controller"] == "aa":
                ok = abs(ratio - 1.0) <= TOL_XI_AA
                tol = "within 5 %"
            else:
                ok = 1.0 / TOL_FACTOR <= ratio <= TOL_FACTOR
                tol = "within a factor 2"
            out.append((f"{r['case']} {r['controller'].upper()} alpha {r['alpha']:g}: {m} {tol} of the paper",
                        "PASS" if ok else "FAIL", f"ours {_fmt(r[m])}, paper {_fmt(p[m])}, ratio {_fmt(ratio)}"))
    return out


def _beam_K(case: str) -> float:
    """Unscaled tip stiffness K_B along the case's interaction axis (Table 2, from config/sim.yaml)."""
    sc = load_scenario(case)
    beam = load_section(sc.path("sim_file"), BeamParams, "beam", node="ftx8_sim")
    axis = max(range(3), key=lambda i: abs(sc.a_b[i]))
    return beam.K_B[axis]


def consistency_md(results) -> str:
    """F_max and F_MA over alpha K_B xi_max, for the paper's runs and ours.

    A beam tip obeying Table 2 on a 3-s cosine ramp is quasi-static along y and z (23 rad/s mode), so
    its force is alpha K_B xi up to ~1 %: F_max / (alpha K_B xi_max) ~ 1 when the force peak and the
    deformation peak coincide. The ratio is computed here from the numbers, not assumed.
    """
    rows = ["## Force over deformation: the paper's runs against Table 2", "",
            "F_max / (alpha K_B xi_max) and F_MA / (alpha K_B xi_max), K_B the Table 2 stiffness along the "
            "interaction axis. A quasi-static tip (Table 2, 3-s ramp) gives about 1 for F_max.", "",
            "| case | controller | alpha | paper F_max/(aK xi_max) | ours | paper F_MA/(aK xi_max) | ours |",
            "|---|---|---|---|---|---|---|"]
    for r in results:
        K = r["alpha"] * _beam_K(r["case"])
        p = PAPER[(r["case"], r["controller"], r["alpha"])]
        rows.append(f"| {r['case']} | {r['controller'].upper()} | {r['alpha']:g} | "
                    f"{p['F_max'] / (K * p['xi_max']):.3f} | {r['F_max'] / (K * r['xi_max']):.3f} | "
                    f"{p['F_MA'] / (K * p['xi_max']):.3f} | {r['F_MA'] / (K * r['xi_max']):.3f} |")
    return "\n".join(rows) + "\n"


def claims_md(results, notes: str = "") -> str:
    rows = claims(results)
    n_pass = sum(1 for _, s, _ in rows if s == "PASS")
    lines = ["# The paper's claims, checked one by one", "",
             f"{n_pass} of {len(rows)} PASS. Generated by `scripts/reproduce.py` from `results.json`.", "",
             "| claim | result | numbers |", "|---|---|---|"]
    lines += [f"| {c} | {s} | {d} |" for c, s, d in rows]
    lines += ["", consistency_md(results)]
    if notes:
        lines += ["", notes]
    return "\n".join(lines) + "\n"


NOTES = """## Reading the FAILs and the ratios
Every residual difference, with the measurement behind it (commands and numbers: docs/beyond.md).
- **F_max** (0.61-0.71 of the paper's in eleven runs): the table above shows the paper's
  F_max / (alpha K_B xi_max) = 1.50 +- 0.02 in all twelve runs; ours is 1.00 wherever the peak is the
  quasi-static deformation peak (Table 2 tip, 3-s cosine ramp). Not an impact (docs/beyond.md
  section 7): our first contact comes at approach speeds below 3.3 mm/s (the ramp starts at zero
  speed), and an impact, set at first contact before FA and AA differ, could not make the paper's
  FA/AA F_max ratio equal its FA/AA xi_max ratio (0.647 vs 0.648 at alpha = 1, y_b) as it does in
  every alpha and case. The paper's peak force is 1.5 x its Table 2 stiffness times its peak
  deformation; its F_MA agrees with ours. Default unchanged.
- **z_b AA F_max at alpha = 0.75 and 1** (ours 0.2285 N in both): a switch-on peak at t = T1, the
  vehicle 0.38 mm past the undeformed tip when the contact wrench starts (z_b approaches from the
  penetrating side, docs/paper-notes.md, note 10), measured at 10.000 s with xi = 0; above it (alpha = 1.25)
  the quasi-static peak wins again.
- **MAE_a, z_b AA** (2.2-3.1x the paper's): AA holds the setpoint on the filtered reference (the
  estimated force cancels, docs/paper-notes.md, note 1), so its MAE_a is the position MRAC's rejection of the
  contact force; it scales as one over the integral gain (Gamma_d + Gamma_Theta Phi_z^2 on z,
  Phi_z^2 = 1.00 with the known effectiveness, docs/beyond.md section 4). The paper's axes differ: its
  z_b MAE_a is 7x smaller than its y_b one at alpha = 1, ours only 1.2x; our adaptation gains (not
  given by the paper) are the same on every axis. Closing it needs Gamma_Theta ~ 29, and the
  linearised closed loop puts the onset at 22.1 in the hover before contact (batch run: 22.17) and
  at 35.2 in the hold (docs/beyond.md section 8). The bound is the 0.15 s motor lag of Table 1.
  Gamma_Theta = 15 keeps every claim and gives 1.2-1.8x the paper's. It is not the default: the
  paper gives no Gamma_Theta, and these tables are of the default 2.
- **MAE_a, y_b AA** (0.45-0.47x at alpha = 1, 1.25): the other side of the same choice. Measured:
  halving Gamma_d and Gamma_Theta raises y_b AA MAE_a at alpha = 1 from 0.434 to 0.665 mm, doubling
  them lowers it to 0.258 mm (paper 0.966): the paper's y_b rejection is slower than ours, its z_b one
  faster. With the nominal Lambda (effectiveness 1, the previous default) the 20 % weak y force made
  it 0.54 mm; the known 0.8 (Section 2) removed that error.
- **MAE_a at alpha = 0.25, y_b** (0.33x FA, 0.22x AA): the paper's MAE_a falls much less than the force
  between alpha = 1 and 0.25 (a floor near 0.5-0.65 mm). Plausible sensor noise does not explain it
  (docs/beyond.md section 6): with position 1 mm, velocity 5 mm/s, attitude 2 mrad, rates 5 mrad/s,
  rotor speeds 2 rad/s and 3 ms latency, ours rises from 0.216 / 0.122 mm to 0.293 / 0.194 mm
  (paper 0.646 / 0.551); four times that noise (4 mm position) is needed to reach 0.579 / 0.431 mm.
- Other open choices that move the numbers (each value and its reason in `config/`): the observer
  bandwidth K_F (FA transient; the observer's mean hold estimate is within 4.5 % of the truth in
  every run, all of it its 1-s lag, test_observer_accuracy.py), the T_c definition (first to last
  sample above 1 mN in [T1, T1 + 2 T_ramp + T_hold]), the approach (quintic over T_approach), the
  compliance-adaptation gains (eq. 8 omits u), J, C_t, C_r and the inner-loop gains.
"""


def run_line(i: int, n: int, rec: dict) -> str:
    """The one-line summary of a finished run: ``[ i/n] case CTRL alpha a: metrics (wall)``."""
    tag = f"[{i:2d}/{n}] {rec['case']} {rec['controller'].upper()} alpha {rec['alpha']:g}"
    if "error" in rec:
        return f"{tag}: FAILED {rec['error']}"
    return (f"{tag}: MAE_a {rec['MAE_a']:.3e} m  F_max {rec['F_max']:.3f} N  F_MA {rec['F_MA']:.3f} N  "
            f"xi_max {rec['xi_max']:.3e} m  ({rec['wall_s']:.1f} s wall)")


def _print_line(i: int, n: int, rec: dict) -> None:
    print(run_line(i, n, rec), flush=True)


def reproduce(out, jobs: int = 2, t_end: float | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> int:
    """All twelve runs on ``jobs`` worker processes, then the tables, claims and figures in ``out``
    (module doc); ``t_end`` (s) shortens every run, for quick checks. ``progress(i, n, record)``
    is called as each run finishes (default: print :func:`run_line`; ``scripts/reproduce.py``
    passes a progress bar with an ETA). Returns 0 when every run finished (whatever the claims
    say), 1 when a run failed."""
    progress = progress or _print_line
    out = Path(out)
    n_jobs = jobs
    (out / "logs").mkdir(parents=True, exist_ok=True)
    overrides = {} if t_end is None else {"t_end": t_end}
    jobs = [(c, k, a, str(out), overrides) for c, k, a in runs_list()]
    # longest first (the alpha = 1 runs also write the full log; AA costs more than FA), so the two
    # workers finish together; results are sorted back into table order below
    order = {j[:3]: n for n, j in enumerate(jobs)}
    jobs.sort(key=lambda j: (abs(j[2] - 1.0) > 1e-12, j[1] != "aa", order[j[:3]]))
    t0 = time.perf_counter()
    results = []
    failed = []
    # the figures of a case are drawn by a worker as soon as both its alpha = 1 runs (the logged
    # ones, scheduled first) are done, beside the remaining runs: on 2 cores the drawing, about as
    # long as the twelve runs, no longer follows them
    logged = {case: {"fa", "aa"} for case in ("yb", "zb")}
    figs: list = []
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(max(1, n_jobs), mp_context=ctx) as pool:
        todo = list(jobs)
        ready_figs: list = []
        running: dict = {}
        done_runs = 0
        while todo or running or ready_figs:
            while len(running) < max(1, n_jobs) and (ready_figs or todo):
                if ready_figs:
                    case = ready_figs.pop(0)
                    running[pool.submit(_case_figures, (str(out), case))] = ("figures", case)
                else:
                    j = todo.pop(0)
                    running[pool.submit(_one, j)] = ("run", j)
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                kind, what = running.pop(fut)
                if kind == "figures":
                    figs += fut.result()
                    continue
                rec = fut.result()
                done_runs += 1
                (failed if "error" in rec else results).append(rec)
                progress(done_runs, len(jobs), rec)
                case, ctrl, alpha = what[:3]
                if abs(alpha - 1.0) < 1e-12 and "error" not in rec and case in logged:
                    logged[case].discard(ctrl)
                    if not logged[case]:
                        del logged[case]
                        ready_figs.append(case)
    wall = time.perf_counter() - t0
    results.sort(key=lambda r: order[(r["case"], r["controller"], r["alpha"])])
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    if failed:
        print(f"{len(failed)} run(s) failed; tables and claims not written", file=sys.stderr)
        return 1
    (out / "table3.md").write_text(table_md(results, "yb", 3))
    (out / "table4.md").write_text(table_md(results, "zb", 4))
    (out / "claims.md").write_text(claims_md(results, NOTES))

    n_pass = sum(1 for _, s, _ in claims(results) if s == "PASS")
    print(f"wrote {out}/results.json, table3.md, table4.md, claims.md ({n_pass}/{len(claims(results))} PASS), "
          f"{len(figs)} figures; wall time {wall:.1f} s for {len(jobs)} runs and the figures")
    return 0
