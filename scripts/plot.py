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
import os
import shutil
import sys
import tempfile
from pathlib import Path


FORMATS = ("png", "pdf", "svg")


def output_format(out) -> str:
    """The file format ``out``'s extension names (png, pdf, svg); else a BagError naming them."""
    from ftx8_interfaces_py.bag import BagError
    ext = Path(out).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise BagError(f"-o {out}: extension {Path(out).suffix or '(none)'!r}: expected .png, .pdf or .svg")
    return ext


def _element_names(bag, topic, field, labels):
    """Columns ``data[i]`` of a labelled array (ftx8 internal states) renamed to the element names."""
    if not all(lab.startswith("data[") for lab in labels):
        return labels
    from ftx8_interfaces_py.bag.fmt import to_plain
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


def plot_fields(bag_path, specs, out, x="auto", title=None) -> Path:
    """Each ``TOPIC:field`` against time, one panel per unit (quantity and unit on its y axis),
    written in the format ``out``'s extension names."""
    from ftx8_interfaces_py.bag import open_bag
    from ftx8_interfaces_py.bag.series import field_series, has_header, parse_spec
    from ftx8_interfaces_py.bag.units import quantity_unit
    fmt = output_format(out)
    bag = open_bag(bag_path)
    parsed = [parse_spec(s) for s in specs]
    bag.check_topics([t for t, _f in parsed])
    if x == "auto":  # one clock for all lines: stamps only if every topic has a header
        x = "stamp" if all(has_header(bag, t) for t, _f in parsed) else "log"
    columns = []  # (unit, quantity, line label, t, values)
    for topic, field in parsed:
        t, vals, labels = field_series(bag, topic, field, x)
        names = _element_names(bag, topic, field, labels)
        msg_type = bag.topics[topic].type
        for j, (lab, name) in enumerate(zip(labels, names)):
            q, u = quantity_unit(msg_type, name)
            columns.append((u, q, f"{topic}:{name}", t, vals[:, j]))
    units = list(dict.fromkeys(c[0] for c in columns))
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
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{os.getpid()}{out.suffix}")
    try:
        fig.savefig(tmp, format=fmt, dpi=150)
        os.replace(tmp, out)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return out


def plot_paper(bag_path, out_dir, case=None, controller=None, alpha=None) -> tuple:
    """Figures of the run in ``bag_path``; case/controller/alpha default to the recorded node
    parameters (``/parameter_events``), then to the arm axis a_n (case), ``aa`` and 1."""
    from ftx8_sim.figures import paper_figures
    from ftx8_interfaces_py.bag import open_bag
    from ftx8_interfaces_py.bag.series import detect_case, run_log, run_params
    import numpy as np
    bag = open_bag(bag_path)
    log = run_log(bag)
    rp = run_params(bag)
    case = case or rp.get("scenario") or detect_case(np.mean(log["a_n"], axis=0))
    controller = controller or rp.get("controller") or "aa"
    if alpha is None:
        alpha = rp.get("alpha") or 0.0
        if alpha == 0.0:  # 0 = the scenario file's value
            try:
                from ftx8_sim.scenario import load_scenario
                alpha = float(load_scenario(case).alpha)
            except Exception:  # no config at hand: the paper's figures are for alpha = 1
                alpha = 1.0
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
    from ftx8_interfaces_py.topics import in_namespace
    args.series = [s if s.startswith("/") or ":" not in s else in_namespace(s.partition(":")[0], args.namespace)
                   + ":" + s.partition(":")[2] for s in args.series]
    from ftx8_interfaces_py.bag import BagError, FieldError, MsgDefError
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
