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

from ftx8_interfaces_py.config import ConfigError
from ftx8_interfaces_py.config.edit import parse_value
from ftx8_sim import linearise as L
from ftx8_sim.scenario import CONFIG_DIR


def build_parser() -> argparse.ArgumentParser:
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
    return ap


def fail(msg) -> int:
    print(f"stability.py: error: {msg}", file=sys.stderr)
    return 2


def _bad_flags(args) -> str:
    """What is wrong with the flags alone ('' when nothing)."""
    if (args.sweep is None) != (args.values is None):
        return "--sweep and --values go together"
    if (args.simulate or args.perturbed) and args.sweep is None:
        return "--simulate and --perturbed need --sweep"
    if args.modes < 1:
        return f"--modes = {args.modes}: must be >= 1"
    if not (0.0 < args.eps < 1e-2):
        return f"--eps = {args.eps}: must lie in (0, 1e-2)"
    return ""


def _bad_hold(args, hover, hold) -> str:
    """What is wrong with --t-hold for the scenario's hover and contact-hold windows ('' when nothing)."""
    (h0, h1), (c0, c1) = hover, hold
    if not (h0 <= args.t_hold < h1 or c0 <= args.t_hold <= c1):
        return (f"--t-hold = {args.t_hold}: must lie in the hover [{h0:g}, {h1:g}) s or the contact "
                f"hold [{c0:g}, {c1:g}] s, where the reference and the arm offset are constant")
    if args.perturbed and not c0 <= args.t_hold <= c1 - 5.0:
        return (f"--perturbed: --t-hold = {args.t_hold} must lie in the contact hold [{c0:g}, {c1 - 5.0:g}] s "
                f"(5 s of hold left for the fit)")
    return ""


def _value_dirs(tmp):
    """The per-value config directories L.sweep wrote, in the order of the values."""
    return sorted(Path(tmp).glob("value_*"), key=lambda p: int(p.name[6:]))


def _simulated(args, tmp, values, win) -> list:
    """--simulate: every value through the batch runner, the growth rate of the tracking error over ``win``."""
    sims = []
    for i, d in enumerate(_value_dirs(tmp)):
        g = L.simulated_growth(args.case, args.controller, args.alpha, d, win, axis="xyz".index(args.axis))
        sims.append(g)
        print(f"[sim {i + 1}/{len(values)}] {values[i]}: growth rate {g['rate']:+.4f} 1/s over "
              f"[{win[0]:g}, {win[1]:g}) s, peak error {g['peak'] * 1e3:.3g} mm", flush=True)
    return sims


def _perturbed(args, tmp, values, config_dir, c1: float) -> list:
    """--perturbed: every value from the nominal hold state displaced 1 mm along --axis, to the hold's end."""
    ax = "xyz".index(args.axis)
    dp = [0.0, 0.0, 0.0]
    dp[ax] = 1e-3
    x_h, cs_h = L.hold_state(args.case, args.controller, args.alpha, args.t_hold, config_dir)[:2]
    perts = []
    for i, d in enumerate(_value_dirs(tmp)):
        sc_v, pp_v, cp_v = L.setup(args.case, args.controller, args.alpha, d)
        g = L.perturbed_growth(x_h, cs_h, sc_v, pp_v, cp_v, duration=c1 - args.t_hold, dp_n=dp, axis=ax)
        perts.append(g)
        print(f"[perturbed {i + 1}/{len(values)}] {values[i]}: growth rate {g['rate']:+.4f} 1/s "
              f"over [{args.t_hold + 2:g}, {c1:g}] s", flush=True)
    return perts


def _sweep(args, values, config_dir, hover, hold, result: dict) -> list:
    """--sweep: every value linearised (and simulated / perturbed), the sweep table's rows."""
    (h0, h1), (c0, c1) = hover, hold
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
            sims = _simulated(args, tmp, values, win)
            result["sim_window"] = list(win)
        perts = _perturbed(args, tmp, values, config_dir, c1) if args.perturbed else None
    return L.print_sweep(args.sweep, runs, sims, perts)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    bad = _bad_flags(args)
    if bad:
        return fail(bad)
    config_dir = args.config_dir or CONFIG_DIR
    try:
        sc, pp, _ = L.setup(args.case, args.controller, args.alpha, config_dir)
        hover, hold = L.hold_window(sc, pp)
        bad = _bad_hold(args, hover, hold)
        if bad:
            return fail(bad)
        values = tuple(parse_value(v) for v in (args.values or ()))
    except (ConfigError, ValueError) as exc:
        return fail(exc)
    where = "contact hold" if args.t_hold >= hold[0] else "hover before contact"
    print(f"# {args.case} {args.controller.upper()} alpha {sc.alpha:g}, operating point t = {args.t_hold:g} s "
          f"({where}), dt = {sc.dt:g} s")
    result: dict = {"case": args.case, "controller": args.controller, "alpha": sc.alpha,
                    "t_hold": args.t_hold, "freeze": args.freeze}
    try:
        if args.sweep is None:
            lin = L.linearise_hold(args.case, args.controller, args.alpha, args.t_hold, config_dir,
                                   freeze=args.freeze, eps=args.eps)
            L.print_modes(lin, args.modes)
            result["modes"] = [L.mode_dict(m) for m in L.non_neutral(lin)]
            result["max_re_s"] = lin.max_sigma
        else:
            result["sweep"] = _sweep(args, values, config_dir, hover, hold, result)
    except (ConfigError, ValueError) as exc:
        return fail(exc)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
