#!/usr/bin/env python3
"""Inspect and repair bags (like ``ros2 bag info``; ``recover`` has no ros2 equivalent).

    scripts/bag.py info runs/bag1            # duration, start/end, per-topic type, count, rate
    scripts/bag.py recover runs/bag1         # rewrite a bag whose recorder was killed, in place
    scripts/bag.py recover runs/bag1 -o runs/bag1_fixed   # e.g. on another disk when this one is full

A killed recorder (or a full disk) leaves an MCAP file without its summary (indexed readers and
Foxglove reject it) and no metadata.yaml; ``recover`` keeps every intact chunk, wherever the file is
damaged (a torn end, overwritten or lost bytes in the middle: each chunk is checked against its CRC),
skips what is damaged, says how many messages and chunks were kept and lost, and writes both.
Exit codes: 0 done; 2 not a bag, or the new bag cannot be written (the original is then unchanged).
"""
import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("info", help="summary of a bag")
    p.add_argument("bag", help="bag directory or .mcap file")
    p = sub.add_parser("recover", help="rewrite a truncated bag into a complete one")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-o", "--output", metavar="BAG_DIR", help="write a new bag here instead of in place")
    args = ap.parse_args(argv)
    from ftx8_interfaces_py.bag import BagError, BagWriteError, info_text, open_bag, recover_report
    try:
        if args.cmd == "info":
            print(info_text(open_bag(args.bag)))
        else:
            out, rep = recover_report(args.bag, args.output)
            print(f"recovered {rep.messages_kept} messages into {out}: {rep.summary()}")
    except (BagError, BagWriteError) as exc:
        print(f"bag.py {args.cmd}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        sys.stderr.close()
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
