"""The MJCF model of the FT-X8 scenario, generated from the same config as our plant.

One function, :func:`build_model`, turns the loaded plant parameters (``vehicle.yaml``,
``sim.yaml``, the scenario: :class:`ftx8_sim.plant.PlantParams`), the scenario's start and the
MuJoCo settings (``config/mujoco.yaml``, :class:`MujocoParams`) into an MJCF string and the compiled
``mujoco.MjModel``. Frames: the MuJoCo world is F_n (NED: gravity ``(0, 0, +g)``), the vehicle body
F_b (FRD at the CoM), quaternions (w, x, y, z) body to world as in our plant.

Vehicle (Sections 2, eqs. (1)-(4)):

* body ``ftx8`` with Table 1's mass and the vehicle's diagonal J at its origin; its six degrees of
  freedom are three slide joints along x_n, y_n, z_n and a ball joint (a free joint carries one
  damping value for all six dofs; eq. (1)'s C_t and eq. (3)'s C_r differ). Slide damping C_t
  (world axes: equal to ``-C_t v_b`` of eq. (1) because C_t is isotropic, checked) and ball
  damping C_r (body rates: eq. (3)'s ``-C_r omega_b``, isotropic, checked);
* eight rotors: a site per rotor at ``p_i`` with its z axis the thrust axis z_i
  (:func:`ftx8_control.vehicle.rotor_geometry`: heights -h_t / +h_b, tilt beta), and a
  ``general`` actuator on it: activation = rotor speed w with ``filterexact`` dynamics,
  ``tau w' = w_cmd - w`` (the motor lag, tau_motor), ctrl and activation limited to
  [w_min, w_max]; gear ``e_i (0, 0, 1, 0, 0, s_i k_m / k_f)`` (force along z_i, drag torque
  ``s_i k_m w^2`` about it, e_i = 0.8 for the lower rotors 5-8), so MuJoCo's actuator moment arms
  are the plant's G of eq. (4) column by column. The actuator force is the thrust ``k_f w^2``:
  a fixed gain times the activation, the gain being ``k_f w_k`` set from MuJoCo's own activation
  at the start of each control step (MuJoCo has no gain quadratic in the activation;
  :class:`ftx8_sim.mujoco.world.MujocoWorld`);
* the contact arm: a sphere ``arm_tip`` of radius ``tip_radius`` whose front point is the paper's
  arm tip ``p_c = p_n + R (r_a,b + s(t) a_b)`` (the world moves it with s(t));
* no other geom of the vehicle collides.

Beam (Section 4, Table 2; base at p_T0 - L_B x_n), every mass, damping and stiffness times alpha:

* ``tip``: the paper's lumped tip, a body at p_T0 on three slide joints with stiffness K_B,
  damping C_B and mass M_B per axis (body mass min(M_B), the rest as joint armature);
* ``elastic``: a cantilever of ``segments`` rigid links along x_n from the base, each joint two
  hinges (bending towards y_n and z_n) with equal stiffness k chosen so that the static tip
  stiffness is K_B exactly (small deflection: ``1 / K = sum_j (L - x_j)^2 / k``), uniform mass
  scaled so that the first bending mode equals the tip model's sqrt(K_B / M_B), and
  stiffness-proportional damping ``c = beta k`` with beta giving that mode the tip model's damping
  ratio; axially rigid (the tip model's 811 Hz axial mode is not loaded in either case).
* both carry gravity compensation (``gravcomp = 1``): the paper's beam deforms about its loaded
  rest (no sag in eq. (9)'s xi), and a box ``beam_face`` at the tip with its face at p_T0, normal
  a_n(0) = R(psi0) a_b towards the vehicle.

Contact (eq. (9)): an explicit pair ``arm_tip``-``beam_face`` through MuJoCo's own soft-contact
solver, constant impedance d (``solimp = (d, d, ...)``) and the direct ``solref`` format; the
stiffness and damping are calibrated against MuJoCo's regulariser R of the pair (read from a probe
contact), so that the static force ``k r / R`` equals ``k_c r``: see :func:`contact_calibration`.
Not representable: the penetration saturation at delta_max and the clamp F_max,c (MuJoCo's soft
contact is linear); the runs stay far from both (0.4 N << 12 N). Friction: ``friction`` (config).

mujoco (the PyPI wheel) and numpy; no rclpy.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ftx8_control.vehicle import rotor_geometry
from ftx8_interfaces_py.config import ConfigError, load_section, param

__all__ = ["MujocoParams", "load_mujoco_params", "BEAMS", "BuiltModel", "build_model", "mjcf_text",
           "contact_calibration", "elastic_design", "rotor_moment_map"]

BEAMS = ("tip", "elastic")
_FACE_HALF = 0.05      # m, half thickness of the beam-tip box along a_n (> delta_max + the tip radius)
_FACE_SIDE = 0.03      # m, its half side across a_n


@dataclasses.dataclass(frozen=True)
class MujocoParams:
    """``config/mujoco.yaml``: what the MuJoCo world needs beyond vehicle.yaml / sim.yaml."""

    substeps: int = param("-", "MuJoCo steps per control step (timestep = dt / substeps)", ge=1, le=100)
    friction: float = param("-", "Coulomb friction coefficient arm tip / beam (eq. 9 has none: 0)", ge=0.0,
                            le=2.0)
    impedance: float = param("-", "MuJoCo constraint impedance d of the contact (constant solimp)", gt=0.0,
                             lt=0.5)
    tip_radius: float = param("m", "radius of the arm-tip sphere", gt=0.0, le=0.05)
    segments: int = param("-", "rigid segments of the elastic cantilever", ge=2, le=100)


def load_mujoco_params(path) -> MujocoParams:
    """Load ``ftx8_sim: mujoco`` of ``path`` (config/mujoco.yaml) strictly."""
    return load_section(path, MujocoParams, "mujoco", node="ftx8_sim")


def _v(x) -> str:
    return " ".join(f"{float(e):.17g}" for e in x)


def _quat_yaw(psi: float):
    return (math.cos(0.5 * psi), 0.0, 0.0, math.sin(0.5 * psi))


def _a_n0(pp, psi0: float) -> np.ndarray:
    """a_n at rest: R(psi0) a_b (unit)."""
    c, s = math.cos(psi0), math.sin(psi0)
    a = np.array(pp.a_b, float)
    return np.array([c * a[0] - s * a[1], s * a[0] + c * a[1], a[2]])


def _check_isotropic(vp) -> None:
    for name in ("C_t", "C_r"):
        v = getattr(vp, name)
        if max(v) - min(v) > 1e-12 * max(1.0, max(v)):
            raise ConfigError(f"vehicle.{name} = {list(v)}: the MuJoCo world needs it isotropic (its slide and "
                              f"ball joints carry one damping each in world axes / body rates), got unequal values")


@dataclasses.dataclass(frozen=True)
class ElasticDesign:
    """The elastic cantilever's numbers (alpha included): per-segment length ``dx`` (m) and mass
    ``m_seg`` (kg); hinge stiffness ``k`` (N m/rad) and damping ``c`` (N m s/rad) per bending plane
    (y_n, z_n); the first bending mode ``omega1`` (rad/s) of the design (linear, from MuJoCo's mass
    matrix) and the tip model's ``omega_tip`` it is tuned to."""

    dx: float
    m_seg: float
    k: tuple
    c: tuple
    omega1: float
    omega_tip: float


