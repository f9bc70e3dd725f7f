"""Resolution and topology of the membrane: cells across its thinnest part, the narrowest gap
between two of its sheets, and the Euler characteristic of the enclosed region.

The paper's model has no redistancing (§3.1) and spreads the membrane over 2ε = 3 cells, so it
is meaningful only while every part of the vesicle is several cells thick: a biconcave
centre that thins to a cell, or two sheets that come within a band width of each other, let the
regularised forces of the two faces overlap, and the level set then pinches or fuses (a change
of topology the model cannot represent physically). These functions measure how close a run is
to that.

* **Thickness** (:func:`min_thickness`): the least chord of the enclosed region along the
  inward normal, taken from every surface point. For a convex body this is its least width
  (an oblate spheroid of semi-axes a ≥ c: 2c), at a biconcave dimple the local thickness, at a
  neck its diameter.
* **Gap** (:func:`min_gap`): the same along the outward normal through the outside fluid until
  the ray meets the membrane again (infinite when it never does, e.g. for any convex body).
* **Euler characteristic** (:func:`euler_characteristic`) of {φ < 0} (6-connected): 1 for a
  vesicle of genus 0, 0 when the centre has punched through (a solid torus), 2 after a pinch-off
  into two vesicles.

The chords are marched with trilinear interpolation of φ (steps of ``step_cells`` cells, the
crossing located by linear interpolation between the two samples around it), so they are
second-order accurate in Δx; starting points are the projections x − φ n/|∇φ| of the cell
centres within half a cell of the membrane.
"""

from __future__ import annotations

import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics import levelset

__all__ = ["surface_samples", "medial_radii", "min_thickness", "min_gap", "euler_characteristic"]


