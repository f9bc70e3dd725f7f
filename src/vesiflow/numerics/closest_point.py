"""Signed distance to the zero set of φ by closest points, for diagnostics (a run redistances only
with ``Params.redistance_every`` > 0; the paper's scheme never does, §3.1).

Why. Without redistancing |∇φ| drifts away from 1 near the membrane, and the regularised
integrals of :mod:`vesiflow.numerics.integrals` and :mod:`vesiflow.numerics.forces` (area, bending energy) then
mix the zero set with its neighbouring level sets. Evaluated on the signed distance of the zero
set instead, they measure the zero set alone: :func:`zero_set_bending_energy` is the bending
energy of the membrane itself, the quantity against which a discrete energy E_h can be judged
(docs/validation.md, "Long runs at 32³ and the filter").

How. :func:`vesiflow.numerics.redistance.signed_distance` (the quintic spline of φ, closest points
by Newton's method in Numba; the redistancing of a run uses the same function): each cell within
``band_cells`` cells of the interface gets sign(φ) × its distance to the spline's zero set;
farther cells get ∓``band_cells`` Δx. Accuracy (tests/numerics/test_closest_point.py): on a sphere
described by a φ whose |∇φ| varies by ±40 % the band error converges at order ≈ 5–7 and the
bending energy on the result equals the exact distance's to about 1e-5
(docs/validation.md#closest-point-distance-of-the-zero-set). Where the zero set is thinner
than about two cells (the paper's ellipsoid's rim at 32³) the spline cannot represent it and the iteration does not converge there (``residual`` reports
max |f(y)|/|∇f| in cells).
"""

from __future__ import annotations

import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics import forces, redistance

__all__ = ["signed_distance", "zero_set_bending_energy"]

def signed_distance(phi: np.ndarray, grid: Grid, band_cells: float = 5.0, iterations: int = 30):
    """``(d, residual)``: the signed distance ``d`` (shape ``grid.shape``, < 0 inside) to the
    zero set of the spline of ``phi`` within ``band_cells`` cells of it (∓``band_cells`` Δx
    beyond), and max |φ_spline(y)| / (|∇φ_spline| Δx) over the closest points y (cells; small
    where the iteration converged). Needs a grid of equal spacings; ``band_cells`` in
    [1, 16], ``iterations`` ≥ 1 (Newton steps, :func:`vesiflow.numerics.redistance.signed_distance`)."""
    d, residual, _ = redistance.signed_distance(phi, grid, band_cells, iterations)
    return d, residual


def zero_set_bending_energy(phi: np.ndarray, grid: Grid, alpha: float = 1.0, c0: float = 0.0,
                            **kwargs) -> float:
    """The regularised bending energy (:func:`vesiflow.numerics.forces.bending_energy`, paper §3.1 with
    the default renormalised δ) of the :func:`signed_distance` of φ's zero set: the energy of
    the membrane itself, whatever |∇φ| is off it. ``kwargs`` go to :func:`signed_distance`."""
    d, _ = signed_distance(phi, grid, **kwargs)
    return forces.bending_energy(d, grid, alpha, c0)