def elastic_design(pp, segments: int, m_total: float | None = None) -> ElasticDesign:
    """Hinge stiffness from K_B (static tip stiffness, exact for small deflection), damping from
    the tip model's damping ratio; with ``m_total`` None the beam mass that puts its first bending
    mode at the tip model's ``sqrt(K_B,y / M_B,y)`` (found from MuJoCo's mass matrix of a unit-mass
    chain: omega^2 scales as 1 / mass)."""
    N, L, a = int(segments), pp.beam.L_B, pp.alpha
    dx = L / N
    lever2 = dx * dx * N * (N + 1) * (2 * N + 1) / 6.0      # sum_j (L - j dx)^2, j = 0 .. N-1
    K = [a * pp.beam.K_B[1], a * pp.beam.K_B[2]]
    k = tuple(Ki * lever2 for Ki in K)
    omega_tip = math.sqrt(pp.beam.K_B[1] / pp.beam.M_B[1])
    zeta = pp.beam.C_B[1] / (2.0 * math.sqrt(pp.beam.K_B[1] * pp.beam.M_B[1]))
    if m_total is None:
        w1 = _chain_first_mode(pp, N, dx, 1.0, k[0])
        m_total = (w1 / omega_tip) ** 2
    w1 = _chain_first_mode(pp, N, dx, m_total, k[0])
    beta = 2.0 * zeta / w1
    return ElasticDesign(dx=dx, m_seg=m_total / N, k=k, c=(beta * k[0], beta * k[1]), omega1=w1,
                         omega_tip=omega_tip)


