"""Force–energy consistency of the run's model over N (issue 17, target 5): a table.

For each N, the virtual-work error ``|dE/dt + ∫F·u| / Σ|F||u|Δx³`` (:mod:`vesiflow.analysis.verify`:
dE/dt by a centred difference in t under φ_t = −u·Dφ, r0 held fixed; for the force with the
transport of r0 (``Params.elastic_r0_transport``) also under r0_t = −u·D r0; D the forces'
centred gradient) of the forces the runs use —
bending eq 27 and the variational elastic force, renormalised delta, ε = 1.5Δx — for the smooth
test flows of :func:`vesiflow.analysis.verify.velocity_fields` (``solenoidal``: a pure strain
plus a divergence-free sine field, asymmetric; ``compressive``: div u ≠ 0; ``rotation``: rigid), on
the torus R/r = 2 of the verify module in three versions:

* ``distance``: its exact signed distance;
* ``stretched``: φ times 1.15 + 0.2 sin(2πx + 0.4) cos(2πy − 0.3) (|∇φ| ≠ 1 along and across
  the membrane: the state of a long run without redistancing), r0 = 1;
* ``redistanced``: the ``stretched`` φ after :func:`vesiflow.numerics.redistance.redistance`, with
  r0 carried over (r0 = |∇φ̃|/|∇φ| near the membrane): what a redistanced run sees.

Usage: ``python bench/force_energy.py [--ns 32 48 64 96]``. Prints a markdown table (one row per
force, field and version; one column per N) and the observed rate (least squares, log error
against log N; negative: the error does not fall).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vesiflow.analysis import verify
from vesiflow.grid import Grid
from vesiflow.numerics import _stencils, forces, redistance

FIELDS = ("solenoidal", "compressive", "rotation")


def _phi(grid, version):
    if version == "distance":
        return verify._torus_for_work(grid, stretched=False), None
    phi = verify._torus_for_work(grid, stretched=True)
    if version == "stretched":
        return phi, None
    out = redistance.redistance(phi, grid, np.ones(grid.shape))
    return out.phi, out.r0


def errors(n: int, version: str) -> dict:
    """``{(force, field): error}`` at N = n for one version of the torus."""
    grid = Grid(n)
    phi, r0 = _phi(grid, version)
    geo = forces.MembraneGeometry(phi, grid)
    r0 = np.ones(grid.shape) if r0 is None else r0
    both = np.stack([phi, r0])   # the state a run transports: φ and the reference stretch r0
    cases = {
        "bending eq27": (forces.bending_force(None, grid, geometry=geo),
                         lambda pr: forces.bending_energy(pr[0], grid), 1e-4),
        "elastic variational": (forces.elastic_force(None, grid, form="variational", r0=r0, geometry=geo),
                                lambda pr: forces.elastic_energy(pr[0], grid, r0=pr[1]), 1e-5),
        "elastic variational, r0 transported": (
            forces.elastic_force(None, grid, form="variational", r0=r0, geometry=geo, advected_r0=True),
            lambda pr: forces.elastic_energy(pr[0], grid, r0=pr[1]), 1e-5),
    }
    us = verify.velocity_fields(grid)
    out = {}
    for name, (F, E, rel_step) in cases.items():
        for field in FIELDS:
            u = us[field]
            r0_t = (-np.einsum("i...,i...->...", u, _stencils.gradient(r0, grid.spacing))
                    if "r0 transported" in name else np.zeros(grid.shape))
            rates = np.stack([-np.einsum("i...,i...->...", u, geo.grad), r0_t])
            step = rel_step * grid.dx / np.abs(rates[0]).max()
            lhs = verify.energy_rate(E, both, rates, step)
            work = geo.integrate(np.einsum("i...,i...->...", F, u))
            scale = float(np.sum(np.sqrt(np.sum(F * F, axis=0)) * np.sqrt(np.sum(u * u, axis=0)))
                          * grid.cell_volume)
            out[(name, field)] = abs(lhs + work) / scale
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ns", type=int, nargs="+", default=[32, 48, 64])
    a = ap.parse_args(argv)
    table = {}
    for version in ("distance", "stretched", "redistanced"):
        for n in a.ns:
            t0 = time.perf_counter()
            for key, value in errors(n, version).items():
                table.setdefault((key[0], key[1], version), {})[n] = value
            print(f"# {version} N={n}: {time.perf_counter() - t0:.1f} s", flush=True)
    print("| force | u | phi | " + " | ".join(f"N = {n}" for n in a.ns) + " | rate |")
    print("|---|---|---|" + "---|" * len(a.ns) + "---|")
    for (force, field, version), row in table.items():
        vals = [row[n] for n in a.ns]
        rate = -np.polyfit(np.log(a.ns), np.log(vals), 1)[0] if len(a.ns) > 1 else float("nan")
        print(f"| {force} | {field} | {version} | " + " | ".join(f"{v:.2e}" for v in vals) + f" | {rate:.2f} |")


if __name__ == "__main__":
    main()
