"""Convergence of the discrete membrane integrals on the paper's shapes and a spheroid.

    python bench/geometry_convergence.py [--ns 32 64 128]

Prints, for each shape, the exact (closed-form) area, volume and τ, the discrete values at each
N and their relative errors with the observed orders, and the reduced bending energy (exact for
the spheroid by 1D quadrature of its mean curvature).
"""

import argparse
import time

import numpy as np
from scipy.integrate import quad

import vesiflow as vf


def spheroid_willmore(a, c):
    """∫H² dS of the spheroid x²/a² + y²/a² + z²/c² = 1 by quadrature (H = κ1 + κ2)."""
    def integrand(t):  # t = polar angle parameter, point (a sin t, 0, c cos t)
        s, co = np.sin(t), np.cos(t)
        w = np.sqrt(a ** 2 * co ** 2 + c ** 2 * s ** 2)
        k_merid = a * c / w ** 3
        k_par = c / (a * w)
        return (k_merid + k_par) ** 2 * 2 * np.pi * a * s * w
    return quad(integrand, 0, np.pi, epsabs=1e-13, epsrel=1e-13, limit=200)[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", type=int, nargs="+", default=[32, 64, 128])
    ns = ap.parse_args().ns
    cases = {
        "paper ellipsoid a=b=0.35 c=0.1": ("ellipsoid", vf.shapes.PAPER_ELLIPSOID),
        "paper dumbbell alpha=0.22 w=0.13 r=0.18": ("dumbbell", vf.shapes.PAPER_DUMBBELL),
        "oblate spheroid a=b=0.3 c=0.2": ("ellipsoid", {"a": 0.3, "b": 0.3, "c": 0.2}),
    }
    for title, (kind, params) in cases.items():
        info = vf.shapes.geometry(kind, **params)
        e_exact = None
        if kind == "ellipsoid" and params["a"] == params["b"]:
            e_exact = spheroid_willmore(params["a"], params["c"]) / (16 * np.pi)
        print(f"\n{title}: exact S = {info.area:.6f}, V = {info.volume:.6f}, tau = {info.tau:.6f}"
              + (f", e = {e_exact:.6f}" if e_exact else ""))
        print(f"{'N':>5} {'tau':>9} {'err S':>10} {'err V':>10} {'err tau':>10} {'e':>9} {'err e':>10} {'s':>6}")
        errs = []
        for n in ns:
            t0 = time.perf_counter()
            grid = vf.Grid(n)
            phi = getattr(vf.shapes, kind)(grid, **params)
            S, V = vf.area(phi, grid), vf.volume(phi, grid)
            tau, e = vf.reduced_volume(phi, grid), vf.reduced_bending_energy(phi, grid)
            row = [S / info.area - 1, V / info.volume - 1, tau / info.tau - 1,
                   (e / e_exact - 1) if e_exact else np.nan]
            errs.append(row)
            print(f"{n:5d} {tau:9.6f} {row[0]:10.2e} {row[1]:10.2e} {row[2]:10.2e} {e:9.5f} {row[3]:10.2e}"
                  f" {time.perf_counter() - t0:6.1f}")
        errs = np.abs(np.array(errs))
        with np.errstate(invalid="ignore", divide="ignore"):
            rates = np.log2(errs[:-1] / errs[1:])
        for (n0, n1), r in zip(zip(ns[:-1], ns[1:]), rates):
            print(f"  order {n0}->{n1}: S {r[0]:5.2f}  V {r[1]:5.2f}  tau {r[2]:5.2f}  e {r[3]:5.2f}")


if __name__ == "__main__":
    main()