def _chain_first_mode(pp, N, dx, m_total, k) -> float:
    """Lowest bending frequency (rad/s) of the chain in one plane: eig(M^-1 K), M from mj_fullM."""
    import mujoco
    xml = ["<mujoco><option gravity='0 0 0'/><worldbody>"]
    m = m_total / N
    inert = _v((1e-6 * m * dx * dx, m * dx * dx / 12.0, m * dx * dx / 12.0))
    for j in range(N):
        xml.append(f"<body pos='{dx if j else 0.0} 0 0'><joint type='hinge' axis='0 0 1'/>"
                   f"<inertial pos='{0.5 * dx} 0 0' mass='{m}' diaginertia='{inert}'/>")
    xml.append("</body>" * N + "</worldbody></mujoco>")
    model = mujoco.MjModel.from_xml_string("".join(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    ev = np.linalg.eigvals(np.linalg.solve(M, k * np.eye(N)))
    return float(math.sqrt(min(ev.real)))


def mjcf_text(pp, p_start, psi0: float, dt: float, mjp: MujocoParams, beam: str, solref=(-1.0, -1.0),
              design: ElasticDesign | None = None) -> str:
    """The MJCF of the scenario (module doc). ``solref`` the contact's direct (-stiffness, -damping)."""
    if beam not in BEAMS:
        raise ConfigError(f"beam = {beam!r}: expected one of {list(BEAMS)}")
    vp = pp.vehicle
    _check_isotropic(vp)
    pos, axes, spin, eff = rotor_geometry(vp)
    kappa = vp.k_m / vp.k_f
    a_b = np.array(pp.a_b, float)
    ra = np.array(pp.arm.r_a_b, float)
    r = mjp.tip_radius
    an0 = _a_n0(pp, psi0)
    p_T0 = np.array(pp.p_T0, float)
    d = mjp.impedance
    mu = mjp.friction
    x = [f"<mujoco model='ftx8_{beam}'>",
         "  <compiler angle='radian' autolimits='true'/>",
         f"  <option timestep='{dt / mjp.substeps:.17g}' gravity='0 0 {vp.g:.17g}' integrator='Euler' "
         f"cone='elliptic'/>",
         "  <default><geom contype='0' conaffinity='0'/></default>",
         "  <worldbody>",
         # the vehicle: slides on the world axes, then a ball (qpos = p_n, q); start set by the world
         "    <body name='ftx8' pos='0 0 0'>",
         f"      <joint name='px' type='slide' axis='1 0 0' damping='{vp.C_t[0]:.17g}'/>",
         f"      <joint name='py' type='slide' axis='0 1 0' damping='{vp.C_t[1]:.17g}'/>",
         f"      <joint name='pz' type='slide' axis='0 0 1' damping='{vp.C_t[2]:.17g}'/>",
         f"      <joint name='att' type='ball' damping='{vp.C_r[0]:.17g}'/>",
         f"      <inertial pos='0 0 0' mass='{vp.mass:.17g}' diaginertia='{_v(vp.J)}'/>",
         f"      <geom name='frame' type='box' size='{vp.arm_length * 0.5:.6g} {vp.arm_length * 0.5:.6g} 0.01' "
         f"mass='0' rgba='0.3 0.3 0.3 1'/>"]
    for i in range(8):
        x.append(f"      <site name='rotor{i + 1}' pos='{_v(pos[i])}' zaxis='{_v(axes[i])}' size='0.02'/>")
    x.append(f"      <geom name='arm_tip' type='sphere' size='{r:.17g}' pos='{_v(ra - r * a_b)}' mass='0' "
             f"rgba='0.9 0.2 0.2 1'/>")
    x.append("    </body>")
    # the beam
    if beam == "tip":
        M, C, K = (np.array(v, float) * pp.alpha for v in (pp.beam.M_B, pp.beam.C_B, pp.beam.K_B))
        m0 = float(M.min())
        x.append(f"    <body name='beam_tip' pos='{_v(p_T0)}' gravcomp='1'>")
        for i, ax in enumerate(("1 0 0", "0 1 0", "0 0 1")):
            x.append(f"      <joint name='xi{'xyz'[i]}' type='slide' axis='{ax}' stiffness='{K[i]:.17g}' "
                     f"damping='{C[i]:.17g}' armature='{M[i] - m0:.17g}'/>")
        x.append(f"      <inertial pos='0 0 0' mass='{m0:.17g}' diaginertia='1e-9 1e-9 1e-9'/>")
        x.append("      <site name='beam_tip' pos='0 0 0' size='0.005'/>")
        x.append(f"      <geom name='beam_face' type='box' size='{_FACE_SIDE} {_FACE_SIDE} {_FACE_HALF}' "
                 f"pos='{_v(an0 * _FACE_HALF)}' zaxis='{_v(an0)}' mass='0' rgba='0.2 0.4 0.9 1'/>")
        x.append("    </body>")
    else:
        ds = design if design is not None else elastic_design(pp, mjp.segments)
        N, dx, m = mjp.segments, ds.dx, ds.m_seg
        inert = _v((1e-6 * m * dx * dx, m * dx * dx / 12.0, m * dx * dx / 12.0))
        base = p_T0 - np.array([pp.beam.L_B, 0.0, 0.0])
        for j in range(N):
            p = base if j == 0 else np.array([dx, 0.0, 0.0])
            x.append(f"    {'  ' * j}<body name='seg{j}' pos='{_v(p)}' gravcomp='1'>")
            x.append(f"    {'  ' * j}  <joint name='bz{j}' type='hinge' axis='0 0 1' stiffness='{ds.k[0]:.17g}' "
                     f"damping='{ds.c[0]:.17g}'/>")
            x.append(f"    {'  ' * j}  <joint name='by{j}' type='hinge' axis='0 1 0' stiffness='{ds.k[1]:.17g}' "
                     f"damping='{ds.c[1]:.17g}'/>")
            x.append(f"    {'  ' * j}  <inertial pos='{0.5 * dx:.17g} 0 0' mass='{m:.17g}' diaginertia='{inert}'/>")
            x.append(f"    {'  ' * j}  <geom type='capsule' fromto='0 0 0 {dx:.17g} 0 0' size='0.004' mass='0' "
                     f"rgba='0.2 0.4 0.9 1'/>")
        ind = "    " + "  " * N
        x.append(f"{ind}<site name='beam_tip' pos='{dx:.17g} 0 0' size='0.005'/>")
        x.append(f"{ind}<geom name='beam_face' type='box' size='{_FACE_SIDE} {_FACE_SIDE} {_FACE_HALF}' "
                 f"pos='{_v(np.array([dx, 0, 0]) + an0 * _FACE_HALF)}' zaxis='{_v(an0)}' mass='0' "
                 f"rgba='0.2 0.4 0.9 1'/>")
        for j in reversed(range(N)):
            x.append(f"    {'  ' * j}</body>")
    x.append("  </worldbody>")
    condim = 3 if mu > 0.0 else 1
    x.append("  <contact>")
    x.append(f"    <pair name='contact' geom1='arm_tip' geom2='beam_face' condim='{condim}' "
             f"friction='{max(mu, 1e-6):.17g} {max(mu, 1e-6):.17g} 0.005 0.0001 0.0001' "
             f"solref='{solref[0]:.17g} {solref[1]:.17g}' solimp='{d:.17g} {d:.17g} 0.001 0.5 2' margin='0'/>")
    x.append("  </contact>")
    x.append("  <actuator>")
    for i in range(8):
        gear = eff[i] * np.array([0.0, 0.0, 1.0, 0.0, 0.0, spin[i] * kappa])
        x.append(f"    <general name='w{i + 1}' site='rotor{i + 1}' dyntype='filterexact' "
                 f"dynprm='{vp.tau_motor:.17g}' gaintype='fixed' gainprm='{vp.k_f:.17g}' biastype='none' "
                 f"ctrlrange='{vp.w_min:.17g} {vp.w_max:.17g}' actlimited='true' "
                 f"actrange='{vp.w_min:.17g} {vp.w_max:.17g}' gear='{_v(gear)}'/>")
    x.append("  </actuator>")
    x.append("</mujoco>")
    return "\n".join(x) + "\n"


@dataclasses.dataclass(frozen=True)
class BuiltModel:
    """A compiled scenario model: ``xml`` (its MJCF), ``model`` (mujoco.MjModel), ``beam``, the
    contact calibration ``calib`` (:func:`contact_calibration`) and, for the elastic beam, its
    ``design`` (:class:`ElasticDesign`)."""

    xml: str
    model: object
    beam: str
    calib: dict
    design: ElasticDesign | None


def contact_calibration(model, pp, k_c: float, b_c: float, impedance: float) -> dict:
    """The direct solref (-stiffness, -damping) that gives eq. (9)'s k_c and b_c.

    MuJoCo's soft contact (Computation chapter: ``f = (a_ref - a0) / (A + R)``, ``a_ref = -b v - k r``,
    ``R = (1 - d) / d A_0`` with A_0 its diagonal approximation frozen at qpos0; direct format:
    ``k = stiffness d / d^2``, ``b = damping / d`` for a constant impedance d). At rest the
    constraint force is exactly ``f = k r / R``: stiffness = k_c d R gives the static curve k_c
    (tested by a settled push, test_mujoco_model.py). The damping force is ``b v / (R + A)``, so
    damping = b_c d R gives ``b_c R / (R + A)``: within ``d A / A_0`` of b_c, 0.1 % at d = 1e-3
    (the closest MuJoCo's formulation allows; d -> 0 is a pure penalty spring-damper).
    R is read from a probe contact: the vehicle placed at the beam tip with the arm 1 mm in."""
    import mujoco
    data = mujoco.MjData(model)
    ga = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "arm_tip")
    gb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "beam_face")
    a_b = np.array(pp.a_b, float)
    data.qpos[0:3] = pp.p_T0
    data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    model.geom_pos[ga] = np.array(pp.arm.r_a_b, float) + (0.001 - model.geom_size[ga, 0]) * a_b
    mujoco.mj_forward(model, data)
    rows = [i for i in range(data.ncon) if {data.contact.geom1[i], data.contact.geom2[i]} == {ga, gb}]
    if not rows:
        raise RuntimeError("contact calibration: the probe found no arm-tip / beam contact")
    adr = int(data.contact.efc_address[rows[0]])
    R = float(data.efc_R[adr])
    A = float(R * impedance / (1.0 - impedance))   # MuJoCo's A_0 of the row (R = (1 - d) / d A_0)
    model.geom_pos[ga] = np.array(pp.arm.r_a_b, float) - model.geom_size[ga, 0] * a_b
    return dict(R=R, A0=A, impedance=impedance, stiffness=k_c * impedance * R, damping=b_c * impedance * R,
                k_c=k_c, b_c=b_c)


