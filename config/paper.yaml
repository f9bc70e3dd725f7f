# The paper's two cases (section 3.2) at 64^3 with its parameters: the ellipsoid
# a = b = 0.35, c = 0.1 (exact tau = 0.643527, quoted 0.6) and the dumbbell alpha = 0.22,
# w = 0.13, r = 0.18 (exact tau = 0.765277, quoted 0.77).
#   snakemake -j2 --configfile config/paper.yaml --directory paper    (outputs under paper/results/)
# Stabilised time steps (README, "Time stepping"): to the paper's t = 4.5 in ~15.8k steps per
# case (explicit membrane forces would need dt ~ 2.9e-7, ~1.6e7 steps). Both cases reach t = 4.5,
# also at twice the step (dt_gain 2000): docs/validation.md#the-papers-cases (run times, end
# states); the stabiliser slows the large-scale transient: docs/validation.md#time-accuracy.
grid:
  n: 64
sweep:            # empty lists replace the default config's families (it is always read first)
  oblate: []
  prolate: []
  discocyte: []
  dumbbell: []
  stomatocyte: []
cases:
  paper-ellipsoid: {shape: ellipsoid, a: 0.35, b: 0.35, c: 0.1}
  paper-dumbbell: {shape: dumbbell, alpha: 0.22, w: 0.13, r: 0.18}
model:
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  time_stepping: stabilised
  area_constraint: 0.0   # the paper's model: local stretching only (the default config's kappa = 1e6 would be inherited)
  stabiliser_symbol: isotropic   # the paper's scheme: never redistanced, the step of dt_gain alone (the
  redistance_every: 0            # default config's time-accurate stepping would be inherited otherwise)
  redistance_spread: false
run:
  time_accuracy: null
  t_end: 4.5
  dt_gain: 1000        # dt = 2.9e-4 at 64^3 (1000x the explicit bending limit), 15.7k steps
  diagnostics_every: 50
  output_interval: 0.5
  stationary_window: null   # no stationarity stop: the paper's figures need the whole run to t = 4.5
