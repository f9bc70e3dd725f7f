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
(:func:`spline_coefficients`), and each cell within
``band_cells`` + 1 cells of a sign change of φ (so every cell within ``band_cells`` of the
zero set) gets its closest point y on the spline's zero set
by Newton's method on y − x + λ∇f(y) = 0, f(y) = 0 with the spline's exact gradient and
Hessian (Numba, :mod:`vesiflow.numerics._redistance_kernels`; the damped iteration of Chopp
2001 where Newton fails). The distance is sign(φ(x))|x − y|, clamped to ±``band_cells`` Δx;
farther cells get ±``band_cells`` Δx. The spline interpolates φ at the cell centres, so no cell
changes sign.

The walls. The spline's coefficients are global: a kink in the data rings back through them,
decaying by about 0.43 per cell. Mirroring φ at a wall puts a slope kink there (a distance
function meets the wall with slope ±1), and a surface 3.5 cells from a wall got its distance
wrong by 1.2e-2 Δx (2.9e-2 Δx at 2.5 cells), its zero set moved as much, and a second
redistancing moved it again: the redistanced paper dumbbell, whose poles lie 3.9 cells from the
walls, had its zero set moved by up to 0.013 cells there at every redistancing. φ is therefore
extended ``_PAD`` = 8 cells past each wall by its odd reflection, which continues value and
slope, and the spline is fitted to the extension (its own mirror ends ring 8 cells further out).

A cell near a critical point of φ (the middle of a thin sheet, where ∇φ nearly vanishes) would
be projected far along the zero set; such cells, and any whose closest point lands farther than
a cell beyond its nearest sign-change cell, start from that sign-change cell instead.

The zero set moves from the trilinear zero crossings of φ to the spline's: :func:`zero_set_shift`
measures it at the old crossings on the grid edges. Accuracy, cost and the area, volume and
energy changes: ``tests/numerics/test_redistance.py`` and ``bench/redistance.py``.

Thin sheets (``keep_thin``, on by default). The distance d has a kink on the medial surface of a
sheet: its gradient flips across it. In a sheet thinner than about 8 cells the kink lies within
the force stencils of the delta band (1.5 cells, plus the 2-cell reach of H and its
Laplace–Beltrami), and redistancing the 48³ discocyte τ = 0.60 (3.6 cells across its dimple)
every 100 steps blows it up by t = 0.036 (docs/validation.md). The safeguard keeps φ there:

    φ̃ = d + k (φ − d),

with k = :func:`keep_weight` of the :func:`medial_cells` (neighbouring cells whose closest points'
normals differ by more than ``MEDIAL_ANGLE_DEG``, shallower than ``MEDIAL_DEPTH_CELLS``): k ≈ 1
within ``KEEP_CELLS`` of such a kink, falling smoothly to 0 over ``RAMP_CELLS``. φ and d have the
same sign at every cell, so no cell changes sign; a sheet of 8 cells or more is not touched; where
k = 1 the zero set is φ's own. The thin parts then keep the paper's scheme (their |∇φ| carries
the stretch as it did); the r0 factor |∇φ̃|/|∇φ| is that of the blend.

Volume (``keep_volume``, on by default). The spline's zero set of a transported φ lies slightly
outside its trilinear one: redistancing the 32³ prolate τ = 0.9 every 25 steps adds +2e-5 to the
marching-cubes volume each time (+0.55 % by t = 1 against +0.35 % every 100 steps). φ̃ is
therefore shifted by the constant c that restores the marching-cubes volume of φ (|c| ≈ 4e-5
cells in a run); surfaces cut by the box's walls are left alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from vesiflow.grid import Grid, bounding_box
from vesiflow.numerics import _redistance_kernels, _stencils, mesh, regularization

__all__ = ["Redistanced", "band_distortion", "carry_stretch", "keep_weight", "medial_cells", "redistance", "signed_distance",
           "spline_coefficients", "stretch_factor", "zero_set_shift"]

