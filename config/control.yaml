# Controller chain parameters (Section 3 of the paper), one entry per controller node.
# ROS 2 layout; loaded strictly by ftx8_interfaces_py.config via ftx8_control.chain.load_chain_params
# (unknown/missing keys, wrong types and out-of-range values are errors). SI units.
# Where the paper gives no value the comment says why this one.
observer:
  ros__parameters:
    observer:
      # [16] only; docs/paper-notes.md, "The wrench observer": K_F ~ 0.5..2 1/s gives FA transients like the paper's
      K_F: 1.0                 # 1/s, force estimate time constant 1 s
      K_tau: 5.0               # 1/s, yaw moment: no contact moment in the scenarios, faster is harmless
      # Tare (force-sensor style): bias tracked in free flight, frozen before contact at T1 = 10 s.
      # Off: with the rotor model's known 0.8 effectiveness the free-flight bias is < 1e-5 N and the
      # tare changes no metric (measured, docs/beyond.md section 5). Needed (9.5 s) with the nominal
      # Lambda (rotor_model.effectiveness all 1: 1.04 N lift bias) or a rotor-speed sensor bias.
      bias_freeze_time: 0.0    # s, 0 disables
      bias_tau: 0.5            # s, bias tracker time constant (settles 19x within the 10 s approach)
admittance:
  ros__parameters:
    fa:                        # Section 4: M_q = 1, zeta_q = 1, T_set^c = 2 s -> w = 2, K = 4, C = 4
      M: [1.0, 1.0, 1.0, 1.0]          # kg (kg m^2 for psi)
      zeta: [1.0, 1.0, 1.0, 1.0]       # -
      T_set: [2.0, 2.0, 2.0, 2.0]      # s
    aa:
      ref_T_set: [3.0, 3.0, 3.0, 3.0]  # s, Section 4: 1.5 T_set^c -> w' = 4/3 rad/s
      ref_zeta: [1.0, 1.0, 1.0, 1.0]   # -, Section 4
      Q: [1.0, 1.0]                    # -, not given: identity
      Gamma_1: 50.0                    # -, Section 4
      Gamma_2: 50.0                    # -, Section 4
      Gamma_r: 50.0                    # -, Section 4
      Gamma_d: 50.0                    # -, Section 4
      comp_omega: [2.0, 2.0, 2.0, 2.0] # rad/s, ideal compliance = the FA model (the initial values)
      comp_zeta: [1.0, 1.0, 1.0, 1.0]  # -, as FA
      b_star: [1.0, 1.0, 1.0, 1.0]     # 1/kg, not given: 1/M_q (docs/paper-notes.md, note 4)
      Q_c: [1.0, 1.0]                  # -, not given: identity
      # eq. (8) leaves out u, so large gains collapse M_hat (docs/paper-notes.md, note 2): keep small
      Gamma_a1: 1.0                    # -
      Gamma_a0: 1.0                    # -
      Gamma_b: 0.1                     # -
      # Projection boxes (not given): around the ideal gains K1* = K - M w'^2 = 2.22,
      # K2* = C - 2 w' M = 1.33, Kr* = M w'^2 = 1.78, Kd* = 0 at M_hat = 1, with room for M_hat
      # in [0.5, 2] and a0, a1 in the ranges below
      K1_bounds: [-20.0, 30.0]         # N/m
      K2_bounds: [-10.0, 20.0]         # N s/m
      Kr_bounds: [0.0, 20.0]           # N/m (>= 0: the reference must pull toward r)
      Kd_bounds: [-5.0, 5.0]           # N, about 40 % of the 12 N contact force limit
      a1_bounds: [1.0, 10.0]           # 1/s, C/M: zeta in [0.25, 2.5] at w = 2
      a0_bounds: [1.0, 16.0]           # 1/s^2, K/M: w in [1, 4] rad/s
      b_bounds: [0.5, 2.0]             # 1/kg, M_hat in [0.5, 2] (docs/paper-notes.md, note 2)
      proj_eps: 0.1                    # -, projection acts in the outer ~5 % of each box
position:
  ros__parameters:
    position:
      T_set: 1.0               # s, Section 4: T_set^p = 1 s -> w_p = 4 rad/s
      zeta: 1.0                # -, Section 4: critically damped
      Q: [100.0, 1.0]          # -, not given: weights position error (docs/paper-notes.md, note 13)
      Gamma_x: [1.0, 1.0]      # -, not given (docs/paper-notes.md, note 13)
      Gamma_r: 1.0             # -, not given
      Gamma_Theta: 2.0         # -, not given; Phi normalised by m g
      Gamma_d: 10.0            # -, not given; 1-D analysis with the 0.15 s motor lag: unstable above ~33
      Kx1_bounds: [-64.0, -4.0]   # 1/s^2, around K_x* = -w_p^2 = -16 (w_p in [2, 8] rad/s)
      Kx2_bounds: [-16.0, -2.0]   # 1/s, around K_x* = -2 w_p = -8
      Kr_bounds: [4.0, 64.0]      # 1/s^2, around K_r* = 16
      Theta_bounds: [-5.0, 5.0]   # m/s^2, covers a +-50 % mass/thrust error at hover (0.5 g)
      Kd_bounds: [-5.0, 5.0]      # m/s^2, 4.75 N on 0.95 kg: > the 12 N limit's share per axis
      proj_eps: 0.1               # -
attitude:
  ros__parameters:
    attitude:
      # PX4-style cascade [15]; gains not given. The first set tried (1.5; 4, 2, 0.2; docs/paper-notes.md,
      # "The inner loop and the allocation") is far too
      # slow for the unmodelled force-to-moment coupling of the real rotor heights (0.037 / 0.056
      # N m per N of lateral force: ~10 rad/s^2 per N on J = 4e-3): with it a 1 m y step tilts
      # the vehicle 0.38 rad. Chosen by a grid on the closed chain (real geometry, 0.15 s motors,
      # 1 m y step: max tilt 0.011 rad, peak tracking error 27 mm) and on a tilted start
      # (0.1, -0.1, 0.2) rad (error < 1 mrad after 2 s); rate_I >= 300 destabilises yaw.
      att_P: [8.0, 8.0, 8.0]        # 1/s
      rate_P: [80.0, 80.0, 80.0]    # 1/s (times J)
      rate_I: [150.0, 150.0, 150.0] # 1/s^2 (times J)
      rate_D: [1.5, 1.5, 1.5]       # - (times J)
      rate_int_limit: [200.0, 200.0, 200.0]   # rad/s^2, anti-windup: 0.8 N m on J = 4e-3
      rate_max: [6.0, 6.0, 4.0]     # rad/s
      d_filter_tau: 0.01            # s, D-term low-pass (rate noise)
      allocation:
        # degradation order when infeasible: roll/pitch moments and f_z first, then yaw, then f_x, f_y
        weights: [1.0, 1.0, 1.0e+4, 1.0e+4, 1.0e+4, 100.0]
        tol: 1.0e-9                 # N
