"""Shared by scripts/bench_*.py: the same measurements on another checkout (``--before DIR``).

``DIR`` is a checkout of the code to compare with, e.g. ``git worktree add --detach /tmp/ftx8-before
main`` (the pre-change code): its three packages go first on PYTHONPATH of a child process, which
runs the same measurement through the public API (plant.step, the *_step functions, batch.run,
reproduce.py, launch.py) that both versions have. Both sets of figures are then printed side by
side from one run of the benchmark, on the same machine, within seconds of each other.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

PACKAGES = ("ftx8_sim", "ftx8_control", "ftx8_interfaces_py")


def tree_env(tree: Path | None) -> dict:
    """Environment whose imports of the three packages resolve in ``tree`` (None: this checkout)."""
    env = dict(os.environ)
    if tree is not None:
        src = Path(tree).resolve() / "src"
        missing = [p for p in PACKAGES if not (src / p / p / "__init__.py").exists()]
        if missing:
            raise SystemExit(f"--before {tree}: no package {missing[0]} under {src} (expected a checkout of "
                             f"this repository)")
        env["PYTHONPATH"] = os.pathsep.join([str(src / p) for p in PACKAGES]
                                            + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def child_figures(script: Path, argv: list[str], tree: Path) -> dict:
    """Run ``script argv --json-figures -`` against ``tree``; returns the figures it printed as JSON."""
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
    import argparse
    ap.add_argument("--before", type=Path, help="also measure this checkout (e.g. a worktree of main) in a "
                                                "child process and print both (scripts/bench/benchlib.py)")
    ap.add_argument("--json-figures", action="store_true", help=argparse.SUPPRESS)


def idle_state() -> str:
    """How this machine's idle CPUs wake (wake-up latency moves every multi-process figure): the
    cpuidle driver and governor, the guest halt-polling window of a KVM guest's haltpoll driver
    (0: a halted vCPU exits to the host), and the PM QoS CPU latency in force now."""
    def read(p):
        try:
            return Path(p).read_text().strip()
        except OSError:
            return None
    parts = [f"cpuidle {read('/sys/devices/system/cpu/cpuidle/current_driver') or 'n/a'}"
             f"/{read('/sys/devices/system/cpu/cpuidle/current_governor_ro') or read('/sys/devices/system/cpu/cpuidle/current_governor') or 'n/a'}"]
    poll = read("/sys/module/haltpoll/parameters/guest_halt_poll_ns")
    if poll is not None:
        parts.append(f"guest halt polling {poll} ns")
    from ftx8_interfaces_py.runtime.rt import cpu_latency_us
    lat = cpu_latency_us()
    parts.append("PM QoS CPU latency " + ("n/a" if lat is None else "none requested" if lat >= 2_000_000_000
                                           else f"{lat} us (requested by some process)"))
    return ", ".join(parts)
