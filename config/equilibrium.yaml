# The default sweep with the former stepping: equilibria only, about a fifth of the steps.
#   snakemake -j2 --configfile config/equilibrium.yaml --directory equilibrium
# The isotropic stabiliser at dt_gain 1000 (2.9e-4 at 64^3) without redistancing slows every
# transient (a near-sphere relaxes at ~0.6 of the explicit rate; the run files' time_axis says
# "not physical"), and the energy creeps up after the transient in most cases. Measured against the default's time-accurate stepping:
# docs/validation.md#time-accuracy-summary.
model:
  stabiliser_symbol: isotropic
  redistance_every: 0
  redistance_spread: false
run:
  time_accuracy: null
