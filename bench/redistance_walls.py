"""Redistancing next to the walls (issue 17): the exact distance of a sphere (R = 0.25) whose
surface passes GAP cells from a wall, redistanced with the spline fitted to φ extended past the
walls (``redistance._PAD`` = 8 cells, the method) and to φ mirrored at them (``_PAD`` = 0, the
method before session 11); then a checkpoint's φ (``--checkpoint``, e.g. of the paper dumbbell,
whose poles lie 3.9 cells from the walls) redistanced twice, the second change being the
method's own error (an exact method is idempotent).

    python bench/redistance_walls.py
    python bench/redistance_walls.py --checkpoint dumbbell.npz
"""
import argparse
import warnings

import numba
import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics import redistance
from vesiflow.runs import checkpoint

ap = argparse.ArgumentParser()
ap.add_argument("--ns", type=int, nargs="+", default=[32, 64])
ap.add_argument("--gaps", type=float, nargs="+", default=[2.5, 3.5, 5.5])
ap.add_argument("--checkpoint")
a = ap.parse_args()
numba.set_num_threads(1)
warnings.simplefilter("ignore")
PADS = (0, redistance._PAD)


def change(phi, grid, exact=None):
    out = redistance.redistance(phi, grid, keep_volume=False)
    ref = phi if exact is None else exact
    band = np.abs(ref) < 4 * grid.dx
    e = (out.phi - ref)[band] / grid.dx
    return out.phi, float(np.sqrt(np.mean(e * e))), float(np.abs(e).max()), out.shift_max


print("| N | gap (cells) | extension (cells) | abs(d − exact) rms, max (cells, 4-cell band) | zero-set shift max (cells) |")
print("|---|---|---|---|---|")
for n in a.ns:
    grid = Grid(n)
    x, y, z = grid.mesh()
    for gap in a.gaps:
        exact = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - (0.75 - gap * grid.dx)) ** 2) - 0.25
        for pad in PADS:
            redistance._PAD = pad
            _, rms, mx, shift = change(exact, grid, exact)
            print(f"| {n} | {gap} | {pad} | {rms:.2e}, {mx:.2e} | {shift:.2e} |")
if a.checkpoint:
    state, _, _ = checkpoint.load(a.checkpoint)
    grid = Grid(state.phi.shape[0])
    print(f"\n{a.checkpoint} (t = {state.t:.4f}): the second redistancing's change, cells (4-cell band)\n")
    print("| extension (cells) | first: rms, max, shift | second: rms, max, shift |")
    print("|---|---|---|")
    for pad in PADS:
        redistance._PAD = pad
        d1, r1, m1, s1 = change(state.phi, grid)
        _, r2, m2, s2 = change(d1, grid)
        print(f"| {pad} | {r1:.2e}, {m1:.2e}, {s1:.2e} | {r2:.2e}, {m2:.2e}, {s2:.2e} |")
