# The first robustness map (docs/beyond.md section 9), part 2: as studies/robustness.yaml plus sensor
# noise, 1000 points. The sensor model runs inside the compiled fused loop (ftx8_sim.sensor.sensor_kernel),
# so a sensor-on 40-s run costs what a sensor-off one does.
#   .venv/bin/python scripts/montecarlo.py studies/robustness_noise.yaml --out results/robustness_noise --workers 2
title: Robustness map over alpha, mass error, K_F and sensor noise
samples: 1000             # points; x 2 cases x 2 controllers = 4000 runs
sampling: lhs
seed: 17
cases: [yb, zb]
controllers: [fa, aa]
t_end: 40.0
parameters:
  alpha: {min: 0.25, max: 4.0, log: true}
  "vehicle.yaml:/**.vehicle.mass": {min: 0.8, max: 1.3, scale: true, plant_only: true, name: mass_scale}
  "control.yaml:observer.observer.K_F": {min: 0.5, max: 200.0, log: true}
  noise:                                            # x the stand-in bridge's noise (docs/beyond.md 6)
    min: 0.0
    max: 3.0
    keys:
      "sim.yaml:ftx8_sim.sensor.noise_p": 1.0e-3    # m
      "sim.yaml:ftx8_sim.sensor.noise_att": 2.0e-3  # rad
      "sim.yaml:ftx8_sim.sensor.noise_v": 5.0e-3    # m/s
      "sim.yaml:ftx8_sim.sensor.noise_omega": 5.0e-3  # rad/s
      "sim.yaml:ftx8_sim.sensor.noise_w": 2.0       # rad/s
  "sim.yaml:ftx8_sim.sensor.seed": {min: 1, max: 1000000, name: noise_seed, map: false}  # a realisation per point
fixed:
  "sim.yaml:ftx8_sim.sensor.enabled": true          # noise 0 then measures the true state
maps:
  bins: 8
