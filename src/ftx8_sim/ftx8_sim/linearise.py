"""Numerical linearisation of the whole closed loop about a hold in contact (beyond the paper).

The paper proves each layer stable on its own (the admittance MRAC, the position MRAC) and leaves
the coupled loop as future work. This module linearises the *whole* discrete closed loop, the
map the batch runner iterates every 1 ms (``ftx8_sim.batch``)::

    x_{k+1} = F(x_k):   meas = measure(x_k),  r = reference(t_h)
                        chain_step: observer -> admittance (FA | AA) -> position MRAC -> attitude/allocation
                        plant.step: rigid body + motor lag + beam + contact, eqs. (1)-(4), (9)

over its full state (plant: p_n, v_b, attitude, omega_b, rotor speeds w, beam xi, xi'; chain:
observer integrals and estimates, admittance filter (and AA's reference models and adapted gains),
the position reference model and its adapted parameters K_x, K_r, Theta, K_d, the attitude loop's
integral and D filter). The Jacobian A = dF/dx is taken by central differences at a state x_h of
the hold, found by running the scenario through the same step functions to t_h; eigenvalues
z of A map to continuous-time s = ln(z) / dt.

Conventions:

* time is frozen at t_h: in the hold the reference r, the arm offset s(t) and the contact switch
  are constant, so F is autonomous there. The hold is a quasi-steady point, not an exact
  equilibrium (AA's force still creeps, the adaptive laws drift slowly): ``|F(x_h) - x_h|`` is
  reported (``Linearisation.drift``).
* attitude in minimal coordinates: the rotation vector delta with q = q_h (x) exp(delta / 2)
  (the unit-norm direction of the quaternion is not a state).
* constants are dropped: a coordinate whose row of A is the unit row (it maps to itself whatever
  the state: the observer's reference momenta, a disabled tare, the admittance's task origin)
  adds only an eigenvalue 1; it is removed from A together with its column (A is block triangular
  in it). ``freeze`` removes chosen coordinates the same way, i.e. holds them at their hold values
  (e.g. the position MRAC's adapted parameters).
* the adaptive laws are linearised like any other state by default: about the hold sigma^p ~ 0,
  so dTheta' = Gamma_Theta Phi dsigma and dK_d' = Gamma_d dsigma: the integral action that
  ``docs/beyond.md`` section 4 names Gamma_eff = Gamma_d + Gamma_Theta Phi_z^2 on z.

The generic finite-difference core (:func:`jacobian`, :func:`continuous_poles`) knows nothing of the
vehicle and is tested against systems with known poles (``test/unit/test_stability.py``).

Numpy only; the closed-loop part imports ``ftx8_control`` (chain, batch runner helpers), the
experiment layer above both packages. No rclpy.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import plant as plant_mod
from ftx8_control.rotation import quat_mul
from ftx8_control import flat

__all__ = ["jacobian", "continuous_poles", "Mode", "modes", "Linearisation", "StatePacker",
           "setup", "hold_state", "linearise", "linearise_hold", "sweep", "onset", "non_neutral",
           "hold_window", "NEUTRAL_S", "growth_rate", "simulated_growth", "perturbed_growth", "POS_THETA_NAMES", "AA_THETA_NAMES"]

#: column names of the position MRAC's theta (3, 7): per axis
POS_THETA_NAMES = ("Kx1", "Kx2", "Kr", "Theta1", "Theta2", "Theta3", "Kd")
#: row names of the AA's theta (7, 4): per channel x, y, z, psi
AA_THETA_NAMES = ("K1", "K2", "Kr", "Kd", "a1", "a0", "b")
_AX = ("x", "y", "z")
_CH = ("x", "y", "z", "psi")


# --------------------------------------------------------------------------------------------- core
def jacobian(f: Callable[[np.ndarray], np.ndarray], x0, eps=1e-6, scale=None) -> np.ndarray:
    """Central-difference Jacobian of ``f`` (R^n -> R^m) at ``x0``: (m, n).

    Column j is ``(f(x0 + h_j e_j) - f(x0 - h_j e_j)) / (2 h_j)`` with ``h_j = eps * scale_j``
    (``scale`` default ``max(1, |x0_j|)``); truncation error O(h^2) per entry.
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim != 1 or not np.all(np.isfinite(x0)):
        raise ValueError(f"jacobian: x0 must be a finite vector, got shape {x0.shape}")
    if not (math.isfinite(eps) and eps > 0.0):
        raise ValueError(f"jacobian: eps = {eps!r} must be a finite number > 0")
    n = x0.size
    sc = np.maximum(1.0, np.abs(x0)) if scale is None else np.asarray(scale, dtype=float)
    cols = []
    for j in range(n):
        h = eps * float(sc[j])
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((np.asarray(f(xp), dtype=float) - np.asarray(f(xm), dtype=float)) / (2.0 * h))
    return np.stack(cols, axis=1)


