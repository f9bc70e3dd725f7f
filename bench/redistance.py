"""Cost of one redistancing (vesiflow.numerics.redistance) against one step of the run, same process.

For each N: the paper's ellipsoid (a = b = 0.35, c = 0.1) and a sphere (R = 0.3), each with
|∇φ| distorted by ±40 % (φ · (1 + 0.4 sin 7x cos 5y)), redistanced with r0 carried over
(median of ``--repeat`` calls after one warm-up), and the median of ``--steps`` stabilised steps
of the default sweep's model (κ = 1e6, gain 100) on the same ellipsoid: the ratio says how many
steps one redistancing costs. Also printed: the cells computed, the zero-set shift (cells), the
Newton fallbacks. The machine's load changes both timings alike (same process, alternated).

Also timed: one increment of a spread redistancing (``redistance_spread``: φ + Δφ with the
stretch carried into r0 by ``redistance.carry_stretch``, what every step of the spread adds).
Threads (``--threads``, default 1 as the sweep runs): Numba's and FFTW's; with one thread the
clock is the process's CPU time, else wall time.

Usage: ``python bench/redistance.py [--ns 32 64] [--repeat 3] [--steps 10] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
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
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    numba.set_num_threads(min(a.threads, numba.config.NUMBA_NUM_THREADS))
    clock = time.process_time if a.threads == 1 else time.perf_counter
    print(f"threads {a.threads}, {'CPU' if a.threads == 1 else 'wall'} time, load average {os.getloadavg()[0]:.2f}")
    print("| N | shape | cells computed | redistance s (median) | spread increment ms | step s (median) | ratio | "
          "shift max (cells) | fallbacks |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in a.ns:
        grid = Grid(n)
        params = Params(time_stepping="stabilised", area_constraint=1e6)
        stepper = stepping.Stepper(grid, params, threads=a.threads)
        state = stepper.initial_state(shapes.ellipsoid(grid, 0.35, 0.35, 0.1))
        state = stepper.step(state, stepper.stable_dt(state))        # warm-up (compilation)
        steps = []
        for _ in range(a.steps):
            t0 = clock()
            state = stepper.step(state, stepper.stable_dt(state))
            steps.append(clock() - t0)
        step = float(np.median(steps))
        for kind in ("ellipsoid", "sphere"):
            phi = _distorted(grid, kind)
            r0 = np.ones(grid.shape)
            out = redistance.redistance(phi, grid, r0)                # warm-up
            cells = int(np.count_nonzero(redistance._near_cells(phi, 9.0)))
            times = []
            for _ in range(a.repeat):
                t0 = clock()
                out = redistance.redistance(phi, grid, r0)
                times.append(clock() - t0)
            t = float(np.median(times))
            dphi = (out.phi - phi) / 25
            incs = []
            for _ in range(10 * a.repeat):
                r = r0.copy()
                t0 = clock()
                new = phi + dphi
                if hasattr(redistance, "carry_stretch"):
                    redistance.carry_stretch(phi, new, r, grid)
                else:                                # an older tree (PYTHONPATH): its increment
                    r *= redistance.stretch_factor(phi, new, grid)
                incs.append(clock() - t0)
            inc = 1e3 * float(np.median(incs))
            print(f"| {n} | {kind} | {cells} | {t:.3f} | {inc:.2f} | {step:.3f} | {t / step:.1f} | {out.shift_max:.4f} | "
                  f"{out.fallbacks} |", flush=True)


if __name__ == "__main__":
    main()
