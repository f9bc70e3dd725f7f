# The former default sweep, at 32^3 (snakemake -j2 --configfile config/sweep32.yaml): oblate (5
# target reduced volumes) and prolate (5) spheroids at the membrane area of a sphere of radius
# R0 = 0.2, and two discocytes (the oblate branch's own equilibrium profile,
# vesiflow.model.shapes.discocyte) at R0 = 0.3, 32^3 cells on [0,1]^3, the paper's parameters,
# stabilised time steps (dt = 2.3e-4 at 32^3, 100x the explicit bending limit) to t = 0.05, about
# ten relaxation times Wc R0^3 / alpha at R0 = 0.2. The oblate spheroids at tau = 0.65 and 0.70 are
# refused at 32^3 (rim curvature radius c^2/a = 0.70 and 0.88 cells < 1): the discocytes at those tau
# replace them. Oblate tau = 0.60 and 0.55 are left out (run them at 48^3 or more).
# The global area constraint keeps tau, the sweep's variable, where the case put it.
# Its oblates and discocytes do not keep the energy law (their total energy rises at every record
# after the transient, e by +0.2..+2.4 % by t = 0.05); the prolates hold. Energies, errors and
# the energy law: docs/validation.md#phase-diagram-sweep and "Target 4 on the 32^3 sweep".
grid:
  n: 32
sweep:
  oblate: [0.75, 0.80, 0.85, 0.90, 0.95]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95]
  discocyte: [0.65, 0.70]
  dumbbell: []      # empty lists replace the default config's families (it is always read first)
  stomatocyte: []
shape:
  equivalent_radius: 0.2
  family_radius:
    discocyte: 0.3   # 3.7 / 5.0 cells across the dimpled centre at 32^3 (2.4 / 3.3 cells at R0 = 0.2)
model:              # vesiflow.model.params.Params; omitted keys take the paper's values
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6   # global area constraint: We = 1e-4 alone lets the area fall by 4-27 % by t = 0.005
  time_stepping: stabilised # implicit stabiliser: dt = 100x the explicit bending limit (README, "Time stepping")
  stabiliser_symbol: isotropic   # the former default stepping (equilibria only; the default config's
  redistance_every: 0            # time-accurate stepping would be inherited otherwise)
  redistance_spread: false
run:
  time_accuracy: null
  t_end: 0.05             # the time cap
  stationary_window: 0.01 # stop when stationary over this window: max|u| < 0.1 and e, tau change by
  stationary_velocity: 0.1  # < 0.1 per unit time (relative for e); measured at 32^3 without it: max|u|
  stationary_rate: 0.1      # falls from 2-12 to 0.03-0.1 by t = 0.04, e then creeps by 0.02-0.15 per unit time
  diagnostics_every: 5
  output_interval: 0.0125
  dt_gain: 100
