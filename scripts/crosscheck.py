#!/usr/bin/env python3
"""The twelve runs of Tables 3/4 on our plant and on MuJoCo, side by side (ftx8_sim.mujoco.crosscheck).

    scripts/crosscheck.py --out DIR [--beam tip|elastic] [--t-end S] [--cases yb,zb] [--no-figures]

Writes DIR/crosscheck.json ({"beam", "runs": [{"case", "controller", "alpha", "ours": {MAE_a, F_max,
F_MA, xi_max}, "mujoco": {...}, "paper": {...}, ...}], "free_flight_max_dev_m", ...}),
DIR/crosscheck.md (the table with the ratios MuJoCo / ours) and DIR/fig{5,6,7}_overlay.png
(Figures 5-7 from both plants). --t-end shortens every run (a smoke test: before T1 = 10 s there is
no contact and the metrics are NaN). Needs the mujoco wheel (requirements.txt).

Exit codes: 0 done; 2 bad arguments or configuration.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--beam", choices=("tip", "elastic"), default="tip",
                    help="MuJoCo beam: the paper's lumped tip or an elastic cantilever (default tip)")
    ap.add_argument("--t-end", type=float, help="override every run's duration (s)")
    ap.add_argument("--cases", default="yb,zb", help="comma-separated cases (default yb,zb)")
    ap.add_argument("--config-dir", type=Path, help="config directory (default: the repo's config/)")
    ap.add_argument("--no-figures", action="store_true", help="skip the Fig. 5-7 overlays")
    ap.add_argument("--quiet", action="store_true", help="no per-run lines")
    args = ap.parse_args(argv)
    if args.t_end is not None and not args.t_end > 0:
        ap.error(f"--t-end {args.t_end:g}: must be > 0 s")
    cases = tuple(c for c in args.cases.split(",") if c)
    bad = [c for c in cases if c not in ("yb", "zb")]
    if bad or not cases:
        ap.error(f"--cases {args.cases!r}: expected a comma-separated subset of yb,zb")
    if args.out.exists() and not args.out.is_dir():
        print(f"crosscheck.py: --out {args.out} exists and is not a directory", file=sys.stderr)
        return 2

    from ftx8_interfaces_py.config import ConfigError
    from ftx8_sim.mujoco.crosscheck import crosscheck

    def say(line):
        if not args.quiet:
            print(line, flush=True)

    try:
        res = crosscheck(args.out, beam=args.beam, t_end=args.t_end, config_dir=args.config_dir, progress=say,
                         cases=cases, figures=not args.no_figures)
    except ConfigError as exc:
        print(f"crosscheck.py: configuration error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"crosscheck.py: error: cannot write into {args.out} ({exc.strerror or exc})", file=sys.stderr)
        return 2
    ff = res["free_flight_max_dev_m"]
    say(f"free flight (y_b AA, t < T1): max |p_n ours - p_n MuJoCo| = "
        f"{'-' if ff is None else f'{ff:.3g} m'}; wrote {args.out / 'crosscheck.json'} and crosscheck.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
