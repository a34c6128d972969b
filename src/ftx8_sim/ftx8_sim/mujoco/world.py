"""Stepping the MuJoCo world: rotors and motor lag as actuators, the arm's prescribed s(t), the truth.

:class:`MujocoWorld` holds a compiled scenario model (:func:`ftx8_sim.mujoco.mjcf.build_model`)
and its ``MjData``; only MuJoCo integrates (``mj_step``, Euler with implicit joint damping, timestep
dt / substeps). Per control step of dt, with the rotor command ``w_cmd`` held (ctrl, clamped by
MuJoCo to [w_min, w_max]), the ``substeps`` MuJoCo steps run in one ``mj_step`` call after setting:

* the thrust gain: actuator force = gain * act with act = w (MuJoCo's ``filterexact`` state of
  ``tau w' = w_cmd - w``, exact for the held command as our plant's lag) and gain = k_f w_k of
  MuJoCo's rotor speed at the step's start, so the force is k_f w_k w(t) (eq. 4's k_f w^2 to first
  order; our plant uses the exact mean of k_f w^2 over the step: they differ by
  k_f w (w - w_k) <= k_f w |w' | dt / 2, a relative 1e-4 at the runs' |w'| ~ 0.3 rad/s per ms);
* the arm tip: the sphere's centre at ``r_a,b + (s - r) a_b`` in F_b with s = s(t + dt / 2) (Section
  4, :func:`ftx8_sim.arm.arm_profile`; the step's mean to second order), so its front point is the
  paper's p_c. It is moved as a geometry, not a joint: MuJoCo's contact damping sees the relative
  body velocities but not s'(t) (|b_c s'| <= 2.41 * 0.0105 = 25 mN during the ramps, none in the
  hold);
* the contact switch: MuJoCo's contact is disabled for t < T1 (our plant: "no contact wrench before
  T1", Section 4: w_e,b is applied after arrival).

Truth (:meth:`MujocoWorld.truth`, after ``mj_forward`` at the current state, the arm tip put at
s(t) for it): the contact force on
the beam tip in F_n from ``mj_contactForce`` (contact frame to world, the force on geom2 =
the beam face), its component on the interaction axis a_n = R a_b, the beam-tip deformation xi
(tip site minus p_T0) and the penetration (minus the contact distance).

mujoco and numpy; no rclpy.
"""
from __future__ import annotations

import math

import numpy as np

from ftx8_control.vehicle import hover_rotor_speeds
from ftx8_sim.arm import arm_profile

from .mjcf import BuiltModel, MujocoParams, build_model

__all__ = ["MujocoWorld", "Truth"]


