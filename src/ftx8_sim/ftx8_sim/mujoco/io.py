"""The MuJoCo world behind the bridge plug, and as the simulator node's plant.

Two adapters over one :class:`ftx8_sim.mujoco.world.MujocoWorld`:

* :class:`MujocoIO`, a ``ftx8_control.bridge.VehicleIO`` (the hardware-bridge template's plug,
  ``-p vehicle_io:=ftx8_sim.mujoco.io:MujocoIO``): free-running, ``read`` steps MuJoCo (one
  control step of dt per step due) up to the wall clock with the last command written: it is
  ``ftx8_sim.nodes.plant_io.PlantIO`` (zero-order hold, catch-up limit, slips, held on the stand
  until armed and after ``disarm``) with :class:`MujocoPlant` as its plant. Scenario from ``FTX8_PLANT_IO_SCENARIO`` (default yb), beam from
  ``FTX8_MUJOCO_BEAM`` (default tip).
* :class:`MujocoPlant`: the plant-module interface the simulator node calls (``initial_state``,
  ``step``, ``outputs``, ``contact_truth`` with the signatures of ``ftx8_sim.plant``), for lock-step
  (MuJoCo stepped once per control step). The world is stateful: ``step`` must be given the state
  the previous call returned (it advances MuJoCo and returns a snapshot). The simulator node flies
  it with ``launch.py --plant mujoco`` (run parameter ``plant``), in both modes.
"""
from __future__ import annotations

import os

import numpy as np

from ftx8_sim.nodes.plant_io import PlantIO

__all__ = ["MujocoIO", "MujocoPlant", "MujocoState", "MujocoOutputs"]


class MujocoState:
    """A snapshot of the world at ``t``: p_n, v_b, q, omega_b, w, xi, xi_dot (the fields the
    simulator node and the sensor model read of ``ftx8_sim.plant.PlantState``)."""

    __slots__ = ("t", "p_n", "v_b", "q", "omega_b", "w", "xi", "xi_dot")

    def __init__(self, t, p_n, v_b, q, omega_b, w, xi, xi_dot):
        self.t, self.p_n, self.v_b, self.q, self.omega_b, self.w = t, p_n, v_b, q, omega_b, w
        self.xi, self.xi_dot = xi, xi_dot


class MujocoOutputs:
    """What the simulator node reads of ``ftx8_sim.plant.PlantOutputs``: f_T_n, w_e_b (6, F_b: the
    reaction -R^T f_T,n and its moment about the CoM, r_c x f), s, s_dot, delta, delta_dot, a_n,
    xi, xi_dot."""

    __slots__ = ("f_T_n", "w_e_b", "s", "s_dot", "delta", "delta_dot", "a_n", "xi", "xi_dot")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)


class MujocoPlant:
    """The MuJoCo world with the plant module's functions (module doc)."""

    def __init__(self, sc, pp, beam: str = "tip", config_dir=None, world=None):
        from .run import make_world
        self.sc, self.pp = sc, pp
        self.world = world or make_world(sc, pp, beam, config_dir)
        self._last = None

    def _snapshot(self) -> MujocoState:
        w = self.world
        y = w.measurement()
        d = w.data
        tr = w.truth()
        v = np.zeros(6)
        import mujoco
        mujoco.mj_objectVelocity(w.model, d, mujoco.mjtObj.mjOBJ_SITE, w._site_tip, v, 0)
        s = MujocoState(y.t, y.p_n, y.v_b, y.q, y.omega_b, y.w, tr.xi, v[3:6].copy())
        self._last = (s, tr)
        return s

    def initial_state(self, pp=None, p_n0=None, psi0=None, w0=None) -> MujocoState:
        """The world's state now (it starts where the scenario starts: the arguments are the
        scenario's and not used)."""
        return self._snapshot()

    def step(self, state, w_cmd, pp=None, dt=None) -> MujocoState:
        """Advance MuJoCo by the scenario's dt with ``w_cmd`` held; ``state`` must be the latest snapshot."""
        if self._last is not None and state is not self._last[0]:
            raise ValueError("MujocoPlant.step: the world is stateful; pass the state the last call returned")
        self.world.step(w_cmd)
        return self._snapshot()

    def contact_truth(self, state, pp=None):
        """(f_T_n, a_n) of the snapshot."""
        tr = self._truth_of(state)
        return tr.f_T_n, tr.a_n

    def _truth_of(self, state):
        if self._last is None or state is not self._last[0]:
            raise ValueError("MujocoPlant: only the latest state can be read")
        return self._last[1]

    def outputs(self, state, pp=None) -> MujocoOutputs:
        tr = self._truth_of(state)
        w = self.world
        R = w.rotation()
        f_b = -(R.T @ tr.f_T_n)
        r_c = w.r_a + tr.s * w.a_b
        a = self.pp.arm
        from ftx8_sim.arm import arm_offset
        s, s_dot = arm_offset(state.t, a)
        rate = float(tr.a_n @ (R @ state.v_b - state.xi_dot)) + s_dot if tr.delta > 0 else 0.0
        return MujocoOutputs(f_T_n=tr.f_T_n, w_e_b=np.concatenate([f_b, np.cross(r_c, f_b)]), s=s, s_dot=s_dot,
                             delta=tr.delta, delta_dot=rate, a_n=tr.a_n, xi=state.xi, xi_dot=state.xi_dot)


class MujocoIO(PlantIO):
    """The bridge template's vehicle: MuJoCo, free-running on the wall clock (module doc): the
    stand-in vehicle of ``PlantIO`` (the same catch-up, hold, arm and loss-of-command logic, and
    the same counters for the tests) with :class:`MujocoPlant` as its plant."""

    def __init__(self, vehicle=None, node=None, scenario: str | None = None, beam: str | None = None):
        super().__init__(vehicle, node, scenario)     # the scenario, the counters; then MuJoCo as the plant
        self.plant = MujocoPlant(self.sc, self.pp, beam or os.environ.get("FTX8_MUJOCO_BEAM", "tip"))
        self.x = self.plant.initial_state()
        self.w_cmd = np.array(self.x.w, float)
