"""Surface and volume integrals of the membrane (paper eqs 21, 23, 28).

Every integral is a midpoint sum over the cells, Σ f δ_ε Δx Δy Δz, with the regularised
delta/Heaviside of :mod:`vesiflow.numerics.regularization`:

* area S = ∫ δ_ε dx, enclosed volume V = ∫ (1 − H_ε) dx;
* reduced volume τ = V / ((4π/3)(S/4π)^{3/2}) (eq 28), 1 for a sphere;
* generalised Willmore energy ∫_Γ A(H) ds (eq 23) with the Helfrich law A(H) = α (H − c0)²;
* reduced bending energy e = ∫_Γ H² ds / 16π, 1 for every sphere.

Smoothing bias and its correction
---------------------------------
Write the cells near Γ by their distance s to it. The level set at distance s has the area
element (1 + Hs + Gs²) ds per unit area of Γ, so for a signed distance the regularised
integrals are, with m₂ = ∫ r² ζ(r) dr = 1/3 − 2/π²,

    ∫ δ_ε dx       = S + m₂ ε² ∫_Γ G ds + O(ε⁴)        (= S + 4π m₂ ε² for genus 0)
    ∫ (1 − H_ε) dx = V + (m₂ ε²/2) ∫_Γ H ds + O(ε⁴)
    ∫ H² δ_ε dx    = ∫_Γ H² ds + m₂ ε² ∫_Γ (H² − G)(H² − 4G) ds + O(ε⁴).

With ε = 1.5 Δx these are O(Δx²) and, for the thin shapes of a sweep at 32³, large (several
per cent in τ for the paper's ellipsoid). By default (``corrected=True``) :func:`area`
and :func:`volume` subtract the leading terms, with ∫G ds and ∫H ds taken by the same delta,
and measure the stretch |∇φ| that normalises the delta with fourth-order differences (the
second-order |∇φ| adds its own O(Δx²) to the area); the resulting errors are in
docs/validation.md, "Area, volume, τ and bending energy" (bench/geometry_convergence.py). The
bending energy is left
uncorrected: its smoothing term is smaller than, and of the opposite sign to, the
curvature's own discretisation error, so subtracting it makes the total error larger.
``corrected=False`` gives the plain regularised integrals of the paper.
"""

from __future__ import annotations

import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics import _stencils, levelset, regularization

__all__ = [
    "CUTOFF_SECOND_MOMENT",
    "area",
    "volume",
    "area_and_volume",
    "reduced_volume",
    "tau_from_area_volume",
    "willmore_energy",
    "reduced_bending_energy",
]

#: m₂ = ∫ r² ζ(r) dr of the cosine cut-off.
CUTOFF_SECOND_MOMENT = 1.0 / 3.0 - 2.0 / np.pi ** 2


def _grad_norm4(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """|∇φ| by fourth-order centred differences (second order in the two outer layers)."""
    g = [_stencils.first_derivative4(phi, a, grid.spacing[a]) for a in range(3)]
    return np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])


def _area_volume(phi: np.ndarray, grid: Grid, eps, form: str, corrected: bool, want_volume: bool,
                 curvatures=None):
    """(S, V) from one evaluation of δ_ε, H_ε and, when ``corrected``, the curvatures (``(H, G)``
    of :func:`vesiflow.numerics.levelset.curvatures` when given)."""
    phi = levelset._check_scalar(phi, grid)
    eps = regularization.epsilon(grid, eps)
    norm = _grad_norm4(phi, grid) if corrected else None
    near = regularization.near_interface(phi, regularization.interface_reach(grid, eps))
    d = regularization.delta(phi, grid, eps, form, grad_norm=norm, near=near)
    s_sum = d.sum()
    v_sum = ((1.0 - regularization.heaviside(phi, grid, eps, form, grad_norm=norm, near=near)).sum()
             if want_volume else 0.0)
    if corrected:
        mean, gauss = levelset.curvatures(phi, grid) if curvatures is None else curvatures
        s_sum -= CUTOFF_SECOND_MOMENT * eps ** 2 * np.sum(gauss * d)
        v_sum -= 0.5 * CUTOFF_SECOND_MOMENT * eps ** 2 * np.sum(mean * d)
    return float(s_sum * grid.cell_volume), float(v_sum * grid.cell_volume)


def area(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
         corrected: bool = True) -> float:
    """Membrane area S = ∫ δ_ε dx (eq 21 with f = 1), less m₂ε²∫G ds when ``corrected``."""
    return _area_volume(phi, grid, eps, form, corrected, want_volume=False)[0]


def volume(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
           corrected: bool = True) -> float:
    """Enclosed volume V = ∫ (1 − H_ε(φ)) dx (the region φ < 0), less (m₂ε²/2)∫H ds when ``corrected``."""
    return _area_volume(phi, grid, eps, form, corrected, want_volume=True)[1]


def area_and_volume(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
                    corrected: bool = True, curvatures=None) -> tuple[float, float]:
    """``(area, volume)`` in one pass (see :func:`area`, :func:`volume`). ``curvatures``: the
    ``(H, G)`` of :func:`vesiflow.numerics.levelset.curvatures` of φ, if already at hand."""
    return _area_volume(phi, grid, eps, form, corrected, want_volume=True, curvatures=curvatures)


class DegenerateShapeError(ValueError):
    """The membrane no longer encloses a region of positive area and volume (τ is undefined)."""


def tau_from_area_volume(area_: float, volume_: float) -> float:
    """τ = V / ((4π/3)(S/4π)^{3/2}) (eq 28); :class:`DegenerateShapeError` unless S, V > 0."""
    if not (area_ > 0 and volume_ > 0):
        raise DegenerateShapeError(f"area and volume must be positive to define τ, got S={area_}, V={volume_}")
    return float(volume_ / (4.0 * np.pi / 3.0 * (area_ / (4.0 * np.pi)) ** 1.5))


def reduced_volume(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised",
                   corrected: bool = True) -> float:
    """Reduced volume τ of eq 28 from the discrete area and volume."""
    return tau_from_area_volume(*area_and_volume(phi, grid, eps, form, corrected))


def willmore_energy(phi: np.ndarray, grid: Grid, alpha: float = 1.0, c0: float = 0.0,
                    eps: float | None = None, form: str = "renormalised") -> float:
    """Generalised Willmore energy ∫_Γ A(H) ds (eq 23) with A(H) = α (H − c0)²."""
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha (bending modulus) must be finite and > 0, got {alpha}")
    if not np.isfinite(c0):
        raise ValueError(f"c0 (spontaneous curvature) must be finite, got {c0}")
    phi = levelset._check_scalar(phi, grid)
    mean = levelset.mean_curvature(phi, grid)
    d = regularization.delta(phi, grid, eps, form)
    return float(alpha * np.sum((mean - c0) ** 2 * d) * grid.cell_volume)


def reduced_bending_energy(phi: np.ndarray, grid: Grid, eps: float | None = None,
                           form: str = "renormalised") -> float:
    """e = ∫_Γ H² ds / 16π: 1 for every sphere, the y-axis of the phase diagram."""
    return willmore_energy(phi, grid, 1.0, 0.0, eps, form) / (16.0 * np.pi)
