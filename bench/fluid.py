"""Benchmark of one FluidSolver.step (paper §3.1 fluid solve) at N = 32, 64, 128.

Prints a table of the median milliseconds per step (and the fastest step, a guide on a
shared machine) and per part (after warm-up), the FFT
floor (the 8 bare FFTW executions a walled step needs: 3 Helmholtz solves of 2 transforms
and one Poisson solve of 2), and as the last line ``N=64 fluid_step_ms=<median>``.

    python bench/fluid.py [--threads 2] [--sizes 32 64 128] [--steps 30]

Measured (2-core AMD EPYC VM, threads=2, quietest of several runs on a machine shared with
other jobs; a busy machine doubles everything):

    N    step ms   rhs/conv  helmholtz  poisson  div+corr  fft floor
    32     2.2       0.27      1.35      0.43      0.17       1.65
    64    11.7       1.21      7.66      2.13      0.62       9.16
   128   ~120       11.8      80.3      21.1       7.3       95.4

i.e. at 64³ the step is the 8 transforms (~1.1 ms each) plus ~2.5 ms of fused point-wise
work.

Parts: ``rhs`` = assembly of α uⁿ + f − G pⁿ − Re N(uⁿ) (the explicit convection, i.e.
the "nonlinear" part), ``helmholtz`` = 3 DST solves incl. scaling, ``poisson`` = the DCT
solve, ``div+corr`` = divergence of u* and the projection/pressure update.
"""

from __future__ import annotations

import argparse
import os
import time
import types

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before pyfftw / numba load (see vesiflow.numerics._r2r)

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.numerics import fluid as fluid_module  # noqa: E402
from vesiflow.numerics.fluid import FluidSolver  # noqa: E402

#: the floor's solver: FFTW's 3-D r2r plans (``dst1="fftw"``; older sources have only those)
_FFTW_R2R = {"dst1": "fftw"} if hasattr(fluid_module, "DST1_METHODS") else {}


def bench(n: int, threads: int, steps: int, warmup: int = 5) -> dict:
    grid = Grid(n)
    t0 = time.perf_counter()
    solver = FluidSolver(grid, Re=0.01, threads=threads)
    plan_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    u = solver.project(tuple(rng.standard_normal(s) for s in solver.face_shapes))
    force = rng.standard_normal((3,) + grid.shape)
    out = solver.zeros_velocity()
    dt = 1e-5
    for _ in range(warmup):
        solver.step(u, force, dt, out=out)
    total, parts = [], {}
    for _ in range(steps):
        d = {}
        t = time.perf_counter()
        solver.step(u, force, dt, out=out, timings=d)
        total.append(time.perf_counter() - t)
        for k, v in d.items():
            parts.setdefault(k, []).append(v)
    fft = []
    # the floor: FFTW's eight 3-D r2r plans of a step (dst1="fftw"), whatever the solver uses
    plans = list(FluidSolver(grid, Re=0.01, threads=threads, **_FFTW_R2R).plans.values())
    for _ in range(max(5, steps // 2)):
        t = time.perf_counter()
        for p in plans:
            p.execute()
        fft.append(time.perf_counter() - t)
    ms = lambda v: 1e3 * float(np.median(v))  # noqa: E731
    return {
        "n": n, "plan_s": plan_s, "step": ms(total), "step_min": 1e3 * min(total), "rhs": ms(parts["rhs"]),
        "helmholtz": ms(parts["helmholtz"]), "poisson": ms(parts["poisson"]),
        "divcorr": ms(np.add(parts["divergence"], parts["correction"])), "fft": ms(fft),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--clock", choices=("cpu", "wall"), default=None,
                    help="cpu: process CPU time (default with --threads 1); wall: perf_counter (default otherwise)")
    args = ap.parse_args(argv)
    if args.clock == "cpu" or (args.clock is None and args.threads == 1):
        # every timing here and the solver's breakdown (vesiflow.numerics.fluid._Timer) on the CPU clock
        clock = types.SimpleNamespace(perf_counter=time.process_time)
        globals()["time"] = clock
        fluid_module.time = clock
    sizes = list(args.sizes)
    print(f"FluidSolver.step, walls, Re=0.01, threads={args.threads}, median of {args.steps} steps (ms)")
    print(f"{'N':>5} {'plan[s]':>8} {'step':>8} {'(min)':>8} {'rhs/conv':>9} {'helmholtz':>10} "
          f"{'poisson':>8} {'div+corr':>9} {'fft floor':>10}")
    results = {}
    for n in sizes:
        steps = args.steps if n <= 64 else max(10, args.steps // 3)
        r = bench(n, args.threads, steps)
        results[n] = r
        print(f"{n:>5} {r['plan_s']:>8.2f} {r['step']:>8.2f} {r['step_min']:>8.2f} {r['rhs']:>9.2f} "
              f"{r['helmholtz']:>10.2f} {r['poisson']:>8.2f} {r['divcorr']:>9.2f} {r['fft']:>10.2f}",
              flush=True)
    if 64 not in results:
        results[64] = bench(64, args.threads, args.steps)
    print(f"N=64 fluid_step_ms={results[64]['step']:.2f}")


if __name__ == "__main__":
    main()
