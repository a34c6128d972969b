# The admittance node's reference r_q(t) (Section 3): a quintic (minimum-jerk) approach from p_start
# to p_T0 over T_approach, then hold, yaw psi0. ROS 2 layout; loaded strictly by
# ftx8_control.reference.load_reference_params. The node reads this file from its config_dir, or the
# one its run parameter reference_file names (the launcher writes the scenario's there, so a
# simulated run flies the reference its scenario starts from). SI units, NED.
admittance:
  ros__parameters:
    reference:
      p_start: [0.0, 0.0, 0.0]  # m, r(0) (Sec. 4: the origin)
      p_T0: [1.0, 1.0, -1.0]    # m, target, held (Sec. 4: the undeformed beam tip)
      T_approach: 3.0           # s, approach duration (the paper gives no law; see scenarios/yb.yaml)
      psi0: 0.0                 # rad, yaw, held
