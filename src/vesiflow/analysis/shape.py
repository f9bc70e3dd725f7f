"""Which branch a relaxed shape is on, and how far it is from the axisymmetric reference shape.

Both read the level set φ alone (φ < 0 inside), so they judge the shape a run ended with, not
the family it started from.

Classification (:func:`classify`)
---------------------------------
* **Moments.** The covariance of the enclosed region (cell weights ``clip(1/2 − φ/Δx, 0, 1)``,
  the volume fraction of a distance function to first order) has eigenvalues λ1 ≤ λ2 ≤ λ3. Its
  *moment parameter* ``m = (λ2 − λ1)/(λ3 − λ1)`` is 0 for a body of revolution elongated along
  its axis (λ1 = λ2) and 1 for a flattened one (λ2 = λ3). The symmetry axis is the eigenvector of
  the eigenvalue that stands apart: λ3's when ``m < 1/2``, λ1's otherwise.
* **Concavity along the axis.** Along the axis through the centroid the membrane is crossed at
  its poles; the sign of the mean curvature H = div n (outward normal; > 0 where convex) there
  tells the branches apart: both poles convex (spheroids, dumbbells), both concave (a biconcave
  discocyte's dimples), or one convex and one concave (a cup: the outer bottom and the bottom of
  the invagination, whose mouth the axis leaves through) — a **stomatocyte**.
* Result: ``stomatocyte`` when the first and last crossings have opposite signs of H; else
  ``prolate`` when ``m < 1/3``, ``oblate`` when ``m > 2/3`` (spheroid or discocyte), ``other``
  in between (triaxial), for a near-sphere (``(λ3 − λ1)/λ2 < 1e-3``: no axis) or without a
  membrane.

Shape distance (:func:`shape_distance`)
---------------------------------------
The vertices of the marching-cubes surface of φ = 0 (:mod:`vesiflow.numerics.mesh`) in the frame of
the centroid and the axis above, ``(ρ, z)``, against the reference meridian scaled to the case's
own equivalent radius ``sqrt(S_mesh/4π)``: the distance of each vertex to the profile polyline
(in the meridian half plane, the exact distance to the surface of revolution), minimised over
a shift along the axis and the two orientations of the axis. Max and RMS over the vertices, in
cells. One-sided (vertices → reference); the marching-cubes chords add ~κΔx²/8.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage, optimize
from scipy.spatial import cKDTree

from vesiflow.grid import Grid
from vesiflow.numerics import levelset, mesh

__all__ = ["CLASSES", "classify", "shape_distance", "meridian_points", "frame"]

CLASSES = ("prolate", "oblate", "stomatocyte", "other")
#: below this relative spread of the eigenvalues of the covariance the shape has no axis
_ISOTROPIC = 1e-3


def frame(phi: np.ndarray, grid: Grid) -> dict:
    """Centroid, eigenvalues (ascending) and eigenvectors (columns) of the enclosed region's covariance."""
    w = np.clip(0.5 - phi / grid.dx, 0.0, 1.0)
    total = float(w.sum())
    if total == 0.0:
        raise ValueError("phi has no inside (phi < 0 nowhere)")
    X = [np.asarray(c) for c in grid.mesh()]
    c = np.array([float((w * x).sum()) / total for x in X])
    d = [x - ci for x, ci in zip(X, c)]
    cov = np.array([[float((w * d[i] * d[j]).sum()) / total for j in range(3)] for i in range(3)])
    lam, vec = np.linalg.eigh(cov)
    return {"center": c, "eigenvalues": lam, "axes": vec}


def _axis_crossings(phi, grid, center, axis, H):
    """The mean curvature at each membrane crossing of the line ``center + s axis`` (in order of s)."""
    h = grid.dx / 4.0
    half = 0.5 * math.sqrt(sum((u - l) ** 2 for u, l in zip(grid.upper, grid.lower)))
    s = np.arange(-half, half + h, h)
    pts = center[:, None] + axis[:, None] * s[None, :]
    idx = (pts - (np.asarray(grid.lower)[:, None] + 0.5 * np.asarray(grid.spacing)[:, None])) \
        / np.asarray(grid.spacing)[:, None]
    inside_box = np.all((idx >= 0) & (idx <= np.asarray(grid.shape)[:, None] - 1), axis=0)
    idx = idx[:, inside_box]
    f = ndimage.map_coordinates(phi, idx, order=1, mode="nearest")
    hv = ndimage.map_coordinates(H, idx, order=1, mode="nearest")
    k = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    return [float(0.5 * (hv[i] + hv[i + 1])) for i in k]


