#!/usr/bin/env python3
"""Compile the numerical core once and leave it in numba's on-disk cache.

    scripts/warm_jit.py [--keep] [--quiet]

Removes every cached kernel under src/ (numba checks only the defining file's time stamp, not the
files of the kernels a kernel calls, so after any source change the whole cache is rebuilt; --keep
skips this), then calls every kernel the way the batch runner, the nodes and the tests do: one
short fused batch run per controller, each block's step function, the plant's step/outputs, the
allocation's bounded least-squares fallback. Prints the wall time it took (the cold compile time
when the cache was empty). ``make run``, ``make test`` and ``make test-fast`` run it once through
the ``.venv/.ftx8-jit`` stamp, so test processes and nodes load compiled code instead of
compiling it. Exit 0 on success.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def clear_cache(src: Path) -> int:
    n = 0
    for pat in ("*.nbi", "*.nbc"):
        for f in src.rglob(pat):
            f.unlink()
            n += 1
    return n


def warm() -> None:
    import numpy as np

    from ftx8_control import chain as chain_mod
    from ftx8_control.allocation import allocation_step
    from ftx8_control.reference import reference
    from ftx8_sim import batch
    from ftx8_sim import plant as plant_mod

    for ctl in ("aa", "fa"):
        batch.run("yb", ctl, 1.0, log=True, t_end=0.01)            # the fused loop
        sc, pp, cp = batch.setup("yb", ctl, 1.0)                   # the step functions (as the nodes)
        x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
        cs = chain_mod.chain_init(cp, batch.measure(x), reference(0.0, sc.reference))
        for k in range(3):
            cs, co = chain_mod.chain_step(cs, batch.measure(x), reference(k * sc.dt, sc.reference), cp, sc.dt)
            plant_mod.outputs(x, pp)
            plant_mod.contact_truth(x, pp)
            x = plant_mod.step(x, co.w_cmd, pp, sc.dt)
    # the identification reference (scenario sysid) as the admittance node and the batch flight call it
    reference(0.0, batch.load("sysid", "aa").scenario.reference)
    # the sensor model as the simulator node calls it (one step per published measurement)
    from ftx8_interfaces_py.config import with_overrides
    from ftx8_sim import sensor as sensor_mod
    sp = with_overrides(sensor_mod.load_sensor_params(ROOT / "config" / "sim.yaml"), enabled=True)
    sensor_mod.sensor_step(sensor_mod.sensor_init(sp), x, sp, np.zeros(3))
    # the saturated allocation (bounded least squares), with an infeasible wrench
    u = np.array([25.0, 0.0, -cp.vehicle.mass * cp.vehicle.g, 0.0, 0.0, 0.0])
    allocation_step(cs.attitude.alloc, u, cp.attitude.allocation)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", action="store_true", help="keep the existing cache (only add to it)")
    ap.add_argument("--quiet", action="store_true", help="print nothing")
    args = ap.parse_args(argv)
    removed = 0 if args.keep else clear_cache(ROOT / "src")
    t0 = time.perf_counter()
    warm()
    wall = time.perf_counter() - t0
    if not args.quiet:
        print(f"warm_jit: compiled/loaded the numerical core in {wall:.1f} s "
              f"({removed} stale cache files removed first)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
