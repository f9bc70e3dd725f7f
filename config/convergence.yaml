# Convergence in the grid (issue 16): three cases, each on N = 32, 48, 64 and 96 cells per axis, at
# the same physical size (the dimensionless e and tau do not depend on R0; the time scale does):
#   discocyte tau = 0.62 (R0 = 0.32: 3.1 cells across its dimpled centre at 32^3; tau = 0.60 is
#     2.6 cells there and refused), prolate tau = 0.80 (R0 = 0.2), stomatocyte tau = 0.62
#     (R0 = 0.42: 3.8 cells across its mouth at 32^3).
#   snakemake -j2 --configfile config/convergence.yaml --directory convergence
#   (restrict to the coarse grids: append results/cases/<id>-n32/summary.nc ... as targets)
# Every run stops when stationary (window 0.02: max|u| < 0.1 and e, tau changing by < 0.1 per unit
# time, relative for e) or at the time cap t = 0.1; dt_gain 1000 on every grid. The equilibrium
# does not depend on dt, so 96^3 may run at the 64^3 physical step instead (an override file with
# grid: {n: [96]} and run: {dt_gain: 3375}). Errors, orders and the command for each table:
# docs/validation.md#phase-diagram-sweep, "Convergence" and "N = 96 convergence".
grid:
  n: [32, 48, 64, 96]
sweep:
  oblate: []
  prolate: [0.80]
  discocyte: [0.62]
  stomatocyte: [0.62]
  dumbbell: []
shape:
  equivalent_radius: 0.2
  family_radius:
    discocyte: 0.32
    stomatocyte: 0.42
cases: {}
model:
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6
  time_stepping: stabilised
  stabiliser_symbol: isotropic   # the former default stepping (equilibria only; the default config's
  redistance_every: 0            # time-accurate stepping would be inherited otherwise)
  redistance_spread: false
run:
  time_accuracy: null
  t_end: 0.1
  dt_gain: 1000
  diagnostics_every: 5
  output_interval: 0.025
  stationary_window: 0.02
  stationary_velocity: 0.1
  stationary_rate: 0.1
