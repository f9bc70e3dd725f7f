"""max abs(u) of every step around the redistancings of a long run's start (issue 17): the paper's
ellipsoid or dumbbell at 64³ with the default sweep's model (stabilised, gain 1000, κ = 1e6),
redistanced every 25 steps, recorded every step; prints the last 60 steps of ``STEPS`` and marks
the steps right after a redistancing (the long runs record every 50 steps, each right after a
redistancing, so they never see those steps).

    python bench/redistance_kick.py ellipsoid 400
    python bench/redistance_kick.py dumbbell 400
"""
import sys

import numba
import numpy as np

from _paper_runs import paper_shape, sweep_model
from vesiflow.grid import Grid
from vesiflow.runs.simulate import simulate

if len(sys.argv) != 3 or sys.argv[1] not in ("ellipsoid", "dumbbell"):
    raise SystemExit("usage: python bench/redistance_kick.py ellipsoid|dumbbell STEPS")
case, steps = sys.argv[1], int(sys.argv[2])
numba.set_num_threads(1)
grid = Grid(64)
phi = paper_shape("paper-" + case, grid)
params = sweep_model(max_steps=steps, diagnostics_every=1, redistance_every=25)
ds = simulate(phi, grid, params, threads=1)
u, step = ds.max_velocity.values, ds.step.values
print("step  t  max|u|")
for k in range(max(0, steps - 60), steps + 1):
    i = np.flatnonzero(step == k)
    if i.size:
        mark = "  <- the step after a redistancing" if k % params.redistance_every == 1 else ""
        print(f"{k} {float(ds.time[i[0]]):.4f} {u[i[0]]:.4g}{mark}")
