"""r0 and the stretch |∇φ|/r0 at the poles of a long run's checkpoint, stepped on with and without
redistancing (issue 17: where the redistanced paper dumbbell piles up compression).

Loads a checkpoint of ``bench/long_runs.py --case paper-dumbbell`` (or ``--case paper-ellipsoid``; 64³, the default sweep's
model: stabilised, gain 1000, κ = 1e6), sets the area constraint's reference area from the
case's initial shape, and takes ``--steps`` steps with ``redistance_every`` = ``--k``. Every 10
steps and right after each redistancing it prints, over the band cells (|φ| < 1.5Δx) with
|z| > ``--pole`` (the two poles) the least stretch, the largest r0 and the range of |∇φ|, and the
least stretch over the other band cells, and max abs(u) and dt of the step.

    python bench/pole_stretch.py dumbbell.npz --k 25 --steps 150
    python bench/pole_stretch.py dumbbell.npz --k 0 --steps 150
"""
import argparse

import numba
import numpy as np

from _paper_runs import add_checkpoint_arguments, load_checkpoint, stepper_for, sweep_model

ap = argparse.ArgumentParser()
add_checkpoint_arguments(ap)
ap.add_argument("--k", type=int, default=25)
ap.add_argument("--steps", type=int, default=150); ap.add_argument("--pole", type=float, default=0.43)
a = ap.parse_args()
numba.set_num_threads(1)
state, grid = load_checkpoint(a.checkpoint)
n = grid.shape[0]
params = sweep_model(t_end=4.5, diagnostics_every=50, redistance_every=a.k)
stepper = stepper_for(a.case, grid, params)
z = (np.arange(n) + 0.5) / n - 0.5
pole = (np.abs(z) > a.pole)[None, None, :]


def probe(s):
    gn = np.sqrt(sum(c * c for c in np.gradient(s.phi, 1.0 / n)))
    band = np.abs(s.phi) < 1.5 / n
    at, rest = band & pole, band & ~pole
    return ((gn[at] / s.r0[at]).min(), s.r0[at].max(), gn[at].min(), gn[at].max(),
            (gn[rest] / s.r0[rest]).min())


def line(s):
    st, r0, g0, g1, rest = probe(s)
    return (f"step {s.step} t {s.t:.5f} poles: least stretch {st:.4f}, largest r0 {r0:.4f}, |grad phi| "
            f"{g0:.4f}..{g1:.4f} | elsewhere least stretch {rest:.4f} | redistancings "
            f"{s.extras.get('redistance_count')} | max|u| {max(float(np.abs(c).max()) for c in s.u):.4g}"
            f"{'' if stepper.last_dt is None else f', dt {stepper.last_dt:.3g}'}")


print(f"k = {a.k}; from {a.checkpoint}")
print(line(state))
s = state
for i in range(a.steps):
    s = stepper.step(s, stepper.stable_dt(s))
    if (i + 1) % 10 == 0 or (a.k and s.step % a.k in (0, 1)):
        print(line(s), flush=True)
