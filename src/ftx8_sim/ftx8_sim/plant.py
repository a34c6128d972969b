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
  the vehicle is ``f_e,b = -R_n^b f_T,n`` (the paper's ``-R_b^n f_T,n`` is a slip, docs/paper-notes.md, note 3)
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

Compiled (numba, :mod:`ftx8_control.jit`): :func:`step` and :func:`outputs` are thin Python shells
over :func:`plant_step_kernel` and :func:`plant_outputs_kernel`, which the fused batch loop
(``ftx8_sim.batch``) calls directly; one contact geometry (:func:`_arm_geometry`) serves the step,
the outputs and the contact truth. Figures: ``scripts/bench/bench_plant.py`` (docs/benchmarks.md).

Bad input: a non-finite or mis-shaped ``w_cmd``, a non-finite state or a bad ``dt`` raises
:class:`PlantInputError` (a ValueError) at entry; nothing non-finite is propagated.
numpy/scipy/numba only; importing this module does not import rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .arm import ArmParams, arm_offset, arm_profile
from .beam import BeamParams, BeamZOH, beam_zoh
from ftx8_interfaces_py.config import ConfigError, load_section, param
from .contact import ContactParams, contact_law, contact_magnitude
from ftx8_control.flat import flat_fields, pack
from ftx8_control.jit import njit
from ftx8_control.rotation import R9_from_quat, quat_from_euler
from ftx8_control.feasibility import check_vehicle  # can it hover inside the rotor limits?
from ftx8_control.vehicle import VehicleParams, geometry_effectiveness, hover_rotor_speeds

__all__ = ["BeamParams", "ContactParams", "ArmParams", "PlantSection", "PlantParams", "PlantState",
           "PlantOutputs", "PlantInputError", "load_plant_params", "initial_state", "make_state", "step", "outputs",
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


# ---- constants of the compiled step: one float64 vector K (indices below), beam rows, rotor matrix
(_E, _C1X2, _C2, _M, _G, _IM, _H, _H2, _HH2, _HH4M, _H2M, _T1, _TRAMP, _THOLD, _SSTAR, _KC, _BC,
 _DMAX, _FMAX, _WMIN, _WMAX, _ABR, _NSUB) = range(23)
_J, _IJ, _CT, _CR, _AB, _RXA, _PT0, _RA = (23 + 3 * i for i in range(8))
_NK = 47


class _StepCoeffs:
    """Sub-step-dependent constants, computed once per (params, h): ``K`` (scalars and 3-vectors
    at the ``_*`` indices), ``B`` (3, 8) beam rows [Phi00 Phi01 Phi10 Phi11, Q0 Q1, H0 H1] (Q: the
    share of the start force of the ramp, H: of its end force) and ``Gk`` (6, 8) = k_f G of eq. (4)."""

    __slots__ = ("h", "E", "c1x2", "c2", "zoh", "K", "B", "Gk")

    def __init__(self, p: PlantParams, h: float):
        vp = p.vehicle
        tau = vp.tau_motor
        self.h = h
        self.E = math.exp(-h / tau)
        # mean over [0, h] of w(t)^2 = (wc + d e^{-t/tau})^2 = wc^2 + 2 wc d c1 + d^2 c2
        self.c1x2 = 2.0 * tau * (1.0 - self.E) / h
        self.c2 = tau * (1.0 - self.E * self.E) / (2.0 * h)
        self.zoh: BeamZOH = beam_zoh(p.beam, p.alpha, h)
        d = p._derived
        z = self.zoh
        hh2m = h * h / (2.0 * vp.mass)
        hm = h / vp.mass
        K = np.zeros(_NK)
        K[[_E, _C1X2, _C2, _M, _G, _IM, _H, _H2, _HH2, _HH4M, _H2M]] = (
            self.E, self.c1x2, self.c2, d.m, d.g, 1.0 / d.m, h, 0.5 * h, 0.5 * h * h, 0.5 * hh2m, 0.5 * hm)
        arm, cp = p.arm, p.contact
        K[[_T1, _TRAMP, _THOLD, _SSTAR, _KC, _BC, _DMAX, _FMAX]] = (
            arm.T1, arm.T_ramp, arm.T_hold, arm.s_star, cp.k_c, cp.b_c, cp.delta_max, cp.F_max_c)
        K[[_WMIN, _WMAX, _ABR, _NSUB]] = (d.w_min, d.w_max, d.abr, p.substeps)
        for i, v in ((_J, d.J), (_IJ, tuple(1.0 / j for j in d.J)), (_CT, d.Ct), (_CR, d.Cr),
                     (_AB, d.a_b), (_RXA, d.rxa), (_PT0, d.p_T0), (_RA, d.r_a_b)):
            K[i:i + 3] = v
        self.K = K
        self.B = np.array([[*z.phi[i], z.gam[i][0] - z.gam1[i][0], z.gam[i][1] - z.gam1[i][1],
                            *z.gam1[i]] for i in range(3)])
        self.Gk = np.ascontiguousarray(d.Gk, dtype=float)


class _Derived:
    """Constants of the plant computed once per PlantParams."""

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
        self._cache: dict[float, _StepCoeffs] = {}

    def coeffs(self, p: PlantParams, h: float) -> _StepCoeffs:
        c = self._cache.get(h)
        if c is None:
            c = self._cache[h] = _StepCoeffs(p, h)
        return c


@flat_fields([("p_n", (3,)), ("v_b", (3,)), ("q", (4,)), ("omega_b", (3,)), ("w", (8,)), ("xi", (3,)),
              ("xi_dot", (3,))])
@dataclasses.dataclass(slots=True)
class PlantState:
    """Plant state at time t (SI units): one flat vector ``S`` (27, ``ftx8_control.flat``) viewed as

    p_n (3,) position in F_n; v_b (3,) velocity in F_b; q (4,) unit quaternion (w, x, y, z), body to
    NED; omega_b (3,) body rates; w (8,) actual rotor speeds (rad/s); xi, xi_dot (3,) beam-tip
    deformation and rate in F_n. Build one with :func:`make_state`, change one with
    ``ftx8_control.flat.replace``.
    """

    t: float
    S: np.ndarray


def make_state(t, p_n, v_b, q, omega_b, w, xi, xi_dot) -> PlantState:
    """A :class:`PlantState` from its named pieces (copied into a new flat vector)."""
    return PlantState(float(t), pack(PlantState, p_n=p_n, v_b=v_b, q=q, omega_b=omega_b, w=w, xi=xi,
                                     xi_dot=xi_dot))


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
    return make_state(0.0, p, np.zeros(3), quat_from_euler(0.0, 0.0, float(psi0)), np.zeros(3), w, np.zeros(3),
                      np.zeros(3))


# ------------------------------------------------------------------ compiled kernels (one source)
@njit
def _mv(R, v):
    """R v for R a row-major 9-tuple (:func:`ftx8_control.rotation.R9_from_quat`) and v a 3-tuple."""
    return (R[0] * v[0] + R[1] * v[1] + R[2] * v[2],
            R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
            R[6] * v[0] + R[7] * v[1] + R[8] * v[2])


@njit
def _mtv(R, v):
    """R^T v (R a row-major 9-tuple)."""
    return (R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
            R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
            R[2] * v[0] + R[5] * v[1] + R[8] * v[2])


@njit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit
def _put(out, i, v):
    """out[i:i + len(v)] = v for a tuple v."""
    for j in range(len(v)):
        out[i + j] = v[j]


@njit
def _v3(K, i):
    return (K[i], K[i + 1], K[i + 2])


@njit
def _arm_geometry(R, p_n, v_b, omega_b, K):
    """The one contact geometry of Section 4 / eq. (9): ``(a_n, d, d')`` with a_n = R_b^n a_b and

        d  = a_n . (p_n - p_T0,n) + a_b . r_a,b        (= a_n . (p_c,n - p_T0,n - s a_n))
        d' = a_b . v_b + omega_b . (r_a,b x a_b)        (= a_n . (v_c,n - s' a_n)),

    so that the penetration and its rate are ``delta = d + s - a_n . xi`` and
    ``delta' = d' + s' - a_n . xi'`` (p_c,n = p_n + R (r_a,b + s a_b), p_T,n = p_T0,n + xi).
    """
    a_b = _v3(K, _AB)
    a_n = _mv(R, a_b)
    d = (a_n[0] * (p_n[0] - K[_PT0]) + a_n[1] * (p_n[1] - K[_PT0 + 1]) + a_n[2] * (p_n[2] - K[_PT0 + 2])
         + K[_ABR])
    dd = (a_b[0] * v_b[0] + a_b[1] * v_b[1] + a_b[2] * v_b[2]
          + omega_b[0] * K[_RXA] + omega_b[1] * K[_RXA + 1] + omega_b[2] * K[_RXA + 2])
    return a_n, d, dd


@njit
def _arm(t, K):
    return arm_profile(t, K[_T1], K[_TRAMP], K[_THOLD], K[_SSTAR])


@njit
def _eq9(pen, rate, K):
    return contact_law(pen, rate, K[_KC], K[_BC], K[_DMAX], K[_FMAX])


@njit
def _solve_end_force(P0, D1, R0, E1, K):
    """Contact force F1 at the end of a sub-step, implicit: ``F1 = g(P0 + D1 F1, R0 + E1 F1)``.

    g is eq. (9) with limits (:func:`ftx8_sim.contact.contact_law`); P0, R0 are the end-of-step
    penetration and rate without F1 and D1, E1 <= 0 their sensitivities to it (beam and vehicle give
    way). g is then non-increasing in F1, so the residual F1 - g is strictly increasing: one root,
    found exactly by checking the linear pieces of g (bisection only when the root sits at g's jump
    at delta = 0+).
    """
    if _eq9(P0, R0, K) == 0.0:  # g is largest at F1 = 0
        return 0.0
    k, b, dmax, Fmax = K[_KC], K[_BC], K[_DMAX], K[_FMAX]
    F1 = (k * P0 + b * R0) / (1.0 - k * D1 - b * E1)  # spring unsaturated, force within limits
    if 0.0 <= F1 <= Fmax and 0.0 < P0 + D1 * F1 <= dmax:
        return F1
    F1 = (k * dmax + b * R0) / (1.0 - b * E1)  # penetration saturated at delta_max
    if 0.0 <= F1 <= Fmax and P0 + D1 * F1 > dmax:
        return F1
    if _eq9(P0 + D1 * Fmax, R0 + E1 * Fmax, K) >= Fmax:  # total clamped at F_max,c
        return Fmax
    lo, hi = 0.0, Fmax
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid - _eq9(P0 + D1 * mid, R0 + E1 * mid, K) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@njit
def _rotors(w, wc, E, A, Bc, Gk, w_new):
    """Motor lag and rotor wrench over a sub-step, eq. (4): exact lag ``w_new = wc + E (w - wc)``
    written into ``w_new``; returns ``Gk mean(w(t)^2)`` (6-tuple), the mean square
    ``wc (wc + A d) + Bc d^2`` with d = w - wc (A = c1x2, Bc = c2; with E = A = Bc = 0 and wc = w
    this is the wrench of the held speeds w)."""
    f = np.empty(8)
    for i in range(8):
        d = w[i] - wc[i]
        f[i] = wc[i] * (wc[i] + A * d) + Bc * d * d
        w_new[i] = wc[i] + E * d
    u = np.zeros(6)
    for r in range(6):
        acc = 0.0
        for i in range(8):
            g = Gk[r, i]
            if g != 0.0:
                acc += g * f[i]
        u[r] = acc
    return (u[0], u[1], u[2]), (u[3], u[4], u[5])


@njit
def _clip8(x, lo, hi):
    out = np.empty(8)
    for i in range(8):
        v = x[i]
        out[i] = lo if v < lo else (hi if v > hi else v)
    return out


@njit
def _beam_unforced(x, u, B):
    """Beam tip over a sub-step with no contact force (:mod:`ftx8_sim.beam`, exact per axis):
    ``xi+ = B00 xi + B01 xi'``, ``xi'+ = B02 xi + B03 xi'``."""
    return ((B[0, 0] * x[0] + B[0, 1] * u[0], B[1, 0] * x[1] + B[1, 1] * u[1], B[2, 0] * x[2] + B[2, 1] * u[2]),
            (B[0, 2] * x[0] + B[0, 3] * u[0], B[1, 2] * x[1] + B[1, 3] * u[1], B[2, 2] * x[2] + B[2, 3] * u[2]))


@njit
def _contact_substep(t, h, R, p, v, om, x, u, f_b, K, B):
    """Contact along ``a_n = R a_b``, eq. (9), and the beam tip over one sub-step [t, t + h]: returns
    the mean contact force ``Fm = (F0 + F1) / 2`` the vehicle feels and the beam's new ``(xi, xi')``.

    F0 is eq. (9) at the start; F1 at the end, implicit (:func:`_solve_end_force`): the beam sees the
    force ramp F0 -> F1 (first-order hold, columns 4-7 of B), the vehicle its mean, so the beam gets
    ``+F a_n`` and the vehicle ``-F a_n`` with the same impulse. No contact before the arm moves
    (t + h <= T1)."""
    xf, uf = _beam_unforced(x, u, B)
    t_end = t + h
    if t_end <= K[_T1]:
        return 0.0, xf, uf
    g, im = K[_G], K[_IM]
    Ct, a_b = _v3(K, _CT), _v3(K, _AB)
    hh2, hh4m, h2m = K[_HH2], K[_HH4M], K[_H2M]
    a_n, dpa, va = _arm_geometry(R, p, v, om, K)
    if t >= K[_T1]:
        s0, sd0 = _arm(t, K)
        F0 = _eq9(dpa + s0 - _dot(a_n, x), va + sd0 - _dot(a_n, u), K)
    else:
        F0 = 0.0
    s1, sd1 = _arm(t_end, K)
    a2 = (a_n[0] * a_n[0], a_n[1] * a_n[1], a_n[2] * a_n[2])
    # vehicle acceleration along a_n without the contact force (a_n . R x = a_b . x)
    acc = g * a_n[2] + (a_b[0] * (f_b[0] - Ct[0] * v[0]) + a_b[1] * (f_b[1] - Ct[1] * v[1])
                        + a_b[2] * (f_b[2] - Ct[2] * v[2])) * im
    # end-of-sub-step penetration P0 + D1 F1 and rate R0 + E1 F1
    P0 = (dpa + s1 + h * _dot(a_b, v) + hh2 * acc - hh4m * F0 - _dot(a_n, xf)
          - F0 * (a2[0] * B[0, 4] + a2[1] * B[1, 4] + a2[2] * B[2, 4]))
    R0 = (va + sd1 + h * acc - h2m * F0 - _dot(a_n, uf)
          - F0 * (a2[0] * B[0, 5] + a2[1] * B[1, 5] + a2[2] * B[2, 5]))
    D1 = -(a2[0] * B[0, 6] + a2[1] * B[1, 6] + a2[2] * B[2, 6]) - hh4m
    E1 = -(a2[0] * B[0, 7] + a2[1] * B[1, 7] + a2[2] * B[2, 7]) - h2m
    F1 = _solve_end_force(P0, D1, R0, E1, K)
    # beam tip: exact step with f_T,n = a_n (F0 -> F1) over the sub-step
    f0 = (F0 * a_n[0], F0 * a_n[1], F0 * a_n[2])
    f1 = (F1 * a_n[0], F1 * a_n[1], F1 * a_n[2])
    x1 = (xf[0] + B[0, 4] * f0[0] + B[0, 6] * f1[0], xf[1] + B[1, 4] * f0[1] + B[1, 6] * f1[1],
          xf[2] + B[2, 4] * f0[2] + B[2, 6] * f1[2])
    u1 = (uf[0] + B[0, 5] * f0[0] + B[0, 7] * f1[0], uf[1] + B[1, 5] * f0[1] + B[1, 7] * f1[1],
          uf[2] + B[2, 5] * f0[2] + B[2, 7] * f1[2])
    return 0.5 * (F0 + F1), x1, u1


@njit
def _rotation_substep(om, M, h, h2, K):
    """Eq. (3), ``J omega' = M - C_r omega - omega x J omega`` (J diagonal), explicit midpoint:
    the body rate after h."""
    J, iJ, Cr = _v3(K, _J), _v3(K, _IJ), _v3(K, _CR)
    ox, oy, oz = om
    mx_ = ox + h2 * (M[0] - Cr[0] * ox - (J[2] - J[1]) * oy * oz) * iJ[0]
    my_ = oy + h2 * (M[1] - Cr[1] * oy - (J[0] - J[2]) * oz * ox) * iJ[1]
    mz_ = oz + h2 * (M[2] - Cr[2] * oz - (J[1] - J[0]) * ox * oy) * iJ[2]
    return (ox + h * (M[0] - Cr[0] * mx_ - (J[2] - J[1]) * my_ * mz_) * iJ[0],
            oy + h * (M[1] - Cr[1] * my_ - (J[0] - J[2]) * mz_ * mx_) * iJ[1],
            oz + h * (M[2] - Cr[2] * mz_ - (J[1] - J[0]) * mx_ * my_) * iJ[2])


@njit
def _attitude_substep(qq, om, on, h2):
    """``q <- q (x) exp(theta / 2)`` with ``theta = h (omega + omega+) / 2`` (the mean body rate),
    normalised."""
    th = (h2 * (om[0] + on[0]), h2 * (om[1] + on[1]), h2 * (om[2] + on[2]))
    ang = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    if ang < 1e-9:
        cw, sk = 1.0 - ang * ang / 8.0, 0.5
    else:
        cw, sk = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
    dx, dy, dz = sk * th[0], sk * th[1], sk * th[2]
    qw, qx, qy, qz = qq
    nq = (qw * cw - qx * dx - qy * dy - qz * dz, qw * dx + qx * cw + qy * dz - qz * dy,
          qw * dy - qx * dz + qy * cw + qz * dx, qw * dz + qx * dy - qy * dx + qz * cw)
    inv = 1.0 / math.sqrt(nq[0] * nq[0] + nq[1] * nq[1] + nq[2] * nq[2] + nq[3] * nq[3])
    return (nq[0] * inv, nq[1] * inv, nq[2] * inv, nq[3] * inv)


@njit
def _translation_substep(p, v, om, R, R1, F, h, h2, K):
    """Eqs. (1)-(2), ``m (v_b' + omega_b x v_b) = m g R_n^b z_n - C_t v_b + F`` and ``p_n' = R v_b``:
    the drag at the explicit-midpoint body velocity, the force rotated with the mean of the start
    and end attitudes (R, R1), trapezoidal position. Returns ``(p_n+, v_b+)``."""
    g, im, Ct = K[_G], K[_IM], _v3(K, _CT)
    ox, oy, oz = om
    vx, vy, vz = v
    bx = vx + h2 * ((F[0] - Ct[0] * vx) * im + g * R[6] - (oy * vz - oz * vy))
    by = vy + h2 * ((F[1] - Ct[1] * vy) * im + g * R[7] - (oz * vx - ox * vz))
    bz = vz + h2 * ((F[2] - Ct[2] * vz) * im + g * R[8] - (ox * vy - oy * vx))
    Fd = (F[0] - Ct[0] * bx, F[1] - Ct[1] * by, F[2] - Ct[2] * bz)
    hm2 = h2 * im  # h * mean(R, R+) F / m
    Rm = (R[0] + R1[0], R[1] + R1[1], R[2] + R1[2], R[3] + R1[3], R[4] + R1[4], R[5] + R1[5],
          R[6] + R1[6], R[7] + R1[7], R[8] + R1[8])
    aF = _mv(Rm, Fd)
    a = (hm2 * aF[0], hm2 * aF[1], hm2 * aF[2] + h * g)
    v_n = _mv(R, v)
    p1 = (p[0] + (h * v_n[0] + h2 * a[0]), p[1] + (h * v_n[1] + h2 * a[1]), p[2] + (h * v_n[2] + h2 * a[2]))
    return p1, _mtv(R1, (v_n[0] + a[0], v_n[1] + a[1], v_n[2] + a[2]))  # v_b+ = R+^T v_n+


@njit
def plant_step_kernel(t0, S, w_cmd, dt, K, B, Gk, out):
    """:func:`step` over arrays: from the state ``S`` (``PlantState.S``: p_n v_b q omega_b w xi
    xi_dot) at ``t0``, writes the new state into ``out`` (28: the 27 of ``S``, then t) and returns
    True, or returns False (``out`` untouched) when an input is not finite.

    Each sub-step (h = dt / substeps) of the module doc's scheme, in the paper's terms: motor lag and
    mean rotor wrench (eq. 4, :func:`_rotors`), contact (eq. 9) and beam tip
    (:func:`_contact_substep`), body rate (eq. 3, :func:`_rotation_substep`), attitude
    (:func:`_attitude_substep`), velocity and position (eqs. 1-2, :func:`_translation_substep`).
    """
    p_n, v_b, q, omega_b, w, xi, xi_dot = S[0:3], S[3:6], S[6:10], S[10:13], S[13:21], S[21:24], S[24:27]
    tot = t0 + dt
    for a in (p_n, v_b, q, omega_b, xi, xi_dot):
        for i in range(a.shape[0]):
            tot += a[i]
    for i in range(8):
        tot += w[i] + w_cmd[i]
    if not math.isfinite(tot):
        return False
    n = int(K[_NSUB])
    h = dt / n
    h2 = K[_H2]
    a_b, rxa = _v3(K, _AB), _v3(K, _RXA)
    wc = _clip8(w_cmd, K[_WMIN], K[_WMAX])
    wk = _clip8(w, K[_WMIN], K[_WMAX])
    t = t0
    p = (p_n[0], p_n[1], p_n[2])
    v = (v_b[0], v_b[1], v_b[2])
    qq = (q[0], q[1], q[2], q[3])
    om = (omega_b[0], omega_b[1], omega_b[2])
    x = (xi[0], xi[1], xi[2])
    u = (xi_dot[0], xi_dot[1], xi_dot[2])
    R = R9_from_quat(qq[0], qq[1], qq[2], qq[3])
    for _ in range(n):
        f_b, m_b = _rotors(wk, wc, K[_E], K[_C1X2], K[_C2], Gk, wk)  # eq. (4); wk <- the speeds after h
        Fm, x, u = _contact_substep(t, h, R, p, v, om, x, u, f_b, K, B)
        # body force and moment without drag: f_e,b = -Fm a_b, tau_e,b = -Fm (r_a,b x a_b)
        F = (f_b[0] - Fm * a_b[0], f_b[1] - Fm * a_b[1], f_b[2] - Fm * a_b[2])
        M = (m_b[0] - Fm * rxa[0], m_b[1] - Fm * rxa[1], m_b[2] - Fm * rxa[2])
        on = _rotation_substep(om, M, h, h2, K)
        qq = _attitude_substep(qq, om, on, h2)
        R1 = R9_from_quat(qq[0], qq[1], qq[2], qq[3])
        p, v = _translation_substep(p, v, om, R, R1, F, h, h2, K)
        om, R, t = on, R1, t + h
    # keep the clock on the dt grid (t = k dt exactly when it started there)
    k = np.rint(t0 / dt)
    if abs(t0 - k * dt) <= 1e-9 * max(1.0, abs(t0)):
        t = (k + 1.0) * dt
    else:
        t = t0 + dt
    _put(out, 0, p)
    _put(out, 3, v)
    _put(out, 6, qq)
    _put(out, 10, om)
    out[13:21] = wk
    _put(out, 21, x)
    _put(out, 24, u)
    out[27] = t
    return True


@njit
def plant_outputs_kernel(t, S, K, Gk, out):
    """:func:`outputs` of the state ``S`` (``PlantState.S``) at ``t`` over arrays, into ``out`` (63):
    p_n v_n v_b eta R_nb(9) omega_b f_T_n w_e_b(6) a_n p_c_n xi xi_dot w w_b(6) delta delta_dot s
    s_dot (the layout of :data:`_OUT`)."""
    p_n, v_b, q, omega_b, w, xi, xi_dot = S[0:3], S[3:6], S[6:10], S[10:13], S[13:21], S[21:24], S[24:27]
    R = R9_from_quat(q[0], q[1], q[2], q[3])
    p = (p_n[0], p_n[1], p_n[2])
    v = (v_b[0], v_b[1], v_b[2])
    om = (omega_b[0], omega_b[1], omega_b[2])
    x = (xi[0], xi[1], xi[2])
    u = (xi_dot[0], xi_dot[1], xi_dot[2])
    a_n, d, dd = _arm_geometry(R, p, v, om, K)
    s, sd = _arm(t, K)
    pen = d + s - _dot(a_n, x)
    rate = dd + sd - _dot(a_n, u)
    F = _eq9(pen, rate, K) if t >= K[_T1] else 0.0
    a_b, rxa = _v3(K, _AB), _v3(K, _RXA)
    r_c = (K[_RA] + s * a_b[0], K[_RA + 1] + s * a_b[1], K[_RA + 2] + s * a_b[2])
    Rrc = _mv(R, r_c)
    _put(out, 0, p)
    _put(out, 3, _mv(R, v))
    _put(out, 6, v)
    out[9] = math.atan2(R[7], R[8])
    out[10] = -math.asin(max(-1.0, min(1.0, R[6])))
    out[11] = math.atan2(R[3], R[0])
    _put(out, 12, R)
    _put(out, 21, om)
    _put(out, 24, (F * a_n[0], F * a_n[1], F * a_n[2]))
    _put(out, 27, (-F * a_b[0], -F * a_b[1], -F * a_b[2], -F * rxa[0], -F * rxa[1], -F * rxa[2]))
    _put(out, 33, a_n)
    _put(out, 36, (p[0] + Rrc[0], p[1] + Rrc[1], p[2] + Rrc[2]))
    _put(out, 39, x)
    _put(out, 42, u)
    out[45:53] = w
    # w_b by the same eq. (4) as step(), with w held: mean of w^2 = w^2
    f_b, m_b = _rotors(w, w, 0.0, 0.0, 0.0, Gk, np.empty(8))
    _put(out, 53, f_b)
    _put(out, 56, m_b)
    out[59] = pen if pen > 0.0 else 0.0
    out[60] = rate if pen > 0.0 else 0.0
    out[61] = s
    out[62] = sd
    return out


_NOUT = 63


# ------------------------------------------------------------------ Python API (what the nodes call)
def _state_vector(state: PlantState) -> np.ndarray:
    S = state.S
    if type(S) is np.ndarray and S.dtype == np.float64 and S.shape == (PlantState.SIZE,):
        return S
    try:
        a = np.asarray(S, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise PlantInputError(f"state: expected {PlantState.SIZE} numbers, got {S!r}") from None
    if a.shape != (PlantState.SIZE,):
        raise PlantInputError(f"state: expected {PlantState.SIZE} values, got {a.size}")
    return a


def _arr(x, n: int, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        return x
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise PlantInputError(f"{name}: expected {n} numbers, got {x!r}") from None
    if a.shape != (n,):
        raise PlantInputError(f"{name}: expected {n} values, got {a.size}")
    return a


def step(state: PlantState, w_cmd, params: PlantParams, dt: float) -> PlantState:
    """Advance the plant by ``dt`` (s) with rotor speed command ``w_cmd`` (8,) rad/s held over dt.

    Fixed-step and deterministic (no randomness, no state outside the arguments; sub-steps
    ``params.substeps``). w_cmd is clamped to [w_min, w_max]. The clock stays on the dt grid: when
    ``state.t`` is k dt, the new time is exactly (k + 1) dt. See the module docstring for the scheme
    (compiled: :func:`plant_step_kernel`).
    """
    if type(dt) is not float:
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise PlantInputError(f"step: dt = {dt!r} must be a finite number > 0") from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise PlantInputError(f"step: dt = {dt!r} must be a finite number > 0")
    c = params._derived.coeffs(params, dt / params.substeps)
    wc = _arr(w_cmd, 8, "w_cmd")
    buf = np.empty(28)
    if not plant_step_kernel(float(state.t), _state_vector(state), wc, dt, c.K, c.B, c.Gk, buf):
        if not np.all(np.isfinite(wc)):
            raise PlantInputError(f"step: w_cmd = {wc.tolist()!r} contains NaN or Inf")
        raise PlantInputError(f"step: state contains NaN or Inf: {state!r}")
    return PlantState(float(buf[27]), buf[0:27])


def _outputs_buf(state: PlantState, params: PlantParams) -> np.ndarray:
    d: _Derived = params._derived
    c = d.coeffs(params, 1e-3)   # only the h-independent constants of K are used
    return plant_outputs_kernel(float(state.t), _state_vector(state), c.K, c.Gk, np.empty(_NOUT))


def outputs(state: PlantState, params: PlantParams) -> PlantOutputs:
    """Observable quantities of ``state`` (see :class:`PlantOutputs`); contact force by eq. (9)
    (compiled: :func:`plant_outputs_kernel`)."""
    b = _outputs_buf(state, params)
    return PlantOutputs(float(state.t), b[0:3], b[3:6], b[6:9], b[9:12], b[12:21].reshape(3, 3), b[21:24],
                        b[45:53], b[53:59], b[24:27], b[27:33], float(b[59]), float(b[60]), float(b[61]),
                        float(b[62]), b[33:36], b[36:39], b[39:42], b[42:45])


def contact_truth(state: PlantState, params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """``(f_T_n, a_n)`` of :func:`outputs` alone, for loops that need only the contact truth per step
    (the same kernel: the same numbers)."""
    b = _outputs_buf(state, params)
    return b[24:27], b[33:36]


@njit
def _plant_kernel_loop(X, w_cmd, dt, K, B, Gk, steps):
    """``steps`` plant steps inside compiled code (scripts/bench/bench_plant.py: what the fused loop pays)."""
    buf = np.empty(28)
    for _ in range(steps):
        plant_step_kernel(X[27], X[0:27], w_cmd, dt, K, B, Gk, buf)
        X[:] = buf
    return X
