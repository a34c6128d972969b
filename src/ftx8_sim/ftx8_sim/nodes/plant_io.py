"""``PlantIO``: the simulator's plant as the "vehicle" of the hardware-bridge template.

The plug of ``ftx8_control.nodes.bridge_template`` (``-p vehicle_io:=ftx8_sim.nodes.plant_io:PlantIO``):
``read`` advances the plant (``ftx8_sim.plant.step``, the scenario's dt) to the wall clock with the
last command written (zero-order hold, at most ``MAX_CATCHUP`` steps per read, the rest dropped and
counted in ``slips``, as the free-running simulator does) and returns its state as the sample;
``write`` keeps the command. Until armed the vehicle is held where it starts (on the stand: the
plant is not stepped); after a ``disarm`` request it is held again. On a loss of command
(``on_command_lost``, which the template calls after ``max_age_s + hold_s``) it flies the simulated
vehicle's own reaction, as the simulator does (``ftx8_sim.command_loss``, sim.yaml ``command_loss``:
hold, land or disarm = zero rotor speeds), until a new arming (the template's rule: a new arm
request) gives it back to the controllers.
Everything the bridge did to it is kept for the tests: ``writes`` (count), ``w_lo``/``w_hi`` (the
extreme commanded speeds), ``armed_ns``, ``lost_ns``, ``first_write_ns``.

The scenario is ``yb`` unless the environment names another in ``FTX8_PLANT_IO_SCENARIO``.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from ftx8_control.bridge import VehicleIO, VehicleSample
from ftx8_sim import plant
from ftx8_sim.batch import setup
from ftx8_sim.command_loss import CommandLoss, load_command_loss_params

__all__ = ["PlantIO", "MAX_CATCHUP"]

MAX_CATCHUP = 50


class PlantIO(VehicleIO):
    def __init__(self, vehicle=None, node=None, scenario: str | None = None):
        self.plant = plant
        self.sc, self.pp, _ = setup(scenario or os.environ.get("FTX8_PLANT_IO_SCENARIO", "yb"), "aa")
        self.dt = self.sc.dt
        self.x = plant.initial_state(self.pp, p_n0=self.sc.p_start, psi0=self.sc.psi0)
        self.w_cmd = np.array(self.x.w, float)
        self.armed = False
        self.t_arm = None
        self.k = 0
        self.slips = 0
        self.writes = 0
        self.w_lo, self.w_hi = math.inf, -math.inf
        self.armed_ns = self.lost_ns = self.first_write_ns = None
        self.reads = 0
        self.loss = CommandLoss(load_command_loss_params(self.sc.path("sim_file")), self.pp)

    def read(self, now_ns):
        self.reads += 1
        if self.armed or self.loss.active:
            due = int((time.monotonic() - self.t_arm) / self.dt) - self.k
            if due > MAX_CATCHUP:
                self.t_arm += (due - MAX_CATCHUP) * self.dt
                self.slips += 1
                due = MAX_CATCHUP
            for _ in range(max(0, due)):
                w = self.loss.rotor_speeds(self.x, self.k * self.dt) if self.loss.active else self.w_cmd
                self.x = self.plant.step(self.x, w, self.pp, self.dt)
                self.k += 1
        x = self.x
        return VehicleSample(p_n=x.p_n, q=x.q, v_b=x.v_b, omega_b=x.omega_b, w=x.w)

    def write(self, w_cmd):
        w = np.asarray(w_cmd, float)
        if self.first_write_ns is None:
            self.first_write_ns = time.time_ns()
        self.w_cmd = w
        self.writes += 1
        self.w_lo = min(self.w_lo, float(w.min()))
        self.w_hi = max(self.w_hi, float(w.max()))

    def arm(self):
        if self.loss.active:
            self.loss.end(self.k * self.dt)
        self.armed = True
        self.armed_ns = time.time_ns()
        self.t_arm = time.monotonic() - self.k * self.dt

    def disarm(self):
        self.armed = False
        self.loss.active = False

    def on_command_lost(self):
        self.lost_ns = time.time_ns()
        self.loss.start(self.x, self.w_cmd, self.k * self.dt)
        self.armed = False   # the controllers' commands no longer reach the plant
