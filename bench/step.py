"""Cost of one full step (stepping.Stepper.step) and its breakdown, at N = 32, 64, 128.

Shape: the paper's ellipsoid (a = b = 0.35, c = 0.1, τ ≈ 0.6) scaled to the box, the paper's
parameters, dt from the stability limits. After ``--warm`` warm-up steps (numba compilation,
FFTW plans), ``--steps`` steps are timed one by one; the breakdown is the median over those
steps of the time in *forces* (band box + geometry + bending and elastic forces + scatter),
*fluid* (FluidSolver.step), *transport* (WENO5 of φ and r0) and *filter* (the low-pass filter
of φ and r0, ``--filter-order``, 0 by default as in ``Params``). ``--full`` also times the
forces on the whole grid (box=False) for comparison. Threads: FFTW and numba use all cores
unless ``--threads``. ``--scheme stabilised`` times the stabilised step (README "Time
stepping"), ``--kappa`` adds the global area constraint (with the stabilised scheme it is
implicit: one more fluid solve per step, counted in *fluid*). ``--numpy-forces`` evaluates the
forces by the numpy reference path instead of the Numba kernels (``forces._KERNELS``), for a
before/after comparison under the same machine load.

The last line is machine-readable: ``N=64 step_ms=<median>``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.model.stepping import Stepper  # noqa: E402
from vesiflow.numerics import forces  # noqa: E402


def bench(n: int, steps: int, warm: int, box: bool = True, threads: int | None = None,
          scheme: str = "explicit", kappa: float = 0.0, filter_order: int = 0) -> dict:
    grid = Grid(n)
    phi = shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)
    params = Params(time_stepping=scheme, area_constraint=kappa, filter_order=filter_order)
    timings: dict = {}
    st = Stepper(grid, params, threads=threads, box=box, timings=timings)
    s = st.initial_state(phi)
    dt = st.stable_dt(s)
    for _ in range(warm):
        s = st.step(s, dt)
    total, parts = [], {"forces": [], "fluid": [], "transport": [], "filter": []}
    for _ in range(steps):
        timings.clear()
        t0 = time.perf_counter()
        s = st.step(s, dt)
        total.append(time.perf_counter() - t0)
        for k in parts:
            parts[k].append(timings.get(k, 0.0))
    ms = lambda v: 1e3 * statistics.median(v)  # noqa: E731
    geo = st.last_geometry
    return {"N": n, "step": ms(total), "min": 1e3 * min(total), **{k: ms(v) for k, v in parts.items()},
            "box": geo.box_shape, "box_fraction": float(np.prod(geo.box_shape)) / grid.size}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--full", action="store_true", help="also time the full-grid force evaluation")
    ap.add_argument("--scheme", choices=("explicit", "stabilised"), default="explicit")
    ap.add_argument("--kappa", type=float, default=0.0, help="global area constraint stiffness (0: off)")
    ap.add_argument("--filter-order", type=int, default=0, help="Params.filter_order (0: off, the default)")
    ap.add_argument("--numpy-forces", action="store_true", help="forces by the numpy path, not the Numba kernels")
    args = ap.parse_args(argv)
    forces._KERNELS = not args.numpy_forces
    print(f"cores: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}; {args.scheme} step, "
          f"area constraint {args.kappa:g}, filter order {args.filter_order}; forces by {'numpy' if args.numpy_forces else 'numba kernels'}")
    print(f"{'N':>4s} {'forces':>8s} {'step ms':>8s} {'(min)':>7s} {'forces':>7s} {'fluid':>7s} {'transp':>7s} {'filter':>7s}  box")
    rows = {}
    for n in args.sizes:
        for box in ((True, False) if args.full else (True,)):
            steps = args.steps if n < 128 else max(5, args.steps // 3)
            r = bench(n, steps, args.warm, box=box, threads=args.threads, scheme=args.scheme, kappa=args.kappa,
                      filter_order=args.filter_order)
            if box:
                rows[n] = r
            print(f"{n:4d} {'box' if box else 'full':>8s} {r['step']:8.1f} {r['min']:7.1f} {r['forces']:7.1f} "
                  f"{r['fluid']:7.1f} {r['transport']:7.1f} {r['filter']:7.1f}  {r['box']} ({100 * r['box_fraction']:.0f} % of the grid)",
                  flush=True)
    n = 64 if 64 in rows else max(rows)
    print(f"N={n} step_ms={rows[n]['step']:.1f}")


if __name__ == "__main__":
    main()
