# Default sweep: 24 cases at 64^3 from tau = 0.55 to 0.97 on the oblate/discocyte, prolate/dumbbell
# and stomatocyte families, the paper's parameters with a global area constraint, stopped when
# stationary. Every other config is merged over this one: sweep32.yaml (the former 32^3 sweep),
# equilibrium.yaml (the former stepping), convergence.yaml, paper.yaml.
# Measured: docs/validation.md#phase-diagram-sweep (the sweep), #time-accuracy-summary (its
# stepping), #redistancing-summary (its redistancing).
#
# sweep: target reduced volumes per family. Each range starts where the family is resolved at 64^3
#   (vesiflow.model.shapes refuses a family member under 3 cells of thickness or 1 cell of
#   curvature radius, and warns under 6 and 3 cells; docs/validation.md#phase-diagram-sweep):
#   oblate spheroids from 0.85 (rim radius c^2/a 3.4 cells; 0.80: 2.7, 0.70: 1.75);
#   discocytes from 0.58 (4.4 cells across the dimpled centre; 0.55: 2.7 cells, refused; below
#     0.58 the oblate branch needs >= 72^3 at the largest R0 the box allows, 0.35);
#   prolate spheroids down to 0.75 (pole radius a^2/c 2.4 cells), dumbbells below;
#   stomatocytes from 0.58 (mouth 6.8-10.1 cells, neck radius 3.3-4.6 cells): a narrower mouth is
#     pulled to 4.7-4.9 cells by the 64^3 model and ends above its branch; tau = 0.52 and 0.55
#     need >= 76^3 at R0 = 0.48 (docs/validation.md, "The thin stomatocytes").
# shape: equivalent_radius, R0 of the spheroids. family_radius: R0 of the revolved families, the
#   largest that fits the box (discocyte 0.35; dumbbell 0.18, 4 cells to the walls at tau = 0.55;
#   stomatocyte 0.48, at tau = 0.64). shape.perturbation (e.g. discocyte: {amplitude: 0.03, mode: 2,
#   seed: 0}) starts a revolved family off axisymmetry; not the default: the m = 2 mode decays with
#   e-folding times 0.3-0.6 against the cap t = 0.05 (docs/validation.md, "Perturbed starts of the
#   revolved families").
# model: the paper's Re, We, Wc. area_constraint (kappa): the global area constraint, which keeps
#   tau where the case put it. time_stepping: stabilised, with stabiliser_symbol: selective: the
#   stabiliser damps only the wavenumbers that the explicit step of that dt cannot carry.
#   redistance_every: 10 with redistance_spread: phi becomes the signed distance of its zero set
#   every 10 steps, each correction spread over the next 10. Without it, or redistanced only when
#   the band has distorted, the energy creeps and runs miss their stationarity stop; every 25
#   steps broke the energy law in one case and slowed the near-sphere's rate by 7 % at 64^3
#   (docs/validation.md#redistancing-summary).
# run: t_end is the cap; a run stops earlier when stationary over stationary_window (max|u| below
#   stationary_velocity, e and tau changing by less than stationary_rate per unit time, relative
#   for e). dt_gain: the largest step, in explicit bending limits. time_accuracy: 0.05 keeps
#   dt * (shape-scale rate) <= 0.05 and the selective symbol's fitted slowdown of the shape
#   <= 1.05 (116-161x the explicit step for R0 <= 0.2, 84x for the discocytes), so that time is
#   physical in 19 of the 24 cases (run.nc and sweep.nc: time_axis). The discocyte tau = 0.58,
#   thinner than 4 eps, keeps the accuracy step alone (its dimple collapses at physical-time
#   steps), and the stomatocytes take the gain's step (family_run: at physical time they are
#   not stationary by the cap); both are labelled not physical
#   (docs/validation.md#time-accuracy-summary).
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
