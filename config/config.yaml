# Default sweep at 64^3: 24 cases from tau = 0.55 to 0.97 on the oblate/discocyte, prolate/dumbbell
# and stomatocyte families (measured: docs/validation.md, "The phase diagram across the tau range").
# config/sweep32.yaml is the former 32^3 sweep (12 cases, a few minutes; energies 1-4.5 % low).
# Resolution at 64^3 (vesiflow.model.shapes checks; thickness = thinnest part, radius = smallest
# curvature radius, in cells):
#   oblate spheroids (R0 = 0.2) only from tau = 0.85 (rim radius c^2/a 3.4 cells; 0.80: 2.7, 0.70: 1.75);
#   discocytes (the oblate branch's own profile, R0 = 0.35) from tau = 0.58 (4.4 cells across the
#     dimpled centre; tau = 0.55 is 2.7 cells and refused: the oblate branch below 0.58 needs >= 72^3
#     at this R0, which the box bounds at 0.35 for 64^3);
#   prolate spheroids (R0 = 0.2) down to 0.75 (pole radius a^2/c 2.4 cells), dumbbells (R0 = 0.18,
#     the largest that fits tau = 0.55 with 4 cells to the walls) below;
#   stomatocytes (R0 = 0.48, the largest the box allows at tau = 0.64) from tau = 0.58 (mouth
#     6.8-10.1 cells wide, neck radius 3.3-4.6 cells). Below 0.58 the mouth is under 7 cells and
#     the 64^3 model pulls it to 4.7-4.9 cells whatever R0 (0.40, 0.44, 0.48 measured): tau = 0.52
#     and 0.55 end +1.1..+1.2 % above their branch, +0.75..+1.0 % of it already in the unrelaxed
#     shape (the delta's smoothing at the saddle-shaped neck); they need a mouth of >= 7 cells,
#     i.e. >= 76^3 at R0 = 0.48 (not run; docs/validation.md, "The thin stomatocytes").
# Time stepping (issue 18): the stabiliser damps only the wavenumbers the explicit step of that dt
# cannot carry (stabiliser_symbol: selective); time_accuracy: 0.05 keeps dt * (shape-scale rate)
# <= 0.05 and the selective symbol's fitted slowdown of the shape <= 1.05 (116-161x the explicit
# step for R0 <= 0.2, 84x for the discocytes); phi is redistanced every 10 steps, each correction
# spread over the next 10 (without it, or redistanced only when the band's |grad phi| has
# distorted, the energy creeps and runs miss their stationarity stop; every 25, the default until
# session 19, the dumbbell tau = 0.60 broke the energy law by 1.1e-4 and the near-sphere's fitted
# rate was 7 % slow at 64^3: docs/validation.md, "Session 19"). Time is then physical for
# 19 of the 24 cases (run.nc and sweep.nc: time_axis). Not for the discocyte tau = 0.58, thinner
# (4.4 cells) than 4 eps: at physical-time steps its dimple collapses (the large step's stabiliser
# holds it); nor for the stomatocytes (family_run below): at physical time (53x) they take 3300
# steps, 8 min each, and are still not stationary at t = 0.05, so they take equilibrium-sized
# steps (1000x; time_axis says not physical). docs/validation.md, "Time accuracy", sessions
# 13-15. config/equilibrium.yaml keeps the former stepping (equilibria only, a fifth of the steps).
# Each run stops when stationary (window 0.01: max|u| < 0.1, e and tau changing by < 0.1 per unit
# time, relative for e) or at the cap t = 0.05.
# The revolved families can start off axisymmetry (shape.perturbation, e.g. discocyte: {amplitude:
# 0.03, mode: 2, seed: 0}); not the default: the m = 2 mode decays with e-folding times 0.3-0.6,
# 6-12 times the cap.
grid:
  n: 64
sweep:
  oblate: [0.85, 0.90, 0.95, 0.97]
  discocyte: [0.58, 0.62, 0.66, 0.70, 0.75, 0.80]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95, 0.97]
  dumbbell: [0.55, 0.60, 0.65, 0.70]
  stomatocyte: [0.58, 0.60, 0.62, 0.64]
shape:
  equivalent_radius: 0.2
  family_radius:
    discocyte: 0.35
    dumbbell: 0.18
    stomatocyte: 0.48
model:
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6
  time_stepping: stabilised
  stabiliser_symbol: selective
  redistance_every: 10
  redistance_spread: true
run:
  t_end: 0.05
  dt_gain: 1000
  time_accuracy: 0.05
  diagnostics_every: 5
  output_interval: 0.0125
  stationary_window: 0.01
  stationary_velocity: 0.1
  stationary_rate: 0.1
family_run:
  stomatocyte:
    time_accuracy: null
