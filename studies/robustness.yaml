# The first robustness map (docs/beyond.md section 9), part 1: beam scaling, plant-mass error and
# observer bandwidth together, both cases, FA and AA, full 40-s Section 4 scenarios, sensor model off
# (the true state, as the paper; the compiled fused batch loop). Part 2 with sensor noise:
# studies/robustness_noise.yaml.
#   .venv/bin/python scripts/montecarlo.py studies/robustness.yaml --out results/robustness --workers 2
title: Robustness map over alpha, mass error and K_F
samples: 1000             # points; x 2 cases x 2 controllers = 4000 runs
sampling: lhs
seed: 16
cases: [yb, zb]
controllers: [fa, aa]
t_end: 40.0
parameters:
  alpha: {min: 0.25, max: 4.0, log: true}           # Section 4.1's beam scaling, 16x range
  "vehicle.yaml:/**.vehicle.mass":                  # the plant's mass / Table 1's 0.95 kg: -20 % .. +30 %
    {min: 0.8, max: 1.3, scale: true, plant_only: true, name: mass_scale}
  "control.yaml:observer.observer.K_F": {min: 0.5, max: 200.0, log: true}   # observer bandwidth, 1/s
maps:
  bins: 8
