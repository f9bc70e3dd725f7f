# Default sweep: oblate and prolate spheroids at fixed membrane area, 32^3 cells on [0,1]^3.
grid:
  n: 32
sweep:
  oblate: [0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95]
  prolate: [0.75, 0.80, 0.85, 0.90, 0.95]
shape:
  equivalent_radius: 0.2
