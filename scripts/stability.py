#!/usr/bin/env python3
"""Linearise the whole closed loop about the hold in contact and print its dominant modes.

    scripts/stability.py [--case zb] [--controller aa] [--alpha A] [--t-hold 23]
    scripts/stability.py --sweep control.yaml:position.position.Gamma_Theta --values 2 5 10 12.5 15
    scripts/stability.py --sweep 'vehicle.yaml:/**.vehicle.tau_motor' --values 0.05 0.1 0.15 0.2

The scenario runs through the batch runner's step functions to --t-hold (in the contact hold, or in
the hover before contact), then the one-step map x_{k+1} = F(x_k) of plant, observer, admittance,
position MRAC, attitude loop and allocation is differentiated by central differences over the full
discrete state (library: ftx8_sim.linearise). Eigenvalues z of the Jacobian give s = ln(z)/dt; the
table shows the least stable non-neutral modes (|s| >= 1e-4 1/s) with damping ratio, frequency and
the states with the largest participation.

--sweep KEY uses the sweep keys of scripts/sweep.py (<file>:<node>.<section>.<name>[<i>], values
read as YAML) and reports per value the largest Re s, the dominant oscillatory mode and, for numeric
values, the interpolated stability onset (max Re s = 0). The operating point is the nominal hold
(--config-dir) unless --own-hold. --freeze PATTERN holds state coordinates at their hold values
(fnmatch on the printed labels, e.g. 'position.Theta*', 'position.K*'). --simulate runs every
value through the batch runner and fits the growth rate of the tracking error in the operating
point's phase (the simulated onset beside the predicted one); --perturbed (hold only) starts each
value from the nominal hold state displaced by 1 mm, for gains whose hover diverges before contact.
Findings: docs/beyond.md section 8.
Exit 0 on success, 2 on a bad key, value or argument.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path


def _fmt_mode(m) -> str:
    top = ", ".join(f"{lab} {share:.2f}" for lab, share in m.top[:3])
    return (f"| {m.s.real:+9.4f} | {m.s.imag:8.3f} | {m.freq_hz:6.3f} | {m.zeta:+6.3f} | "
            f"{abs(m.z):.7f} | {top} |")


MODE_HEAD = ("| Re s (1/s) | Im s (rad/s) | f (Hz) | zeta | abs(z) | largest participation |\n"
             "|---|---|---|---|---|---|")


def _mode_dict(m) -> dict:
    return {"s_re": m.s.real, "s_im": m.s.imag, "freq_hz": m.freq_hz, "zeta": m.zeta,
            "z_abs": abs(m.z), "top": [list(t) for t in m.top]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default="zb", choices=("yb", "zb"), help="default: zb")
    ap.add_argument("--controller", default="aa", choices=("fa", "aa"), help="default: aa")
    ap.add_argument("--alpha", type=float, help="beam scaling (default: the scenario's)")
    ap.add_argument("--t-hold", type=float, default=23.0,
                    help="operating point time (s): in the contact hold [13, 33] or the hover [T_approach, T1)")
    ap.add_argument("--config-dir", type=Path, help="config directory (default: the repo's config/)")
    ap.add_argument("--sweep", metavar="KEY", help="parameter key to sweep")
    ap.add_argument("--values", nargs="+", metavar="V", help="values of --sweep (YAML)")
    ap.add_argument("--own-hold", action="store_true",
                    help="each swept value simulates its own hold (default: the nominal one)")
    ap.add_argument("--freeze", nargs="+", default=[], metavar="PATTERN",
                    help="hold these state coordinates at their hold values")
    ap.add_argument("--modes", type=int, default=10, help="modes to print (default 10)")
    ap.add_argument("--eps", type=float, default=1e-7, help="relative finite-difference step (default 1e-7)")
    ap.add_argument("--simulate", action="store_true",
                    help="with --sweep: also run every value through the batch runner and measure the growth "
                         "rate of the tracking error in the operating point's phase (hover: [T_approach + 1, T1), "
                         "hold: [hold start + 5, hold end]), for the simulated onset")
    ap.add_argument("--perturbed", action="store_true",
                    help="with --sweep and a hold --t-hold: also run each value from the nominal hold state, "
                         "displaced 1 mm along the axis, to the hold's end, and measure the growth rate "
                         "(the batch run cannot reach a hold whose gains make the hover unstable)")
    ap.add_argument("--axis", default="z", choices=("x", "y", "z"), help="--simulate: tracking-error axis (default z)")
    ap.add_argument("--json", type=Path, help="write the results to this JSON file")
    args = ap.parse_args(argv)

    from ftx8_interfaces_py.config.edit import parse_value
    from ftx8_sim import linearise as L
    from ftx8_interfaces_py.config import ConfigError
    from ftx8_sim.scenario import CONFIG_DIR

    def fail(msg):
        print(f"stability.py: error: {msg}", file=sys.stderr)
        return 2

    if (args.sweep is None) != (args.values is None):
        return fail("--sweep and --values go together")
    if (args.simulate or args.perturbed) and args.sweep is None:
        return fail("--simulate and --perturbed need --sweep")
    if args.modes < 1:
        return fail(f"--modes = {args.modes}: must be >= 1")
    if not (0.0 < args.eps < 1e-2):
        return fail(f"--eps = {args.eps}: must lie in (0, 1e-2)")
    config_dir = args.config_dir or CONFIG_DIR
    try:
        sc, pp, _ = L.setup(args.case, args.controller, args.alpha, config_dir)
        (h0, h1), (c0, c1) = L.hold_window(sc, pp)
        if not (h0 <= args.t_hold < h1 or c0 <= args.t_hold <= c1):
            return fail(f"--t-hold = {args.t_hold}: must lie in the hover [{h0:g}, {h1:g}) s or the contact "
                        f"hold [{c0:g}, {c1:g}] s, where the reference and the arm offset are constant")
        if args.perturbed and not c0 <= args.t_hold <= c1 - 5.0:
            return fail(f"--perturbed: --t-hold = {args.t_hold} must lie in the contact hold [{c0:g}, {c1 - 5.0:g}] s "
                        f"(5 s of hold left for the fit)")
        values = tuple(parse_value(v) for v in (args.values or ()))
    except (ConfigError, ValueError) as exc:
        return fail(exc)

    where = "contact hold" if args.t_hold >= c0 else "hover before contact"
    print(f"# {args.case} {args.controller.upper()} alpha {sc.alpha:g}, operating point t = {args.t_hold:g} s "
          f"({where}), dt = {sc.dt:g} s")
    result: dict = {"case": args.case, "controller": args.controller, "alpha": sc.alpha,
                    "t_hold": args.t_hold, "freeze": args.freeze}
    try:
        if args.sweep is None:
            lin = L.linearise_hold(args.case, args.controller, args.alpha, args.t_hold, config_dir,
                                   freeze=args.freeze, eps=args.eps)
            _report(lin, args.modes)
            result["modes"] = [_mode_dict(m) for m in L.non_neutral(lin)]
            result["max_re_s"] = lin.max_sigma
        else:
            with tempfile.TemporaryDirectory(prefix="ftx8_stability_") as tmp:
                def progress(i, n, v, lin):
                    print(f"[{i + 1}/{n}] {args.sweep.split('.')[-1]} = {v}: max Re s {lin.max_sigma:+.4f} 1/s",
                          flush=True)
                runs = L.sweep(args.sweep, values, args.case, args.controller, args.alpha, args.t_hold,
                               config_dir, work_dir=tmp, freeze=args.freeze, own_hold=args.own_hold,
                               eps=args.eps, progress=progress)
                sims = None
                if args.simulate:
                    win = (h0 + 1.0, h1) if args.t_hold < h1 else (c0 + 5.0, c1)
                    sims = []
                    for i, d in enumerate(sorted(Path(tmp).glob("value_*"), key=lambda p: int(p.name[6:]))):
                        g = L.simulated_growth(args.case, args.controller, args.alpha, d, win,
                                               axis="xyz".index(args.axis))
                        sims.append(g)
                        print(f"[sim {i + 1}/{len(values)}] {values[i]}: growth rate {g['rate']:+.4f} 1/s over "
                              f"[{win[0]:g}, {win[1]:g}) s, peak error {g['peak'] * 1e3:.3g} mm", flush=True)
                    result["sim_window"] = list(win)
                perts = None
                if args.perturbed:
                    ax = "xyz".index(args.axis)
                    dp = [0.0, 0.0, 0.0]
                    dp[ax] = 1e-3
                    x_h, cs_h = L.hold_state(args.case, args.controller, args.alpha, args.t_hold, config_dir)[:2]
                    perts = []
                    for i, d in enumerate(sorted(Path(tmp).glob("value_*"), key=lambda p: int(p.name[6:]))):
                        sc_v, pp_v, cp_v = L.setup(args.case, args.controller, args.alpha, d)
                        g = L.perturbed_growth(x_h, cs_h, sc_v, pp_v, cp_v, duration=c1 - args.t_hold,
                                               dp_n=dp, axis=ax)
                        perts.append(g)
                        print(f"[perturbed {i + 1}/{len(values)}] {values[i]}: growth rate {g['rate']:+.4f} 1/s "
                              f"over [{args.t_hold + 2:g}, {c1:g}] s", flush=True)
            result["sweep"] = _report_sweep(args.sweep, runs, sims, perts)
    except (ConfigError, ValueError) as exc:
        return fail(exc)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def _report(lin, n_modes: int) -> None:
    from ftx8_sim import linearise as L

    nn = L.non_neutral(lin)
    n_unst = sum(1 for m in nn if m.sigma > 0)
    print(f"state: {lin.n_full} coordinates, {len(lin.dropped)} constant at this point, {len(lin.frozen)} frozen, "
          f"{len(lin.labels)} kept; {len(lin.modes) - len(nn)} neutral modes (abs(s) < {L.NEUTRAL_S:g} 1/s); "
          f"drift max abs(F(x_h) - x_h) = {lin.drift:.2e} per step (relative)")
    print(f"max Re s = {lin.max_sigma:+.4f} 1/s; {n_unst} unstable non-neutral mode(s)\n")
    print(MODE_HEAD)
    for m in nn[:n_modes]:
        print(_fmt_mode(m))
    osc = lin.dominant_oscillatory()
    print(f"\ndominant oscillatory mode: Re s {osc.sigma:+.4f} 1/s, {osc.freq_hz:.3f} Hz, zeta {osc.zeta:.3f} "
          f"({', '.join(lab for lab, _ in osc.top[:3])})")


def _report_sweep(key: str, runs, sims=None, perts=None) -> list[dict]:
    from ftx8_sim import linearise as L

    name = key.split(".")[-1]
    sim_h = (" simulated growth (1/s) | peak error (mm) |" if sims else "") + \
        (" perturbed-hold growth (1/s) |" if perts else "")
    print(f"\n| {name} | max Re s (1/s) | least stable mode: f (Hz), zeta, states | dominant oscillatory: "
          f"Re s, f (Hz), zeta, states |{sim_h}\n|---|---|---|---|" + ("---|---|" if sims else "")
          + ("---|" if perts else ""))
    rows = []
    for i, (v, lin) in enumerate(runs):
        nn = L.non_neutral(lin)
        m0 = nn[0]
        osc = lin.dominant_oscillatory()
        st0 = ", ".join(lab for lab, _ in m0.top[:2])
        sto = ", ".join(lab for lab, _ in osc.top[:2])
        print(f"| {v} | {lin.max_sigma:+.4f} | {m0.freq_hz:.3f}, {m0.zeta:+.3f}, {st0} | "
              f"{osc.sigma:+.4f}, {osc.freq_hz:.3f}, {osc.zeta:+.3f}, {sto} |"
              + (f" {sims[i]['rate']:+.4f} | {sims[i]['peak'] * 1e3:.3g} |" if sims else "")
              + (f" {perts[i]['rate']:+.4f} |" if perts else ""))
        rows.append({"value": v, "max_re_s": lin.max_sigma, "least_stable": _mode_dict(m0),
                     "dominant_oscillatory": _mode_dict(osc), **({"sim": sims[i]} if sims else {}),
                     **({"perturbed": perts[i]} if perts else {})})
    nums = [(v, lin.max_sigma) for v, lin in runs if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if len(nums) == len(runs) and len(nums) >= 2 and all(a[0] < b[0] for a, b in zip(nums, nums[1:])):
        on = L.onset([v for v, _ in nums], [s for _, s in nums])
        print(f"\npredicted onset (max Re s = 0): " + (f"{name} = {on:.4g}" if on is not None else
                                                        "no crossing in the swept range"))
        if sims:
            so = L.onset([v for v, _ in nums], [g["rate"] for g in sims])
            print(f"simulated onset (growth rate = 0): " + (f"{name} = {so:.4g}" if so is not None else
                                                           "no crossing in the swept range"))
            if on is not None and so is not None:
                print(f"predicted / simulated = {on / so:.3f}")
        if perts:
            po = L.onset([v for v, _ in nums], [g["rate"] for g in perts])
            print(f"perturbed-hold onset (growth rate = 0): " + (f"{name} = {po:.4g}" if po is not None else
                                                                 "no crossing in the swept range"))
            if on is not None and po is not None:
                print(f"predicted / perturbed-hold = {on / po:.3f}")
    return rows


if __name__ == "__main__":
    sys.exit(main())
