"""The membrane as a triangulated surface: marching cubes on the zero level set of φ.

An independent measure of the membrane's area and enclosed volume (and so of τ, eq 28) for
the diagnostics. The regularised integrals of :mod:`vesiflow.numerics.integrals` (∫δ_ε, ∫(1 − H_ε))
average over the level sets of φ in the band |φ| < ε|∇φ|; they are accurate while φ is close
to a distance function, but no redistancing is done during a run (§3.1), and the flow
spreads and compresses the level sets next to the membrane; those integrals then measure the
band, not the membrane (they can even read τ > 1). The marching-cubes surface depends on φ only
through its zero crossings on the grid edges (linear interpolation between the two cells of
a sign change), not on |∇φ| elsewhere.

Accuracy: the triangles are chords of the surface, so area and volume are biased low at second
order (τ much less: the two biases nearly cancel in V/S^{3/2}); drifts from t = 0 cancel most
of it. On a distance function the bias-corrected regularised integrals are the more accurate;
where the two estimates part, the level set has been distorted. Figures: docs/validation.md,
"Marching-cubes measures of the zero set" (tests/numerics/test_mesh.py).

skimage computes the vertices in float32; each is recomputed here in float64 as the zero of
the linear interpolant on its grid edge, so a sub-box gives the full grid's surface to
round-off.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage import measure

from vesiflow.grid import Grid, bounding_box
from vesiflow.numerics import levelset

__all__ = ["zero_level_mesh", "area_volume", "refined_area_volume"]


def zero_level_mesh(phi: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` of the triangulated zero level set of ``phi`` (φ < 0 inside).

    ``phi``: shape ``grid.shape`` on the cell centres (or a sub-box of a grid given as its own
    :class:`Grid`). ``vertices``: ``(M, 3)`` physical coordinates; ``faces``: ``(K, 3)``
    vertex indices, oriented with the outward normal (from φ < 0 to φ > 0). The array is
    padded by one outside cell per side, so a membrane cut by the box edge is closed between
    the edge cells and the padding (the surface is always closed).
    Empty arrays when φ has no sign change.
    """
    phi = levelset._check_scalar(phi, grid)
    if not (np.any(phi < 0) and np.any(phi > 0)):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    pad = float(np.abs(phi).max()) + 1.0
    padded = np.pad(phi, 1, mode="constant", constant_values=pad)
    # skimage orients the faces against the ascent of the field unless told "descent": with
    # φ increasing outwards, "descent" gives outward normals (checked in tests/numerics/test_mesh.py)
    verts, faces, _, _ = measure.marching_cubes(padded, 0.0, spacing=grid.spacing, gradient_direction="descent",
                                                allow_degenerate=False)
    verts = _refine_vertices(verts / np.asarray(grid.spacing, dtype=np.float32), padded)
    h = np.asarray(grid.spacing)
    origin = np.asarray(grid.lower) + 0.5 * h - h     # padded index 0 is the centre of cell −1
    return verts * h + origin, faces


def _refine_vertices(index_verts: np.ndarray, field: np.ndarray) -> np.ndarray:
    """The marching-cubes vertices (float32 index coordinates, each on a grid edge) recomputed
    in float64: on its edge (the axis whose coordinate is not an integer) between nodes i0 and
    i0 + 1, the zero of the linear interpolant, i0 + f(i0)/(f(i0) − f(i0 + 1))."""
    v = index_verts.astype(np.float64)
    nearest = np.rint(v)
    off = np.abs(v - nearest)
    axis = np.argmax(off, axis=1)
    rows = np.arange(v.shape[0])
    on_edge = off[rows, axis] > 0          # a vertex on a node (f = 0 there) stays where it is
    node = nearest.astype(np.int64)
    lo = node.copy()
    lo[rows, axis] = np.floor(v[rows, axis]).astype(np.int64)
    hi = lo.copy()
    hi[rows, axis] += 1
    f0 = field[lo[:, 0], lo[:, 1], lo[:, 2]]
    f1 = field[hi[:, 0], hi[:, 1], hi[:, 2]]
    out = nearest.copy()
    r, a = rows[on_edge], axis[on_edge]
    out[r, a] = lo[r, a] + f0[on_edge] / (f0[on_edge] - f1[on_edge])
    return out