#: cells by which φ is extended past the walls before the spline fit (:func:`spline_coefficients`)
_PAD = 8
_MAX_ITERATIONS = 20
_FALLBACK_ITERATIONS = 60
#: thin-sheet safeguard (module docstring): a kink is an angle above this between the normals at
#: the closest points of two neighbouring cells
MEDIAL_ANGLE_DEG = 150.0
#: φ is kept (weight 1) within this many cells of a kink ...
KEEP_CELLS = 2.0
#: ... and the weight falls to 0 over about this many cells beyond
RAMP_CELLS = 4.0
#: ... counting only kinks shallower than this many cells (the delta band's 1.5 cells and the
#: 2-cell reach of the bending force's stencils, H and its Laplace-Beltrami, with half a cell)
MEDIAL_DEPTH_CELLS = 4.0
#: a kink counts as deeper than ``MEDIAL_DEPTH_CELLS`` from this many cells below it: the
#: closest points converge to ~1e-10 cells, so the mid-plane of a sheet exactly 8 cells thick
#: (4 cells deep) is not flagged by round-off
_DEPTH_SLACK = 1e-6
#: the delta band on which ``Redistanced.kept`` is reported (cells)
ZERO_BAND_CELLS = 1.5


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
    change = regularization.sign_change_cells(phi)
    if not change.any():
        return change
    return ndimage.distance_transform_edt(~change) <= cells


def spline_coefficients(phi: np.ndarray) -> np.ndarray:
    """The quintic B-spline coefficients of ``phi`` (shape ``phi.shape`` + 2 ``_PAD`` per axis):
    φ extended by ``_PAD`` cells past each wall by its odd reflection about the last cell centre
    (φ(−i) = 2φ(0) − φ(i): value and slope continue), then the quintic prefilter with mirror
    boundaries at the ends of the extension
    (:func:`vesiflow.numerics._redistance_kernels.quintic_prefilter`: that of
    :func:`scipy.ndimage.spline_filter`, to round-off). Index i of the grid is index i + ``_PAD``
    of the coefficients (:func:`vesiflow.numerics._redistance_kernels.evaluate`)."""
    padded = np.pad(np.asarray(phi, dtype=np.float64), _PAD, mode="reflect", reflect_type="odd")
    return _redistance_kernels.quintic_prefilter(np.ascontiguousarray(padded))


def _projected(phi, g, lo, h, cells):
    """The cells ``cells`` (3, m; integer indices) moved by one projection x − φ ∇φ/|∇φ|² with the
    centred gradient ``g`` of φ on the box whose first cell is ``lo`` (index coordinates, grid
    spacing ``h``)."""
    at = tuple(cells)
    gn = g[(slice(None),) + tuple(c - o for c, o in zip(cells, lo))] * h
    return cells - phi[at] * gn / np.maximum(np.einsum("im,im->m", gn, gn), 1e-30)


