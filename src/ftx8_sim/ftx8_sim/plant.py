"""FT-X8 plant: rigid body, eight rotors, contact arm, cantilever beam tip and contact (Sections 2, 4).

State, inputs and parameters are dataclasses and one function advances them, so the batch runner,
the simulator node and the tests call the same code::

    params = load_plant_params("config/vehicle.yaml", "config/sim.yaml", a_b=(0, 1, 0), alpha=1.0,
                               p_T0=(1, 1, -1))
    x = initial_state(params)                       # hover speeds of the real geometry
    x = step(x, w_cmd, params, 1e-3)                 # fixed step, deterministic
    o = outputs(x, params)                           # eta, wrenches, contact force, beam tip, ...

Model (frames: F_n NED, F_b FRD at the CoM; attitude as a unit quaternion inside, ZYX Euler on output):

* Rigid body, eqs. (1)-(3): ``p_n' = R_b^n v_b``,
  ``m (v_b' + omega_b x v_b) = m g R_n^b z_n - C_t v_b + f_b + f_e,b`` and
  ``J omega_b' + omega_b x J omega_b = -C_r omega_b + m_b + tau_e,b``.
* Rotors, eq. (4): ``w_b = G (k_f w^2)`` with G from the real geometry
  (:func:`ftx8_control.vehicle.geometry_effectiveness`: upper rotors at -h_t, lower at +h_b, lower rotors
  at 0.8 effectiveness in thrust and drag torque). Motor lag ``tau w' = w_cmd - w`` (Section 2),
  w_cmd and w held in [w_min, w_max].
* Contact arm (Section 4): ``p_c,n = p_n + R_b^n (r_a,b + s(t) a_b)``,
  ``v_c,n = p_n' + R_b^n (omega_b x r_c,b + s'(t) a_b)``; s(t) from :func:`ftx8_sim.arm.arm_offset`.
* Beam tip (Section 4): ``alpha (M_B xi'' + C_B xi' + K_B xi) = f_T,n``, ``p_T,n = p_T0,n + xi``.
* Contact, eq. (9) with the limits of :mod:`ftx8_sim.contact`; zero for t < T1. The external wrench on
  the vehicle is ``f_e,b = -R_n^b f_T,n`` (the paper's ``-R_b^n f_T,n`` is a slip, paper-notes item 3)
  and ``tau_e,b = r_c,b x f_e,b``. Since a_n = R_b^n a_b, ``f_e,b = -F a_b`` exactly.

Integration (one call of :func:`step` = ``substeps`` equal sub-steps h = dt / substeps):

* motor lag: exact first-order response to the held command; the rotor wrench over the sub-step is
  the exact mean of ``k_f w(t)^2`` along that response (not the start value);
* beam: exact discretisation per axis (:mod:`ftx8_sim.beam`, matrix exponential), stable and exact
  at any step for the 811 Hz axial mode;
* contact: F_k is eq. (9) at the start of the sub-step and F_k+1 eq. (9) at its end, computed
  implicitly from the beam's exact response to the force ramp F_k -> F_k+1 (first-order hold) and
  the vehicle's response to the mean (F_k + F_k+1) / 2 (a scalar monotone equation, solved exactly).
  The beam gets ``+F a_n`` and the vehicle ``-F a_n`` with the same impulse (momentum balance). This
  makes the stiff contact (600 N/m on the 0.02 kg tip, 175 rad/s) an implicit, energy-consistent
  coupling (an explicit force feeds energy into the contact mode at 1 ms), and the ramp keeps a
  staircase force from ringing the 811 Hz axis;
* rigid body: explicit midpoint (second order) for omega_b and the drag, quaternion update with the
  mean body rate, force rotated with the mean of the start and end attitude, trapezoidal position.

Cost: plain Python floats in the hot path (numpy on 3- and 8-vectors costs ~1 us per operation here),
the rotor matvec unrolled once per parameter set, one array allocation per returned state. Measured
with ``scripts/bench_plant.py`` on the 2-core project machine: about 25 us per 1 ms step in free
flight and 31 us in contact; ``outputs()`` about 18 us.

Bad input: a non-finite or mis-shaped ``w_cmd``, a non-finite state or a bad ``dt`` raises
:class:`PlantInputError` (a ValueError) at entry; nothing non-finite is propagated.
numpy/scipy only; importing this module does not import rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .arm import ArmParams, arm_offset
from .beam import BeamParams, BeamZOH, beam_zoh
from ftx8_interfaces_py.config import ConfigError, load_section, param
from .contact import ContactParams, contact_magnitude
from ftx8_control.rotation import R9_from_quat as _R9, quat_from_euler
from ftx8_control.feasibility import check_vehicle  # can it hover inside the rotor limits? (issue 12)
from ftx8_control.vehicle import VehicleParams, geometry_effectiveness, hover_rotor_speeds

__all__ = ["BeamParams", "ContactParams", "ArmParams", "PlantSection", "PlantParams", "PlantState",
           "PlantOutputs", "PlantInputError", "load_plant_params", "initial_state", "step", "outputs",
           "contact_truth", "arm_offset", "contact_magnitude"]


class PlantInputError(ValueError):
    """A plant input (rotor command, state, dt) is non-finite or mis-shaped."""


@dataclasses.dataclass(frozen=True)
class PlantSection:
    """The ``plant`` section of config/sim.yaml (integration settings)."""

    substeps: int = param("-", "plant sub-steps per call of step(); the scheme is exact/2nd order "
                               "at 1 ms, so 1 is enough (test_plant_beam.py)", ge=1, le=1000)


@dataclasses.dataclass(frozen=True)
class PlantParams:
    """Everything the plant needs: vehicle (Table 1), beam, contact (Table 2), arm (Section 4), scenario.

    ``a_b``, ``alpha`` and ``p_T0`` come from the scenario (Section 4: a_b = y_b or z_b,
    alpha in {0.25, 0.75, 1, 1.25}, p_T0 = [1, 1, -1] m); the beam base is ``p_T0 - L_B x_n``.
    """

    vehicle: VehicleParams = param("-", "vehicle and rotors (config/vehicle.yaml)")
    beam: BeamParams = param("-", "beam tip, unscaled (Table 2)")
    contact: ContactParams = param("-", "contact law and limits (Table 2)")
    arm: ArmParams = param("-", "contact arm and s(t) profile (Section 4)")
    a_b: tuple[float, ...] = param("-", "unit contact-arm axis a_b in F_b", length=3)
    alpha: float = param("-", "beam scale: M_B, C_B, K_B <- alpha (.) (Section 4.1)", gt=0.0)
    p_T0: tuple[float, ...] = param("m", "undeformed beam tip p_T0,n in F_n (Section 4: [1, 1, -1])",
                                    length=3)
    substeps: int = param("-", "plant sub-steps per step() call", ge=1, le=1000, default=1)

    def __post_init__(self):
        for name in ("a_b", "p_T0"):
            v = getattr(self, name)
            try:
                v = tuple(float(x) for x in v)
            except (TypeError, ValueError):
                raise ConfigError(f"{name} = {v!r}: expected a list of 3 numbers") from None
            object.__setattr__(self, name, v)
        object.__setattr__(self, "alpha", float(self.alpha))
        self.validate()
        object.__setattr__(self, "_derived", _Derived(self))

    def __reduce__(self):
        # pickle/copy by the fields only: the derived constants (incl. generated code) are rebuilt
        return (self.__class__, tuple(getattr(self, f.name) for f in dataclasses.fields(self)))

    def validate(self) -> None:
        """Cross-field and scenario checks (also run on direct construction)."""
        for name in ("a_b", "p_T0"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ConfigError(f"{name} = {list(v)!r}: expected 3 finite numbers")
        n = math.sqrt(sum(x * x for x in self.a_b))
        if abs(n - 1.0) > 1e-6:
            raise ConfigError(f"a_b = {list(self.a_b)!r}: must be a unit vector (|a_b| = {n:.6g}, "
                              f"allowed 1 +- 1e-6)")
        if not (math.isfinite(self.alpha) and self.alpha > 0.0):
            raise ConfigError(f"alpha = {self.alpha!r}: must be > 0.0 and finite")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 1 <= self.substeps <= 1000:
            raise ConfigError(f"substeps = {self.substeps!r}: must be an integer in [1, 1000]")
        for name, cls in (("vehicle", VehicleParams), ("beam", BeamParams), ("contact", ContactParams),
                          ("arm", ArmParams)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: expected a {cls.__name__}")

    @property
    def p_0_n(self) -> np.ndarray:
        """Beam base p_0,n = p_T0,n - L_B x_n (Section 4), m."""
        return np.array(self.p_T0) - np.array([self.beam.L_B, 0.0, 0.0])

    @property
    def G(self) -> np.ndarray:
        """Real-geometry effectiveness (6, 8) of eq. (4) used by the plant: w_b = G (k_f w^2)."""
        return self._derived.G.copy()


def _make_rotor_fn(Gk: np.ndarray):
    """Unrolled motor-lag and mean-wrench update for the hot path (numpy on 8 elements costs ~1 us/op).

    ``rotors(w, wc, E, c1x2, c2) -> (w_new, wrench)``: exact lag ``w_new = wc + E (w - wc)`` and the
    rotor wrench ``Gk @ mean(w(t)^2)`` over the sub-step (``Gk = k_f G``, eq. 4) with the mean square
    ``wc (wc + c1x2 d) + c2 d^2``, d = w - wc. Generated once per PlantParams from Gk's exact values
    (zero entries skipped), so it computes the same numbers as the matrix product.
    """
    lines = ["def rotors(w, wc, E, A, B):",
             "    " + ", ".join(f"w{i}" for i in range(8)) + " = w",
             "    " + ", ".join(f"c{i}" for i in range(8)) + " = wc"]
    for i in range(8):
        lines.append(f"    d{i} = w{i} - c{i}")
        lines.append(f"    f{i} = c{i} * (c{i} + A * d{i}) + B * d{i} * d{i}")
    rows = []
    for r in range(6):
        terms = [f"{float(Gk[r, i])!r} * f{i}" for i in range(8) if Gk[r, i] != 0.0]
        rows.append(" + ".join(terms) if terms else "0.0")
    lines.append("    return [" + ", ".join(f"c{i} + E * d{i}" for i in range(8)) + "], (" + ", ".join(rows) + ")")
    ns: dict = {}
    exec(compile("\n".join(lines), "<ftx8_sim.plant rotors>", "exec"), ns)  # noqa: S102 (own code)
    return ns["rotors"]


class _StepCoeffs:
    """Sub-step-dependent constants, computed once per (params, h)."""

    __slots__ = ("h", "E", "c1x2", "c2", "zoh", "hh2m", "hm", "consts")

    def __init__(self, p: PlantParams, h: float):
        vp = p.vehicle
        tau = vp.tau_motor
        self.h = h
        self.E = math.exp(-h / tau)
        # mean over [0, h] of w(t)^2 = (wc + d e^{-t/tau})^2 = wc^2 + 2 wc d c1 + d^2 c2
        self.c1x2 = 2.0 * tau * (1.0 - self.E) / h
        self.c2 = tau * (1.0 - self.E * self.E) / (2.0 * h)
        self.zoh: BeamZOH = beam_zoh(p.beam, p.alpha, h)
        self.hh2m = h * h / (2.0 * vp.mass)
        self.hm = h / vp.mass
        d = p._derived
        z = self.zoh
        # everything step() needs, unpacked in one statement (attribute loads cost ~40 ns each)
        ramp = [(g0 - g1, v0 - v1) for (g0, v0), (g1, v1) in zip(z.gam, z.gam1)]  # share of F at start
        self.consts = (self.E, self.c1x2, self.c2, *z.phi[0], *z.phi[1], *z.phi[2], *ramp[0], *ramp[1],
                       *ramp[2], *z.gam1[0], *z.gam1[1], *z.gam1[2], d.m, d.g, 1.0 / d.m, *d.J,
                       *(1.0 / j for j in d.J), *d.Ct, *d.Cr,
                       *d.a_b, *d.rxa, d.abr, *d.p_T0, d.T1, p.arm, p.contact, d.rotors, 0.5 * h,
                       0.5 * h * h, 0.5 * self.hh2m, 0.5 * self.hm)


class _Derived:
    """Constants of the hot path as plain floats (computed once per PlantParams)."""

    def __init__(self, p: PlantParams):
        vp = p.vehicle
        self.G = geometry_effectiveness(vp)
        self.Gk = self.G * vp.k_f
        self.m, self.g = vp.mass, vp.g
        self.J = tuple(vp.J)
        self.Ct = tuple(vp.C_t)
        self.Cr = tuple(vp.C_r)
        self.w_min, self.w_max = vp.w_min, vp.w_max
        self.a_b = p.a_b
        ra = p.arm.r_a_b
        ab = p.a_b
        self.r_a_b = tuple(ra)
        self.abr = sum(x * y for x, y in zip(ab, ra))  # a_b . r_a,b
        # r_a,b x a_b: tau_e,b = r_c,b x (-F a_b) = -F (r_a,b x a_b), since a_b x a_b = 0
        self.rxa = (ra[1] * ab[2] - ra[2] * ab[1], ra[2] * ab[0] - ra[0] * ab[2], ra[0] * ab[1] - ra[1] * ab[0])
        self.p_T0 = p.p_T0
        self.T1 = p.arm.T1
        self.rotors = _make_rotor_fn(self.Gk)
        self.last_R = None  # (q, R) of the last state step() returned; a pure cache (see step)
        self._cache: dict[float, _StepCoeffs] = {}

    def coeffs(self, p: PlantParams, h: float) -> _StepCoeffs:
        c = self._cache.get(h)
        if c is None:
            c = self._cache[h] = _StepCoeffs(p, h)
        return c


@dataclasses.dataclass(slots=True)
class PlantState:
    """Plant state at time t (SI units).

    p_n (3,) position in F_n; v_b (3,) velocity in F_b; q (4,) unit quaternion (w, x, y, z), body to
    NED; omega_b (3,) body rates; w (8,) actual rotor speeds (rad/s); xi, xi_dot (3,) beam-tip
    deformation and rate in F_n.
    """

    t: float
    p_n: np.ndarray
    v_b: np.ndarray
    q: np.ndarray
    omega_b: np.ndarray
    w: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray


@dataclasses.dataclass(slots=True)
class PlantOutputs:
    """Everything observable of the plant at the state's time (SI units, frames in the names).

    eta = (phi, theta, psi) ZYX Euler angles; R_nb = R_b^n (body to NED); w_b (6,) rotor wrench of
    the actual speeds through the real geometry, eq. (4); f_T_n (3,) contact force on the beam tip,
    eq. (9), zero for t < T1; w_e_b (6,) external wrench on the vehicle in F_b
    (-R_n^b f_T,n, r_c,b x that); delta (m) and delta_dot (m/s) the penetration and its rate as the
    paper defines them (geometric, unsaturated, reported also before T1); s, s_dot the arm offset;
    a_n (3,) the arm axis in F_n; p_c_n (3,) the arm tip; xi, xi_dot (3,) beam-tip deformation.
    """

    t: float
    p_n: np.ndarray
    v_n: np.ndarray
    v_b: np.ndarray
    eta: np.ndarray
    R_nb: np.ndarray
    omega_b: np.ndarray
    w: np.ndarray
    w_b: np.ndarray
    f_T_n: np.ndarray
    w_e_b: np.ndarray
    delta: float
    delta_dot: float
    s: float
    s_dot: float
    a_n: np.ndarray
    p_c_n: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray


def load_plant_params(vehicle_yaml, sim_yaml, *, a_b, alpha, p_T0) -> PlantParams:
    """Load vehicle.yaml (``/**: vehicle``) and sim.yaml (``ftx8_sim: beam, contact, arm, plant``) strictly.

    ``a_b``, ``alpha``, ``p_T0`` come from the scenario; an invalid one raises ConfigError naming it.
    """
    vp = check_vehicle(load_section(vehicle_yaml, VehicleParams, "vehicle"), where=vehicle_yaml)  # can it hover?
    beam = load_section(sim_yaml, BeamParams, "beam", node="ftx8_sim")
    contact = load_section(sim_yaml, ContactParams, "contact", node="ftx8_sim")
    arm = load_section(sim_yaml, ArmParams, "arm", node="ftx8_sim")
    sect = load_section(sim_yaml, PlantSection, "plant", node="ftx8_sim")
    try:
        return PlantParams(vehicle=vp, beam=beam, contact=contact, arm=arm, a_b=a_b, alpha=alpha,
                           p_T0=p_T0, substeps=sect.substeps)
    except ConfigError as exc:
        raise ConfigError(f"scenario: {exc}") from None


def _vec(x, n: int, name: str) -> list:
    try:
        v = x.tolist()
    except AttributeError:
        v = [float(e) for e in x]
    if len(v) != n:
        raise PlantInputError(f"{name}: expected {n} values, got {len(v)}")
    return v


def initial_state(params: PlantParams, p_n0=(0.0, 0.0, 0.0), psi0: float = 0.0, w0=None) -> PlantState:
    """State at t = 0, at rest at ``p_n0`` with yaw ``psi0`` (rad), level, beam undeformed.

    ``w0`` None: the hover rotor speeds of the real geometry (zero net wrench with gravity,
    :func:`ftx8_control.vehicle.hover_rotor_speeds`); otherwise 8 speeds within [w_min, w_max].
    """
    vp = params.vehicle
    p = np.array(_vec(p_n0, 3, "p_n0"), dtype=float)
    if not (np.all(np.isfinite(p)) and math.isfinite(psi0)):
        raise PlantInputError(f"initial_state: p_n0 = {p_n0!r}, psi0 = {psi0!r} must be finite")
    if w0 is None:
        w = hover_rotor_speeds(vp, params._derived.G)
    else:
        w = np.array(_vec(w0, 8, "w0"), dtype=float)
    if not (np.all(np.isfinite(w)) and np.all(w >= vp.w_min) and np.all(w <= vp.w_max)):
        raise PlantInputError(f"initial_state: w0 = {w!r} must lie in [w_min, w_max] = "
                              f"[{vp.w_min}, {vp.w_max}] rad/s")
    return PlantState(t=0.0, p_n=p, v_b=np.zeros(3), q=quat_from_euler(0.0, 0.0, float(psi0)),
                      omega_b=np.zeros(3), w=w.copy(), xi=np.zeros(3), xi_dot=np.zeros(3))


def _solve_end_force(P0: float, D1: float, R0: float, E1: float, cp: ContactParams) -> float:
    """Contact force F1 at the end of a sub-step, implicit: ``F1 = g(P0 + D1 F1, R0 + E1 F1)``.

    g is eq. (9) with limits (:func:`contact_magnitude`); P0, R0 are the end-of-step penetration and
    rate without F1 and D1, E1 <= 0 their sensitivities to it (beam and vehicle give way). g is then
    non-increasing in F1, so the residual F1 - g is strictly increasing: one root, found exactly by
    checking the linear pieces of g (bisection only when the root sits at g's jump at delta = 0+).
    """
    if contact_magnitude(P0, R0, cp) == 0.0:  # g is largest at F1 = 0
        return 0.0
    k, b, dmax, Fmax = cp.k_c, cp.b_c, cp.delta_max, cp.F_max_c
    F1 = (k * P0 + b * R0) / (1.0 - k * D1 - b * E1)  # spring unsaturated, force within limits
    if 0.0 <= F1 <= Fmax and 0.0 < P0 + D1 * F1 <= dmax:
        return F1
    F1 = (k * dmax + b * R0) / (1.0 - b * E1)  # penetration saturated at delta_max
    if 0.0 <= F1 <= Fmax and P0 + D1 * F1 > dmax:
        return F1
    if contact_magnitude(P0 + D1 * Fmax, R0 + E1 * Fmax, cp) >= Fmax:  # total clamped at F_max,c
        return Fmax
    lo, hi = 0.0, Fmax
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid - contact_magnitude(P0 + D1 * mid, R0 + E1 * mid, cp) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def _R9_cached(d, qw: float, qx: float, qy: float, qz: float) -> tuple:
    """:func:`_R9`, reusing the R that step() stored for the quaternion it returned (same floats)."""
    last = d.last_R
    if last is not None and last[0] == (qw, qx, qy, qz):
        return last[1]
    return _R9(qw, qx, qy, qz)


def step(state: PlantState, w_cmd, params: PlantParams, dt: float) -> PlantState:
    """Advance the plant by ``dt`` (s) with rotor speed command ``w_cmd`` (8,) rad/s held over dt.

    Fixed-step and deterministic (no randomness, no state outside the arguments; sub-steps
    ``params.substeps``). w_cmd is clamped to [w_min, w_max]. The clock stays on the dt grid: when
    ``state.t`` is k dt, the new time is exactly (k + 1) dt. See the module docstring for the scheme.
    """
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise PlantInputError(f"step: dt = {dt!r} must be a finite number > 0") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise PlantInputError(f"step: dt = {dt!r} must be a finite number > 0")
    d: _Derived = params._derived
    try:  # fast path: arrays of the right length
        wc = w_cmd.tolist()
        t = float(state.t)
        px, py, pz = state.p_n.tolist()
        vx, vy, vz = state.v_b.tolist()
        qw, qx, qy, qz = state.q.tolist()
        ox, oy, oz = state.omega_b.tolist()
        w = state.w.tolist()
        x0, x1, x2 = state.xi.tolist()
        u0, u1, u2 = state.xi_dot.tolist()
        if len(wc) != 8 or len(w) != 8:
            raise ValueError
    except (AttributeError, ValueError, TypeError):  # sequences, or a wrong length: clear message
        wc = _vec(w_cmd, 8, "w_cmd")
        t = float(state.t)
        px, py, pz = _vec(state.p_n, 3, "p_n")
        vx, vy, vz = _vec(state.v_b, 3, "v_b")
        qw, qx, qy, qz = _vec(state.q, 4, "q")
        ox, oy, oz = _vec(state.omega_b, 3, "omega_b")
        w = _vec(state.w, 8, "w")
        x0, x1, x2 = _vec(state.xi, 3, "xi")
        u0, u1, u2 = _vec(state.xi_dot, 3, "xi_dot")
    if not math.isfinite(t + px + py + pz + vx + vy + vz + qw + qx + qy + qz + ox + oy + oz + x0 + x1 + x2
                         + u0 + u1 + u2 + sum(w) + sum(wc)):  # one test for all (any NaN/Inf spoils the sum)
        if not math.isfinite(sum(wc)):
            raise PlantInputError(f"step: w_cmd = {wc!r} contains NaN or Inf")
        raise PlantInputError(f"step: state contains NaN or Inf: {state!r}")
    lo, hi = d.w_min, d.w_max
    if min(wc) < lo or max(wc) > hi:
        wc = [lo if x < lo else (hi if x > hi else x) for x in wc]
    if min(w) < lo or max(w) > hi:
        w = [lo if x < lo else (hi if x > hi else x) for x in w]

    n = params.substeps
    h = dt / n
    c = d.coeffs(params, h)
    (E, c1x2, c2, P00, P01, P02, P03, P10, P11, P12, P13, P20, P21, P22, P23, Q00, Q01, Q10, Q11, Q20,
     Q21, H00, H01, H10, H11, H20, H21, m, g, im, Jx, Jy, Jz, iJx, iJy, iJz, ctx, cty, ctz, crx, cry, crz,
     abx, aby, abz, sx, sy, sz, abr, pTx, pTy, pTz, T1, arm, cp, rotors, h2, hh2, hh4m, h2m) = c.consts

    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _R9_cached(d, qw, qx, qy, qz)

    for i_sub in range(n):
        if i_sub:  # attitude at the start of the sub-step: R = R_b^n(q), from the previous sub-step
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = s00, s01, s02, s10, s11, s12, s20, s21, s22

        # --- motors (exact first-order lag) and the mean rotor wrench over the sub-step, eq. (4)
        w, (fbx, fby, fbz, mbx, mby, mbz) = rotors(w, wc, E, c1x2, c2)

        # --- contact along a_n = R a_b, eq. (9): force F0 at the start, F1 (implicit) at the end
        anx = r00 * abx + r01 * aby + r02 * abz
        any_ = r10 * abx + r11 * aby + r12 * abz
        anz = r20 * abx + r21 * aby + r22 * abz
        xf0, uf0 = P00 * x0 + P01 * u0, P02 * x0 + P03 * u0  # free beam response
        xf1, uf1 = P10 * x1 + P11 * u1, P12 * x1 + P13 * u1
        xf2, uf2 = P20 * x2 + P21 * u2, P22 * x2 + P23 * u2
        t_end = t + h
        if t_end <= T1:
            Fm = 0.0
            x0, u0, x1, u1, x2, u2 = xf0, uf0, xf1, uf1, xf2, uf2
        else:
            va = abx * vx + aby * vy + abz * vz + ox * sx + oy * sy + oz * sz  # a_n . (v_c,n - s' a_n)
            dpa = anx * (px - pTx) + any_ * (py - pTy) + anz * (pz - pTz) + abr  # a_n . (p_c - p_T0 - s a_n)
            if t >= T1:
                s0, sd0 = arm_offset(t, arm)
                F0 = contact_magnitude(dpa + s0 - (anx * x0 + any_ * x1 + anz * x2),
                                       va + sd0 - (anx * u0 + any_ * u1 + anz * u2), cp)
            else:
                F0 = 0.0
            s1, sd1 = arm_offset(t_end, arm)
            a2x, a2y, a2z = anx * anx, any_ * any_, anz * anz
            # vehicle acceleration along a_n without the contact force (a_n . R x = a_b . x)
            acc = g * anz + (abx * (fbx - ctx * vx) + aby * (fby - cty * vy) + abz * (fbz - ctz * vz)) * im
            # end-of-sub-step penetration P0 + D1 F1 and rate R0 + E1 F1: the beam sees the force ramp
            # F0 -> F1 (first-order hold), the vehicle its mean (F0 + F1) / 2
            P0 = (dpa + s1 + h * (abx * vx + aby * vy + abz * vz) + hh2 * acc - hh4m * F0
                  - (anx * xf0 + any_ * xf1 + anz * xf2)
                  - F0 * (a2x * Q00 + a2y * Q10 + a2z * Q20))
            R0 = (va + sd1 + h * acc - h2m * F0 - (anx * uf0 + any_ * uf1 + anz * uf2)
                  - F0 * (a2x * Q01 + a2y * Q11 + a2z * Q21))
            D1 = -(a2x * H00 + a2y * H10 + a2z * H20) - hh4m
            E1 = -(a2x * H01 + a2y * H11 + a2z * H21) - h2m
            F1 = _solve_end_force(P0, D1, R0, E1, cp)
            Fm = 0.5 * (F0 + F1)
            # --- beam tip: exact step with f_T,n = a_n (F0 -> F1) over the sub-step
            f0x, f0y, f0z = F0 * anx, F0 * any_, F0 * anz
            f1x, f1y, f1z = F1 * anx, F1 * any_, F1 * anz
            x0, u0 = xf0 + Q00 * f0x + H00 * f1x, uf0 + Q01 * f0x + H01 * f1x
            x1, u1 = xf1 + Q10 * f0y + H10 * f1y, uf1 + Q11 * f0y + H11 * f1y
            x2, u2 = xf2 + Q20 * f0z + H20 * f1z, uf2 + Q21 * f0z + H21 * f1z

        # --- vehicle: body force/moment without drag; f_e,b = -Fm a_b, tau_e,b = -Fm (r_a,b x a_b)
        Fx, Fy, Fz = fbx - Fm * abx, fby - Fm * aby, fbz - Fm * abz
        Mx, My, Mz = mbx - Fm * sx, mby - Fm * sy, mbz - Fm * sz
        # rotation, eq. (3): explicit midpoint
        mx_ = ox + h2 * (Mx - crx * ox - (Jz - Jy) * oy * oz) * iJx
        my_ = oy + h2 * (My - cry * oy - (Jx - Jz) * oz * ox) * iJy
        mz_ = oz + h2 * (Mz - crz * oz - (Jy - Jx) * ox * oy) * iJz
        nox = ox + h * (Mx - crx * mx_ - (Jz - Jy) * my_ * mz_) * iJx
        noy = oy + h * (My - cry * my_ - (Jx - Jz) * mz_ * mx_) * iJy
        noz = oz + h * (Mz - crz * mz_ - (Jy - Jx) * mx_ * my_) * iJz
        # attitude: q <- q (x) exp(theta / 2), theta = h (omega + omega+) / 2
        tx, ty, tz = h2 * (ox + nox), h2 * (oy + noy), h2 * (oz + noz)
        ang = math.sqrt(tx * tx + ty * ty + tz * tz)
        if ang < 1e-9:
            cw, sk = 1.0 - ang * ang / 8.0, 0.5
        else:
            cw, sk = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
        dx, dy, dz = sk * tx, sk * ty, sk * tz
        nqw = qw * cw - qx * dx - qy * dy - qz * dz
        nqx = qw * dx + qx * cw + qy * dz - qz * dy
        nqy = qw * dy - qx * dz + qy * cw + qz * dx
        nqz = qw * dz + qx * dy - qy * dx + qz * cw
        inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        qw, qx, qy, qz = nqw * inv, nqx * inv, nqy * inv, nqz * inv
        s00, s01, s02, s10, s11, s12, s20, s21, s22 = _R9(qw, qx, qy, qz)
        # translation, eqs. (1)-(2): drag at the midpoint body velocity (explicit midpoint in F_b)
        bx = vx + h2 * ((Fx - ctx * vx) * im + g * r20 - (oy * vz - oz * vy))
        by = vy + h2 * ((Fy - cty * vy) * im + g * r21 - (oz * vx - ox * vz))
        bz = vz + h2 * ((Fz - ctz * vz) * im + g * r22 - (ox * vy - oy * vx))
        Fx, Fy, Fz = Fx - ctx * bx, Fy - cty * by, Fz - ctz * bz
        hm2 = h2 * im  # h * mean(R, R+) F / m
        ax = hm2 * ((r00 + s00) * Fx + (r01 + s01) * Fy + (r02 + s02) * Fz)
        ay = hm2 * ((r10 + s10) * Fx + (r11 + s11) * Fy + (r12 + s12) * Fz)
        az = hm2 * ((r20 + s20) * Fx + (r21 + s21) * Fy + (r22 + s22) * Fz) + h * g
        vnx = r00 * vx + r01 * vy + r02 * vz
        vny = r10 * vx + r11 * vy + r12 * vz
        vnz = r20 * vx + r21 * vy + r22 * vz
        px += h * vnx + h2 * ax
        py += h * vny + h2 * ay
        pz += h * vnz + h2 * az
        vnx, vny, vnz = vnx + ax, vny + ay, vnz + az
        vx = s00 * vnx + s10 * vny + s20 * vnz  # v_b+ = R+^T v_n+
        vy = s01 * vnx + s11 * vny + s21 * vnz
        vz = s02 * vnx + s12 * vny + s22 * vnz
        ox, oy, oz = nox, noy, noz
        t = t_end

    # keep the clock on the dt grid (t = k dt exactly when it started there)
    k = round(float(state.t) / dt)
    t = (k + 1) * dt if abs(float(state.t) - k * dt) <= 1e-9 * max(1.0, abs(state.t)) else float(state.t) + dt
    d.last_R = ((qw, qx, qy, qz), (s00, s01, s02, s10, s11, s12, s20, s21, s22))
    buf = np.array([px, py, pz, vx, vy, vz, qw, qx, qy, qz, ox, oy, oz, *w, x0, x1, x2, u0, u1, u2])
    return PlantState(t, buf[0:3], buf[3:6], buf[6:10], buf[10:13], buf[13:21], buf[21:24], buf[24:27])


def outputs(state: PlantState, params: PlantParams) -> PlantOutputs:
    """Observable quantities of ``state`` (see :class:`PlantOutputs`); contact force by eq. (9)."""
    d: _Derived = params._derived
    t = float(state.t)
    try:
        px, py, pz = state.p_n.tolist()
        vx, vy, vz = state.v_b.tolist()
        qw, qx, qy, qz = state.q.tolist()
        ox, oy, oz = state.omega_b.tolist()
        w = state.w.tolist()
        x0, x1, x2 = state.xi.tolist()
        u0, u1, u2 = state.xi_dot.tolist()
        if len(w) != 8:
            raise ValueError
    except (AttributeError, ValueError, TypeError):
        px, py, pz = _vec(state.p_n, 3, "p_n")
        vx, vy, vz = _vec(state.v_b, 3, "v_b")
        qw, qx, qy, qz = _vec(state.q, 4, "q")
        ox, oy, oz = _vec(state.omega_b, 3, "omega_b")
        w = _vec(state.w, 8, "w")
        x0, x1, x2 = _vec(state.xi, 3, "xi")
        u0, u1, u2 = _vec(state.xi_dot, 3, "xi_dot")
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _R9_cached(d, qw, qx, qy, qz)
    theta = -math.asin(max(-1.0, min(1.0, r20)))
    phi = math.atan2(r21, r22)
    psi = math.atan2(r10, r00)
    abx, aby, abz = d.a_b
    rax, ray, raz = d.r_a_b
    sx, sy, sz = d.rxa
    anx = r00 * abx + r01 * aby + r02 * abz
    any_ = r10 * abx + r11 * aby + r12 * abz
    anz = r20 * abx + r21 * aby + r22 * abz
    s, sd = arm_offset(t, params.arm)
    rcx, rcy, rcz = rax + s * abx, ray + s * aby, raz + s * abz
    pcx = px + r00 * rcx + r01 * rcy + r02 * rcz
    pcy = py + r10 * rcx + r11 * rcy + r12 * rcz
    pcz = pz + r20 * rcx + r21 * rcy + r22 * rcz
    pTx, pTy, pTz = d.p_T0
    pen = anx * (pcx - pTx - x0) + any_ * (pcy - pTy - x1) + anz * (pcz - pTz - x2)
    rate = (abx * vx + aby * vy + abz * vz + ox * sx + oy * sy + oz * sz + sd
            - (anx * u0 + any_ * u1 + anz * u2))
    F = contact_magnitude(pen, rate, params.contact) if t >= d.T1 else 0.0
    delta = pen if pen > 0.0 else 0.0
    delta_dot = rate if pen > 0.0 else 0.0
    buf = np.array([
        px, py, pz,
        r00 * vx + r01 * vy + r02 * vz, r10 * vx + r11 * vy + r12 * vz, r20 * vx + r21 * vy + r22 * vz,
        vx, vy, vz, phi, theta, psi,
        r00, r01, r02, r10, r11, r12, r20, r21, r22,
        ox, oy, oz,
        F * anx, F * any_, F * anz,
        -F * abx, -F * aby, -F * abz, -F * sx, -F * sy, -F * sz,
        anx, any_, anz, pcx, pcy, pcz, x0, x1, x2, u0, u1, u2, *w, *d.rotors(w, w, 0.0, 0.0, 0.0)[1]])
    # positional, in field order: t p_n v_n v_b eta R_nb omega_b w w_b f_T_n w_e_b delta delta_dot s s_dot
    # a_n p_c_n xi xi_dot (w_b by the same unrolled eq. (4) as step(), with w held: mean of w^2 = w^2)
    return PlantOutputs(t, buf[0:3], buf[3:6], buf[6:9], buf[9:12], buf[12:21].reshape(3, 3), buf[21:24],
                        buf[45:53], buf[53:59], buf[24:27], buf[27:33], delta, delta_dot, s, sd,
                        buf[33:36], buf[36:39], buf[39:42], buf[42:45])


def contact_truth(state: PlantState, params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """``(f_T_n, a_n)`` of :func:`outputs` alone, for loops that need only the contact truth per step.

    Same numbers as ``outputs(state, params).f_T_n`` and ``.a_n`` at a fraction of the cost (the batch
    metrics need p_n and xi, which are state fields, plus these two).
    """
    d: _Derived = params._derived
    t = float(state.t)
    px, py, pz = _vec(state.p_n, 3, "p_n")
    vx, vy, vz = _vec(state.v_b, 3, "v_b")
    qw, qx, qy, qz = _vec(state.q, 4, "q")
    ox, oy, oz = _vec(state.omega_b, 3, "omega_b")
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _R9_cached(d, qw, qx, qy, qz)
    abx, aby, abz = d.a_b
    anx = r00 * abx + r01 * aby + r02 * abz
    any_ = r10 * abx + r11 * aby + r12 * abz
    anz = r20 * abx + r21 * aby + r22 * abz
    F = 0.0
    if t >= d.T1:
        x0, x1, x2 = _vec(state.xi, 3, "xi")
        u0, u1, u2 = _vec(state.xi_dot, 3, "xi_dot")
        sx, sy, sz = d.rxa
        pTx, pTy, pTz = d.p_T0
        s, sd = arm_offset(t, params.arm)
        pen = anx * (px - pTx - x0) + any_ * (py - pTy - x1) + anz * (pz - pTz - x2) + d.abr + s
        rate = (abx * vx + aby * vy + abz * vz + ox * sx + oy * sy + oz * sz + sd
                - (anx * u0 + any_ * u1 + anz * u2))
        F = contact_magnitude(pen, rate, params.contact)
    buf = np.array([F * anx, F * any_, F * anz, anx, any_, anz])
    return buf[0:3], buf[3:6]
