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

One source, compiled (:func:`sensor_kernel`, ``ftx8_control.jit``): ``sensor_step`` (the simulator
node, one draw of 23 per step) and the fused batch loop (the same stream drawn for the whole run
at once, ``rng.standard_normal((n, 23))``, which numpy makes equal to n draws of 23) call it.

Numpy and numba only; no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import load_section, param
from ftx8_control.jit import cached_vector, njit

__all__ = ["SensorParams", "SensorState", "SensorOutputs", "load_sensor_params", "sensor_init", "sensor_step",
           "sensor_kernel", "params_vector", "N_DRAWS", "N_TRUTH"]

#: Gaussian samples drawn per step (p 3, att 3, v 3, omega 3, w 8, f 3)
N_DRAWS = 23
#: values of one true (and measured) sample: p_n 3, v_b 3, omega_b 3, q 4, w 8, f 3
N_TRUTH = 24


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
    """Noise generator, the delay line of past true samples (``hist``: ring buffer of L + 1 rows of
    :data:`N_TRUTH` values) and the step count (``k``: 1-element int64 array); mutated in place by
    sensor_step (and by the fused batch loop, which runs the same :func:`sensor_kernel`)."""

    rng: np.random.Generator
    hist: np.ndarray
    k: np.ndarray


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
    return SensorState(rng=np.random.default_rng(params.seed), hist=np.zeros((params.latency_steps + 1, N_TRUTH)),
                       k=np.zeros(1, dtype=np.int64))


def params_vector(params: SensorParams) -> np.ndarray:
    """The kernel's parameter vector: bias_p bias_v bias_omega bias_f (3 each), noise_p noise_att
    noise_v noise_omega noise_w noise_f bias_w."""
    P = params
    return np.array([*P.bias_p, *P.bias_v, *P.bias_omega, *P.bias_f, P.noise_p, P.noise_att, P.noise_v,
                     P.noise_omega, P.noise_w, P.noise_f, P.bias_w], dtype=float)


@njit
def sensor_kernel(H, kc, truth, n, P, out):
    """One step of the model (module doc) over arrays: ``truth`` (24) = p_n v_b omega_b q w f_e_b of
    this step (f NaN: no force sensor), ``n`` (23) this step's standard normal draws, ``P`` of
    :func:`params_vector`; ``H`` the (L + 1, 24) delay ring and ``kc[0]`` the step count, both
    advanced. Writes the measurement (the same 24 layout, q renormalised) into ``out``."""
    m = H.shape[0]
    k = kc[0]
    H[k % m, :] = truth
    y = H[(k - (m - 1)) % m] if k >= m - 1 else H[0]
    kc[0] = k + 1
    for i in range(3):
        out[i] = y[i] + P[i] + P[12] * n[i]                       # p_n
        out[3 + i] = y[3 + i] + P[3 + i] + P[14] * n[6 + i]       # v_b
        out[6 + i] = y[6 + i] + P[6 + i] + P[15] * n[9 + i]       # omega_b
        out[21 + i] = y[21 + i] + P[9 + i] + P[17] * n[20 + i]    # f_s,b
    # q_m = q (x) [1, da], da = noise_att n_att / 2, renormalised
    aw, ax, ay, az = y[9], y[10], y[11], y[12]
    bx, by, bz = 0.5 * P[13] * n[3], 0.5 * P[13] * n[4], 0.5 * P[13] * n[5]
    qw = aw - ax * bx - ay * by - az * bz
    qx = aw * bx + ax + ay * bz - az * by
    qy = aw * by - ax * bz + ay + az * bx
    qz = aw * bz + ax * by - ay * bx + az
    s = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    out[9], out[10], out[11], out[12] = qw / s, qx / s, qy / s, qz / s
    for i in range(8):
        out[13 + i] = max(0.0, y[13 + i] * (1.0 + P[18]) + P[16] * n[12 + i])   # w
    return out


def sensor_step(state: SensorState, x, params: SensorParams, f_e_b=None, draws=None):
    """Measurement of plant state ``x`` (a ``plant.PlantState``) at its step (module doc).

    ``f_e_b`` (3, N, F_b): the true external force on the vehicle for the force sensor (``None``:
    no force sensor output). Call once per step, in step order (the delay line and the noise
    stream advance by one). ``draws`` (23): this step's normal draws when the caller drew the stream
    ahead (the batch runner); ``None`` draws them from ``state.rng``. Returns ``(state,
    SensorOutputs)``; the true state is not modified.
    """
    if not params.enabled:
        return state, SensorOutputs(x.t, x.p_n, x.v_b, x.omega_b, x.q, x.w, None)
    truth = np.empty(N_TRUTH)
    truth[0:3], truth[3:6], truth[6:9], truth[9:13], truth[13:21] = x.p_n, x.v_b, x.omega_b, x.q, x.w
    truth[21:24] = np.nan if f_e_b is None else f_e_b
    n = state.rng.standard_normal(N_DRAWS) if draws is None else np.asarray(draws, dtype=float)
    out = sensor_kernel(state.hist, state.k, truth, n,
                        cached_vector(params, params_vector), np.empty(N_TRUTH))
    return state, SensorOutputs(x.t, out[0:3], out[3:6], out[6:9], out[9:13], out[13:21],
                                None if f_e_b is None else out[21:24])
