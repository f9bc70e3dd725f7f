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
from skimage import measure

from vesiflow.grid import Grid
from vesiflow.numerics import levelset

__all__ = ["zero_level_mesh", "area_volume"]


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