def _closest(phi, grid, band_cells, iterations):
    """The closest-point pass of :func:`signed_distance`: ``(d, idx, points, grad, residual,
    fallbacks)`` with the computed cells ``idx`` (a tuple of index arrays, None when φ has no
    sign change), their closest ``points`` (3, m; index coordinates) and the spline's gradient
    ``grad`` (3, m; index units) there."""
    h = grid.dx
    far = np.where(phi < 0, -band_cells * h, band_cells * h)
    change = regularization.sign_change_cells(phi)
    if not change.any():
        return far, None, None, None, 0.0, 0
    lo, hi = _reach_box(change, band_cells + 1.0)
    reach, nearest = _reach(change, band_cells + 1.0, (lo, hi))
    # ∇φ on _reach's box: every computed cell is a cell or more inside it (or on a wall, where
    # the whole grid's stencil is one-sided too), so its centred gradient is the whole grid's
    g = _stencils.gradient(phi[tuple(slice(a, b) for a, b in zip(lo, hi))], grid.spacing)
    idx = np.nonzero(reach <= band_cells + 1.0)
    coef = spline_coefficients(phi)
    cells = np.stack(idx).astype(np.int64)
    reach = reach[idx]
    start = _projected(phi, g, lo, h, cells)
    # Near a critical point of φ (the middle of a sheet) the projection above jumps far along
    # the zero set; start those cells from the nearest cell next to a sign change instead, one
    # projection from it (within about a cell of the zero set).
    near = nearest[(slice(None),) + idx]
    jump = np.sqrt(np.einsum("im,im->m", start - cells, start - cells))
    far_start = jump > reach + 2.0
    if far_start.any():
        start[:, far_start] = _projected(phi, g, lo, h, near[:, far_start])
    points, grad, residual, fell_back = _redistance_kernels.closest_points(
        coef, cells + _PAD, np.ascontiguousarray(start + _PAD), int(iterations), _FALLBACK_ITERATIONS)
    points -= _PAD
    # The zero set is within a cell of the nearest sign-change cell: a closest point farther than
    # that was the wrong stationary point; redo those cells from the nearest sign-change cell.
    dist = np.sqrt(np.einsum("im,im->m", points - cells, points - cells))
    wrong = dist > reach + 1.5
    if wrong.any():
        start_near = _projected(phi, g, lo, h, near[:, wrong])
        redo, grad2, res2, fb2 = _redistance_kernels.closest_points(
            coef, np.ascontiguousarray(cells[:, wrong] + _PAD), np.ascontiguousarray(start_near + _PAD),
            int(iterations), _FALLBACK_ITERATIONS)
        points[:, wrong], grad[:, wrong], residual[wrong], fell_back[wrong] = redo - _PAD, grad2, res2, fb2
    dist = np.sqrt(np.einsum("im,im->m", points - cells, points - cells)) * h
    d = far
    d[idx] = np.where(phi[idx] < 0, -1.0, 1.0) * np.minimum(dist, band_cells * h)
    return d, idx, points, grad, float(residual.max()), int(np.count_nonzero(fell_back))


def signed_distance(phi: np.ndarray, grid: Grid, band_cells: float = 8.0, iterations: int = _MAX_ITERATIONS):
    """``(d, residual, fallbacks)``: the signed distance ``d`` (shape ``grid.shape``, < 0 inside)
    to the zero set of the quintic spline of ``phi``, clamped to ±``band_cells`` Δx; the largest
    |f(y)|/|∇f(y)| over the closest points y (cells; the iteration's convergence), and the number
    of cells whose Newton iteration failed (Chopp fallback). Needs equal spacings;
    ``band_cells`` in [1, 16], ``iterations`` ≥ 1 (Newton steps)."""
    phi, band_cells = _check(phi, grid, band_cells)
    if isinstance(iterations, bool) or int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")
    d, _, _, _, residual, fallbacks = _closest(phi, grid, band_cells, iterations)
    return d, residual, fallbacks


def medial_cells(shape: tuple, idx: tuple, grad: np.ndarray, depth: np.ndarray,
                 angle_deg: float = MEDIAL_ANGLE_DEG, depth_cells: float = MEDIAL_DEPTH_CELLS) -> np.ndarray:
    """Cells next to a kink of the distance function (boolean, ``shape``): a computed cell whose
    face neighbour (also computed) has its closest point on a part of the zero set whose normal
    makes an angle above ``angle_deg`` with that of its own closest point. On the medial surface
    of a sheet the two normals are opposite (180°); at depth d inside a surface of curvature
    radius R the angle between neighbours is about Δx/(R − d): only a cell within about a cell
    of the centre of curvature is flagged. Only cells with ``depth`` (|d|, cells, shape ``shape``)
    below ``depth_cells`` take part: a deeper kink is outside the force stencils of the delta
    band. Normals: ``grad`` ``(3, m)``, the gradient of the spline of :func:`spline_coefficients`
    at the closest points of the cells ``idx`` (any common scale)."""
    flagged = np.zeros(shape, dtype=bool)
    if idx is None:
        return flagged
    normal = np.ascontiguousarray(grad / np.maximum(np.sqrt(np.einsum("im,im->m", grad, grad)), 1e-30))
    shallow = depth[idx] < depth_cells - _DEPTH_SLACK
    index = np.full(shape, -1, dtype=np.int64)
    index[idx] = np.arange(normal.shape[1])
    _redistance_kernels.flag_kinks(index, normal, shallow, float(np.cos(np.radians(angle_deg))), flagged)
    return flagged


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)