def surface_samples(phi: np.ndarray, grid: Grid, grad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Points on the membrane and the outward unit normals there, each of shape ``(m, 3)``
    (physical coordinates): the projections x − φ ∇φ/|∇φ|² (one Newton step, error
    O(κΔx²)) of the cell centres within half a cell of {φ = 0}, about one per Δx² of area.
    ``grad``: ∇φ by the centred stencil of :func:`vesiflow.numerics.levelset.gradient`, if already at hand."""
    g = levelset.gradient(phi, grid) if grad is None else grad
    norm = np.sqrt(np.einsum("i...,i...->...", g, g))
    safe = np.maximum(norm, levelset.GRAD_FLOOR)
    near = (np.abs(phi) < 0.5 * grid.dx * safe) & (norm > levelset.GRAD_FLOOR)
    n = (g[:, near] / safe[near]).T
    centres = np.stack([grid.centers(a)[idx] for a, idx in enumerate(np.nonzero(near))], axis=1)
    return centres - (phi[near] / safe[near])[:, None] * n, n


def medial_radii(points: np.ndarray, normals: np.ndarray, direction: float, tol: float,
                 max_radius: float, min_angle: float = np.pi / 2, min_separation: float = 0.0,
                 candidates: int = 8, max_iterations: int = 50) -> np.ndarray:
    """Radius of the largest ball tangent to the sampled membrane at each sample, shape
    ``(m,)``: on the inside for ``direction`` −1, in the outside fluid for +1; ``inf`` when
    the ball of ``max_radius`` is already empty (e.g. every outside ball of a convex vesicle).

    The shrinking-ball algorithm (Ma, Bae & Kobbelt, Comput. Graph. 36, 2012): the ball of
    radius ρ centred at c = s + direction·ρ n is tangent at s; if a sample q is closer to c
    than ρ − ``tol``, the ball through s and q with the same tangent plane has radius
    ρ' = |q − s|² / (2 (q − s)·direction·n) < ρ; repeat with the nearest such q (among the
    ``candidates`` nearest to c) until the ball is empty. The limit is the medial radius up
    to ``tol`` and the sample spacing (~Δx, an O(Δx²/ρ) error).

    Denoising: a q closer to s than ``min_separation``, or seen from the new centre less than
    ``min_angle`` away from s, is a neighbouring sample offset by projection noise, not
    another part of the membrane (two sides of a sheet or a neck are seen ~180° apart), and
    is passed over (without the rule, such pairs in runs at 32³ gave sub-cell balls on a
    12-cell-thick vesicle; tests/numerics/test_topology.py). The price:
    the rim of a spheroid (the end of its medial axis, where the contacts merge) reads as the
    thickness a little inside the rim, above 2/κ_max."""
    from scipy.spatial import cKDTree

    m = points.shape[0]
    radius = np.full(m, float(max_radius))
    if m == 0:
        return radius
    tree = cKDTree(points)
    dirn = direction * normals
    active = np.arange(m)
    unbounded = np.zeros(m, dtype=bool)
    cos_min = np.cos(min_angle)
    k_near = min(candidates, m)
    for it in range(max_iterations):
        rho = radius[active]
        dist, idx = tree.query(points[active] + rho[:, None] * dirn[active], k=k_near, workers=1)
        dist, idx = dist.reshape(active.size, k_near), idx.reshape(active.size, k_near)
        v = points[idx] - points[active][:, None, :]                       # (a, k, 3)
        vv = np.einsum("akj,akj->ak", v, v)
        vn = np.einsum("akj,aj->ak", v, dirn[active])
        inside = dist < (rho - tol)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            shrunk = np.where(inside, vv / (2.0 * vn), np.inf)
        # |q − s|² = 2ρ'²(1 − cos θ), θ the separation angle at the new centre
        valid = inside & (vv >= min_separation ** 2)
        if min_angle > 0:
            valid &= vv >= 2.0 * (1.0 - cos_min) * np.where(valid, shrunk, 0.0) ** 2
        first = np.argmax(valid, axis=1)                                  # nearest valid candidate
        go = valid[np.arange(active.size), first]
        if it == 0:
            unbounded[active[~go]] = True
        radius[active[go]] = shrunk[np.arange(active.size), first][go]
        active = active[go]
        if active.size == 0:
            break
    radius[unbounded] = np.inf
    return radius


def _least_diameter(phi, grid, direction, samples) -> float:
    points, normals = surface_samples(np.asarray(phi, dtype=np.float64), grid) if samples is None else samples
    r = medial_radii(points, normals, direction, tol=0.05 * grid.dx, max_radius=float(np.linalg.norm(grid.lengths)),
                     min_separation=0.5 * grid.dx)
    return 2.0 * float(np.min(r, initial=np.inf))


def min_thickness(phi: np.ndarray, grid: Grid, samples=None) -> float:
    """Thinnest part of the vesicle {φ < 0}: the least local thickness, i.e. the least
    diameter of the largest inscribed ball through a membrane point (physical units; ``inf``
    when φ has no membrane). A sheet of thickness h gives h, a neck of radius w gives 2w, a
    spheroid with semi-axes a ≥ c gives 2c²/a (its rim, where the medial axis ends).
    ``samples``: :func:`surface_samples` of φ, when already computed."""
    return _least_diameter(phi, grid, -1.0, samples)


def min_gap(phi: np.ndarray, grid: Grid, samples=None) -> float:
    """Narrowest gap of outside fluid between two sheets of the membrane: the least
    diameter of the largest ball in the outside fluid tangent to the membrane (physical
    units; ``inf`` for a convex vesicle; the box walls do not bound the balls)."""
    return _least_diameter(phi, grid, 1.0, samples)


def euler_characteristic(phi: np.ndarray) -> int:
    """Euler characteristic of the enclosed region {φ < 0} with 6-connectivity (its
    complement 26-connected): 1 per genus-0 vesicle, minus 1 per handle (a punched-through
    centre gives 0), plus 1 per extra piece (a pinch-off into two vesicles gives 2)."""
    from skimage.measure import euler_number

    inside = np.asarray(phi) < 0
    if not inside.any():
        return 0
    return int(euler_number(np.pad(inside, 1), connectivity=1))
