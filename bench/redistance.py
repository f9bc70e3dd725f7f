"""Cost of one redistancing (vesiflow.numerics.redistance) against one step of the run, same process.

For each N: the paper's ellipsoid (a = b = 0.35, c = 0.1) and a sphere (R = 0.3), each with
|∇φ| distorted by ±40 % (φ · (1 + 0.4 sin 7x cos 5y)), redistanced with r0 carried over
(median of ``--repeat`` calls after one warm-up), and the median of ``--steps`` stabilised steps
of the default sweep's model (κ = 1e6, gain 100) on the same ellipsoid: the ratio says how many
steps one redistancing costs. Also printed: the cells computed, the zero-set shift (cells), the
Newton fallbacks. The machine's load changes both timings alike (same process, alternated).

Usage: ``python bench/redistance.py [--ns 32 64] [--repeat 3] [--steps 10]``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes, stepping  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.numerics import redistance  # noqa: E402


def _distorted(grid, kind):
    x, y, z = grid.mesh()
    if kind == "sphere":
        exact = np.sqrt((x - 0.5) ** 2 + (y - 0.47) ** 2 + (z - 0.52) ** 2) - 0.3
    else:
        exact = shapes.ellipsoid(grid, 0.35, 0.35, 0.1)
    return exact * (1 + 0.4 * np.sin(7 * x) * np.cos(5 * y))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ns", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10)
    a = ap.parse_args(argv)
    print("| N | shape | cells computed | redistance s (median) | step s (median) | ratio | shift max (cells) | fallbacks |")
    print("|---|---|---|---|---|---|---|---|")
    for n in a.ns:
        grid = Grid(n)
        params = Params(time_stepping="stabilised", area_constraint=1e6)
        stepper = stepping.Stepper(grid, params, threads=1)
        state = stepper.initial_state(shapes.ellipsoid(grid, 0.35, 0.35, 0.1))
        state = stepper.step(state, stepper.stable_dt(state))        # warm-up (compilation)
        steps = []
        for _ in range(a.steps):
            t0 = time.perf_counter()
            state = stepper.step(state, stepper.stable_dt(state))
            steps.append(time.perf_counter() - t0)
        step = float(np.median(steps))
        for kind in ("ellipsoid", "sphere"):
            phi = _distorted(grid, kind)
            r0 = np.ones(grid.shape)
            out = redistance.redistance(phi, grid, r0)                # warm-up
            cells = int(np.count_nonzero(redistance._near_cells(phi, 9.0)))
            times = []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                out = redistance.redistance(phi, grid, r0)
                times.append(time.perf_counter() - t0)
            t = float(np.median(times))
            print(f"| {n} | {kind} | {cells} | {t:.3f} | {step:.3f} | {t / step:.1f} | {out.shift_max:.4f} | "
                  f"{out.fallbacks} |", flush=True)


if __name__ == "__main__":
    main()
