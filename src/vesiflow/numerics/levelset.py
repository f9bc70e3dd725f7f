"""Differential geometry of the level set φ (paper §1, eqs 3–17).

The membrane Γ is the zero level set of φ, with φ < 0 inside, so that n = ∇φ/|∇φ| (eq 3) is the
outward normal and the mean curvature H = κ1 + κ2 = div n is positive on a sphere (H = 2/R).

Discretisation: second-order centred differences (paper §3.1). The normal gradient is formed
from the Hessian of φ,

    [∇n]_{ij} = ∂_j n_i = (∂_ij φ − n_i n_k ∂_kj φ) / |∇φ|,

which is the exact derivative of eq 3; H = Tr ∇n and G = Tr Cof ∇n = ½((Tr ∇n)² − Tr(∇n²))
are then eq 16. Using the compact second differences of φ (rather than differencing a
differenced normal) keeps the curvature stencil to 3×3×3 points.

Shapes: scalar fields are ``grid.shape``; vector fields ``(3, *grid.shape)``; tensors
``(3, 3, *grid.shape)`` with ``T[i, j] = ∂_j v_i``.
"""

from __future__ import annotations

import numpy as np

from vesiflow.grid import Grid
from vesiflow.numerics import _stencils

__all__ = [
    "gradient",
    "grad_norm",
    "normal",
    "normal_gradient",
    "mean_curvature",
    "gaussian_curvature",
    "curvatures",
    "tangential_gradient",
    "tangential_divergence",
    "laplace_beltrami",
]

#: Floor on |∇φ| in divisions: where the gradient vanishes (e.g. the centre of a signed
#: distance) the normal is undefined; those points lie far outside the delta's support.
GRAD_FLOOR = 1e-12


def _check_scalar(f: np.ndarray, grid: Grid, name: str = "phi") -> np.ndarray:
    f = np.asarray(f, dtype=np.float64)
    if f.shape != grid.shape:
        raise ValueError(f"{name} must have the grid's shape {grid.shape}, got {f.shape}")
    return f


def _safe_norm(g: np.ndarray) -> np.ndarray:
    return np.maximum(np.sqrt(np.einsum("i...,i...->...", g, g)), GRAD_FLOOR)


def gradient(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """∇φ by second-order centred differences, shape ``(3, *grid.shape)``."""
    return _stencils.gradient(_check_scalar(phi, grid), grid.spacing)


def grad_norm(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """|∇φ| (the local stretch of the membrane, §3.1), shape ``grid.shape``."""
    g = gradient(phi, grid)
    return np.sqrt(np.einsum("i...,i...->...", g, g))


def normal(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """Outward unit normal n = ∇φ/|∇φ| (eq 3), shape ``(3, *grid.shape)``."""
    g = gradient(phi, grid)
    return g / _safe_norm(g)


def normal_gradient_from(n: np.ndarray, hess: np.ndarray, safe_norm: np.ndarray) -> np.ndarray:
    """∇n[i, j] = ∂_j n_i = (∂_ij φ − n_i (nᵀ∇²φ)_j) / |∇φ| from n, the Hessian and the floored |∇φ|."""
    n_hess = np.einsum("k...,kj...->j...", n, hess)  # (nᵀ ∇²φ)_j
    return (hess - n[:, None] * n_hess[None, :]) / safe_norm


def _normal_and_gradient(phi: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """(n, ∇n) from the gradient and Hessian of φ; ∇n[i, j] = ∂_j n_i."""
    phi = _check_scalar(phi, grid)
    g = _stencils.gradient(phi, grid.spacing)
    norm = _safe_norm(g)
    n = g / norm
    return n, normal_gradient_from(n, _stencils.hessian(phi, grid.spacing), norm)


def normal_gradient(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """[∇n]_{ij} = ∂_j n_i, shape ``(3, 3, *grid.shape)``; satisfies [∇n]ᵀn = 0 (eq 4)."""
    return _normal_and_gradient(phi, grid)[1]


def _trace_and_cofactor_trace(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tr A and Tr Cof A = ½((Tr A)² − Tr A²) for a field of 3×3 matrices ``(3, 3, ...)``."""
    tr = np.einsum("ii...->...", a)
    tr_sq = np.einsum("ij...,ji...->...", a, a)
    return tr, 0.5 * (tr * tr - tr_sq)


def curvatures(phi: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Mean and Gaussian curvature ``(H, G)`` of the level sets of φ (eq 16).

    H = Tr ∇n = div n = κ1 + κ2 and G = Tr Cof(∇n) = κ1 κ2; on a sphere of radius R with
    φ < 0 inside, H = 2/R and G = 1/R². Each of shape ``grid.shape``.
    """
    return _trace_and_cofactor_trace(normal_gradient(phi, grid))


def mean_curvature(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """H = div n = κ1 + κ2 (eqs 15–16), shape ``grid.shape``."""
    return np.einsum("ii...->...", normal_gradient(phi, grid))


def gaussian_curvature(phi: np.ndarray, grid: Grid) -> np.ndarray:
    """G = Tr Cof(∇n) = κ1 κ2 (eqs 15–16), shape ``grid.shape``."""
    return curvatures(phi, grid)[1]


def tangential_gradient(f: np.ndarray, phi: np.ndarray, grid: Grid) -> np.ndarray:
    """∇_Γ f = ∇f − (∇f·n) n (§1.2), shape ``(3, *grid.shape)``; independent of f's extension off Γ."""
    n = normal(phi, grid)
    g = _stencils.gradient(_check_scalar(f, grid, "f"), grid.spacing)
    return g - np.einsum("i...,i...->...", g, n) * n


def tangential_divergence(v: np.ndarray, phi: np.ndarray, grid: Grid) -> np.ndarray:
    """div_Γ v = div v − ([∇v] n)·n (§1.2), for a vector field ``v`` of shape ``(3, *grid.shape)``."""
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (3,) + grid.shape:
        raise ValueError(f"v must have shape {(3,) + grid.shape}, got {v.shape}")
    n = normal(phi, grid)
    jac = _stencils.jacobian(v, grid.spacing)
    return np.einsum("ii...->...", jac) - np.einsum("i...,ij...,j...->...", n, jac, n)


def laplace_beltrami(f: np.ndarray, phi: np.ndarray, grid: Grid) -> np.ndarray:
    """Laplace–Beltrami operator Δ_Γ f = div_Γ(∇_Γ f) (§1.2), shape ``grid.shape``.

    Expanding the definitions of §1.2 with eq 4 gives the compact form used here,

        Δ_Γ f = Δf − H ∂_n f − nᵀ(∇²f) n,

    which needs only the gradient and the (3×3×3-point) Hessian of f, and like div_Γ ∇_Γ f
    does not depend on how f is extended off the level sets of φ.
    """
    f = _check_scalar(f, grid, "f")
    n, grad_n = _normal_and_gradient(phi, grid)
    mean = np.einsum("ii...->...", grad_n)
    g = _stencils.gradient(f, grid.spacing)
    hess = _stencils.hessian(f, grid.spacing)
    lap = np.einsum("ii...->...", hess)
    return lap - mean * np.einsum("i...,i...->...", g, n) - np.einsum("i...,ij...,j...->...", n, hess, n)