def keep_weight(medial: np.ndarray, keep_cells: float = KEEP_CELLS, ramp_cells: float = RAMP_CELLS) -> np.ndarray:
    """The weight of the old φ in the thin-sheet blend φ̃ = d + k (φ − d) (module docstring),
    shape of ``medial``: with K the cells within ``keep_cells`` cells (Euclidean) of a ``medial``
    cell and r the distance to K (cells), k = G * S(1 − r/``ramp_cells``), S the C² smoothstep
    on [0, 1] and G a Gaussian of σ = 1 cell (it smooths the staircase of K). k ≈ 1 on K, falls
    to 0 over ``ramp_cells`` cells outside it (plus the Gaussian's few cells), and is 0
    everywhere without medial cells."""
    if not medial.any():
        return np.zeros(medial.shape)
    near = ndimage.distance_transform_edt(~medial) <= keep_cells
    r = ndimage.distance_transform_edt(~near)
    k = ndimage.gaussian_filter(_smoothstep(1.0 - r / ramp_cells), sigma=1.0, mode="nearest")
    k = np.clip(k, 0.0, 1.0)
    k[k < 1e-12] = 0.0
    return k


def band_distortion(phi: np.ndarray, grid: Grid, band_cells: float = ZERO_BAND_CELLS) -> float:
    """max | |∇φ| − 1 | over the cells with |φ| < ``band_cells`` Δx (the delta band; 0 when there
    is none): how far the level sets next to the membrane are from the spacing of a distance
    function (|∇φ| by the forces' centred stencil, so a signed distance itself reads its
    stencil error, of order (Δx κ)² / 2 with κ the largest curvature: 4.6e-3 on a sphere of
    9.6 cells, ``tests/numerics/test_redistance.py``)."""
    phi = np.asarray(phi, dtype=np.float64)
    band = np.abs(phi) < band_cells * grid.dx
    if not band.any():
        return 0.0
    norm, _ = _grad_norm(phi, grid)
    return float(np.abs(norm[band] - 1.0).max())


def stretch_factor(phi: np.ndarray, phi_new: np.ndarray, grid: Grid, stretch_cells: float = 6.0) -> np.ndarray:
    """|∇φ̃|/|∇φ| where |φ̃| < ``stretch_cells`` Δx, 1 elsewhere (shape ``grid.shape``): the
    factor that keeps the stretch |∇φ|/r0 pointwise when φ → φ̃ (module docstring). |∇φ| by the
    forces' centred stencil (to the bit); where it vanishes the factor is 1."""
    return carry_stretch(phi, phi_new, np.ones(grid.shape), grid, stretch_cells)


def carry_stretch(phi: np.ndarray, phi_new: np.ndarray, r0: np.ndarray, grid: Grid,
                  stretch_cells: float = 6.0) -> np.ndarray:
    """``r0`` multiplied in place by :func:`stretch_factor` (and returned): one Numba pass that
    computes the gradients only where the factor is applied (a spread redistancing applies it at
    every step). ``r0``: float64, C-contiguous, shape ``grid.shape``."""
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    phi_new = np.ascontiguousarray(phi_new, dtype=np.float64)
    shape = tuple(grid.shape)
    if phi.shape != shape or phi_new.shape != shape or r0.shape != shape:
        raise ValueError(f"phi, phi_new and r0 must have the grid's shape {shape}, "
                         f"got {phi.shape}, {phi_new.shape} and {r0.shape}")
    if r0.dtype != np.float64 or not r0.flags.c_contiguous:
        raise ValueError("r0 must be a C-contiguous float64 array (it is scaled in place)")
    if min(shape) < 3:
        raise ValueError(f"the r0 factor needs at least 3 cells per axis, got {shape}")
    hx, hy, hz = (float(h) for h in grid.spacing)
    _redistance_kernels.scale_by_stretch(phi, phi_new, hx, hy, hz, float(stretch_cells) * grid.dx, r0)
    return r0