def continuous_poles(z, dt: float) -> np.ndarray:
    """s = ln(z) / dt (principal branch, 1/s) of discrete eigenvalues z; z = 0 gives -inf."""
    z = np.asarray(z, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(z) / dt


@dataclasses.dataclass(frozen=True)
class Mode:
    """One eigenvalue of the linearised loop (complex pairs reported once, Im s >= 0).

    z discrete eigenvalue; s = ln(z)/dt (1/s); sigma = Re s (1/s, > 0 unstable); freq_hz = Im s / 2 pi;
    zeta = -Re s / |s| (damping ratio; 1 for a real stable pole); top = the coordinates with the
    largest participation factors |v_i w_i| (label, share), which add up to 1 over all coordinates.
    """

    z: complex
    s: complex
    sigma: float
    freq_hz: float
    zeta: float
    top: tuple[tuple[str, float], ...]


def modes(A: np.ndarray, dt: float, labels: Sequence[str] | None = None, n_top: int = 4) -> list[Mode]:
    """Eigen-decomposition of the discrete Jacobian A, sorted by Re s descending (least stable first)."""
    A = np.asarray(A, dtype=float)
    z, V = np.linalg.eig(A)
    try:
        W = np.linalg.inv(V)           # rows: left eigenvectors normalised so that W V = I
    except np.linalg.LinAlgError:
        W = np.linalg.pinv(V)
    s = continuous_poles(z, dt)
    labels = list(labels) if labels is not None else [f"x[{i}]" for i in range(A.shape[0])]
    out = []
    for k in np.argsort(-s.real, kind="stable"):
        if s[k].imag < -1e-9:
            continue                   # the conjugate of a reported pair
        p = np.abs(V[:, k] * W[k, :])
        tot = float(p.sum()) or 1.0
        idx = np.argsort(-p)[:n_top]
        sk = complex(s[k])
        mag = abs(sk)
        zeta = -sk.real / mag if math.isfinite(mag) and mag > 0 else 1.0
        out.append(Mode(z=complex(z[k]), s=sk, sigma=float(sk.real), freq_hz=float(abs(sk.imag)) / (2 * math.pi),
                        zeta=float(zeta), top=tuple((labels[i], float(p[i] / tot)) for i in idx)))
    return out


# ------------------------------------------------------------------------------ closed-loop state
def _rotvec_to_quat(d) -> np.ndarray:
    a = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if a < 1e-12:
        return np.array([1.0, 0.5 * d[0], 0.5 * d[1], 0.5 * d[2]]) / math.sqrt(1.0 + 0.25 * a * a)
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * d[0], s * d[1], s * d[2]])


def _quat_to_rotvec(q) -> np.ndarray:
    q = np.asarray(q, float)
    if q[0] < 0.0:
        q = -q
    v = q[1:]
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(n, q[0]) / n * v


