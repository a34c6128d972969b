"""The step functions the nodes call run the same compiled kernels as the fused loop, and the kernels
run interpreted under NUMBA_DISABLE_JIT."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np


def test_step_functions_reproduce_the_fused_loop_bit_for_bit():
    """chain_step + plant.step (what the nodes and linearise.hold_state call, one Python call per
    block) and batch.run's compiled loop give identical samples: they run the same kernels."""
    from ftx8_control import chain as chain_mod
    from ftx8_control.reference import reference
    from ftx8_sim import batch
    from ftx8_sim import plant as plant_mod

    t_end = 0.4
    _, log = batch.run("zb", "aa", 1.0, log=True, t_end=t_end)
    sc, pp, cp = batch.setup("zb", "aa", 1.0, t_end=t_end)
    x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    cs = chain_mod.chain_init(cp, batch.measure(x), reference(0.0, sc.reference))
    n = int(round(t_end / sc.dt)) + 1
    for k in range(n):
        cs, co = chain_mod.chain_step(cs, batch.measure(x), reference(k * sc.dt, sc.reference), cp, sc.dt)
        o = plant_mod.outputs(x, pp)
        for key, got in (("p_n", x.p_n), ("xi", x.xi), ("omega", x.w), ("q_sp", co.q_sp), ("w_hat", co.w_hat),
                         ("a_cmd", co.a_cmd), ("omega_cmd", co.w_cmd), ("f_T_n", o.f_T_n), ("eta", o.eta),
                         ("K_q1", co.K_q1), ("Theta", co.Theta), ("x_ref_p", co.x_ref_p), ("u_b_cmd", co.u_b_cmd)):
            assert np.array_equal(log[key][k], got), (k, key)
        if k < n - 1:
            x = plant_mod.step(x, co.w_cmd, pp, sc.dt)


def test_kernels_run_interpreted_with_the_switch():
    """NUMBA_DISABLE_JIT=1 leaves the kernels plain Python functions (the debugging path)."""
    code = ("from ftx8_sim.plant import plant_step_kernel; from ftx8_control.observer import observer_kernel;"
            "import types; assert isinstance(plant_step_kernel, types.FunctionType);"
            "assert isinstance(observer_kernel, types.FunctionType); print('ok')")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr[-2000:]
