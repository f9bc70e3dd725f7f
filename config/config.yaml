# Default sweep: oblate (8 target reduced volumes) and prolate (5) spheroids at the membrane area
# of a sphere of radius R0 = 0.2, 32^3 cells on [0,1]^3, the paper's parameters, explicit time
# steps (dt ~ 2.2e-6 at 32^3, bending-limited) to t = 0.005: the first relaxation transient.
# Longer runs of the explicit scheme at 32^3 show a slow rise of the total energy and, for the
# thin oblates, blow-ups (issue 4); tau = 0.55 is only 3.9 cells thick at 32^3 and is left out.
# The global area constraint keeps tau, the sweep's variable, where the case put it.
grid:
  n: 32
sweep:
  oblate: [0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95]
shape:
  equivalent_radius: 0.2
model:              # vesiflow.params.Params; omitted keys take the paper's values
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
  area_constraint: 1.0e+6   # global area constraint: We = 1e-4 alone lets the area fall by 4-27 % by t = 0.005
run:
  t_end: 0.005
  diagnostics_every: 20
  output_interval: 0.0025
