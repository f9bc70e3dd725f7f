"""Surface and volume integrals of the membrane (paper eqs 21, 23, 28).

Every integral is a midpoint sum over the cells, Σ f δ_ε Δx Δy Δz, with the regularised
delta/Heaviside of :mod:`vesiflow.regularization`:

* area S = ∫ δ_ε dx, enclosed volume V = ∫ (1 − H_ε) dx;
* reduced volume τ = V / ((4π/3)(S/4π)^{3/2}) (eq 28), 1 for a sphere;
* generalised Willmore energy ∫_Γ A(H) ds (eq 23) with the Helfrich law A(H) = α (H − c0)²;
* reduced bending energy e = ∫_Γ H² ds / 16π, 1 for every sphere.

Accuracy (for a signed distance, ε = 1.5 Δx): the regularisation alone biases the area by
m₂ ε² ∫G ds = 4π m₂ ε² for a closed genus-0 surface (Gauss–Bonnet) and the volume by
(m₂ ε²/2) ∫H ds, with m₂ = ∫ r² ζ(r) dr = 1/3 − 2/π²; both are O(Δx²), the order measured
by the tests together with the curvature's second-order error.
"""

from __future__ import annotations

import numpy as np

from vesiflow import levelset, regularization
from vesiflow.grid import Grid

__all__ = [
    "area",
    "volume",
    "reduced_volume",
    "tau_from_area_volume",
    "willmore_energy",
    "reduced_bending_energy",
]


def area(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised") -> float:
    """Membrane area S = ∫ δ_ε dx (eq 21 with f = 1)."""
    return float(regularization.delta(phi, grid, eps, form).sum() * grid.cell_volume)


def volume(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised") -> float:
    """Enclosed volume V = ∫ (1 − H_ε(φ)) dx (the region φ < 0)."""
    return float((1.0 - regularization.heaviside(phi, grid, eps, form)).sum() * grid.cell_volume)


def tau_from_area_volume(area_: float, volume_: float) -> float:
    """τ = V / ((4π/3)(S/4π)^{3/2}) (eq 28)."""
    if not (area_ > 0 and volume_ > 0):
        raise ValueError(f"area and volume must be positive to define τ, got S={area_}, V={volume_}")
    return float(volume_ / (4.0 * np.pi / 3.0 * (area_ / (4.0 * np.pi)) ** 1.5))


def reduced_volume(phi: np.ndarray, grid: Grid, eps: float | None = None, form: str = "renormalised") -> float:
    """Reduced volume τ of eq 28 from the discrete area and volume."""
    return tau_from_area_volume(area(phi, grid, eps, form), volume(phi, grid, eps, form))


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
