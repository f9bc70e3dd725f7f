"""Cost of the real-to-real 3-D transforms of the walled fluid step, and of the alternatives
considered for issue 19 (one thread, process CPU time, median of ``--reps`` executions).

Rows: FFTW's eight 3-D r2r plans of a step (``FluidSolver(dst1="fftw").plans``: per velocity
component a DST-I along its own axis and DST-II along the two others, forward and inverse; the
DCT-II Poisson pair: the floor of ``bench/step.py``); one Helmholtz solve per component
(forward transform, multiplier, inverse) by those plans and by the DST-I by a real DFT of n points
(``dst1="rfft"``; u_z by the kernels' line loops), and the sum of the three for the solver's
default ``dst1="auto"`` (the real DFT along axes of at least ``fluid.DST1_MIN_CELLS`` cells);
the same velocity transform split into a 2-D DST-II over the tangential axes and a 1-D DST-I
along the normal one (where the time goes); every kind again in float32 (what lead 3, float32
transforms, would save); and the real DFT of the same size (what FFTW's r2c kinds cost, for
comparison). The walled step needs all eight transforms: see docs/validation.md, "Fewer
transforms per step".

    python bench/transforms.py [--n 64] [--reps 40]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import pyfftw  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.numerics import fluid  # noqa: E402


def cpu_ms(fn, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return 1e3 * statistics.median(times)


def alternated(fns: dict, reps: int) -> dict:
    """Median CPU ms of each function, the functions run in turn in every repetition (so that
    they share the machine's load)."""
    for fn in fns.values():
        fn()
    times = {k: [] for k in fns}
    for _ in range(reps):
        for k, fn in fns.items():
            t0 = time.process_time()
            fn()
            times[k].append(time.process_time() - t0)
    return {k: 1e3 * statistics.median(v) for k, v in times.items()}


def plan(shape, kinds, axes, dtype, effort="FFTW_MEASURE"):
    buf = pyfftw.empty_aligned(shape, dtype=dtype)
    obj = pyfftw.FFTW(buf, buf, axes=axes, direction=kinds, flags=(effort,), threads=1)
    buf[...] = np.random.default_rng(0).standard_normal(shape)
    return obj


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--reps", type=int, default=40)
    args = ap.parse_args(argv)
    n, reps = args.n, args.reps
    print(f"N = {n}, one thread, CPU ms per execution (median of {reps}); load average {os.getloadavg()[0]:.2f}")
    solver = fluid.FluidSolver(Grid(n), threads=1, dst1="fftw")
    total = 0.0
    for name, obj in solver.plans.items():
        ms = cpu_ms(obj.execute, reps)
        total += ms
        print(f"{'r2r ' + name:44s} {ms:7.2f}")
    print(f"{'r2r: the 8 transforms of a step (the floor)':44s} {total:7.2f}")
    # one Helmholtz solve of each component (forward, multiplier, inverse): FFTW's 3-D r2r plans
    # against the DST-I by a real DFT of n points (the solver's default), alternated
    fast = fluid.FluidSolver(Grid(n), threads=1, dst1="rfft")
    for s in (solver, fast):
        for buf in s._buf:
            buf[...] = 0.0
            buf[(slice(1, -1),) * 3] = np.random.default_rng(1).standard_normal(buf[(slice(1, -1),) * 3].shape)
    sums = {"fftw": 0.0, "rfft": 0.0}
    for s in (solver, fast):
        for a in range(3):
            s._helmholtz_component(a, 1e4)
        # the multipliers set to the normalisation alone, so that repeated solves neither decay
        # to subnormal numbers (which slow every operation down) nor grow
        for _, arr in s._symbols.values():
            arr[...] = 1.0 / s._norm
    for a in range(3):
        times = alternated({tag: (lambda s=s: s._helmholtz_component(a, 1e4))
                            for tag, s in (("fftw", solver), ("rfft", fast))}, reps)
        for tag, ms in times.items():
            sums[tag] += ms
            print(f"{'Helmholtz solve ' + 'xyz'[a] + ', dst1=' + tag:44s} {ms:7.2f}")
    # the solver's default, dst1="auto": the real DFT along axes of at least DST1_MIN_CELLS cells
    sums["auto"] = sums["rfft"] if n >= fluid.DST1_MIN_CELLS else sums["fftw"]
    for tag, ms in sums.items():
        print(f"{'Helmholtz solves x+y+z, dst1=' + tag:44s} {ms:7.2f}")
    for dtype in (np.float64, np.float32):
        tag = np.dtype(dtype).name
        shape = (n - 1, n, n)
        vel = plan(shape, ["FFTW_RODFT00", "FFTW_RODFT10", "FFTW_RODFT10"], (0, 1, 2), dtype)
        tan = plan(shape, ["FFTW_RODFT10"] * 2, (1, 2), dtype)
        nor = plan(shape, ["FFTW_RODFT00"], (0,), dtype)
        dct = plan((n, n, n), ["FFTW_REDFT10"] * 3, (0, 1, 2), dtype)
        dst2 = plan((n, n, n), ["FFTW_RODFT10"] * 3, (0, 1, 2), dtype)
        print(f"{tag + ' DST-I x DST-II x DST-II (velocity)':44s} {cpu_ms(vel.execute, reps):7.2f}")
        print(f"{tag + '   of which 2-D DST-II (tangential)':44s} {cpu_ms(tan.execute, reps):7.2f}")
        print(f"{tag + '   of which 1-D DST-I (normal, n - 1)':44s} {cpu_ms(nor.execute, reps):7.2f}")
        print(f"{tag + ' DST-II x 3 (n^3)':44s} {cpu_ms(dst2.execute, reps):7.2f}")
        print(f"{tag + ' DCT-II x 3 (Poisson)':44s} {cpu_ms(dct.execute, reps):7.2f}")
        real = pyfftw.empty_aligned((n, n, n), dtype=dtype)
        spec = pyfftw.empty_aligned((n, n, n // 2 + 1), dtype=np.complex64 if dtype == np.float32 else np.complex128)
        r2c = pyfftw.FFTW(real, spec, axes=(0, 1, 2), flags=("FFTW_MEASURE",), threads=1)
        real[...] = 1.0
        print(f"{tag + ' real DFT r2c (n^3, reference)':44s} {cpu_ms(r2c.execute, reps):7.2f}")


if __name__ == "__main__":
    main()
