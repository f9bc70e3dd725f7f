"""Redistancing φ during a run, with the membrane's local stretch carried over into r0.

Why. φ is transported by the flow and never reset in the paper's scheme (§3.1), so |∇φ| drifts
away from 1 around the membrane; the regularised integrals and forces then mix the zero set with
its neighbouring level sets (README "Known limits"). Redistancing replaces φ by the signed
distance φ̃ of its zero set. In this model |∇φ| also carries the membrane's local stretch, which
the paper's never-redistance rule protects; here the stretch is carried over into the
reference stretch r0 of the variational elastic energy instead.

The r0 factor. With the stretch s = |∇φ|/r0 and W(s) the energy per unit reference area
(:mod:`vesiflow.numerics.forces`), the discrete stretching-energy density is, for both delta forms,

    w = W(s) r0 (1/ε) ζ(φ/(|∇φ|ε)) / |∇φ| = (W(s)/s) δ_ε          (renormalised δ_ε = ζ(q)/ε)
    w = W(s) r0 (1/ε) ζ(φ/ε)              = (W(s)/s) δ_ε          (eq 21, δ_ε = |∇φ| ζ(φ/ε)/ε)

— the energy per unit *current* area W(s)/s times the area measure δ_ε. Keeping the stretch s
pointwise, s̃ = |∇φ̃|/r̃0 = |∇φ|/r0, gives

    r̃0 = r0 |∇φ̃| / |∇φ|,

and then W(s)/s is unchanged pointwise, so w̃/w = δ̃_ε/δ_ε: with the renormalised delta
ζ(q̃)/ζ(q) with q = φ/(|∇φ|ε) and q̃ = φ̃/(|∇φ̃|ε), two approximations of d/ε that differ at
second order in the distance from the membrane (and the band's |∇φ| ≠ 1 no longer enters).
No other r0 keeps the stretch; an r0 that kept w exactly would change the tension W'(s). The
factor is applied where |φ̃| < ``stretch_cells`` Δx (6 cells: the delta band of 1.5 cells and the
4-cell reach of the force stencils); beyond it r0 is left as it was (the forces never read it).
|∇φ| is the centred gradient of :mod:`vesiflow.numerics._stencils`, the forces' stencil.

How. :func:`signed_distance`: φ is interpolated by its quintic B-spline
(:func:`scipy.ndimage.spline_filter`, mirror boundaries), and each cell within
``band_cells`` + 1 cells of a sign change of φ (so every cell within ``band_cells`` of the
zero set) gets its closest point y on the spline's zero set
by Newton's method on y − x + λ∇f(y) = 0, f(y) = 0 with the spline's exact gradient and
Hessian (Numba, :mod:`vesiflow.numerics._redistance_kernels`; the damped iteration of Chopp
2001 where Newton fails). The distance is sign(φ(x))|x − y|, clamped to ±``band_cells`` Δx;
farther cells get ±``band_cells`` Δx. The spline interpolates φ at the cell centres, so no cell
changes sign.

The zero set moves from the trilinear zero crossings of φ to the spline's: :func:`zero_set_shift`
measures it at the old crossings on the grid edges. Accuracy, cost and the area, volume and
energy changes: ``tests/numerics/test_redistance.py`` and ``bench/redistance.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from vesiflow.grid import Grid
from vesiflow.numerics import _redistance_kernels, _stencils

__all__ = ["Redistanced", "redistance", "signed_distance", "stretch_factor", "zero_set_shift"]

_SPLINE_ORDER = 5
_MAX_ITERATIONS = 20
_FALLBACK_ITERATIONS = 60


def _check(phi, grid, band_cells):
    phi = np.asarray(phi, dtype=np.float64)
    if phi.shape != tuple(grid.shape):
        raise ValueError(f"phi must have the grid's shape {tuple(grid.shape)}, got {phi.shape}")
    if not np.allclose(grid.spacing, grid.dx, rtol=1e-12, atol=0):
        raise ValueError(f"redistancing needs equal spacings, got {grid.spacing}")
    if not np.all(np.isfinite(phi)):
        raise ValueError("phi must be finite to be redistanced")
    band_cells = float(band_cells)
    if not 1.0 <= band_cells <= 16.0:
        raise ValueError(f"band_cells must be in [1, 16], got {band_cells!r}")
    return phi, band_cells


def _grad_norm(phi, grid):
    g = _stencils.gradient(phi, grid.spacing)
    return np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]), g


def _near_cells(phi: np.ndarray, cells: float) -> np.ndarray:
    """Cells within ``cells`` cells (Euclidean, cell centre to cell centre) of a cell with a
    face neighbour of the other sign: every cell within ``cells`` − 1 cells of the zero set."""
    neg = phi < 0
    change = np.zeros(phi.shape, dtype=bool)
    for a in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[a], hi[a] = slice(None, -1), slice(1, None)
        edge = neg[tuple(lo)] != neg[tuple(hi)]
        change[tuple(lo)] |= edge
        change[tuple(hi)] |= edge
    if not change.any():
        return change
    return ndimage.distance_transform_edt(~change) <= cells


def signed_distance(phi: np.ndarray, grid: Grid, band_cells: float = 8.0, iterations: int = _MAX_ITERATIONS):
    """``(d, residual, fallbacks)``: the signed distance ``d`` (shape ``grid.shape``, < 0 inside)
    to the zero set of the quintic spline of ``phi``, clamped to ±``band_cells`` Δx; the largest
    |f(y)|/|∇f(y)| over the closest points y (cells; the iteration's convergence), and the number
    of cells whose Newton iteration failed (Chopp fallback). Needs equal spacings;
    ``band_cells`` in [1, 16], ``iterations`` ≥ 1 (Newton steps)."""
    phi, band_cells = _check(phi, grid, band_cells)
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    h = grid.dx
    far = np.where(phi < 0, -band_cells * h, band_cells * h)
    norm, g = _grad_norm(phi, grid)
    idx = np.nonzero(_near_cells(phi, band_cells + 1.0))
    if idx[0].size == 0:
        return far, 0.0, 0
    coef = ndimage.spline_filter(phi, order=_SPLINE_ORDER, mode="mirror")
    cells = np.stack(idx).astype(np.int64)
    gi = g[(slice(None),) + idx] * h                           # ∇φ in index units
    start = cells - phi[idx] * gi / np.maximum(np.einsum("im,im->m", gi, gi), 1e-30)
    points, residual, fell_back = _redistance_kernels.closest_points(
        np.ascontiguousarray(coef), cells, np.ascontiguousarray(start), int(iterations), _FALLBACK_ITERATIONS)
    dist = np.sqrt(np.einsum("im,im->m", points - cells, points - cells)) * h
    d = far
    d[idx] = np.where(phi[idx] < 0, -1.0, 1.0) * np.minimum(dist, band_cells * h)
    return d, float(residual.max()), int(np.count_nonzero(fell_back))


def stretch_factor(phi: np.ndarray, phi_new: np.ndarray, grid: Grid, stretch_cells: float = 6.0) -> np.ndarray:
    """|∇φ̃|/|∇φ| where |φ̃| < ``stretch_cells`` Δx, 1 elsewhere (shape ``grid.shape``): the
    factor that keeps the stretch |∇φ|/r0 pointwise when φ → φ̃ (module docstring). |∇φ| by the
    forces' centred stencil; where it vanishes the factor is 1."""
    n_old, _ = _grad_norm(phi, grid)
    n_new, _ = _grad_norm(phi_new, grid)
    inside = (np.abs(phi_new) < stretch_cells * grid.dx) & (n_old > 1e-12)
    out = np.ones(grid.shape)
    out[inside] = n_new[inside] / n_old[inside]
    return out


def zero_set_shift(phi: np.ndarray, phi_new: np.ndarray, grid: Grid) -> tuple[float, float]:
    """``(max, rms)`` in cells of |φ̃(p)|/(|∇φ̃| Δx) over the zero crossings p of ``phi`` on the
    grid edges (linear interpolation between the two cells of a sign change), with φ̃
    (``phi_new``) and its centred |∇φ̃| interpolated linearly on the same edge: the distance
    from the old zero set, as marching cubes sees it, to the new one. (0, 0) without a sign
    change."""
    phi = np.asarray(phi, dtype=np.float64)
    phi_new = np.asarray(phi_new, dtype=np.float64)
    norm, _ = _grad_norm(phi_new, grid)
    shifts = []
    for a in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[a], hi[a] = slice(None, -1), slice(1, None)
        f0, f1 = phi[tuple(lo)], phi[tuple(hi)]
        cross = (f0 < 0) != (f1 < 0)
        if not cross.any():
            continue
        f0, f1 = f0[cross], f1[cross]
        t = f0 / (f0 - f1)
        g0, g1 = phi_new[tuple(lo)][cross], phi_new[tuple(hi)][cross]
        n0, n1 = norm[tuple(lo)][cross], norm[tuple(hi)][cross]
        value = (1 - t) * g0 + t * g1
        grad = np.maximum((1 - t) * n0 + t * n1, 1e-12)
        shifts.append(np.abs(value) / grad / grid.dx)
    if not shifts:
        return 0.0, 0.0
    s = np.concatenate(shifts)
    return float(s.max()), float(np.sqrt(np.mean(s * s)))


@dataclass(frozen=True)
class Redistanced:
    """The result of :func:`redistance`: the new ``phi`` and ``r0`` (None when none was given),
    the zero set's ``shift_max``/``shift_rms`` (cells, :func:`zero_set_shift`), the closest-point
    ``residual`` (cells) and the number of ``fallbacks`` (cells where Newton failed)."""

    phi: np.ndarray
    r0: np.ndarray | None
    shift_max: float
    shift_rms: float
    residual: float
    fallbacks: int


def redistance(phi: np.ndarray, grid: Grid, r0: np.ndarray | None = None, *, band_cells: float = 8.0,
               stretch_cells: float = 6.0) -> Redistanced:
    """φ → its :func:`signed_distance` φ̃, and ``r0`` → ``r0 · stretch_factor`` (the stretch
    |∇φ|/r0 kept pointwise within ``stretch_cells`` cells of the membrane; module docstring).
    ``stretch_cells`` in [1, ``band_cells``]."""
    phi, band_cells = _check(phi, grid, band_cells)
    stretch_cells = float(stretch_cells)
    if not 1.0 <= stretch_cells <= band_cells:
        raise ValueError(f"stretch_cells must be in [1, band_cells = {band_cells:g}], got {stretch_cells!r}")
    d, residual, fallbacks = signed_distance(phi, grid, band_cells)
    new_r0 = None
    if r0 is not None:
        r0 = np.asarray(r0, dtype=np.float64)
        if r0.shape != phi.shape:
            raise ValueError(f"r0 must have the grid's shape {tuple(grid.shape)}, got {r0.shape}")
        new_r0 = r0 * stretch_factor(phi, d, grid, stretch_cells)
    shift_max, shift_rms = zero_set_shift(phi, d, grid)
    return Redistanced(d, new_r0, shift_max, shift_rms, residual, fallbacks)