def zero_set_shift(phi: np.ndarray, phi_new: np.ndarray, grid: Grid) -> tuple[float, float]:
    """``(max, rms)`` in cells of |φ̃(p)|/(|∇φ̃| Δx) over the zero crossings p of ``phi`` on the
    grid edges (linear interpolation between the two cells of a sign change), with φ̃
    (``phi_new``) and its centred |∇φ̃| interpolated linearly on the same edge: the distance
    from the old zero set, as marching cubes sees it, to the new one. (0, 0) without a sign
    change."""
    phi = np.asarray(phi, dtype=np.float64)
    phi_new = np.asarray(phi_new, dtype=np.float64)
    change = regularization.sign_change_cells(phi)
    if not change.any():
        return 0.0, 0.0
    # every crossing edge joins two sign-change cells; 2 cells of margin keep the centred |∇φ̃|
    # at them that of the whole grid (one-sided only where the box's side is a wall, as there)
    lo, hi = bounding_box(change, 2)
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    phi, phi_new = phi[box], phi_new[box]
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
    ``residual`` (cells), the number of ``fallbacks`` (cells where Newton failed) and ``kept``, the
    largest weight of the old φ on the delta band (0: redistanced everywhere; 1: φ kept somewhere
    on the membrane by the thin-sheet safeguard) and ``volume_shift``, the constant (cells)
    subtracted to keep the marching-cubes volume (``keep_volume``)."""

    phi: np.ndarray
    r0: np.ndarray | None
    shift_max: float
    shift_rms: float
    residual: float
    fallbacks: int
    kept: float = 0.0
    volume_shift: float = 0.0


def _touches_the_walls(phi: np.ndarray) -> bool:
    faces = (phi[0], phi[-1], phi[:, 0], phi[:, -1], phi[:, :, 0], phi[:, :, -1])
    return any(bool((f <= 0).any()) for f in faces)


def _reach_box(change: np.ndarray, cells: float) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The box of :func:`_reach`: ``cells`` + 1 cells around the ``change`` cells."""
    return bounding_box(change, int(np.ceil(cells)) + 1)


