"""Least-squares identification of the FT-X8 model from a free flight: the plant's eqs. (1)-(4).

Known: the geometry of ``vehicle.yaml`` (beta, l, h_t, h_b, rotor layout and spins: a ruler
measures them), g, and one scale (below). Identified, from :class:`~.data.FlightData` alone:

1. **Motor lag** (Section 2, ``tau w' = w_cmd - w``), output error: the measured speeds against the
   command through the exact discrete lag ``y_{k+1} = c_k + E (y_k - c_k)``, ``E = exp(-dt/tau)``,
   ``c = clip(w_cmd, w_min, w_max)``, delayed by ``d`` samples (the measurement latency; the same on
   odometry and rotor speeds, so it does not disturb steps 2-3), scaled by ``s`` (an ESC speed scale):
   ``min_{tau, s} sum (w_meas[k + d] - s y_k)^2``, scipy's bounded scalar minimisation for tau (s in
   closed form), the integer ``d`` by search. No derivative, so rotor-speed noise does not bias tau.
2. **Translation**, eqs. (1)-(2) with eq. (4)'s force rows, f_e = 0 (a free flight):
   ``v_b' + omega_b x v_b - g R_n^b z_n = (k_f/m) F_u w_u^2 + (e k_f/m) F_l w_l^2 - (C_t/m) v_b``,
   F_u, F_l the unit-thrust force columns of the upper (1-4) and lower (5-8) rotors. Linear in
   theta = [k_f/m, e k_f/m, C_t/m (3)]: so ``m = k_f / theta_0`` and ``e = theta_1 / theta_0``
   (the x force comes from the upper rotors only, the y force from the lower ones, which separates them).
3. **Rotation**, eq. (3) with eq. (4)'s moment rows (e from step 2):
   ``J omega' + omega x J omega + C_r omega - k_m B w^2 = k_f A w^2`` (J diagonal), A the arm part
   ``eff_i (p_i x z_i)`` and B the drag-torque part ``eff_i s_i z_i`` of the moment columns. Linear in
   [J_x, J_y, J_z, C_r (3), k_m], solved as an equation error (the moment of the measured rotor
   speeds is the target) with the normal equations bias-compensated for the gyro noise that
   omega' carries as a regressor (:func:`gyro_noise_correction`). Why not omega' as the output: the
   moment of the measured speeds is the noisier side (5 rad/s of ESC noise is ~0.08 rad/s^2 of
   omega' after the filter, against ~0.02 rad/s^2 from 5 mrad/s of gyro noise); with it as the
   regressor J_x, J_y came out 34-80 % high on the identification flight, with the equation error
   uncompensated 2-6 % low (measured, docs/sysid.md).

**Scale.** Every equation is homogeneous in (m, J, k_f, k_m, C_t, C_r): a vehicle with all of them
times c flies identically. So one must be known: by default k_f (a thrust-stand value, from
``vehicle.yaml``), then m, J, k_m, C_t, C_r follow; with ``known_mass`` (weighed) k_f follows
instead. If the flight does not determine k_m (relative uncertainty above ``km_max_rel``), k_m is
kept at its ``vehicle.yaml`` value and J refitted without it (said in the fit record).

**Derivatives** (stated): every column of a regression (the target and each regressor, products
like omega x v and w_i^2 formed sample by sample from the measurements first) goes through the
same zero-phase low-pass, a Butterworth of order ``order`` at ``f_cut`` Hz run forward and backward
(scipy ``sosfiltfilt``); the equations are linear in the parameters, so filtering both sides keeps
them exact; ``v_b'`` and ``omega'`` are central differences (``numpy.gradient``) of the filtered
v_b, omega. ``trim_s`` at both ends is left out (filter edges).

**Uncertainty**: delete-one-block jackknife over ``blocks`` contiguous blocks of the flight (each
fit repeated without one block; ``sd = sqrt((B-1)/B sum (theta_b - mean)^2)``), which holds for the
correlated residuals of filtered data where the textbook ``sigma^2 (X^T X)^-1`` would be optimistic.
Numpy and scipy; no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.linalg import lstsq, solve
from scipy.optimize import minimize_scalar
from scipy.signal import butter, lfilter, sosfiltfilt

from ftx8_control.rotation import R9_from_quat
from ftx8_control.vehicle import ROTOR_UPPER, VehicleParams, rotor_geometry
from .data import FlightData, SysidError

__all__ = ["SysidOptions", "identify", "fit_motor", "translation_rows", "rotation_signals", "rotation_rows",
           "lower_effectiveness_G"]


@dataclasses.dataclass(frozen=True)
class SysidOptions:
    """Settings of :func:`identify` (module doc)."""

    f_cut: float = 8.0            # Hz, low-pass of every regression column
    order: int = 4                # Butterworth order (doubled by forward-backward filtering)
    trim_s: float = 1.0           # s left out at both ends
    blocks: int = 8               # jackknife blocks
    max_delay: int = 40           # samples searched for the rotor-speed latency d
    known_mass: float | None = None   # kg: the scale is the mass (k_f identified), else k_f of vehicle.yaml
    km_max_rel: float = 0.2       # k_m kept at vehicle.yaml's value above this relative uncertainty
    noise_correction: bool = True  # bias-compensate eq. (3) for the gyro noise in omega' (white noise)

    def validate(self) -> None:
        if not (0.1 <= self.f_cut <= 100.0):
            raise SysidError(f"f_cut = {self.f_cut}: must be in [0.1, 100] Hz")
        if not (self.blocks >= 3):
            raise SysidError(f"blocks = {self.blocks}: must be >= 3")
        if self.known_mass is not None and not (math.isfinite(self.known_mass) and self.known_mass > 0):
            raise SysidError(f"known mass = {self.known_mass}: must be a positive number (kg)")


# ------------------------------------------------------------------------------------- motor lag
def _lag(c, y0, E):
    """y_{k+1} = (1 - E) c_k + E y_k from y_0 (scipy lfilter, per column)."""
    return lfilter([0.0, 1.0 - E], [1.0, -E], c, axis=0, zi=np.asarray(y0, dtype=float)[None, :])[0]


def _motor_residual(c, w, dt, tau, d, mask):
    """(sum of squares, scale s, residuals) of w_meas[k + d] - s y_k over the samples ``mask``."""
    n = len(w)
    y = _lag(c[:n - d], w[d], math.exp(-dt / tau))
    wm = w[d:]
    if mask is not None:
        y, wm = y[mask[d:]], wm[mask[d:]]
    s = float(np.sum(y * wm) / np.sum(y * y))
    r = wm - s * y
    return float(np.sum(r * r)), s, r


def _fit_tau(c, w, dt, d, mask=None):
    """(tau, sum of squares) at delay ``d``: bounded scalar minimisation over log tau in [5 ms, 2 s]."""
    res = minimize_scalar(lambda lt: _motor_residual(c, w, dt, math.exp(lt), d, mask)[0],
                          bounds=(math.log(0.005), math.log(2.0)), method="bounded", options={"xatol": 1e-6})
    return math.exp(res.x), float(res.fun)


def fit_motor(w, w_cmd, dt, w_min, w_max, max_delay=40):
    """(tau s, delay d samples, scale s, rms residual rad/s) of the motor lag (module doc, step 1);
    d searched upwards from 0 until four delays in a row fit worse than the best."""
    c = np.clip(w_cmd, w_min, w_max)
    best, worse = None, 0
    for d in range(0, max_delay + 1):
        tau, f = _fit_tau(c, w, dt, d)
        if best is None or f < best[2]:
            best, worse = (tau, d, f), 0
        else:
            worse += 1
            if worse >= 4:
                break
    tau, d, _ = best
    _f, s, r = _motor_residual(c, w, dt, tau, d, None)
    return tau, d, s, float(np.sqrt(np.mean(r * r)))


# ---------------------------------------------------------------------------- the regressions
def lower_effectiveness_G(vp: VehicleParams):
    """(F_u (3, 8), F_l (3, 8), A (3, 8) per e, B (3, 8) per e): unit-k_f columns of eq. (4) with the
    lower rotors at effectiveness 1, split so that the plant's G = [F_u + e F_l; A(e) + kappa B(e)]
    (A(e), B(e): the lower columns times e)."""
    pos, axes, spin, _ = rotor_geometry(vp)
    up = ROTOR_UPPER.astype(float)
    F = axes.T                                     # (3, 8): thrust axis z_i
    A = np.cross(pos, axes).T                      # p_i x z_i
    B = (spin[:, None] * axes).T                   # s_i z_i
    return F * up, F * (1.0 - up), A, B


def _lowpass(x, dt, f_cut, order):
    sos = butter(order, f_cut, fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def translation_rows(d: FlightData, vp: VehicleParams, opt: SysidOptions):
    """(X (3n, 5), y (3n,), sample index (3n,)) of step 2, filtered, rows of x, y, z interleaved."""
    # g R_n^b z_n = g (third row of R_b^n), R_b^n from the quaternion by the one conversion
    gb = vp.g * np.array([R9_from_quat(*q)[6:9] for q in d.q])
    w2 = d.w * d.w
    Fu, Fl, _A, _B = lower_effectiveness_G(vp)
    cols = np.column_stack([d.v_b, np.cross(d.omega_b, d.v_b), gb, w2 @ Fu.T, w2 @ Fl.T])
    f = _lowpass(cols, d.dt, opt.f_cut, opt.order)
    v, oxv, g_, fu, fl = f[:, 0:3], f[:, 3:6], f[:, 6:9], f[:, 9:12], f[:, 12:15]
    vdot = np.gradient(v, d.dt, axis=0)
    y = vdot + oxv - g_
    n = len(d.t)
    X = np.zeros((n, 3, 5))
    X[:, :, 0], X[:, :, 1] = fu, fl
    for i in range(3):
        X[:, i, 2 + i] = -v[:, i]
    return X.reshape(3 * n, 5), y.reshape(3 * n), np.repeat(np.arange(n), 3)


def rotation_signals(d: FlightData, vp: VehicleParams, e: float, k_f: float, opt: SysidOptions) -> dict:
    """The filtered pieces of step 3 for lower effectiveness ``e``, each (N, 3): ``od`` = omega',
    ``o`` = omega, ``p`` = (w_y w_z, w_z w_x, w_x w_y), ``a`` = k_f A(e) w^2, ``b`` = B(e) w^2."""
    w2 = d.w * d.w
    _Fu, _Fl, A, B = lower_effectiveness_G(vp)
    eff = np.where(ROTOR_UPPER, 1.0, e)
    om = d.omega_b
    pr = np.column_stack([om[:, 1] * om[:, 2], om[:, 2] * om[:, 0], om[:, 0] * om[:, 1]])
    cols = np.column_stack([om, pr, w2 @ (A * eff).T, w2 @ (B * eff).T])
    f = _lowpass(cols, d.dt, opt.f_cut, opt.order)
    return {"od": np.gradient(f[:, 0:3], d.dt, axis=0), "o": f[:, 0:3], "p": f[:, 3:6], "a": k_f * f[:, 6:9],
            "b": f[:, 9:12]}


def rotation_rows(sig: dict):
    """(X (3n, 7), y (3n,), sample index) of eq. (3) as an equation error linear in
    [J_x, J_y, J_z, C_r,x, C_r,y, C_r,z, k_m], target k_f A w^2 (module doc, step 3)."""
    od, o, p, b = sig["od"], sig["o"], sig["p"], sig["b"]
    n = len(od)
    X = np.zeros((n, 3, 7))
    # x: Jx wx' + (Jz - Jy) wy wz;  y: Jy wy' + (Jx - Jz) wz wx;  z: Jz wz' + (Jy - Jx) wx wy
    X[:, 0, 0], X[:, 0, 1], X[:, 0, 2] = od[:, 0], -p[:, 0], p[:, 0]
    X[:, 1, 0], X[:, 1, 1], X[:, 1, 2] = p[:, 1], od[:, 1], -p[:, 1]
    X[:, 2, 0], X[:, 2, 1], X[:, 2, 2] = -p[:, 2], p[:, 2], od[:, 2]
    for i in range(3):
        X[:, i, 3 + i] = o[:, i]
    X[:, :, 6] = -b
    return X.reshape(3 * n, 7), sig["a"].reshape(3 * n), np.repeat(np.arange(n), 3)


def _lstsq(X, y, rows, C=None):
    """Least squares on ``rows``; with ``C`` (p, p) the bias-compensated normal equations
    ``(X^T X - C) theta = X^T y`` (C: the summed noise covariance of the regressors)."""
    if C is None or not C.any():
        th, *_ = lstsq(X[rows], y[rows])
        return th
    Xk, yk = X[rows], y[rows]
    D = np.linalg.norm(Xk, axis=0)              # unit-norm columns: the units' scales out of the solve
    D[D == 0] = 1.0
    Xs = Xk / D
    return solve(Xs.T @ Xs - C / np.outer(D, D), Xs.T @ yk, assume_a="sym") / D


def _noise_gains(dt: float, opt: SysidOptions):
    """(sum h^2 of omega' = gradient(filtfilt(.)), sum h^2 of filtfilt(.)): the variance a unit white
    noise keeps through each pipeline (impulse responses of the zero-phase low-pass, exact)."""
    n = 8 * int(round(1.0 / (opt.f_cut * dt))) + 1
    imp = np.zeros(n)
    imp[n // 2] = 1.0
    h = _lowpass(imp, dt, opt.f_cut, opt.order)
    return float(np.sum(np.gradient(h, dt) ** 2)), float(np.sum(h * h))


def gyro_noise_correction(d: FlightData, keep, opt: SysidOptions) -> np.ndarray:
    """C (7, 7) of eq. (3)'s regression (columns J (3), C_r (3), k_m): the noise that the measured
    omega brings into the omega' and omega columns, summed over the rows used.

    omega' is a regressor, so its noise (white gyro noise through the filter and the derivative:
    variance sigma^2 sum h^2) biases J low by about var(noise)/var(omega'), 4 % at 8 Hz on the
    identification flight with 5 mrad/s gyro noise. sigma_i^2 is estimated from the data as
    mean((second difference of omega_i)^2) / 6 (white noise; the signal's own second difference at
    1 kHz is 1e-6 of it); a gyro that filters its output breaks the white assumption: switch the
    correction off there (``noise_correction``)."""
    g_d, g_o = _noise_gains(d.dt, opt)
    m = keep[1:-1]
    dd = np.diff(d.omega_b, n=2, axis=0)[m]
    var = np.mean(dd * dd, axis=0) / 6.0
    n = int(keep.sum())
    return np.diag(np.r_[n * var * g_d, n * var * g_o, 0.0])


def _r2(X, y, th, rows, axis_of_row):
    out = []
    for i in range(3):
        m = rows & (axis_of_row == i)
        r = y[m] - X[m] @ th
        var = float(np.var(y[m]))
        out.append(1.0 - float(np.mean(r * r)) / var if var > 0 else float("nan"))
    return out


# ---------------------------------------------------------------------------------- the whole fit
def _solve(d, vp, opt, keep, Xt, yt, it, km_fixed):
    """One fit of all parameters on the samples ``keep`` (N,) bool: (values dict, fit info)."""
    rows_t = keep[it]
    th = _lstsq(Xt, yt, rows_t)
    if th[0] <= 0:
        raise SysidError("the translational fit gives k_f/m <= 0: the log holds no usable hover "
                         "(check the topics, the window and the frames)")
    e = th[1] / th[0]
    if opt.known_mass is not None:
        m, k_f = opt.known_mass, opt.known_mass * th[0]
    else:
        k_f = vp.k_f
        m = k_f / th[0]
    sig = rotation_signals(d, vp, e, k_f, opt)
    Xr, yr, ir = rotation_rows(sig)
    rows_r = keep[ir]
    C = gyro_noise_correction(d, keep, opt) if opt.noise_correction else np.zeros((7, 7))
    if km_fixed is None:
        thr = _lstsq(Xr, yr, rows_r, C)
    else:             # the known k_m term moved to the target
        thr = np.r_[_lstsq(Xr[:, :6], yr + km_fixed * Xr[:, 6], rows_r, C[:6, :6]), km_fixed]
    res_r = (yr - Xr @ thr).reshape(-1, 3)
    vals = {"mass": m, "lower_effectiveness": e, "k_f": k_f, "k_m": float(thr[6]),
            "J": [float(v) for v in thr[0:3]], "C_t": [float(c * m) for c in th[2:5]],
            "C_r": [float(v) for v in thr[3:6]]}
    info = {"Xt": Xt, "yt": yt, "rows_t": rows_t, "th": th, "res_r": res_r[keep], "mr": sig["a"][keep]}
    return vals, info


def _flat(vals):
    return np.array([vals["mass"], vals["lower_effectiveness"], vals["k_f"], vals["k_m"], *vals["J"],
                     *vals["C_t"], *vals["C_r"]])


def _unflat(a):
    return {"mass": a[0], "lower_effectiveness": a[1], "k_f": a[2], "k_m": a[3], "J": list(a[4:7]),
            "C_t": list(a[7:10]), "C_r": list(a[10:13])}


def _jackknife(reps):
    R = np.array(reps)
    B = len(R)
    return np.sqrt((B - 1) / B * np.sum((R - R.mean(axis=0)) ** 2, axis=0))


def identify(d: FlightData, vp: VehicleParams, opt: SysidOptions | None = None) -> dict:
    """Estimates, uncertainties (1 sd, jackknife) and fit statistics of a free flight (module doc):
    ``{"estimates": {...}, "uncertainty": {...}, "fit": {...}}`` in SI units, JSON-ready."""
    opt = opt or SysidOptions()
    opt.validate()
    n = len(d.t)
    trim = int(round(opt.trim_s / d.dt))
    if n - 2 * trim < 20 * opt.blocks:
        raise SysidError(f"{d.source}: {n} samples ({n * d.dt:.2f} s) leave too few after trimming "
                         f"{opt.trim_s} s at each end")
    inner = np.zeros(n, dtype=bool)
    inner[trim:n - trim] = True
    edges = np.linspace(trim, n - trim, opt.blocks + 1).astype(int)
    blocks = [np.arange(edges[b], edges[b + 1]) for b in range(opt.blocks)]

    tau, delay, scale, mrms = fit_motor(d.w, d.w_cmd, d.dt, vp.w_min, vp.w_max, opt.max_delay)
    Xt, yt, it = translation_rows(d, vp, opt)
    vals, info = _solve(d, vp, opt, inner, Xt, yt, it, None)
    km_note = "identified"
    reps = []
    taus = []
    for blk in blocks:
        keep = inner.copy()
        keep[blk] = False
        reps.append(_flat(_solve(d, vp, opt, keep, Xt, yt, it, None)[0]))
        taus.append(_fit_tau(np.clip(d.w_cmd, vp.w_min, vp.w_max), d.w, d.dt, delay, keep)[0])
    sd = _jackknife(reps)
    km_rel = sd[3] / abs(vals["k_m"]) if vals["k_m"] != 0 else float("inf")
    if not (km_rel <= opt.km_max_rel) or vals["k_m"] <= 0:
        km_note = (f"not identifiable from this flight (k_m = {vals['k_m']:.3g} +- {sd[3]:.2g}, "
                   f"{100 * km_rel:.0f} % > {100 * opt.km_max_rel:.0f} %): kept at vehicle.yaml's "
                   f"{vp.k_m:.4g}, J refitted")
        vals, info = _solve(d, vp, opt, inner, Xt, yt, it, vp.k_m)
        reps = []
        for blk in blocks:
            keep = inner.copy()
            keep[blk] = False
            reps.append(_flat(_solve(d, vp, opt, keep, Xt, yt, it, vp.k_m)[0]))
        sd = _jackknife(reps)
    u = _unflat(sd)
    u["tau_motor"] = float(_jackknife([[t] for t in taus])[0])
    est = {**vals, "tau_motor": tau}
    # what this flight does not determine: 1 sd above half the value (the sign is not even known)
    loose = [f"{k}[{i}]" if isinstance(est[k], list) else k
             for k in ("mass", "lower_effectiveness", "tau_motor", "J", "k_m", "C_t", "C_r")
             for i, (v, s_) in enumerate(zip(np.atleast_1d(est[k]), np.atleast_1d(u[k])))
             if not s_ <= 0.5 * abs(v)]
    ax = np.tile(np.arange(3), n)
    fit = {
        "samples": int(inner.sum()), "duration_s": float(inner.sum() * d.dt), "dt_s": d.dt,
        "max_gap_s": d.max_gap_s,
        "filter": f"Butterworth order {opt.order}, {opt.f_cut} Hz, zero-phase (sosfiltfilt) on every "
                  f"regression column; derivatives: central differences of the filtered v_b, omega_b",
        "trim_s": opt.trim_s, "jackknife_blocks": opt.blocks,
        "scale": ("mass known (weighed): k_f identified" if opt.known_mass is not None else
                  "k_f known (vehicle.yaml): mass, J, k_m, C_t, C_r identified; the equations fix only "
                  "k_f/m, k_f/J, k_m/J, so k_f and m are not identifiable together"),
        "k_m": km_note,
        "not_determined": loose,
        "gyro_noise": {"compensated": bool(opt.noise_correction),
                       "sd_rad_s": [float(v) for v in np.sqrt(np.mean(np.diff(d.omega_b[inner], n=2, axis=0) ** 2,
                                                                      axis=0) / 6.0)]},
        "motor": {"delay_samples": int(delay), "delay_s": delay * d.dt, "speed_scale": scale,
                  "rms_residual_rad_s": mrms},
        "translation": {"R2_xyz": _r2(info["Xt"], info["yt"], info["th"], info["rows_t"], ax),
                        "cond_scaled": _cond(info["Xt"][info["rows_t"]])},
        "rotation": {"R2_xyz": [1.0 - float(np.var(info["res_r"][:, i]) / np.var(info["mr"][:, i]))
                                for i in range(3)],
                     "rms_residual_N_m": [float(np.sqrt(np.mean(info["res_r"][:, i] ** 2))) for i in range(3)]},
    }
    return {"estimates": _plain(est), "uncertainty": _plain(u), "fit": _plain(fit)}


def _cond(X):
    """Condition number of X with unit-norm columns (the scale of the units removed)."""
    return float(np.linalg.cond(X / np.linalg.norm(X, axis=0)))


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
