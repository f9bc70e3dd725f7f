# Tiny end-to-end sweep for CI: two cases on a 16^3 grid.
grid:
  n: 16
sweep:
  oblate: [0.9]
  prolate: [0.9]
  discocyte: []   # (the default config's discocytes are inherited otherwise)
  dumbbell: []
  stomatocyte: []
shape:
  equivalent_radius: 0.18
model:
  Re: 0.01
run:
  t_end: 2.0e-4
  dt: 5.0e-6
  diagnostics_every: 10
