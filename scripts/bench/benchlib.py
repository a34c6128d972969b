"""Shared by scripts/bench_*.py: the same measurements on another checkout (``--before DIR``).

``DIR`` is a checkout of the code to compare with, e.g. ``git worktree add --detach /tmp/ftx8-before
main`` (the pre-change code): its three packages go first on PYTHONPATH of a child process, which
runs the same measurement through the public API (plant.step, the *_step functions, batch.run,
reproduce.py, launch.py) that both versions have. Both sets of figures are then printed side by
side from one run of the benchmark, on the same machine, within seconds of each other.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path


def child_figures(script: Path, argv: list[str], tree: Path) -> dict:
    """Run ``script argv --json-figures -`` against ``tree``; returns the figures it printed as JSON."""
    # here, not at the top: the --before child imports this module from an older checkout's
    # packages, which may have no ftx8_sim.bench
    from ftx8_sim.bench.machine import tree_env
    r = subprocess.run([sys.executable, str(script), *argv, "--json-figures"], env=tree_env(tree),
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"the --before run failed (exit {r.returncode}):\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def print_side_by_side(before: dict | None, after: dict, unit: str, lower_is_better: bool = True) -> None:
    """One line per figure: after, and with --before: before, after and the speed-up."""
    width = max(len(k) for k in after)
    if before is None:
        for k, v in after.items():
            print(f"  {k:<{width}}  {v:9.2f} {unit}")
        return
    print(f"  {'':<{width}}  {'before':>9}  {'after':>9}  speed-up")
    for k, v in after.items():
        b = before.get(k)
        if b is None:
            print(f"  {k:<{width}}  {'-':>9}  {v:9.2f}  ({unit}; not measurable before)")
            continue
        ratio = b / v if lower_is_better else v / b
        print(f"  {k:<{width}}  {b:9.2f}  {v:9.2f}  {ratio:6.1f}x  ({unit})")


def add_before_args(ap) -> None:
    """``--before DIR`` (and the child's hidden ``--json-figures``) on a benchmark's parser."""
    ap.add_argument("--before", type=Path, help="also measure this checkout (e.g. a worktree of main) in a "
                                                "child process and print both (scripts/bench/benchlib.py)")
    ap.add_argument("--json-figures", action="store_true", help=argparse.SUPPRESS)