def classify(phi: np.ndarray, grid: Grid) -> dict:
    """``{"shape_class", "moment_parameter", "anisotropy", "axis", "center", "pole_curvatures"}``
    of the level set ``phi`` (module docstring)."""
    phi = np.asarray(phi, dtype=np.float64)
    out = {"shape_class": "other", "moment_parameter": math.nan, "anisotropy": math.nan,
           "axis": np.full(3, np.nan), "center": np.full(3, np.nan), "pole_curvatures": []}
    if not (np.any(phi < 0) and np.any(phi > 0)):
        return out
    fr = frame(phi, grid)
    lam = fr["eigenvalues"]
    spread = lam[2] - lam[0]
    m = float((lam[1] - lam[0]) / spread) if spread > 0 else math.nan
    axis = fr["axes"][:, 2] if (m < 0.5) else fr["axes"][:, 0]
    out.update(moment_parameter=m, anisotropy=float(spread / lam[1]), axis=axis, center=fr["center"])
    if not spread > _ISOTROPIC * lam[1]:
        return out
    H = levelset.mean_curvature(phi, grid)
    poles = _axis_crossings(phi, grid, fr["center"], axis, H)
    out["pole_curvatures"] = poles
    if len(poles) >= 2 and poles[0] * poles[-1] < 0:
        out["shape_class"] = "stomatocyte"
    elif m < 1.0 / 3.0:
        out["shape_class"] = "prolate"
    elif m > 2.0 / 3.0:
        out["shape_class"] = "oblate"
    return out


#: relative margin by which a flipped alignment must fit better (:func:`shape_distance`)
_TIE = 1e-9


def _local(vertices, center, axis):
    rel = vertices - center
    z = rel @ axis
    rho = np.linalg.norm(rel - z[:, None] * axis[None, :], axis=1)
    return rho, z


def shape_distance(phi: np.ndarray, grid: Grid, rho_ref, z_ref, center=None, axis=None) -> dict:
    """Distance of the zero set of ``phi`` to the surface of revolution of the meridian
    ``(rho_ref, z_ref)`` (units of R0 = 1, pole to pole, z centred), after best alignment.

    ``center``/``axis``: the frame (default from :func:`classify`). Returns ``max_cells``,
    ``rms_cells``, ``shift`` (along the axis, box units, to the search's tolerance 1e-4 Δx),
    ``flip`` (the axis reversed; only where that fits better than the unflipped frame by more
    than a relative 1e-9, so that an up-down symmetric shape is not flipped), ``R0`` (of the
    marching-cubes area) and the frame.
    """
    verts, faces = mesh.zero_level_mesh(np.asarray(phi, dtype=np.float64), grid)
    if faces.size == 0:
        raise ValueError("phi has no zero level set")
    s_mesh, _ = mesh.area_volume(phi, grid)
    R0 = math.sqrt(s_mesh / (4.0 * math.pi))
    if center is None or axis is None:
        fr = classify(phi, grid)
        center, axis = fr["center"], fr["axis"]
    center, axis = np.asarray(center, float), np.asarray(axis, float) / np.linalg.norm(axis)
    rho_ref, z_ref = np.asarray(rho_ref, float), np.asarray(z_ref, float)
    # dense reference vertices (spacing <= 1e-3 R0): vertex distance within 5e-4 R0 of the polyline's
    seg = np.hypot(np.diff(rho_ref), np.diff(z_ref))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(arc[-1] / 1e-3) + 1, rho_ref.size)
    a = np.linspace(0.0, arc[-1], n)
    ref = np.stack([np.interp(a, arc, rho_ref), np.interp(a, arc, z_ref)], 1) * R0
    tree = cKDTree(ref)
    rho, z = _local(verts, center, axis)

    def dist(shift, sign):
        d, _ = tree.query(np.stack([rho, sign * z - shift], 1))
        return d

    xatol = 1e-4 * grid.dx
    best = None
    for sign in (1.0, -1.0):
        res = optimize.minimize_scalar(lambda s: float(np.mean(dist(s, sign) ** 2)), bounds=(-0.6 * R0, 0.6 * R0),
                                       method="bounded", options={"xatol": xatol})
        # The flipped frame replaces the unflipped one only when it fits better beyond round-off
        # (_TIE): a shape symmetric about its equator, whose two fits tie, keeps the unflipped
        # frame on every machine instead of the one that round-off happens to favour.
        if best is None or res.fun < best[0] * (1.0 - _TIE):
            best = (res.fun, float(res.x), sign)
    _, shift, sign = best
    # the shift is known to the search's tolerance only: reported on that grid (a symmetric
    # shape's 1e-17 of round-off reads 0)
    shift = float(xatol * round(shift / xatol))
    d = dist(shift, sign)
    return {"max_cells": float(d.max() / grid.dx), "rms_cells": float(math.sqrt(np.mean(d * d)) / grid.dx),
            "shift": shift, "flip": bool(sign < 0), "R0": R0, "center": center, "axis": axis}


def meridian_points(phi: np.ndarray, grid: Grid, center, axis, shift: float = 0.0, flip: bool = False):
    """``(rho, z)`` of the marching-cubes vertices of φ = 0 in the aligned frame of :func:`shape_distance`."""
    verts, faces = mesh.zero_level_mesh(np.asarray(phi, dtype=np.float64), grid)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    rho, z = _local(verts, np.asarray(center, float), axis)
    return rho, (-z if flip else z) - shift