def _conj(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


# (block, field, labeller) of every dynamic field; everything else in the states is a constant
_PLANT_FIELDS = ("p_n", "v_b", "q", "omega_b", "w", "xi", "xi_dot")
_OBS_FIELDS = ("h0", "L0", "I_f", "I_t", "f_hat", "tau_hat", "known_f", "known_t", "bias")
_FA_FIELDS = ("e", "e_dot")
_AA_FIELDS = ("origin", "x1", "x2", "xr1", "xr2", "xm1", "xm2", "theta")
_POS_FIELDS = ("origin", "xr", "theta")
_ATT_FIELDS = ("integ", "omega_prev", "omega_dot_f")


def _labels(block: str, field: str, shape) -> list[str]:
    n = int(np.prod(shape)) if shape else 1
    if block == "plant" and field == "q":
        return [f"plant.att_{a}" for a in _AX]
    if block == "plant" and field == "w":
        return [f"plant.w{i + 1}" for i in range(8)]
    if block == "position" and field == "theta":
        return [f"position.{c}_{a}" for a in _AX for c in POS_THETA_NAMES]
    if block == "position" and field == "xr":
        return [f"position.xref{j + 1}_{a}" for a in _AX for j in range(2)]
    if block == "aa" and field == "theta":
        return [f"aa.{r}_{c}" for r in AA_THETA_NAMES for c in _CH]
    if block in ("aa", "fa") and n == 4:
        return [f"{block}.{field}_{c}" for c in _CH]
    if n == 3:
        return [f"{block}.{field}_{a}" for a in _AX]
    return [f"{block}.{field}[{i}]" for i in range(n)]


class StatePacker:
    """Flat coordinates of a (plant state, chain state) pair and back.

    ``q_ref``: the attitude chart's base (the hold attitude); attitude coordinates are the rotation
    vector of q_ref^-1 (x) q. ``unpack`` writes into copies of template states, so the constants of
    the template (discretisations, gains precomputed by the blocks' inits) are the ones used.
    """

    def __init__(self, x_template, cs_template, q_ref):
        self.q_ref = np.asarray(q_ref, float).copy()
        self.adm_block = "fa" if _is_fa(cs_template.admittance) else "aa"
        self.spec = []                 # (owner, field, shape, kind) ; owner in plant/observer/adm/position/attitude
        labels = []
        for owner, obj, fields, block in (("plant", x_template, _PLANT_FIELDS, "plant"),
                                          ("observer", cs_template.observer, _OBS_FIELDS, "observer"),
                                          ("admittance", cs_template.admittance,
                                           _FA_FIELDS if self.adm_block == "fa" else _AA_FIELDS, self.adm_block),
                                          ("position", cs_template.position, _POS_FIELDS, "position"),
                                          ("attitude", cs_template.attitude, _ATT_FIELDS, "attitude")):
            for f in fields:
                v = getattr(obj, f)
                kind = "list" if isinstance(v, list) else "array"
                shape = np.shape(v)
                if owner == "plant" and f == "q":
                    kind, shape = "quat", (3,)
                self.spec.append((owner, f, shape, kind))
                labels += _labels(block, f, shape)
        self.labels = labels
        self.n = len(labels)

    def pack(self, x, cs) -> np.ndarray:
        parts = []
        objs = self._objs(x, cs)
        for owner, f, shape, kind in self.spec:
            v = getattr(objs[owner], f)
            if kind == "quat":
                parts.append(_quat_to_rotvec(quat_mul(_conj(self.q_ref), np.asarray(v, float))))
            else:
                parts.append(np.asarray(v, float).ravel())
        return np.concatenate(parts)

    def unpack(self, vec, x_template, cs_template):
        vec = np.asarray(vec, float)
        new = {"plant": {}, "observer": {}, "admittance": {}, "position": {}, "attitude": {}}
        i = 0
        for owner, f, shape, kind in self.spec:
            n = int(np.prod(shape)) if shape else 1
            seg = vec[i:i + n]
            i += n
            if kind == "quat":
                val = quat_mul(self.q_ref, _rotvec_to_quat(seg))
            elif kind == "list":
                val = seg.tolist()
            else:
                val = seg.reshape(shape).copy()
            new[owner][f] = val
        x = flat.replace(x_template, **new["plant"])
        cs = cs_template
        cs = dataclasses.replace(
            cs, observer=flat.replace(cs.observer, **new["observer"]),
            admittance=flat.replace(cs.admittance, **new["admittance"]),
            position=flat.replace(cs.position, **new["position"]),
            attitude=flat.replace(cs.attitude, **new["attitude"]))
        return x, cs

    @staticmethod
    def _objs(x, cs):
        return {"plant": x, "observer": cs.observer, "admittance": cs.admittance,
                "position": cs.position, "attitude": cs.attitude}


def _is_fa(adm) -> bool:
    return hasattr(adm, "e_dot")


# -------------------------------------------------------------------------------- the experiment
def setup(case, controller, alpha, config_dir):
    """(scenario, plant params, chain params) as ``ftx8_sim.batch.setup`` loads them; ValueError if
    the sensor model is on (its noise and latency buffer are not part of the linearised state)."""
    from . import batch
    from . import sensor as sensor_mod

    sc, pp, cp = batch.setup(case, controller, alpha, config_dir)
    sp = sensor_mod.load_sensor_params(sc.path("sim_file", config_dir))
    if sp.enabled:
        raise ValueError("linearise: the sensor model is enabled (sim.yaml ftx8_sim.sensor.enabled): noise "
                         "and latency buffers are not part of the linearised state; switch it off")
    return sc, pp, cp


def _initial(sc, pp, cp):
    """(x0, cs0) exactly as batch.run starts (sensor off: the measurement is the state)."""
    from . import batch
    from ftx8_control import chain as chain_mod
    from ftx8_control.reference import reference

    x = plant_mod.initial_state(pp, p_n0=sc.p_start, psi0=sc.psi0)
    cs = chain_mod.chain_init(cp, batch.measure(x), reference(0.0, sc), sc.dt)
    return x, cs


def hold_state(case: str = "zb", controller: str = "aa", alpha: float | None = None, t_hold: float = 23.0,
               config_dir=None):
    """Run the scenario to ``t_hold`` (s) through batch.run's step sequence; returns (x, cs, sc, pp, cp).

    The loop is batch.run's (measure, reference, chain_step, plant.step, on the same k dt grid) with
    the sensor model off; ``x.t`` is the hold time k_h dt.
    """
    from . import batch
    from ftx8_control import chain as chain_mod
    from ftx8_control.reference import reference

    sc, pp, cp = setup(case, controller, alpha, config_dir)
    if not (math.isfinite(t_hold) and 0.0 <= t_hold <= sc.t_end):
        raise ValueError(f"hold_state: t_hold = {t_hold!r} must lie in [0, t_end = {sc.t_end}] s")
    dt = sc.dt
    x, cs = _initial(sc, pp, cp)
    k_h = int(round(t_hold / dt))
    for k in range(k_h):
        cs, co = chain_mod.chain_step(cs, batch.measure(x), reference(k * dt, sc), cp, dt)
        x = plant_mod.step(x, co.w_cmd, pp, dt)
    return x, cs, sc, pp, cp


@dataclasses.dataclass
class Linearisation:
    """Result of :func:`linearise`.

    A (n, n) discrete Jacobian over the kept coordinates ``labels``; dt (s); t_hold (s); modes
    (least stable first); dropped: coordinates removed as constants; frozen: removed by request;
    drift: max |F(x_h) - x_h| over the kept coordinates, per step, relative to max(1, |x_h|).
    """

    A: np.ndarray
    labels: list[str]
    dt: float
    t_hold: float
    modes: list[Mode]
    dropped: list[str]
    frozen: list[str]
    drift: float
    n_full: int

    @property
    def max_sigma(self) -> float:
        """Largest Re s (1/s) of the non-neutral modes: > 0 means the hold is locally unstable."""
        return max(m.sigma for m in self.modes if not abs(m.s) < NEUTRAL_S)

    def dominant_oscillatory(self, f_min: float = 0.05) -> Mode:
        """The least damped-in-time (largest Re s) mode with frequency above ``f_min`` Hz."""
        osc = [m for m in self.modes if m.freq_hz > f_min and not abs(m.s) < NEUTRAL_S]
        return osc[0] if osc else self.modes[0]


def _match_freeze(labels: Sequence[str], freeze: Sequence[str]) -> list[int]:
    """Indices of labels matched by ``freeze`` patterns (fnmatch, e.g. 'position.Theta*', 'aa.*')."""
    import fnmatch

    idx = []
    for pat in freeze:
        hit = [i for i, lab in enumerate(labels) if fnmatch.fnmatchcase(lab, pat)]
        if not hit:
            raise ValueError(f"freeze pattern {pat!r} matches no state coordinate (e.g. 'position.Theta*', "
                             f"'position.K*', 'aa.*'; labels look like {labels[0]!r}, {labels[-1]!r})")
        idx += hit
    return sorted(set(idx))


def linearise(x_h, cs_h, sc, pp, cp, *, freeze: Sequence[str] = (), eps: float = 1e-7,
              n_top: int = 4, template_cs=None) -> Linearisation:
    """Jacobian of the one-step closed-loop map at (x_h, cs_h) (module doc), and its modes.

    ``cp``/``pp`` may differ from the parameters the hold state was simulated with (a gain sweep about
    one operating point): the chain state is then re-initialised with ``cp`` (``template_cs``, default
    ``chain_init(cp, ...)`` as batch.run starts) and the hold's dynamic fields copied into it, so the
    blocks' precomputed constants are those of ``cp``.
    """
    from . import batch
    from ftx8_control import chain as chain_mod
    from ftx8_control.reference import reference

    dt = sc.dt
    t_h = float(x_h.t)
    if template_cs is None:
        _, template_cs = _initial(sc, pp, cp)
    packer = StatePacker(x_h, cs_h, x_h.q)
    x0 = packer.pack(x_h, cs_h)
    ref = reference(t_h, sc)

    def F(vec):
        x, cs = packer.unpack(vec, x_h, template_cs)
        cs, co = chain_mod.chain_step(cs, batch.measure(x), ref, cp, dt)
        xn = plant_mod.step(x, co.w_cmd, pp, dt)
        return packer.pack(xn, cs)

    A = jacobian(F, x0, eps=eps)
    fx = F(x0)
    n = packer.n
    eye = np.eye(n)
    const = [i for i in range(n) if np.max(np.abs(A[i] - eye[i])) < 1e-9]
    frz = _match_freeze(packer.labels, freeze) if freeze else []
    drop = sorted(set(const) | set(frz))
    keep = [i for i in range(n) if i not in set(drop)]
    Ak = A[np.ix_(keep, keep)]
    labels = [packer.labels[i] for i in keep]
    drift = float(np.max(np.abs(fx[keep] - x0[keep]) / np.maximum(1.0, np.abs(x0[keep]))))
    return Linearisation(A=Ak, labels=labels, dt=dt, t_hold=t_h, modes=modes(Ak, dt, labels, n_top),
                         dropped=[packer.labels[i] for i in const if i not in set(frz)],
                         frozen=[packer.labels[i] for i in frz], drift=drift, n_full=n)


def linearise_hold(case: str = "zb", controller: str = "aa", alpha: float | None = None, t_hold: float = 23.0,
                   config_dir=None, *, op_config_dir=None, freeze: Sequence[str] = (),
                   eps: float = 1e-7) -> Linearisation:
    """:func:`hold_state` with ``op_config_dir`` (default ``config_dir``: the operating point), then
    :func:`linearise` with the parameters of ``config_dir``."""
    x_h, cs_h, sc, pp, cp = hold_state(case, controller, alpha, t_hold,
                                       config_dir if op_config_dir is None else op_config_dir)
    if op_config_dir is not None and Path(op_config_dir) != Path(config_dir or ""):
        sc, pp, cp = setup(case, controller, alpha, config_dir)
    return linearise(x_h, cs_h, sc, pp, cp, freeze=freeze, eps=eps)


# ------------------------------------------------------------------------------------- gain sweep
#: |s| below this (1/s; a time constant above 10^4 s, far beyond the 40-s scenario) is a neutral mode:
#: the adaptive laws' parameter manifold (more adapted parameters than the hold constrains)
NEUTRAL_S = 1e-4


def non_neutral(lin: Linearisation) -> list[Mode]:
    """The modes of ``lin`` with |s| >= NEUTRAL_S, least stable first."""
    return [m for m in lin.modes if not abs(m.s) < NEUTRAL_S]


def hold_window(sc, pp) -> tuple[tuple[float, float], tuple[float, float]]:
    """((hover start, T1), (hold start, hold end)) in s: where the map is autonomous (r and s(t) constant)."""
    a = pp.arm
    return (sc.T_approach, a.T1), (a.T1 + a.T_ramp, a.T1 + a.T_ramp + a.T_hold)


def sweep(key: str, values: Sequence, case: str = "zb", controller: str = "aa", alpha: float | None = None,
          t_hold: float = 23.0, config_dir=None, *, work_dir, freeze: Sequence[str] = (), own_hold: bool = False,
          eps: float = 1e-7, progress=None) -> list[tuple[object, Linearisation]]:
    """Linearise the loop for every value of one config key (``ftx8_sim.sweep`` key syntax).

    Each value gets a config copy (``ftx8_sim.study.configs.override_validated`` into ``work_dir/value_<i>``).
    The operating point is the hold state of ``config_dir`` (the nominal run) unless ``own_hold``: a
    gain sweep then asks how the *same* hold responds to other gains, which also works beyond the
    onset, where a simulation of its own would diverge before reaching the hold. (The integrators'
    equilibria do not depend on their gains; with ``own_hold`` each value runs its own scenario.)
    Returns [(value, Linearisation)].
    """
    from .study.configs import override_validated
    from ftx8_sim.scenario import CONFIG_DIR

    base = Path(config_dir) if config_dir is not None else CONFIG_DIR
    work = Path(work_dir)
    dirs = [override_validated(base, work / f"value_{i}", {key: v}) for i, v in enumerate(values)]
    op = None if own_hold else hold_state(case, controller, alpha, t_hold, base)
    out = []
    for i, (v, d) in enumerate(zip(values, dirs)):
        if own_hold:
            x_h, cs_h, sc, pp, cp = hold_state(case, controller, alpha, t_hold, d)
        else:
            x_h, cs_h = op[0], op[1]
            sc, pp, cp = setup(case, controller, alpha, d)
        lin = linearise(x_h, cs_h, sc, pp, cp, freeze=freeze, eps=eps)
        out.append((v, lin))
        if progress is not None:
            progress(i, len(values), v, lin)
    return out


def onset(values: Sequence[float], sigmas: Sequence[float]) -> float | None:
    """The value where max Re s first crosses 0 going up the sweep, by linear interpolation; None if no
    crossing. ``values`` must be increasing."""
    for (v0, s0), (v1, s1) in zip(zip(values, sigmas), zip(values[1:], sigmas[1:])):
        if s0 < 0.0 <= s1:
            return float(v0 + (v1 - v0) * (-s0) / (s1 - s0))
    return None


# --------------------------------------------------------------------------- simulation check
def growth_rate(t, e, t0: float, t1: float, bin_s: float = 1.0) -> float:
    """Exponential growth rate (1/s) of the envelope of ``e`` over [t0, t1): the least-squares slope
    of ln(max |e|) over consecutive bins of ``bin_s`` s (at least 3 bins). > 0: the oscillation grows."""
    t = np.asarray(t, float)
    e = np.abs(np.asarray(e, float))
    if e.ndim > 1:
        e = np.linalg.norm(e, axis=1)
    edges = np.arange(t0, t1 - 0.5 * bin_s + 1e-12, bin_s)
    if len(edges) < 3:
        raise ValueError(f"growth_rate: [{t0}, {t1}) s holds fewer than 3 bins of {bin_s} s")
    mids, logs = [], []
    for a in edges:
        m = (t >= a) & (t < a + bin_s)
        peak = float(np.max(e[m])) if np.any(m) else 0.0
        if not (math.isfinite(peak) and peak > 0.0):
            raise ValueError(f"growth_rate: no finite non-zero samples in [{a}, {a + bin_s}) s")
        mids.append(a + 0.5 * bin_s)
        logs.append(math.log(peak))
    return float(np.polyfit(mids, logs, 1)[0])


def simulated_growth(case: str, controller: str, alpha: float | None, config_dir, window: tuple[float, float],
                     axis: int = 2, bin_s: float = 1.0) -> dict:
    """Run the scenario with the batch runner (``ftx8_sim.batch.run``, logged, up to the window's
    end) and measure the growth rate of the position MRAC tracking error p_n - x_ref,p on ``axis``
    (0, 1, 2 = x, y, z of F_n) over ``window`` (s). Returns {"rate", "peak", "wall_s"}: rate in 1/s
    (comparable with Re s of the linearisation), peak = max |e| in the window (m)."""
    from . import batch

    t0, t1 = window
    rec, log = batch.run(case, controller, alpha, log=True, config_dir=config_dir, t_end=float(t1))
    t = log["t"]
    e = log["p_n"][:, axis] - log["x_ref_p"][:, axis, 0]
    m = (t >= t0) & (t < t1)
    peak = float(np.max(np.abs(e[m]))) if np.all(np.isfinite(e[m])) else float("inf")
    return {"rate": growth_rate(t, e, t0, t1, bin_s), "peak": peak, "wall_s": rec["wall_s"]}


def perturbed_growth(x_h, cs_h, sc, pp, cp, *, duration: float, dp_n=(0.0, 0.0, 1e-3), axis: int = 2,
                     settle: float = 2.0, bin_s: float = 1.0) -> dict:
    """Nonlinear check of a hold's stability with parameters ``cp``/``pp``: start from the hold state
    (x_h, cs_h: e.g. the nominal run's, re-initialised with ``cp`` as in :func:`linearise`), displace
    the vehicle by ``dp_n`` (m), run ``duration`` s of the hold through chain_step and plant.step (the
    batch runner's steps, reference r(t_h), arm offset s(t) as the scenario gives it), and fit the growth
    rate (1/s) of the tracking error p_n - x_ref,p on ``axis`` after ``settle`` s. The batch run itself
    cannot test a hold whose gains make the hover before contact unstable: it diverges before T1.
    Returns {"rate", "peak"}."""
    from . import batch
    from ftx8_control import chain as chain_mod
    from ftx8_control.reference import reference

    dt = sc.dt
    t_h = float(x_h.t)
    (_, _), (c0, c1) = hold_window(sc, pp)
    if not (c0 <= t_h and t_h + duration <= c1 + 1e-9):
        raise ValueError(f"perturbed_growth: [{t_h}, {t_h + duration}] s must lie in the hold [{c0}, {c1}] s")
    _, template = _initial(sc, pp, cp)
    packer = StatePacker(x_h, cs_h, x_h.q)
    x, cs = packer.unpack(packer.pack(x_h, cs_h), x_h, template)
    x = flat.replace(x, p_n=np.asarray(x.p_n, float) + np.asarray(dp_n, float))
    n = int(round(duration / dt))
    k0 = int(round(t_h / dt))
    ts, es = [], []
    for k in range(n):
        t = (k0 + k) * dt
        cs, co = chain_mod.chain_step(cs, batch.measure(x), reference(t, sc), cp, dt)
        ts.append(t)
        es.append(float(x.p_n[axis]) - float(co.x_ref_p[axis, 0]))
        x = plant_mod.step(x, co.w_cmd, pp, dt)
    ts, es = np.array(ts), np.array(es)
    return {"rate": growth_rate(ts, es, t_h + settle, t_h + duration, bin_s),
            "peak": float(np.max(np.abs(es[ts >= t_h + settle])))}


# -- reports (scripts/stability.py) ------------------------------------------------------------
def format_mode(m) -> str:
    """One row of MODE_HEAD's table."""
    top = ", ".join(f"{lab} {share:.2f}" for lab, share in m.top[:3])
    return (f"| {m.s.real:+9.4f} | {m.s.imag:8.3f} | {m.freq_hz:6.3f} | {m.zeta:+6.3f} | "
            f"{abs(m.z):.7f} | {top} |")


MODE_HEAD = ("| Re s (1/s) | Im s (rad/s) | f (Hz) | zeta | abs(z) | largest participation |\n"
             "|---|---|---|---|---|---|")


def mode_dict(m) -> dict:
    """A mode for JSON."""
    return {"s_re": m.s.real, "s_im": m.s.imag, "freq_hz": m.freq_hz, "zeta": m.zeta,
            "z_abs": abs(m.z), "top": [list(t) for t in m.top]}


def print_modes(lin, n_modes: int) -> None:
    """The state's size, max Re s and the table of the least stable non-neutral modes (scripts/stability.py)."""
    nn = non_neutral(lin)
    n_unst = sum(1 for m in nn if m.sigma > 0)
    print(f"state: {lin.n_full} coordinates, {len(lin.dropped)} constant at this point, {len(lin.frozen)} frozen, "
          f"{len(lin.labels)} kept; {len(lin.modes) - len(nn)} neutral modes (abs(s) < {NEUTRAL_S:g} 1/s); "
          f"drift max abs(F(x_h) - x_h) = {lin.drift:.2e} per step (relative)")
    print(f"max Re s = {lin.max_sigma:+.4f} 1/s; {n_unst} unstable non-neutral mode(s)\n")
    print(MODE_HEAD)
    for m in nn[:n_modes]:
        print(format_mode(m))
    osc = lin.dominant_oscillatory()
    print(f"\ndominant oscillatory mode: Re s {osc.sigma:+.4f} 1/s, {osc.freq_hz:.3f} Hz, zeta {osc.zeta:.3f} "
          f"({', '.join(lab for lab, _ in osc.top[:3])})")


def print_sweep(key: str, runs, sims=None, perts=None) -> list[dict]:
    """Per swept value: max Re s, the least stable and the dominant oscillatory mode (and the simulated /
    perturbed-hold growth rates); the onsets where the values are numbers; the rows for the JSON."""
    name = key.split(".")[-1]
    sim_h = (" simulated growth (1/s) | peak error (mm) |" if sims else "") + \
        (" perturbed-hold growth (1/s) |" if perts else "")
    print(f"\n| {name} | max Re s (1/s) | least stable mode: f (Hz), zeta, states | dominant oscillatory: "
          f"Re s, f (Hz), zeta, states |{sim_h}\n|---|---|---|---|" + ("---|---|" if sims else "")
          + ("---|" if perts else ""))
    rows = []
    for i, (v, lin) in enumerate(runs):
        nn = non_neutral(lin)
        m0 = nn[0]
        osc = lin.dominant_oscillatory()
        st0 = ", ".join(lab for lab, _ in m0.top[:2])
        sto = ", ".join(lab for lab, _ in osc.top[:2])
        print(f"| {v} | {lin.max_sigma:+.4f} | {m0.freq_hz:.3f}, {m0.zeta:+.3f}, {st0} | "
              f"{osc.sigma:+.4f}, {osc.freq_hz:.3f}, {osc.zeta:+.3f}, {sto} |"
              + (f" {sims[i]['rate']:+.4f} | {sims[i]['peak'] * 1e3:.3g} |" if sims else "")
              + (f" {perts[i]['rate']:+.4f} |" if perts else ""))
        rows.append({"value": v, "max_re_s": lin.max_sigma, "least_stable": mode_dict(m0),
                     "dominant_oscillatory": mode_dict(osc), **({"sim": sims[i]} if sims else {}),
                     **({"perturbed": perts[i]} if perts else {})})
    nums = [(v, lin.max_sigma) for v, lin in runs if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if len(nums) == len(runs) and len(nums) >= 2 and all(a[0] < b[0] for a, b in zip(nums, nums[1:])):
        _print_onsets(name, nums, sims, perts)
    return rows


def _print_onsets(name: str, nums, sims=None, perts=None) -> None:
    """The predicted onset (max Re s = 0) of increasing numeric values, beside the simulated and
    perturbed-hold ones (growth rate = 0) and their ratios."""
    on = onset([v for v, _ in nums], [s for _, s in nums])
    print("\npredicted onset (max Re s = 0): " + (f"{name} = {on:.4g}" if on is not None else
                                                    "no crossing in the swept range"))
    if sims:
        so = onset([v for v, _ in nums], [g["rate"] for g in sims])
        print("simulated onset (growth rate = 0): " + (f"{name} = {so:.4g}" if so is not None else
                                                       "no crossing in the swept range"))
        if on is not None and so is not None:
            print(f"predicted / simulated = {on / so:.3f}")
    if perts:
        po = onset([v for v, _ in nums], [g["rate"] for g in perts])
        print("perturbed-hold onset (growth rate = 0): " + (f"{name} = {po:.4g}" if po is not None else
                                                             "no crossing in the swept range"))
        if on is not None and po is not None:
            print(f"predicted / perturbed-hold = {on / po:.3f}")
