# The per-rule workflow tests (tests/workflow/test_rules.py): two 16^3 cases, 10 stabilised steps,
# the prolate and oblate reference branches on 7 reduced volumes around the cases' 0.9 (the
# stomatocyte alone takes 13 times as long as both). Every model and run value that
# config/config.yaml sets is set here too, so that the fixtures do not follow the default config.
# After changing this file: python tests/workflow/regenerate.py
grid:
  n: 16
sweep:
  oblate: [0.9]
  prolate: [0.9]
  discocyte: []   # (the default config's discocytes are inherited otherwise)
  dumbbell: []
  stomatocyte: []
cases:            # an explicit case, for the rules that only explicit cases have (case_figure)
  ellipsoid:
    shape: ellipsoid
    a: 0.3
    b: 0.3
    c: 0.2
shape:
  equivalent_radius: 0.18
model:
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6
  time_stepping: stabilised
  stabiliser_symbol: isotropic
  redistance_every: 0
  redistance_spread: false
run:
  t_end: 5.0e-5
  dt: 5.0e-6
  dt_gain: 100     # the default config's 1000 is inherited otherwise (dt is given: no effect on the step)
  time_accuracy: null
  diagnostics_every: 5
  output_interval: 0.0125
  stationary_window: 0.01
  stationary_velocity: 0.1
  stationary_rate: 0.1
reference:
  taus: [0.87, 0.88, 0.89, 0.90, 0.91, 0.92, 0.93]
  branches: [prolate, oblate]
