"""FT-X8 vehicle parameters (Table 1), rotor geometry (eq. 4) and the paper's nominal Lambda.

Frames: body F_b is FRD at the centre of mass. Rotor numbering, positions, tilt axes and spin
directions are derived so that the geometry with h_t = h_b = 0 and effectiveness 1 reproduces the
paper's Lambda column by column (see ``docs``/config/vehicle.yaml for the derivation):

======  ================  ==================  ======  =========
rotor   (x, y) / (l/sqrt2) thrust axis z_i     spin s  level
======  ================  ==================  ======  =========
1       (+1, +1)          (-s_b, 0,  -c_b)     -1      upper
2       (+1, -1)          (-s_b, 0,  -c_b)     +1      upper
3       (-1, -1)          (+s_b, 0,  -c_b)     -1      upper
4       (-1, +1)          (+s_b, 0,  -c_b)     +1      upper
5       (+1, -1)          (0, +s_b,  -c_b)     -1      lower
6       (+1, +1)          (0, -s_b,  -c_b)     +1      lower
7       (-1, +1)          (0, -s_b,  -c_b)     -1      lower
8       (-1, -1)          (0, +s_b,  -c_b)     +1      lower
======  ================  ==================  ======  =========

Coaxial pairs (same x, y): (1, 6), (2, 5), (3, 8), (4, 7), each counter-rotating. The reaction
torque of rotor i is ``s_i * k_m * w_i^2 * z_i`` (eq. 4 with m_i signed by spin). Which level of a
pair is upper is a choice (the paper does not say); upper rotors sit at z = -h_t, lower at +h_b
and run at the 0.8 effectiveness of Section 2.

Numpy only; no rclpy.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ftx8_interfaces_py.config import ConfigError, param

__all__ = ["VehicleParams", "nominal_lambda", "model_lambda", "rotor_geometry", "geometry_effectiveness",
           "hover_rotor_speeds", "ROTOR_XY_SIGN", "ROTOR_SPIN", "ROTOR_UPPER"]

# (x, y) sign of each rotor position in units of l / sqrt(2); derived from Lambda (module doc).
ROTOR_XY_SIGN = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1],
                          [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)
# spin sign s_i: reaction moment = s_i k_m w_i^2 z_i
ROTOR_SPIN = np.array([-1, 1, -1, 1, -1, 1, -1, 1], dtype=float)
# rotors 1-4 tilt about body y (thrust axis in the x-z plane), 5-8 about body x
ROTOR_UPPER = np.array([True, True, True, True, False, False, False, False])
# tilt direction of each thrust axis: (x component sign, y component sign) times sin(beta)
_TILT = np.array([[-1, 0], [-1, 0], [1, 0], [1, 0], [0, 1], [0, -1], [0, -1], [0, 1]], dtype=float)


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """FT-X8 rigid body and rotors. Table 1 values, plus J, C_t, C_r chosen in config/vehicle.yaml."""

    mass: float = param("kg", "vehicle mass m (Table 1: 0.95)", gt=0.0)
    g: float = param("m/s^2", "gravitational acceleration g", gt=0.0)
    J: tuple[float, ...] = param("kg m^2", "principal inertia diag(Jx, Jy, Jz), eq. (3)", gt=0.0, length=3)
    C_t: tuple[float, ...] = param("N s/m", "translational drag diag, eq. (1)", ge=0.0, length=3)
    C_r: tuple[float, ...] = param("N m s", "rotational damping diag, eq. (3)", ge=0.0, length=3)
    k_f: float = param("N s^2/rad^2", "thrust coefficient k_f (Table 1: 1.21e-6)", gt=0.0)
    k_m: float = param("N m s^2/rad^2", "reaction torque coefficient k_m (Table 1: 1.04e-8)", gt=0.0)
    tau_motor: float = param("s", "motor time constant tau (Table 1: 0.15)", gt=0.0)
    w_min: float = param("rad/s", "minimum rotor speed (Table 1: 350)", ge=0.0)
    w_max: float = param("rad/s", "maximum rotor speed (Table 1: 1774)", gt=0.0)
    beta_deg: float = param("deg", "rotor tilt angle beta (Table 1: 31)", gt=0.0, lt=90.0)
    arm_length: float = param("m", "arm length l, D = 2 l (Table 1: 0.0885)", gt=0.0)
    h_t: float = param("m", "upper rotor height above the CoM (Table 1: 0.035)", ge=0.0)
    h_b: float = param("m", "lower rotor depth below the CoM (Table 1: 0.020)", ge=0.0)
    lower_effectiveness: float = param("-", "thrust/torque factor of lower coaxial rotors (Sec. 2: 0.8)",
                                       gt=0.0, le=1.0)

    def validate(self) -> None:
        if self.w_min >= self.w_max:
            raise ConfigError(f"w_min = {self.w_min} must be < w_max = {self.w_max}")

    # derived quantities -------------------------------------------------------------------
    @property
    def beta(self) -> float:
        """Tilt angle in rad."""
        return math.radians(self.beta_deg)

    @property
    def D(self) -> float:
        """Diagonal rotor distance D = 2 l used by the paper's sigma terms."""
        return 2.0 * self.arm_length

    @property
    def f_min(self) -> float:
        """Minimum rotor thrust k_f w_min^2 (N)."""
        return self.k_f * self.w_min ** 2

    @property
    def f_max(self) -> float:
        """Maximum rotor thrust k_f w_max^2 (N)."""
        return self.k_f * self.w_max ** 2


