"""The identification flight: the ``sysid`` scenario flown on a plant of its own, recorded as a bag.

Loop per 1 ms step k (the batch runner's data flow, ``ftx8_sim.batch``, with the excitation
reference of :mod:`ftx8_control.excitation` instead of the approach-and-hold one):

    y_k = sensor(x_k)                                 (ftx8_sim.sensor; the truth when it is off)
    r_k = excitation(t_k)
    w_cmd,k = chain_step(y_k, r_k)                     (observer -> admittance -> position -> attitude)
    x_{k+1} = plant.step(x_k, w_cmd,k)

and each step writes what a bridge publishes (``ftx8_interfaces_py.topics``): ``/ftx8/odom``
(p_n, q, v_b, omega_b of y_k) and ``/ftx8/rotor_speed`` (w of y_k), stamped t_k, and
``/ftx8/rotor_cmd`` (w_cmd,k) stamped t_k, as raw CDR (``ftx8_interfaces_py.cdr``, the bytes the
nodes publish) into an MCAP bag (``ftx8_interfaces_py.bag.BagWriter``). The plant reads its vehicle
and sim files from ``plant_config_dir``, the controllers theirs from ``config_dir`` (the Monte
Carlo engine's ``plant_only``; ``batch.setup`` does the same for the Section 4 cases).

The node graph flies the same scenario (``scripts/launch.py --scenario sysid
[--plant-config-dir DIR] --record BAG``): its admittance node computes the same reference
(``ftx8_control.reference.reference_arrays`` of the excitation, one compiled kernel), and its bag
has the bridge's topics, stamps and bytes written here, so ``scripts/identify.py`` reads both alike.
This loop stays as the batch flight that needs no DDS (``scripts/sysid_flight.py``).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ftx8_control import chain as chain_mod
from ftx8_control.excitation import ExcitationParams, excitation_arrays
from ftx8_interfaces_py import cdr, topics
from ftx8_interfaces_py.bag import BagWriter
from ftx8_interfaces_py.config import ConfigError, node_params
from ftx8_sim import plant as plant_mod
from ftx8_sim import sensor as sensor_mod
from ftx8_sim.scenario import CONFIG_DIR, SYSID, ScenarioParams, load_scenario, scenario_path

__all__ = ["SysidScenario", "load_sysid_scenario", "fly", "SYSID_SCENARIO", "BRIDGE_TOPICS"]

#: the identification scenario shipped with the repository (config/scenarios/sysid.yaml)
SYSID_SCENARIO = scenario_path(SYSID)
#: the topics a bridge publishes and identify.py reads (topic -> type)
BRIDGE_TOPICS = {tp: topics.TOPIC_TYPES[tp] for tp in (topics.ODOM, topics.ROTOR_SPEED, topics.ROTOR_CMD)}


@dataclasses.dataclass(frozen=True)
class SysidScenario:
    """The ``scenario`` section (a Section 4 scenario's keys; name ``sysid``) and the ``excitation``."""

    scenario: ScenarioParams
    excitation: ExcitationParams
    path: Path


def load_sysid_scenario(path=None) -> SysidScenario:
    """Load the identification scenario strictly (default :data:`SYSID_SCENARIO`) through the
    scenario loader (``ftx8_sim.scenario.load_scenario``: every key, type and bound of both
    sections; start point and yaw agree; ``t_end`` covers the excitation). The file must be the
    ``sysid`` scenario. Errors name the file, the key, the value and the bound."""
    path = Path(path) if path is not None else SYSID_SCENARIO
    name = node_params(path).get("scenario", {})
    name = name.get("name") if isinstance(name, dict) else None
    if name != SYSID:
        raise ConfigError(f"{path}: scenario.name = {name!r}: must be 'sysid'")
    sc = load_scenario(str(path))
    return SysidScenario(sc, sc.excitation, path)


def fly(bag_dir, *, scenario=None, config_dir=None, plant_config_dir=None, t_end=None, progress=None) -> dict:
    """Fly the identification scenario and write the bridge's topics into a new bag ``bag_dir``.

    ``scenario``: the scenario file (default: ``config_dir``'s ``scenarios/sysid.yaml``);
    ``config_dir``: the controllers' vehicle and control files (default: the repository's
    ``config/``); ``plant_config_dir``: the plant's vehicle and sim files, sensor model included
    (default: ``config_dir``). ``t_end`` shortens the flight (tests). Returns a summary: samples,
    wall time, min/max rotor command, allocation saturation share, largest position and yaw
    excursion from the hover point after the climb (true state).
    """
    cdir = Path(config_dir) if config_dir is not None else Path(CONFIG_DIR)
    ss_ = load_sysid_scenario(scenario if scenario is not None else scenario_path(SYSID, cdir))
    sc, ex = ss_.scenario, ss_.excitation
    pdir = Path(plant_config_dir) if plant_config_dir is not None else cdir
    pp = plant_mod.load_plant_params(sc.path("vehicle_file", pdir), sc.path("sim_file", pdir),
                                     a_b=sc.a_b, alpha=sc.alpha, p_T0=sc.p_T0)
    cp = chain_mod.load_chain_params(sc.path("vehicle_file", cdir), sc.path("control_file", cdir), sc.controller)
    sp = sensor_mod.load_sensor_params(sc.path("sim_file", pdir))
    dt = sc.dt
    t_stop = sc.t_end if t_end is None else min(float(t_end), sc.t_end)
    n = int(round(t_stop / dt)) + 1
    x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    sst = sensor_mod.sensor_init(sp)

    def meas(k, x):
        nonlocal sst
        f_e = plant_mod.outputs(x, pp).w_e_b[:3] if sp.enabled else None
        sst, y = sensor_mod.sensor_step(sst, x, sp, f_e)
        return chain_mod.Measurement(x.t, np.asarray(y.p_n), np.asarray(y.v_b), np.asarray(y.omega_b),
                                     np.asarray(y.q), np.asarray(y.w))

    def ref(t):
        return chain_mod.Reference(*excitation_arrays(t, ex))

    y = meas(0, x)
    cs = chain_mod.chain_init(cp, y, ref(0.0), dt)
    w_lo, w_hi, sat, dev = np.inf, -np.inf, 0, np.zeros(4)
    wall0 = time.perf_counter()
    with BagWriter(bag_dir) as bag:
        for tp, ty in BRIDGE_TOPICS.items():
            bag.add_topic(tp, ty)
        for k in range(n):
            t_ns = k * int(round(dt * 1e9))
            if k > 0:
                y = meas(k, x)
            cs, out = chain_mod.chain_step(cs, y, ref(k * dt), cp, dt)
            w_cmd = np.array(out.w_cmd, dtype=float)
            bag.write(topics.ODOM, cdr.odom_cdr(t_ns, y.p_n.tolist(), y.q.tolist(), y.v_b.tolist(),
                                                y.omega_b.tolist()), t_ns)
            bag.write(topics.ROTOR_SPEED, cdr.rotor_cdr(t_ns, y.w.tolist()), t_ns)
            bag.write(topics.ROTOR_CMD, cdr.rotor_cdr(t_ns, w_cmd.tolist()), t_ns)
            w_lo, w_hi = min(w_lo, float(w_cmd.min())), max(w_hi, float(w_cmd.max()))
            sat += bool(out.saturated)
            if k * dt >= ex.T_climb:
                o = plant_mod.outputs(x, pp)
                dev = np.maximum(dev, np.abs(np.r_[o.p_n - np.array(ex.p_hover), o.eta[2] - ex.psi0]))
            if k < n - 1:
                x = plant_mod.step(x, w_cmd, pp, dt)
            if progress is not None and k % 1000 == 0:
                progress(k * dt, t_stop)
    return {"samples": n, "t_end": t_stop, "wall_s": time.perf_counter() - wall0, "w_cmd_min": w_lo,
            "w_cmd_max": w_hi, "w_min": pp.vehicle.w_min, "w_max": pp.vehicle.w_max,
            "saturated_share": sat / n, "max_dev_xyz_psi": dev.tolist(), "bag": str(bag_dir)}
