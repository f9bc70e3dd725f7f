# Default sweep: oblate and prolate spheroids at fixed membrane area, 32^3 cells on [0,1]^3.
grid:
  n: 32
sweep:
  oblate: [0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95]
shape:
  equivalent_radius: 0.2
model:              # vesiflow.params.Params; omitted keys take the paper's values
  Re: 0.01
  We: 1.0e-4
  Wc: 0.3
run:
  t_end: 0.02
  diagnostics_every: 20
  output_interval: 0.005
