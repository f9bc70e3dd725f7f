"""How many cells must the smallest curvature radius of an initial shape span?

Discrete reduced bending energy e_h = integral(H^2 delta)/16 pi of the exact signed distance of
oblate spheroids (a = b > c, smallest radius c^2/a at the rim) or prolate ones (a^2/c at the poles) against the exact e (1-D Gauss
quadrature of the meridian), at area 4 pi R0^2 on [0,1]^3, for a range of rim radii in cells.
Prints one row per (N, tau): rim radius in cells, thickness 2c in cells, e exact, e_h, error.

    python bench/curvature_cells.py            # oblate, N = 32, 48, 64; R0 = 0.2
    python bench/curvature_cells.py --family prolate
"""
import argparse
import math
import warnings

import numpy as np
from scipy.special import roots_legendre

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import integrals


def spheroid_energy(a, c, n=400):
    """e = integral(H^2 dS)/16 pi of the spheroid rho = a cos t, z = c sin t (Gauss-Legendre;
    oblate for c < a, prolate for c > a)."""
    x, w = roots_legendre(n)
    t = 0.5 * math.pi * x
    w = 0.5 * math.pi * w
    g = np.sqrt(a * a * np.sin(t) ** 2 + c * c * np.cos(t) ** 2)
    km = a * c / g ** 3
    kp = c / (a * g)
    dS = 2 * math.pi * a * np.cos(t) * g
    return float(np.sum(w * (km + kp) ** 2 * dS) / (16 * math.pi))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, nargs="+", default=[32, 48, 64])
    p.add_argument("--R0", type=float, default=0.2)
    p.add_argument("--family", choices=("oblate", "prolate"), default="oblate")
    p.add_argument("--taus", type=float, nargs="+",
                   default=[0.98, 0.95, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6])
    args = p.parse_args()
    print(f"{args.family}: {'N':>4} {'tau':>5} {'r_min/dx':>8} {'2min/dx':>6} {'e_exact':>8} {'e_h':>8} {'err':>8}")
    for n in args.n:
        g = Grid(n)
        for tau in args.taus:
            info = shapes.geometry(args.family, tau=tau, R0=args.R0)
            a, c = info.params["a"], info.params["c"]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    phi = shapes.ellipsoid(g, a, a, c)
                except ValueError as exc:
                    print(f"{n:4d} {tau:5.2f} refused: {exc}"[:100])
                    continue
            e_h = integrals.reduced_bending_energy(phi, g)
            e = spheroid_energy(a, c)
            print(f"{n:4d} {tau:5.2f} {info.min_curvature_radius / g.dx:8.2f} {info.thickness / g.dx:6.2f} {e:8.4f} {e_h:8.4f} "
                  f"{e_h / e - 1:+8.2%}", flush=True)


if __name__ == "__main__":
    main()
