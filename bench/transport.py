"""Benchmark of vesiflow.numerics.transport: ms per call of the WENO5 advection operator and of one
``advect`` step (Euler and SSP-RK3) at N = 32, 64, 128 for each nonlinear-weight rule
(``weights="js"``, Jiang–Shu; ``"z"``, WENO-Z), median of repeated runs after a warm-up.

Run:  python bench/transport.py [--repeat R] [--sizes 32 64 128] [--weights js z]
The numba thread count is whatever numba picked (NUMBA_NUM_THREADS to change it).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics.transport import WENO_WEIGHTS, advect, advection_weno5, cfl_dt


def _timing_ms(fn, repeat: int) -> tuple[float, float]:
    """(median, minimum) wall time in ms over ``repeat`` calls after one warm-up call."""
    fn()  # warm-up (compilation, page faults of first allocations)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def _case(n: int):
    grid = Grid(n)
    x, y, z = grid.mesh()
    phi = np.sqrt((x - 0.4) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) - 0.2
    # rigid rotation about the box centre: every component changes sign in the box
    w = np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0)
    r = np.stack([x - 0.5, y - 0.5, z - 0.5])
    velocity = np.ascontiguousarray(np.stack([w[1] * r[2] - w[2] * r[1],
                                              w[2] * r[0] - w[0] * r[2],
                                              w[0] * r[1] - w[1] * r[0]]))
    return grid, phi, velocity


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=0, help="timed runs per entry (default: by size)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    parser.add_argument("--weights", nargs="+", default=list(WENO_WEIGHTS), choices=WENO_WEIGHTS,
                        help="nonlinear-weight rules to time (default: all)")
    args = parser.parse_args()

    print(f"vesiflow.numerics.transport benchmark  numba {numba.__version__}, numba threads "
          f"{numba.get_num_threads()}, os.cpu_count() {os.cpu_count()}, {platform.processor() or platform.machine()}")
    print("ms per call, median (min) of the timed runs; load average at start "
          f"{os.getloadavg()[0]:.2f}")
    cols = ("advection_weno5", "  out=", "advect euler", "advect ssp-rk3", "cfl_dt")
    print(f"{'N':>5} {'cells':>9} {'weights':>7} " + " ".join(f"{c:>17}" for c in cols)
          + f" {'ns/cell (op)':>13}")
    for n in args.sizes:
        grid, phi, velocity = _case(n)
        repeat = args.repeat or {32: 200, 64: 50}.get(n, 15)
        out = np.empty(grid.shape)
        dt = cfl_dt(velocity, grid, 0.5)
        for w in args.weights:
            res = [
                _timing_ms(lambda: advection_weno5(phi, velocity, grid, weights=w), repeat),
                _timing_ms(lambda: advection_weno5(phi, velocity, grid, out=out, weights=w), repeat),
                _timing_ms(lambda: advect(phi, velocity, grid, dt, "euler", out=out, weights=w), repeat),
                _timing_ms(lambda: advect(phi, velocity, grid, dt, "ssp-rk3", out=out, weights=w), repeat),
                _timing_ms(lambda: cfl_dt(velocity, grid), repeat),
            ]
            cells = " ".join(f"{med:>8.3f} ({mn:>6.3f})" for med, mn in res)
            print(f"{n:>5} {grid.size:>9} {w:>7} {cells} {1e6 * res[1][0] / grid.size:>13.2f}")


if __name__ == "__main__":
    main()
