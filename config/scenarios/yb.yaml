# Section 4.1 of the paper: y_b contact-arm case. Loaded strictly by ftx8_sim.scenario.
/**:
  ros__parameters:
    scenario:
      name: yb
      a_b: [0.0, 1.0, 0.0]        # -, contact-arm axis in F_b (Sec. 4.1)
      alpha: 1.0                # -, beam scaling; --alpha overrides
      alphas: [0.25, 1.0, 1.25]   # -, the paper's robustness set (Table 3)
      p_start: [0.0, 0.0, 0.0]  # m, p_n(0) (Sec. 4)
      psi0: 0.0                 # rad
      p_T0: [1.0, 1.0, -1.0]    # m, undeformed beam tip (Sec. 4)
      T_arr: 10.0               # s, arrival by T_arr = T1 (Sec. 4)
      # The paper gives no approach law. A quintic (minimum-jerk) over 3 s is C2 (r'' exists, which
      # AA's nu_q needs, docs/paper-notes.md, note 6) and leaves 7 s for the 3-s AA reference model and the
      # 1-s position model to settle before contact at T1 = 10 s (docs/paper-notes.md, note 10, z_b case).
      T_approach: 3.0           # s
      t_end: 40.0               # s; contact ends at T1 + 2 T_ramp + T_hold = 36 s
      dt: 0.001                 # s, T_s = 1 ms (Sec. 4)
      controller: aa
      vehicle_file: vehicle.yaml
      sim_file: sim.yaml
      control_file: control.yaml