def _reach(change: np.ndarray, cells: float, box: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(reach, nearest)`` of :func:`scipy.ndimage.distance_transform_edt` of ``~change``
    (the distance in cells to the nearest ``change`` cell and that cell's indices, shape
    ``(3,) + change.shape``), computed on the box ``cells`` + 1 cells around the ``change`` cells
    only: inside it they are the full grid's (every cell within ``cells`` of a change cell is in
    the box); outside it reach is +inf and nearest −1. ``box``: :func:`_reach_box` of the same
    arguments, when the caller has it already."""
    lo, hi = _reach_box(change, cells) if box is None else box
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    sub_reach, sub_near = ndimage.distance_transform_edt(~change[box], return_indices=True)
    reach = np.full(change.shape, np.inf)
    nearest = np.full((3,) + change.shape, -1, dtype=sub_near.dtype)
    reach[box] = sub_reach
    for a in range(3):
        nearest[(a,) + box] = sub_near[a] + lo[a]
    return reach, nearest


def _keep_volume(phi: np.ndarray, new: np.ndarray, grid: Grid) -> tuple[np.ndarray, float]:
    """``new`` − c with the constant c that gives it the marching-cubes volume of ``phi`` (two
    Newton steps of V(new − c) = V(phi), dV/dc = area), and c in cells; a cell that the shift
    would move across zero keeps its value (no cell changes sign; |c| ≈ 4e-5 cells in a run). Left
    alone (c = 0) where the inside touches the box's walls: the surface is not closed there. The
    surfaces are meshed on the box two cells around the inside only (both fields have the same
    sign at every cell, and marching cubes on a sub-box gives the full grid's surface to
    round-off, :mod:`vesiflow.numerics.mesh`)."""
    if _touches_the_walls(phi) or not (phi < 0).any():
        return new, 0.0
    lo, hi = bounding_box(phi < 0, 2)
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    sub = grid.box(lo, hi)
    with np.errstate(under="ignore"):          # the mesh is built in single precision
        _, target = mesh.area_volume(phi[box], sub)
        c = 0.0
        for _ in range(2):
            area, vol = mesh.area_volume(new[box] - c, sub)
            if area <= 0.0:
                return new, 0.0
            c += (target - vol) / area
    shifted = new - c
    shifted = np.where((shifted < 0) == (phi < 0), shifted, new)
    return shifted, c / grid.dx


def redistance(phi: np.ndarray, grid: Grid, r0: np.ndarray | None = None, *, band_cells: float = 8.0,
               stretch_cells: float = 6.0, keep_thin: bool = True, keep_volume: bool = True,
               keep_cells: float = KEEP_CELLS, ramp_cells: float = RAMP_CELLS,
               medial_angle: float = MEDIAL_ANGLE_DEG) -> Redistanced:
    """φ → its :func:`signed_distance` d, blended back to φ near the kinks of d when
    ``keep_thin`` (φ̃ = d + k (φ − d), k = :func:`keep_weight` of the :func:`medial_cells`;
    the thin-sheet safeguard of the module docstring), and ``r0`` → ``r0 · stretch_factor``
    (the stretch |∇φ|/r0 kept pointwise within ``stretch_cells`` cells of the membrane); with
    ``keep_volume`` φ̃ is then shifted by a constant to the marching-cubes volume of φ.
    ``stretch_cells`` in [1, ``band_cells``]; ``keep_cells`` ≥ 0, ``ramp_cells`` > 0,
    ``medial_angle`` in (0, 180) degrees."""
    phi, band_cells = _check(phi, grid, band_cells)
    stretch_cells = float(stretch_cells)
    if not 1.0 <= stretch_cells <= band_cells:
        raise ValueError(f"stretch_cells must be in [1, band_cells = {band_cells:g}], got {stretch_cells!r}")
    if not keep_cells >= 0.0:
        raise ValueError(f"keep_cells must be >= 0, got {keep_cells!r}")
    if not ramp_cells > 0.0:
        raise ValueError(f"ramp_cells must be > 0, got {ramp_cells!r}")
    if not 0.0 < medial_angle < 180.0:
        raise ValueError(f"medial_angle must be in (0, 180) degrees, got {medial_angle!r}")
    d, idx, _, grad, residual, fallbacks = _closest(phi, grid, band_cells, _MAX_ITERATIONS)
    kept = 0.0
    if keep_thin and idx is not None:
        medial = medial_cells(phi.shape, idx, grad, np.abs(d) / grid.dx, medial_angle)
        k = keep_weight(medial, keep_cells, ramp_cells)
        if k.any():
            d = np.clip(d + k * (phi - d), -band_cells * grid.dx, band_cells * grid.dx)
            kept = float(k[np.abs(d) < ZERO_BAND_CELLS * grid.dx].max(initial=0.0))
    volume_shift = 0.0
    if keep_volume and idx is not None:
        d, volume_shift = _keep_volume(phi, d, grid)
    new_r0 = None
    if r0 is not None:
        r0 = np.asarray(r0, dtype=np.float64)
        if r0.shape != phi.shape:
            raise ValueError(f"r0 must have the grid's shape {tuple(grid.shape)}, got {r0.shape}")
        new_r0 = carry_stretch(phi, d, r0.copy(), grid, stretch_cells)
    shift_max, shift_rms = zero_set_shift(phi, d, grid)
    return Redistanced(d, new_r0, shift_max, shift_rms, residual, fallbacks, kept, volume_shift)
