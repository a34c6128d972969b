"""Sensor model: what a real vehicle would measure of the plant state (not in the paper).

The paper's simulation feeds the controllers the true state (Section 4 names no sensor). This
optional model turns the plant state x_k into the measurement the controllers get, for studies of
noise, bias and delay. ONE implementation, called by the batch runner (``ftx8_sim.batch``), the
simulator node and the stand-in hardware bridge alike, so a lock-step graph run with the sensor on
still equals the batch run.

Per 1 ms step k (``sensor_step``), with L = ``latency_steps`` and x_j the plant state of step j:

* delayed truth   y_k = x_{max(k - L, 0)}  (odometry and rotor speeds alike; the truth at step 0
  until L steps have passed)
* odometry        p_n = y.p_n + b_p + n_p,  v_b = y.v_b + b_v + n_v,  omega_b = y.omega_b + b_omega + n_omega,
                  q = y.q (x) exp(n_att / 2) (a small body-frame rotation, renormalised)
* rotor speeds    w_i = max(0, y.w_i (1 + b_w) + n_w,i)   (b_w: a relative scale error, e.g. of the ESC
                  speed estimate)
* force sensor    f_s,b = w_e,b[:3] + b_f + n_f  (the external force on the vehicle in F_b, as a force
                  sensor at the arm base would read it; output only: no controller block uses it,
                  the observer is sensorless as in the paper)

n_* are independent zero-mean Gaussian samples with the standard deviations of ``SensorParams``,
drawn every step in a fixed order (p, att, v, omega, w, f: 23 numbers) from
``numpy.random.default_rng(seed)``, so runs repeat bit for bit. With ``enabled: false`` the
measurement is the true state of the same step (no draw, no copy): the default, as the paper.

Numpy only; no rclpy.
"""
from __future__ import annotations

import collections
import dataclasses

import numpy as np

from ftx8_interfaces_py.config import load_section, param
from ftx8_control.rotation import quat_mul

__all__ = ["SensorParams", "SensorState", "SensorOutputs", "load_sensor_params", "sensor_init", "sensor_step",
           "N_DRAWS"]

#: Gaussian samples drawn per step (p 3, att 3, v 3, omega 3, w 8, f 3)
N_DRAWS = 23


@dataclasses.dataclass(frozen=True)
class SensorParams:
    """Measurement noise, bias and delay (not given in the paper; all zero / off by default)."""

    enabled: bool = param("-", "false: the controllers measure the true state (the paper's simulation)")
    seed: int = param("-", "seed of the noise generator (runs repeat bit for bit)", ge=0)
    latency_steps: int = param("steps", "measurement delay L in control steps (1 step = dt)", ge=0, le=1000)
    noise_p: float = param("m", "position noise standard deviation (per axis)", ge=0.0, le=1.0)
    noise_att: float = param("rad", "attitude noise standard deviation (per body axis)", ge=0.0, le=0.5)
    noise_v: float = param("m/s", "body velocity noise standard deviation", ge=0.0, le=10.0)
    noise_omega: float = param("rad/s", "body rate noise standard deviation", ge=0.0, le=10.0)
    noise_w: float = param("rad/s", "rotor speed noise standard deviation", ge=0.0, le=500.0)
    noise_f: float = param("N", "force sensor noise standard deviation", ge=0.0, le=100.0)
    bias_p: tuple[float, ...] = param("m", "position bias in F_n", ge=-1.0, le=1.0, length=3)
    bias_v: tuple[float, ...] = param("m/s", "body velocity bias", ge=-1.0, le=1.0, length=3)
    bias_omega: tuple[float, ...] = param("rad/s", "body rate (gyro) bias", ge=-1.0, le=1.0, length=3)
    bias_w: float = param("-", "relative rotor speed scale error (0.01 = reads 1 % high)", ge=-0.5, le=0.5)
    bias_f: tuple[float, ...] = param("N", "force sensor bias in F_b", ge=-10.0, le=10.0, length=3)


@dataclasses.dataclass(slots=True)
class SensorState:
    """Noise generator and the delay line of past true samples (mutated in place by sensor_step)."""

    rng: np.random.Generator
    hist: collections.deque


@dataclasses.dataclass(slots=True)
class SensorOutputs:
    """What the controllers get: t (s), p_n (3, m, F_n), v_b (3, m/s), omega_b (3, rad/s),
    q (4, wxyz body->NED), w (8, rad/s); f_s_b (3, N, F_b) the force sensor (None when disabled)."""

    t: float
    p_n: np.ndarray
    v_b: np.ndarray
    omega_b: np.ndarray
    q: np.ndarray
    w: np.ndarray
    f_s_b: np.ndarray | None = None


def load_sensor_params(sim_yaml) -> SensorParams:
    """The ``ftx8_sim: sensor`` section of sim.yaml, strictly."""
    return load_section(sim_yaml, SensorParams, "sensor", node="ftx8_sim")


def sensor_init(params: SensorParams) -> SensorState:
    return SensorState(rng=np.random.default_rng(params.seed),
                       hist=collections.deque(maxlen=params.latency_steps + 1))


def sensor_step(state: SensorState, x, params: SensorParams, f_e_b=None):
    """Measurement of plant state ``x`` (a ``plant.PlantState``) at its step (module doc).

    ``f_e_b`` (3, N, F_b): the true external force on the vehicle for the force sensor (``None``:
    no force sensor output). Call once per step, in step order (the delay line and the noise
    stream advance by one). Returns ``(state, SensorOutputs)``; the true state is not modified.
    """
    if not params.enabled:
        return state, SensorOutputs(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w, None)
    f_true = None if f_e_b is None else np.array(f_e_b, dtype=float)
    state.hist.append((x.p_n, x.v_b, x.omega_b, x.q, x.w, f_true))
    p, v, om, q, w, f = state.hist[0]
    n = state.rng.standard_normal(N_DRAWS)
    P = params
    p_m = p + np.asarray(P.bias_p) + P.noise_p * n[0:3]
    da = 0.5 * P.noise_att * n[3:6]
    q_m = quat_mul(q, np.array([1.0, da[0], da[1], da[2]]))
    q_m = q_m / np.linalg.norm(q_m)
    v_m = v + np.asarray(P.bias_v) + P.noise_v * n[6:9]
    om_m = om + np.asarray(P.bias_omega) + P.noise_omega * n[9:12]
    w_m = np.maximum(0.0, w * (1.0 + P.bias_w) + P.noise_w * n[12:20])
    f_m = None if f is None else f + np.asarray(P.bias_f) + P.noise_f * n[20:23]
    return state, SensorOutputs(x.t, p_m, v_m, om_m, q_m, w_m, f_m)
