"""Signed distance to the zero set of φ by closest points, for diagnostics (the run itself never
redistances, §3.1).

Why. Without redistancing |∇φ| drifts away from 1 near the membrane, and the regularised
integrals of :mod:`vesiflow.numerics.integrals` and :mod:`vesiflow.numerics.forces` (area, bending energy) then
mix the zero set with its neighbouring level sets. Evaluated on the signed distance of the zero
set instead, they measure the zero set alone: :func:`zero_set_bending_energy` is the bending
energy of the membrane itself, the quantity against which a discrete energy E_h can be judged
(docs/validation.md, "Long runs at 32³ and the filter").

How. φ is interpolated by the quintic B-spline of :func:`scipy.ndimage.map_coordinates`
(mirror boundaries), and each cell centre x within ``band_cells`` cells of the interface (by
|φ|/|∇φ|) gets its closest point y on the spline's zero set by the iteration of Chopp (2001,
SIAM J. Sci. Comput. 23, 230), in the damped form used here:

    y ← y − f(y) ∇f(y)/|∇f(y)|²                 (onto the zero set)
    y ← y + ½ min(1, ½/|t|) t,   t = (x − y) − ((x − y)·n) n   (along it, towards x)

with ∇f by centred differences of the spline (step 1e-3 cells). The distance is
sign(φ(x)) |x − y|; cells farther out get ∓``band_cells`` Δx. The spline is fifth order, so
the band error converges at high order even where |∇φ| is far from 1, and the bending energy on
the result is that of the zero set to the accuracy of the energy itself (docs/validation.md,
"Closest-point distance of the zero set"; tests/numerics/test_closest_point.py). Where the zero
set is thinner than about two cells (the paper's ellipsoid's rim at 32³) the spline cannot
represent it and the iteration does not converge there (``residual`` reports max |f(y)| in
cells).

Cost: seconds per call (scipy, single thread): a diagnostic for snapshots, not for every record.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from vesiflow.grid import Grid
from vesiflow.numerics import _stencils, forces

__all__ = ["signed_distance", "zero_set_bending_energy"]

_SPLINE_ORDER = 5
_FD_STEP = 1e-3      # cells, for the gradient of the spline


def signed_distance(phi: np.ndarray, grid: Grid, band_cells: float = 5.0, iterations: int = 30):
    """``(d, residual)``: the signed distance ``d`` (shape ``grid.shape``, < 0 inside) to the
    zero set of the spline of ``phi`` within ``band_cells`` cells of it (∓``band_cells`` Δx
    beyond), and max |φ_spline(y)| / (|∇φ_spline| Δx) over the closest points y (cells; small
    where the iteration converged). Needs a grid of equal spacings; ``band_cells`` in
    [1, 16], ``iterations`` ≥ 1."""
    phi = np.asarray(phi, dtype=np.float64)
    if phi.shape != tuple(grid.shape):
        raise ValueError(f"phi must have the grid's shape {tuple(grid.shape)}, got {phi.shape}")
    if not np.allclose(grid.spacing, grid.dx, rtol=1e-12, atol=0):
        raise ValueError(f"signed_distance needs equal spacings, got {grid.spacing}")
    band_cells = float(band_cells)
    if not 1.0 <= band_cells <= 16.0:
        raise ValueError(f"band_cells must be in [1, 16], got {band_cells!r}")
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    h = grid.dx
    coef = ndimage.spline_filter(phi, order=_SPLINE_ORDER, mode="mirror")

    def value(y):
        return ndimage.map_coordinates(coef, y, order=_SPLINE_ORDER, prefilter=False, mode="mirror")

    def gradient(y):   # ∂f/∂(index), shape (3, m)
        out = np.empty_like(y)
        for a in range(3):
            step = np.zeros((3, 1))
            step[a] = _FD_STEP
            out[a] = (value(y + step) - value(y - step)) / (2.0 * _FD_STEP)
        return out

    g = _stencils.gradient(phi, grid.spacing)
    norm = np.sqrt(np.einsum("i...,i...->...", g, g))
    idx = np.nonzero(np.abs(phi) < band_cells * h * np.maximum(norm, 1e-12))
    x = np.stack([i.astype(np.float64) for i in idx])           # cell indices as coordinates
    gi = g[(slice(None),) + idx] * h
    y = x - phi[idx] * gi / np.maximum(np.einsum("im,im->m", gi, gi), 1e-30)
    for _ in range(iterations):
        G = gradient(y)
        y = y - value(y) * G / np.maximum(np.einsum("im,im->m", G, G), 1e-30)
        G = gradient(y)
        n = G / np.maximum(np.sqrt(np.einsum("im,im->m", G, G)), 1e-30)
        r = x - y
        t = r - np.einsum("im,im->m", r, n) * n
        size = np.sqrt(np.einsum("im,im->m", t, t))
        y = y + 0.5 * np.minimum(1.0, 0.5 / np.maximum(size, 1e-30)) * t
    G = gradient(y)
    residual = float(np.max(np.abs(value(y)) / np.maximum(np.sqrt(np.einsum("im,im->m", G, G)), 1e-30),
                            initial=0.0))
    d = np.where(phi < 0, -band_cells * h, band_cells * h)
    d[idx] = np.where(phi[idx] < 0, -1.0, 1.0) * np.sqrt(np.einsum("im,im->m", x - y, x - y)) * h
    return d, residual


def zero_set_bending_energy(phi: np.ndarray, grid: Grid, alpha: float = 1.0, c0: float = 0.0,
                            **kwargs) -> float:
    """The regularised bending energy (:func:`vesiflow.numerics.forces.bending_energy`, paper §3.1 with
    the default renormalised δ) of the :func:`signed_distance` of φ's zero set: the energy of
    the membrane itself, whatever |∇φ| is off it. ``kwargs`` go to :func:`signed_distance`."""
    d, _ = signed_distance(phi, grid, **kwargs)
    return forces.bending_energy(d, grid, alpha, c0)
