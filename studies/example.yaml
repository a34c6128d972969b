# The study-file form (scripts/montecarlo.py studies/example.yaml --out DIR).
# Every key is described in src/ftx8_sim/ftx8_sim/study/spec.py.
samples: 16
sampling: random          # grid | random | lhs
seed: 7
cases: [yb]
controllers: [fa, aa]
t_end: 12.0
parameters:
  alpha: {min: 0.5, max: 2.0}                       # a scenario key
  "vehicle.yaml:/**.vehicle.mass": {min: 0.8, max: 1.2, plant_only: true}   # sweep.py's key form