def build_model(pp, p_start, psi0: float, dt: float, mjp: MujocoParams, beam: str = "tip",
                mjcf_out=None) -> BuiltModel:
    """Generate, calibrate (:func:`contact_calibration`) and compile the scenario model; write the
    final MJCF to ``mjcf_out`` when given (``--mjcf-out FILE``). The vehicle start (p_start, psi0)
    is set by the world, not the model (qpos0 = origin, level: MuJoCo's A_0 is frozen there)."""
    import mujoco
    design = elastic_design(pp, mjp.segments) if beam == "elastic" else None
    probe = mujoco.MjModel.from_xml_string(mjcf_text(pp, p_start, psi0, dt, mjp, beam, design=design))
    cal = contact_calibration(probe, pp, pp.contact.k_c, pp.contact.b_c, mjp.impedance)
    xml = mjcf_text(pp, p_start, psi0, dt, mjp, beam, solref=(-cal["stiffness"], -cal["damping"]), design=design)
    model = mujoco.MjModel.from_xml_string(xml)
    if mjcf_out is not None:
        Path(mjcf_out).write_text(xml)
    return BuiltModel(xml=xml, model=model, beam=beam, calib=cal, design=design)


def rotor_moment_map(model, data=None) -> np.ndarray:
    """The 6x8 map from rotor thrusts (actuator forces, N) to the body wrench [f_b; m_b] in F_b,
    from MuJoCo's actuator moment arms at the data's configuration (qpos0 when None).

    Generalised forces: slides = the force in F_n, ball = the moment in F_b; the force rows are
    rotated to F_b with the body's attitude."""
    import mujoco
    if data is None:
        data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                            data.moment_colind)
    Rm = data.xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ftx8")].reshape(3, 3)
    W = np.zeros((6, model.nu))
    W[0:3] = Rm.T @ moment[:, 0:3].T
    W[3:6] = moment[:, 3:6].T
    return W[:, :8]
