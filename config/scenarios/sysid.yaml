# Identification flight ("sysid" scenario): hover, then per-axis smooth steps in the position and yaw
# setpoints, flown by the unchanged controllers, about 60 s, no contact. Loaded strictly by
# ftx8_sim.scenario.load_scenario("sysid") (section scenario: the keys of a Section 4 scenario;
# section excitation: ftx8_control.excitation.ExcitationParams, the controllers' reference). Not a
# Section 4 case: the tables, reproduction, studies and figures iterate over yb and zb only
# (ftx8_sim.scenario.CASES). Flown by scripts/launch.py --scenario sysid (the node graph),
# scripts/simulate.py --scenario sysid and scripts/sysid_flight.py (the batch flight).
/**:
  ros__parameters:
    scenario:
      name: sysid
      a_b: [0.0, 1.0, 0.0]      # -, arm axis (the arm moves after T1, but the beam is far away)
      alpha: 1.0                # -
      alphas: [1.0]             # -
      p_start: [0.0, 0.0, 0.0]  # m, p_n(0)
      psi0: 0.0                 # rad
      # the beam tip is put 5 m away (beam base at p_T0 - L_B x_n): the arm never touches it, so the
      # external wrench is zero and eqs. (1)-(4) hold with f_e = 0, tau_e = 0 (what identify.py assumes)
      p_T0: [5.0, 5.0, -1.0]    # m
      T_arr: 10.0               # s, unused (no approach to the beam)
      T_approach: 3.0           # s, = excitation.T_climb
      t_end: 60.0               # s
      dt: 0.001                 # s
      controller: aa
      vehicle_file: vehicle.yaml
      sim_file: sim.yaml
      control_file: control.yaml
    excitation:
      p_start: [0.0, 0.0, 0.0]  # m, = scenario.p_start
      p_hover: [0.0, 0.0, -1.0] # m, 1 m up
      psi0: 0.0                 # rad, = scenario.psi0
      T_climb: 3.0              # s
      T_hover: 4.0              # s
      axes: [x, y, z, psi]
      # peak r'' = 5.77 (jump) / T_move^2: the largest jump on a 0.8-s move is 1.5 amplitudes
      # (-1 -> 0.5, -0.5 -> 1), on a 1.2-s move 2 (1 -> -1): x, y up to 2.0 m/s^2 (~2 N of lateral
      # force, inside the tilted rotors' range), z 2.7 m/s^2, yaw 4.1 rad/s^2 (~0.03 N m). Flown on
      # the perturbed plants of docs/sysid.md: rotor commands 826-1392 rad/s, no allocation saturation.
      amplitude: [0.15, 0.15, 0.2, 0.3]   # m, m, m, rad
      levels: [1.0, -1.0, 0.5, -0.5, 1.0, 0.0]   # -, a doublet, a half doublet, back to 0
      T_move: 0.8               # s, moves 1, 3, 5 of each axis
      T_move_alt: 1.2           # s, moves 2, 4, 6 (the 2-amplitude move among them)
      T_dwell: 1.0              # s
      T_tail: 4.0               # s
