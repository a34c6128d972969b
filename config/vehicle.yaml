# FT-X8 vehicle and rotors: Table 1 of the paper plus the quantities it does not give.
# ROS 2 parameter-file layout; "/**" so every node (simulator, observer, position, attitude) reads
# the same vehicle. Loaded strictly by ftx8_interfaces_py.config (unknown/missing keys, bad types and
# out-of-range values are errors). SI units; angles in degrees only where the name says _deg.
/**:
  ros__parameters:
    vehicle:
      mass: 0.95                 # kg, Table 1
      g: 9.81                    # m/s^2
      # J, C_t, C_r: not in the paper. J ~ diag(4, 4, 7) g m^2 is a 0.95 kg X8 with 88.5 mm arms
      # (eight ~40 g motors at r = 88.5 mm give ~2.5e-3 about x/y plus the frame and battery).
      J: [4.0e-3, 4.0e-3, 7.0e-3]   # kg m^2
      C_t: [0.1, 0.1, 0.1]       # N s/m; small parasitic drag (0.1 m/s gives 10 mN)
      C_r: [1.0e-3, 1.0e-3, 1.0e-3] # N m s; rotor in-plane damping order of magnitude
      k_f: 1.21e-6               # N s^2/rad^2, Table 1
      k_m: 1.04e-8               # N m s^2/rad^2, Table 1
      tau_motor: 0.15            # s, Table 1
      w_min: 350.0               # rad/s, Table 1
      w_max: 1774.0              # rad/s, Table 1
      beta_deg: 31.0             # deg, Table 1
      arm_length: 0.0885         # m, Table 1 (D = 2 l = 0.177 m reproduces Lambda)
      h_t: 0.035                 # m, Table 1: upper rotors (1-4) at z_b = -h_t
      h_b: 0.020                 # m, Table 1: lower rotors (5-8) at z_b = +h_b
      lower_effectiveness: 0.8   # -, Section 2: lower rotor of each coaxial pair
      # Rotor numbering, tilt axes and spins are derived from the paper's Lambda (see
      # ftx8_sim/vehicle.py): pairs (1,6), (2,5), (3,8), (4,7) share an (x, y) position and
      # counter-rotate; which of a pair is "upper" is our choice (1-4), the paper does not say.
    rotor_model:
      # The CONTROLLERS' rotor model Lambda_c = Lambda diag(e) (observer, position MRAC regressor,
      # allocation; ftx8_control/rotor_model.py). The plant never reads it (it uses the geometry
      # above). Section 2 models the lower rotor of each coaxial pair "by assigning ... an
      # effectiveness factor of 0.8", so the controllers know it (rotors 5-8 are the lower ones);
      # the rotor heights stay unmodelled (the MRAC's model error). All 1.0 = the paper's nominal Lambda.
      effectiveness: [1.0, 1.0, 1.0, 1.0, 0.8, 0.8, 0.8, 0.8]   # -