def nominal_lambda(vp: VehicleParams) -> np.ndarray:
    """The paper's nominal effectiveness matrix Lambda (Section 2), w_b = Lambda f_r, shape (6, 8).

    sigma_1 = sqrt(2)/4 D cos(beta), sigma_2 = sigma_1 - (k_m/k_f) sin(beta),
    sigma_3 = (k_m/k_f) cos(beta) + sqrt(2)/4 D sin(beta).
    """
    sb, cb = math.sin(vp.beta), math.cos(vp.beta)
    kappa = vp.k_m / vp.k_f
    s1 = math.sqrt(2.0) / 4.0 * vp.D * cb
    s2 = s1 - kappa * sb
    s3 = kappa * cb + math.sqrt(2.0) / 4.0 * vp.D * sb
    return np.array([
        [-sb, -sb, sb, sb, 0, 0, 0, 0],
        [0, 0, 0, 0, sb, -sb, -sb, sb],
        [-cb] * 8,
        [-s2, s2, s2, -s2, s1, -s1, -s1, s1],
        [s1, s1, -s1, -s1, s2, s2, -s2, -s2],
        [s3, -s3, s3, -s3, s3, -s3, s3, -s3],
    ], dtype=float)


def model_lambda(vp: VehicleParams, effectiveness) -> np.ndarray:
    """A controller's rotor model: the nominal Lambda with per-rotor effectiveness, Lambda diag(e), (6, 8).

    Eq. (4) with the rotor heights left out (h_t = h_b = 0) but each rotor's thrust and drag
    torque scaled by ``effectiveness[i]`` (Section 2: the lower rotors of the coaxial pairs at 0.8).
    ``effectiveness`` = eight ones gives :func:`nominal_lambda`; the plant's eight factors give
    :func:`geometry_effectiveness` of the geometry without heights.
    """
    e = np.asarray(effectiveness, dtype=float)
    if e.shape != (8,) or not np.all(np.isfinite(e)) or np.any(e <= 0.0):
        raise ValueError(f"effectiveness must be 8 positive numbers, got {effectiveness!r}")
    return nominal_lambda(vp) * e[None, :]


def rotor_geometry(vp: VehicleParams, ideal: bool = False):
    """Rotor positions p_i (8, 3), unit thrust axes z_i in F_b (8, 3), spins (8,), effectiveness (8,).

    ``ideal=True`` puts every rotor in the CoM plane with effectiveness 1 (the nominal model).
    """
    r = vp.arm_length / math.sqrt(2.0)
    pos = np.zeros((8, 3))
    pos[:, :2] = ROTOR_XY_SIGN * r
    eff = np.ones(8)
    if not ideal:
        pos[:, 2] = np.where(ROTOR_UPPER, -vp.h_t, vp.h_b)
        eff = np.where(ROTOR_UPPER, 1.0, vp.lower_effectiveness)
    sb, cb = math.sin(vp.beta), math.cos(vp.beta)
    axes = np.zeros((8, 3))
    axes[:, :2] = _TILT * sb
    axes[:, 2] = -cb
    return pos, axes, ROTOR_SPIN.copy(), eff


def geometry_effectiveness(vp: VehicleParams, ideal: bool = False) -> np.ndarray:
    """Effectiveness from the geometry, eq. (4): w_b = G @ (k_f w^2), shape (6, 8).

    Column i = eff_i [z_i ; p_i x z_i + s_i (k_m/k_f) z_i]. With ``ideal=True`` this equals
    :func:`nominal_lambda`.
    """
    pos, axes, spin, eff = rotor_geometry(vp, ideal=ideal)
    kappa = vp.k_m / vp.k_f
    moments = np.cross(pos, axes) + (spin * kappa)[:, None] * axes
    return (np.hstack([axes, moments]) * eff[:, None]).T


def hover_rotor_speeds(vp: VehicleParams, G: np.ndarray | None = None) -> np.ndarray:
    """Rotor speeds (8,) giving exactly w_b = [0, 0, -m g, 0, 0, 0] through G (default: real geometry).

    Minimum-norm thrust solution f = G^+ w (all positive for this layout), w_i = sqrt(f_i / k_f).
    """
    G = geometry_effectiveness(vp) if G is None else G
    wrench = np.array([0.0, 0.0, -vp.mass * vp.g, 0.0, 0.0, 0.0])
    f = np.linalg.pinv(G) @ wrench
    if np.any(f <= 0):
        raise ValueError(f"hover needs a negative rotor thrust: {f}")
    return np.sqrt(f / vp.k_f)
