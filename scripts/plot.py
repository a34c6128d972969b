#!/usr/bin/env python3
"""Plot fields of recorded topics, or the paper's Figures 4-11 from a recorded run.

    scripts/plot.py runs/bag1 /ftx8/odom:pose.pose.position.z -o z.png
    scripts/plot.py runs/bag1 /ftx8/rotor_speed:velocity /ftx8/rotor_cmd:velocity[0] -o w.png
    scripts/plot.py runs/bag1 --paper -o figs/

A field may be a number, an array (one line per element) or a sub-message (one line per numeric
leaf); on the ftx8 internal states a field may name elements (``admittance/state:K_q1``). Each
panel holds one unit, its y axis labelled with quantity and unit (``docs/topics.md``); the output
format follows the extension of ``-o`` (PNG, PDF, SVG). Time is the header stamp if every plotted topic has a header (sim time in a lock-step run),
else the receive (log) time; in seconds from the first message. ``--paper`` converts the run's topics into the log dict
of ``scripts/simulate.py --log`` and calls ``ftx8_sim.figures.paper_figures``; one bag holds one
run, so it draws the figures that run supports and names them.
"""
import argparse
import sys

from ftx8_interfaces_py.bag import BagError, FieldError, MsgDefError
from ftx8_interfaces_py.topics import in_namespace
from ftx8_sim.figures import plot_fields, plot_paper


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", help="bag directory or .mcap file")
    ap.add_argument("series", nargs="*", metavar="TOPIC:field.path",
                    help="what to plot; a relative TOPIC (odom:...) is resolved in --namespace")
    ap.add_argument("--namespace", default="ftx8", metavar="NS",
                    help="namespace relative TOPIC names are resolved in (default ftx8, as launch.py)")
    ap.add_argument("-o", "--output", required=True,
                    help="figure file, its format from the extension (.png, .pdf, .svg); a directory with "
                         "--paper (each figure as PNG and vector PDF)")
    ap.add_argument("--paper", action="store_true", help="draw the paper's Figures 4-11 this run supports")
    ap.add_argument("--x", choices=("auto", "stamp", "log"), default="auto",
                    help="time axis: message stamp (header, or element t of a labelled array), log (receive) "
                         "time, or stamp where every topic has one")
    ap.add_argument("--case", choices=("yb", "zb"),
                    help="--paper: the run's case (default: recorded node parameters, else from a_n)")
    ap.add_argument("--controller", choices=("fa", "aa"),
                    help="--paper: the run's admittance (default: recorded node parameters, else aa)")
    ap.add_argument("--alpha", type=float,
                    help="--paper: the run's alpha (default: recorded node parameters, else 1)")
    args = ap.parse_args(argv)
    if args.paper == bool(args.series):
        ap.error("give either TOPIC:field.path series or --paper")
    args.series = [s if s.startswith("/") or ":" not in s else in_namespace(s.partition(":")[0], args.namespace)
                   + ":" + s.partition(":")[2] for s in args.series]
    try:
        if args.paper:
            case, ctrl, alpha, paths = plot_paper(args.bag, args.output, args.case, args.controller, args.alpha)
            n_figs = len({p.stem for p in paths})
            print(f"run ({case}, {ctrl}, alpha={alpha:g}): drew {n_figs} figure(s), "
                  f"{len(paths)} files ({', '.join(sorted({p.suffix[1:].upper() for p in paths}))}):")
            for p in paths:
                print(f"  {p}")
            if not paths:
                print("  (none: this run supports none of Figures 4-11)")
        else:
            print(plot_fields(args.bag, args.series, args.output, args.x))
    except (BagError, FieldError, MsgDefError) as exc:
        print(f"plot.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
