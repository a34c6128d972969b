# FT-X8 contact scenario physics: cantilever beam tip, contact law, contact arm and plant integration.
# ROS 2 parameter-file layout (node ftx8_sim), loaded strictly by ftx8_sim.plant.load_plant_params:
# unknown or missing keys, wrong types and out-of-range values stop with an error naming the file,
# the key, the value and the bound. SI units. The scenario (config/scenarios/*.yaml) supplies the
# arm axis a_b, the beam scale alpha and the undeformed tip p_T0.
ftx8_sim:
  ros__parameters:
    beam:                        # Table 2; decoupled tip model on the inertial axes, unscaled
      L_B: 1.0                   # m, beam length; base at p_T0 - L_B x_n (Section 4)
      M_B: [0.10, 0.02, 0.02]    # kg, tip mass diag (x axial, y, z)
      C_B: [204.74, 0.25, 0.25]  # N s/m, tip damping diag
      K_B: [2.6e+6, 10.78, 10.78] # N/m, tip stiffness diag (x: 811 Hz axial mode; y, z: 3.7 Hz)
    contact:                     # Table 2; eq. (9)
      k_c: 600.0                 # N/m, contact stiffness
      b_c: 2.41                  # N s/m, contact damping
      delta_max: 0.02            # m, penetration limit (k_c delta_max = F_max,c)
      F_max_c: 12.0              # N, contact force limit; also clamps the total incl. b_c delta'
                                 #   (docs/paper-notes.md, note 12: saturating delta alone does not bound it)
    arm:                         # Section 4
      r_a_b: [0.0, 0.0, 0.0]     # m, arm base in F_b. Not given by the paper: at the CoM, because the
                                 #   reference is the beam tip itself (docs/paper-notes.md, note 9); then the
                                 #   contact force is along a_b and gives no moment.
      s_star: 0.02               # m, hold value s* of the prescribed tip offset
      T1: 10.0                   # s, start of the ramp; no contact wrench before T1
      T_ramp: 3.0                # s, cosine ramp duration (up and, symmetrically, down)
      T_hold: 20.0               # s, hold at s*
    plant:
      substeps: 1                # -, sub-steps per 1 ms step. Not a paper quantity: the beam is
                                 #   advanced exactly (ZOH), the contact implicitly and the body at
                                 #   2nd order, so 1 ms needs no sub-steps (test/unit/test_plant_beam.py
                                 #   compares with 20 sub-steps); raise it only for studies of the scheme.
    sensor:                      # ftx8_sim/sensor.py; the paper's simulation measures the true state: off
      enabled: false             # -, true: the controllers get the noisy, biased, delayed measurement below
      seed: 1                    # -, noise generator seed (runs repeat bit for bit)
      latency_steps: 0           # steps (1 ms each), measurement delay of odometry and rotor speeds
      noise_p: 0.0               # m, position noise std (motion capture ~0.2-1 mm)
      noise_att: 0.0             # rad, attitude noise std (~1-5 mrad)
      noise_v: 0.0               # m/s, velocity noise std (~2-10 mm/s)
      noise_omega: 0.0           # rad/s, gyro noise std at 1 kHz (~2-10 mrad/s)
      noise_w: 0.0               # rad/s, rotor speed noise std (ESC estimate, ~1-10 rad/s)
      noise_f: 0.0               # N, force sensor noise std (output only, not used by the controllers)
      bias_p: [0.0, 0.0, 0.0]    # m
      bias_v: [0.0, 0.0, 0.0]    # m/s
      bias_omega: [0.0, 0.0, 0.0] # rad/s
      bias_w: 0.0                # -, relative rotor speed scale error
      bias_f: [0.0, 0.0, 0.0]    # N, force sensor bias in F_b
    command_loss:                # ftx8_sim/command_loss.py: the simulated vehicle's own reaction when no good
                                 #   rotor command came for max_age_s + hold_s (+ the simulator's command_grace_s),
                                 #   as an autopilot leaves offboard (PX4: COM_OF_LOSS_T, then COM_OBL_RC_ACT)
      reaction: hold             # hold | land | disarm. hold: contact work is flown close to a structure, where
                                 #   a descent or a fall is the worse outcome; it is the stand-in for the
                                 #   autopilot's position hold (docs/paper-notes.md)
      retake: arm                # arm: the controllers take the vehicle back only after a new arm request
                                 #   (bridge/arm true), as PX4 requires; fresh: as soon as their commands are fresh
      hold_omega: 4.0            # rad/s, position hold natural frequency (critically damped PD)
      att_omega: 8.0             # rad/s, attitude hold natural frequency (critically damped PD)
      land_speed: 0.5            # m/s, descent speed of land (level)
