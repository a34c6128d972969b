"""The machine a benchmark runs on: its load, how its idle CPUs wake, and the environment that
runs another checkout's packages (``--before DIR``, scripts/bench/benchlib.py)."""
from __future__ import annotations

import os
from pathlib import Path

from ftx8_interfaces_py.runtime.rt import cpu_latency_us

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


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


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
    lat = cpu_latency_us()
    parts.append("PM QoS CPU latency " + ("n/a" if lat is None else "none requested" if lat >= 2_000_000_000
                                           else f"{lat} us (requested by some process)"))
    return ", ".join(parts)
