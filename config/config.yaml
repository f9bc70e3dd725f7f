# Default sweep: oblate (7 target reduced volumes) and prolate (5) spheroids at the membrane area
# of a sphere of radius R0 = 0.2, 32^3 cells on [0,1]^3, the paper's parameters, stabilised time
# steps (dt = 2.3e-4 at 32^3, 100x the explicit bending limit) to t = 0.05, about ten relaxation
# times Wc R0^3 / alpha. Oblate tau = 0.60 (5 cells thick at 32^3) blows up at t = 0.019 and
# tau = 0.55 (3.9 cells) is too thin: both are left out (run them at 48^3 or more).
# The global area constraint keeps tau, the sweep's variable, where the case put it.
grid:
  n: 32
sweep:
  oblate: [0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95]
shape:
  equivalent_radius: 0.2
model:              # vesiflow.model.params.Params; omitted keys take the paper's values
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6   # global area constraint: We = 1e-4 alone lets the area fall by 4-27 % by t = 0.005
  time_stepping: stabilised # implicit stabiliser: dt = 100x the explicit bending limit (README, "Time stepping")
run:
  t_end: 0.05
  diagnostics_every: 5
  output_interval: 0.0125