def area_volume(phi: np.ndarray, grid: Grid) -> tuple[float, float]:
    """``(S, V)``: area of the marching-cubes surface of φ = 0 and the volume it encloses
    (divergence theorem, V = Σ a·(b − a)×(c − a)/6 over the outward-oriented triangles (a, b, c);
    exact for the polyhedron). Zero when φ has no sign change."""
    verts, faces = zero_level_mesh(phi, grid)
    if faces.size == 0:
        return 0.0, 0.0
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * float(np.linalg.norm(cross, axis=1).sum())
    volume = float(np.einsum("ij,ij->i", a, cross).sum()) / 6.0
    return area, volume


#: fine points per block of :func:`refined_area_volume`'s spline evaluation (bounds its memory)
_REFINE_BLOCK = 1 << 20


def refined_area_volume(phi: np.ndarray, grid: Grid, factor: int = 3) -> tuple[float, float]:
    """``(S, V)`` of the marching-cubes surface of the zero set of φ's quintic B-spline
    interpolant, sampled on a grid ``factor`` times finer: the chords' second-order bias of
    :func:`area_volume` falls by ``factor²`` (measured order 2 in ``factor``,
    tests/numerics/test_mesh.py). The spline is scipy's with mirror ends
    (:func:`scipy.ndimage.spline_filter`), not the redistancing's wall-extended one
    (:func:`vesiflow.numerics.redistance.spline_coefficients`): the two differ only within a few
    cells of the walls, where no membrane is. For the final shapes of a sweep, where the plain
    marching-cubes τ of a 64³ dumbbell neck is 0.003 low.

    ``phi``: shape ``grid.shape``, φ < 0 inside, the zero set away from the walls (the spline is
    fitted with mirror ends). Only the box around the inside (two cells beyond it) is refined,
    in blocks of planes. Cost at 64³, factor 3: a few seconds."""
    phi = levelset._check_scalar(phi, grid)
    if factor < 1 or int(factor) != factor:
        raise ValueError(f"factor must be a positive integer, got {factor!r}")
    factor = int(factor)
    inside = phi < 0
    if not inside.any() or inside.all():
        return 0.0, 0.0
    lo, hi = bounding_box(inside, 2)
    coef = ndimage.spline_filter(np.asarray(phi, dtype=np.float64), order=5, mode="mirror")
    axes = [a + np.arange((b - a - 1) * factor + 1) / factor for a, b in zip(lo, hi)]
    fine = np.empty(tuple(ax.size for ax in axes))
    plane = fine.shape[1] * fine.shape[2]
    yy, zz = np.meshgrid(axes[1], axes[2], indexing="ij")
    step = max(1, _REFINE_BLOCK // plane)
    for i0 in range(0, fine.shape[0], step):
        xs = axes[0][i0:i0 + step]
        pts = np.stack([np.repeat(xs, plane), np.tile(yy.ravel(), xs.size), np.tile(zz.ravel(), xs.size)])
        fine[i0:i0 + step] = ndimage.map_coordinates(coef, pts, order=5, mode="mirror",
                                                     prefilter=False).reshape(xs.size, *yy.shape)
    h = np.asarray(grid.spacing)
    centre0 = np.asarray(grid.lower) + (np.asarray(lo) + 0.5) * h     # the first fine point, a cell centre
    lower = centre0 - 0.5 * h / factor
    sub = Grid(fine.shape, lower=tuple(lower), upper=tuple(lower + np.asarray(fine.shape) * h / factor))
    return area_volume(fine, sub)
