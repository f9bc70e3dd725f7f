"""Measure the explicit stability limits of the coupled step (stepping.py) and fit its constants.

For each regime and grid size N, bisect (geometrically) on a fixed dt for the largest dt at
which ``STEPS`` steps from a relaxing prolate spheroid (τ = 0.9, R0 = 0.2, u = 0) are
*stable*:

* every field finite and max|u| below ``simulate.BLOWUP_VELOCITY``;
* max|u| stays bounded: its maximum over the second half of the run is not above its maximum
  over the first half (the relaxation decelerates; a growing grid mode does not);
* the total energy E_c/Wc + E_e/We + (Re/2)∫|u|², sampled every ``EVERY`` steps, never
  increases by more than ``ENERGY_TOL`` (relative) between samples.

Regimes (viscosity 1, Re = 0.01 as in the paper):

* ``bending``:    λ = 0 (no stretching force), Wc = 0.3, α = 1: fit ``dt = C_b Δx³ Wc/α``;
* ``stretching``: the paper's We = 1e-4, λ = 1 with a weak bending drive, Wc = 1e3 (the
  bending limit is then > 100× above the stretching one at every N used, and dt stays above
  the grid-scale viscous time Re Δx², so the fluid responds viscously): fit ``dt = C_s Δx We/λ``;
* ``paper``:      the paper's parameters (Re 0.01, We 1e-4, Wc 0.3), for the record.

Usage: ``python bench/dt_limits.py [--sizes 16 24 32] [--steps 200] [--regimes bending stretching paper]``.
Prints one line per bisection trial and a final table with C = dt_max / (Δx³ Wc/α) or
dt_max / (Δx We/λ).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params
from vesiflow.model.stepping import Stepper
from vesiflow.runs import diagnostics
from vesiflow.runs.simulate import BLOWUP_VELOCITY

R0 = 0.2          # area 4π R0²; the τ = 0.9 prolate fits the 16³ box with 3 cells to spare
EVERY = 10
ENERGY_TOL = 1e-6

REGIMES = {
    "bending": dict(lam=0.0),
    "stretching": dict(Wc=1e3),
    "paper": dict(),
}


def scale(regime: str, grid: Grid, p: Params) -> float:
    """The Δx-scaling whose coefficient is fitted: Δx³Wc/α (bending) or ΔxWe/λ (otherwise)."""
    h = grid.dx
    return h ** 3 * p.Wc / p.alpha if regime == "bending" else h * p.We / p.lam


def trial(n: int, params: Params, dt: float, steps: int, threads: int | None = None) -> tuple[bool, str]:
    grid = Grid(n)
    phi = shapes.prolate(grid, 0.9, R0=R0)
    st = Stepper(grid, params, threads=threads)
    s = st.initial_state(phi)
    energies = [diagnostics.measure(st, s, dt)["total_energy"]]
    umax = []
    with np.errstate(all="ignore"):   # an unstable trial is expected to overflow
        for k in range(1, steps + 1):
            try:
                s = st.step(s, dt)
            except (ValueError, FloatingPointError) as err:    # e.g. a non-finite r0 refused
                return False, f"failed at step {k}: {err}"
            u = max(float(np.abs(c).max()) for c in s.u)
            if not math.isfinite(u) or u > BLOWUP_VELOCITY:
                return False, f"blow-up at step {k} (max|u| = {u:.3g})"
            umax.append(u)
            if k % EVERY == 0:
                try:
                    e = diagnostics.measure(st, s, dt)["total_energy"]
                except (ValueError, FloatingPointError) as err:   # e.g. a negative area
                    return False, f"diagnostics failed at step {k}: {err}"
                if not math.isfinite(e) or e > energies[-1] * (1 + ENERGY_TOL):
                    return False, f"energy increase at step {k}: {energies[-1]:.9g} -> {e:.9g}"
                energies.append(e)
    half = len(umax) // 2
    if max(umax[half:]) > max(umax[:half]):
        return False, f"max|u| growing: {max(umax[:half]):.3g} -> {max(umax[half:]):.3g}"
    return True, f"stable; E {energies[0]:.6g} -> {energies[-1]:.6g}, max|u| {max(umax):.3g}"


def largest_stable(n, params, guess, steps, rel=0.04, threads=None, verbose=True):
    """Bracket then bisect in log dt; returns (dt_stable, dt_unstable)."""
    lo = hi = None
    dt = guess
    while lo is None or hi is None:
        ok, why = trial(n, params, dt, steps, threads)
        if verbose:
            print(f"   N={n} dt={dt:.4e} {'OK ' if ok else 'BAD'} {why}", flush=True)
        if ok:
            lo = dt
            dt = dt * 2 if hi is None else dt
        else:
            hi = dt
            dt = dt / 2 if lo is None else dt
        if lo is not None and hi is not None:
            break
    while hi / lo > 1 + rel:
        dt = math.sqrt(lo * hi)
        ok, why = trial(n, params, dt, steps, threads)
        if verbose:
            print(f"   N={n} dt={dt:.4e} {'OK ' if ok else 'BAD'} {why}", flush=True)
        if ok:
            lo = dt
        else:
            hi = dt
    return lo, hi


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 24, 32])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--regimes", nargs="+", default=["bending", "stretching", "paper"], choices=list(REGIMES))
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--Re", type=float, default=None, help="override the Reynolds number")
    args = ap.parse_args(argv)
    rows = []
    for regime in args.regimes:
        for n in args.sizes:
            p = Params(**{**REGIMES[regime], **({'Re': args.Re} if args.Re else {})})
            grid = Grid(n)
            # first guess from the prototype constants
            guess = min(2.2 * grid.dx ** 3 * p.Wc / p.alpha,
                        29 * grid.dx * p.We / p.lam if p.lam > 0 else math.inf)
            t0 = time.perf_counter()
            lo, hi = largest_stable(n, p, guess, args.steps, threads=args.threads)
            c = lo / scale(regime, grid, p)
            rows.append((regime, n, lo, hi, c, time.perf_counter() - t0))
            print(f"{regime:10s} N={n:3d} dt_stable={lo:.4e} dt_unstable={hi:.4e} C={c:.3f}", flush=True)
    print()
    print(f"{'regime':10s} {'N':>4s} {'dx':>9s} {'dt_stable':>11s} {'dt_unstable':>11s} {'C':>7s}  (C = dt/(dx^3 Wc/alpha) bending, dt/(dx We/lam) else)")
    for regime, n, lo, hi, c, wall in rows:
        print(f"{regime:10s} {n:4d} {1 / n:9.5f} {lo:11.4e} {hi:11.4e} {c:7.3f}")
    for regime in ("bending", "stretching"):
        cs = [c for r, _, _, _, c, _ in rows if r == regime]
        if cs:
            print(f"{regime}: C min {min(cs):.3f}, max {max(cs):.3f}")


if __name__ == "__main__":
    main()