def _rot(q) -> np.ndarray:
    """R_b^n of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q.tolist()
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class Truth:
    """Ground truth at the world's time: ``f_T_n`` (3, N, force on the beam tip in F_n), ``a_n``
    (3), ``xi`` (3, m), ``delta`` (m, penetration >= 0), ``s`` (m), ``p_c_n`` (3, m, arm tip)."""

    __slots__ = ("f_T_n", "a_n", "xi", "delta", "s", "p_c_n")

    def __init__(self, f_T_n, a_n, xi, delta, s, p_c_n):
        self.f_T_n, self.a_n, self.xi, self.delta, self.s, self.p_c_n = f_T_n, a_n, xi, delta, s, p_c_n


class MujocoWorld:
    """The scenario in MuJoCo (module doc).

    ``MujocoWorld(pp, p_start, psi0, dt, mjp, beam)``: ``pp`` the plant params (vehicle, beam,
    contact, arm, a_b, alpha, p_T0), the scenario's start and step, ``mjp`` :class:`MujocoParams`.
    ``step(w_cmd)`` advances dt; ``t``, ``measurement()`` (p_n, v_b, omega_b, q, w) and ``truth()``
    read it. Starts at rest at p_start with yaw psi0 and the hover rotor speeds of the real geometry
    (as :func:`ftx8_sim.plant.initial_state`).
    """

    def __init__(self, pp, p_start, psi0: float, dt: float, mjp: MujocoParams, beam: str = "tip",
                 built: BuiltModel | None = None, mjcf_out=None):
        import mujoco
        self._mj = mujoco
        self.pp, self.dt, self.mjp = pp, float(dt), mjp
        self.built = built or build_model(pp, p_start, psi0, dt, mjp, beam, mjcf_out=mjcf_out)
        m = self.model = self.built.model
        d = self.data = mujoco.MjData(m)
        self.substeps = int(mjp.substeps)
        self.h = m.opt.timestep
        vp = pp.vehicle
        self.k_f = vp.k_f
        self.a_b = np.array(pp.a_b, float)
        self.r_a = np.array(pp.arm.r_a_b, float)
        self.r_tip = mjp.tip_radius
        self.p_T0 = np.array(pp.p_T0, float)
        self._ga = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "arm_tip")
        self._gb = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "beam_face")
        self._site_tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "beam_tip")
        # cached views of model / data memory (a property read builds a new view: slow)
        self._gain = m.actuator_gainprm[:, 0]
        self._act = d.act
        self._ctrl = d.ctrl
        self._arm_pos = m.geom_pos[self._ga]
        self._qpos, self._qvel = d.qpos, d.qvel
        self._flag_contact = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self._f6 = np.zeros(6)
        w0 = hover_rotor_speeds(vp)
        self._qpos[0:3] = p_start
        self._qpos[3:7] = (math.cos(0.5 * psi0), 0.0, 0.0, math.sin(0.5 * psi0))
        self._act[:8] = w0
        self._ctrl[:8] = w0
        self.k = 0
        self._R_k = -1
        self._opt = m.opt
        self._contact_on = True
        self._arm_profile = arm_profile.py_func if hasattr(arm_profile, "py_func") else arm_profile
        self._set_arm(0.0)
        self._fresh = False

    # ------------------------------------------------------------------ stepping
    @property
    def t(self) -> float:
        """World time k dt (s), on the control grid."""
        return self.k * self.dt

    def _set_arm(self, t: float, lead: float = 0.5) -> None:
        """Arm tip at s(t + lead dt) and the contact switch for time ``t`` (a control step starting
        at t: lead 1/2, its mean; a readout at t: lead 0)."""
        a = self.pp.arm
        s, _ = self._arm_profile(t + lead * self.dt, a.T1, a.T_ramp, a.T_hold, a.s_star)
        self._arm_pos[:] = self.r_a + (s - self.r_tip) * self.a_b
        on = t >= a.T1
        if on != self._contact_on:
            opt = self._opt
            opt.disableflags = (opt.disableflags & ~self._flag_contact) if on else (opt.disableflags
                                                                                   | self._flag_contact)
            self._contact_on = on

    def step(self, w_cmd) -> None:
        """Advance dt with the rotor command ``w_cmd`` (8, rad/s) held; MuJoCo clamps it to its
        ctrlrange [w_min, w_max] as our plant does. One call of ``mj_step`` for the ``substeps``
        MuJoCo steps, with the arm tip at s(t + dt / 2) (the step's mean, to second order) and the
        thrust gain k_f w of the step's start (module doc)."""
        w = np.asarray(w_cmd, dtype=float)
        if w.shape != (8,) or not np.all(np.isfinite(w)):
            raise ValueError(f"MujocoWorld.step: w_cmd = {w_cmd!r} must be 8 finite rotor speeds")
        self._ctrl[:8] = w
        self._set_arm(self.t)
        np.multiply(self._act[:8], self.k_f, out=self._gain)
        self._mj.mj_step(self.model, self.data, self.substeps)
        self.k += 1
        self._fresh = False

    def _forward(self) -> None:
        """mj_forward at the current state with the arm tip at s(t) (not the last step's mean)."""
        if not self._fresh:
            self._set_arm(self.t, lead=0.0)
            self._mj.mj_forward(self.model, self.data)
            self._fresh = True

    # ------------------------------------------------------------------ reading
    def state(self):
        """(p_n, v_n, q, omega_b, w) copies: position and velocity in F_n, quaternion (w, x, y, z)
        body to F_n, body rates in F_b, the eight rotor speeds (MuJoCo's activations)."""
        qp, qv = self._qpos, self._qvel
        return qp[0:3].copy(), qv[0:3].copy(), qp[3:7].copy(), qv[3:6].copy(), self._act[:8].copy()

    def rotation(self) -> np.ndarray:
        """R_b^n (3, 3) of the world's attitude now (computed once per step)."""
        if self._R_k != self.k:
            self._R = _rot(self._qpos[3:7])
            self._R_k = self.k
        return self._R

    def measurement(self):
        """What the simulator publishes: ``ftx8_control.chain.Measurement`` (t, p_n, v_b, omega_b, q, w)."""
        from ftx8_control.chain import Measurement
        p, v_n, q, om, w = self.state()
        v_b = self.rotation().T @ v_n
        return Measurement(self.t, p, v_b, om, q, w)

    def truth(self) -> Truth:
        """Contact force (mj_contactForce), a_n, xi, penetration and s at the current state."""
        mj, m, d = self._mj, self.model, self.data
        self._forward()
        R = self.rotation()
        a_n = R @ self.a_b
        f = np.zeros(3)
        delta = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} != {self._ga, self._gb}:
                continue
            mj.mj_contactForce(m, d, i, self._f6)
            frame = c.frame.reshape(3, 3)              # rows: normal, tangent 1, tangent 2 (world)
            fw = frame.T @ self._f6[0:3]               # force of geom1 on geom2, world frame
            f += fw if c.geom2 == self._gb else -fw
            delta = max(delta, -float(c.dist))
        xi = d.site_xpos[self._site_tip] - self.p_T0
        a = self.pp.arm
        s, _ = self._arm_profile(self.t, a.T1, a.T_ramp, a.T_hold, a.s_star)
        p_c = self._qpos[0:3] + R @ (self.r_a + s * self.a_b)
        return Truth(f, a_n, xi.copy(), delta, s, p_c)
