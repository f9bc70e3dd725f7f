"""The cut-off ζ, the regularised surface delta and Heaviside (paper §2.2 eq 21 and §3.1).

ζ(r) = ½(1 + cos πr) on [−1, 1], 0 elsewhere; ∫ζ = 1. With a half-width ε (default 1.5 Δx,
§3.1) a surface integral ∫_Γ f ds is approximated by the volume integral ∫_Q f δ_ε dx (eq 21)
with one of two deltas:

* ``"eq21"``: δ_ε = |∇φ| (1/ε) ζ(φ/ε), the form of the lemma (eq 21);
* ``"renormalised"`` (default, §3.1): δ_ε = (1/ε) ζ(φ/(|∇φ| ε)), which measures the distance
  to the interface by φ/|∇φ| and so stays a good delta when φ drifts from a distance function
  during a run (no redistancing is done).

Both tend to the surface measure as ε → 0 and coincide when φ is a signed distance.
The matching Heaviside is H_ε(s) = ∫_{-∞}^{s} ζ = ½(1 + s + sin(πs)/π) on [−1, 1], so that
d/dφ H_ε(φ/ε) = (1/ε) ζ(φ/ε); the enclosed volume is ∫(1 − H_ε) dx.

Support: both deltas (and H_ε) are restricted to the cells within
:func:`interface_reach` cells (4 for ε = 1.5 Δx) of a sign change of φ (:func:`near_interface`). Without
redistancing nothing stops the flow from squeezing far-field level sets until φ/|∇φ| < ε
where there is no zero crossing near; the renormalised formula would then put a "ghost
membrane" there (tests/numerics/test_integrals.py). This is a safeguard: the true band lies
within ε (1.5 cells) of the zero set, well inside the reach, so the restriction changes nothing
there.

Why ε = 1.5 Δx: the Fourier transform of ζ, sin(ω)/ω · π²/(π² − ω²), vanishes at ω = 2πmε/Δx
for every integer m ≠ 0 when ε/Δx is a half-integer, so the discrete sum Σ Δx (1/ε)ζ(x_j/ε)
equals 1 exactly for any offset of a grid-aligned plane.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from vesiflow.grid import Grid
from vesiflow.numerics import levelset

__all__ = ["EPSILON_CELLS", "INTERFACE_REACH_CELLS", "DELTA_FORMS", "epsilon", "cutoff", "cutoff_integral",
           "interface_reach", "near_interface", "sign_change_cells", "scaled_distance", "delta", "heaviside"]

#: Default half-width of the regularised delta in cells, ε = 1.5 Δx (§3.1).
EPSILON_CELLS = 1.5
DELTA_FORMS = ("renormalised", "eq21")

#: The delta's support is cut to at least this many cells (per axis) around a sign change of φ.
INTERFACE_REACH_CELLS = 4


def interface_reach(grid: Grid, eps: float) -> int:
    """Cells (per axis) around a sign change of φ that hold the delta's support: 2ε in cells
    (room for φ/|∇φ| to underestimate the distance by half) plus one, at least
    :data:`INTERFACE_REACH_CELLS` (= 4, the value for the paper's ε = 1.5 Δx)."""
    return max(INTERFACE_REACH_CELLS, int(np.ceil(2.0 * eps / min(grid.spacing) - 1e-9)) + 1)


def epsilon(grid: Grid, eps: float | None = None) -> float:
    """The delta half-width: ``eps`` if given (must be > 0), else 1.5·grid.dx (§3.1)."""
    if eps is None:
        return EPSILON_CELLS * grid.dx
    eps = float(eps)
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a finite positive length, got {eps}")
    return eps


def cutoff(r: np.ndarray) -> np.ndarray:
    """ζ(r) = ½(1 + cos πr) for |r| ≤ 1, else 0 (§3.1)."""
    r = np.asarray(r, dtype=np.float64)
    return np.where(np.abs(r) <= 1.0, 0.5 * (1.0 + np.cos(np.pi * np.clip(r, -1.0, 1.0))), 0.0)


def cutoff_integral(r: np.ndarray) -> np.ndarray:
    """∫_{-∞}^{r} ζ = ½(1 + r + sin(πr)/π) on [−1, 1], 0 below, 1 above."""
    r = np.asarray(r, dtype=np.float64)
    inside = 0.5 * (1.0 + r + np.sin(np.pi * np.clip(r, -1.0, 1.0)) / np.pi)
    return np.where(r <= -1.0, 0.0, np.where(r >= 1.0, 1.0, inside))


def _check_form(form: str) -> str:
    if form not in DELTA_FORMS:
        raise ValueError(f"delta form must be one of {DELTA_FORMS}, got {form!r}")
    return form


def near_interface(phi: np.ndarray, reach: int = INTERFACE_REACH_CELLS) -> np.ndarray:
    """Cells within ``reach`` cells along every axis (a (2·reach+1)³ cube) of a sign change
    of φ between two face neighbours, shape ``phi.shape``, boolean."""
    change = sign_change_cells(phi).view(np.uint8)
    return ndimage.maximum_filter(change, size=2 * reach + 1, mode="constant").astype(bool)


def sign_change_cells(phi: np.ndarray) -> np.ndarray:
    """Cells whose sign (φ < 0 or not) differs from that of a face neighbour, boolean."""
    inside = np.asarray(phi) < 0
    change = np.zeros(inside.shape, dtype=bool)
    for axis in range(inside.ndim):
        lo = [slice(None)] * inside.ndim
        hi = [slice(None)] * inside.ndim
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        d = inside[tuple(lo)] != inside[tuple(hi)]
        change[tuple(lo)] |= d
        change[tuple(hi)] |= d
    return change


def scaled_distance(phi: np.ndarray, grid: Grid, eps: float, form: str, norm: np.ndarray | None = None,
                    near: np.ndarray | None = None):
    """``(s, |∇φ|)`` with s = φ/ε (eq 21) or φ/(|∇φ| ε) (renormalised) near the interface
    (``near``, default :func:`near_interface` of φ) and ±2 (outside the cut-off's support)
    elsewhere."""
    if norm is None:
        norm = levelset.grad_norm(phi, grid)
    if form == "eq21":
        s = phi / eps
    else:
        s = phi / (np.maximum(norm, levelset.GRAD_FLOOR) * eps)
    near = near_interface(phi, interface_reach(grid, eps)) if near is None else near
    return np.where(near, s, np.where(phi < 0, -2.0, 2.0)), norm


def delta(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
          grad_norm: np.ndarray | None = None, near: np.ndarray | None = None) -> np.ndarray:
    """Regularised surface delta δ_ε, shape ``grid.shape`` (eq 21 or §3.1, see module doc).

    ``grad_norm`` and ``near`` may pass a precomputed |∇φ| and :func:`near_interface` mask.
    """
    phi = levelset._check_scalar(phi, grid)
    eps = epsilon(grid, eps)
    s, norm = scaled_distance(phi, grid, eps, _check_form(form), grad_norm, near)
    zeta = cutoff(s) / eps
    return norm * zeta if form == "eq21" else zeta


def heaviside(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
              grad_norm: np.ndarray | None = None, near: np.ndarray | None = None) -> np.ndarray:
    """Regularised Heaviside H_ε, 0 inside (φ < −ε), 1 outside, matching :func:`delta`."""
    phi = levelset._check_scalar(phi, grid)
    eps = epsilon(grid, eps)
    s, _ = scaled_distance(phi, grid, eps, _check_form(form), grad_norm, near)
    return cutoff_integral(s)
