# The MuJoCo world (ftx8_sim/mujoco/): the second plant the controllers fly, generated from
# vehicle.yaml, sim.yaml and the scenario; these are only the settings MuJoCo needs beyond them.
# ROS 2 layout (node ftx8_sim), loaded strictly by ftx8_sim.mujoco.mjcf.load_mujoco_params.
ftx8_sim:
  ros__parameters:
    mujoco:
      substeps: 4               # -, MuJoCo steps per 1 ms control step (timestep 0.25 ms). The tip
                                #   beam's axial mode (K_B,x = 2.6e6 N/m on 0.1 kg, 5099 rad/s) is an
                                #   explicit joint spring in MuJoCo: omega h = 1.27 < 2 keeps it stable
                                #   (1 ms would not: 5.1); the contact mode (175 rad/s) is resolved.
      friction: 0.0             # -, Coulomb coefficient at the arm tip. Eq. (9) is normal-only and the
                                #   paper gives no friction, so 0 compares like for like; a plastic tip on
                                #   an aluminium beam would be ~0.3-0.5 (a study, not the cross-check).
      impedance: 0.001          # -, MuJoCo's constraint impedance d (solimp, constant). Small d makes
                                #   the soft contact a spring-damper f = (k r + b v) R / (R + A):
                                #   the damping within d A / A0 ~ 0.1 % of b_c (docs/mujoco.md).
      tip_radius: 0.005         # m, arm-tip sphere; its front point is the paper's p_c
      segments: 10              # -, rigid segments of the elastic cantilever (two bending hinges each)
