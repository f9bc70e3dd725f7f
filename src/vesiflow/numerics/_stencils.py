"""Second-order finite differences on the cell-centred grid (paper §3.1: "classical centred
schemes of order two").

Interior points use centred stencils; the first and last cell of each axis use second-order
one-sided stencils, so every derivative is second-order accurate up to the walls. The membrane
is kept well away from the walls (the shapes check it), so the wall stencils only keep the
fields finite and smooth where the regularised delta vanishes anyway.

All functions take a scalar field ``f`` of shape ``(nx, ny, nz)`` and the grid spacing
``h = (dx, dy, dz)``.
"""

from __future__ import annotations

import numpy as np


def _slice(axis: int, sl: slice | int) -> tuple:
    index = [slice(None)] * 3
    index[axis] = sl
    return tuple(index)


def first_derivative(f: np.ndarray, axis: int, h: float) -> np.ndarray:
    """∂f/∂x_axis: centred (f[i+1] − f[i−1]) / 2h inside, one-sided second order at the ends."""
    out = np.empty_like(f)
    s = lambda sl: _slice(axis, sl)  # noqa: E731
    out[s(slice(1, -1))] = (f[s(slice(2, None))] - f[s(slice(None, -2))]) / (2.0 * h)
    out[s(0)] = (-3.0 * f[s(0)] + 4.0 * f[s(1)] - f[s(2)]) / (2.0 * h)
    out[s(-1)] = (3.0 * f[s(-1)] - 4.0 * f[s(-2)] + f[s(-3)]) / (2.0 * h)
    return out


def first_derivative4(f: np.ndarray, axis: int, h: float) -> np.ndarray:
    """∂f/∂x_axis, fourth-order centred (8(f[i+1] − f[i−1]) − (f[i+2] − f[i−2])) / 12h inside;
    the two outermost layers at each end fall back to the second-order stencils."""
    out = first_derivative(f, axis, h)
    s = lambda sl: _slice(axis, sl)  # noqa: E731
    out[s(slice(2, -2))] = (8.0 * (f[s(slice(3, -1))] - f[s(slice(1, -3))])
                            - (f[s(slice(4, None))] - f[s(slice(None, -4))])) / (12.0 * h)
    return out


def second_derivative(f: np.ndarray, axis: int, h: float) -> np.ndarray:
    """∂²f/∂x_axis²: centred (f[i+1] − 2f[i] + f[i−1]) / h² inside, one-sided second order at the ends."""
    out = np.empty_like(f)
    s = lambda sl: _slice(axis, sl)  # noqa: E731
    out[s(slice(1, -1))] = (f[s(slice(2, None))] - 2.0 * f[s(slice(1, -1))] + f[s(slice(None, -2))]) / (h * h)
    out[s(0)] = (2.0 * f[s(0)] - 5.0 * f[s(1)] + 4.0 * f[s(2)] - f[s(3)]) / (h * h)
    out[s(-1)] = (2.0 * f[s(-1)] - 5.0 * f[s(-2)] + 4.0 * f[s(-3)] - f[s(-4)]) / (h * h)
    return out


def gradient(f: np.ndarray, h) -> np.ndarray:
    """∇f, shape ``(3, *f.shape)``."""
    return np.stack([first_derivative(f, a, h[a]) for a in range(3)])


def hessian(f: np.ndarray, h) -> np.ndarray:
    """∇²f, symmetric, shape ``(3, 3, *f.shape)``; mixed terms are centred differences of centred differences."""
    out = np.empty((3, 3) + f.shape, dtype=f.dtype)
    first = [first_derivative(f, a, h[a]) for a in range(3)]
    for a in range(3):
        out[a, a] = second_derivative(f, a, h[a])
        for b in range(a + 1, 3):
            out[a, b] = out[b, a] = first_derivative(first[a], b, h[b])
    return out


def divergence(v: np.ndarray, h) -> np.ndarray:
    """div v for a cell-centred vector field ``v`` of shape ``(3, nx, ny, nz)``."""
    return sum(first_derivative(v[a], a, h[a]) for a in range(3))


def jacobian(v: np.ndarray, h) -> np.ndarray:
    """[∇v]_{ij} = ∂_j v_i for ``v`` of shape ``(3, nx, ny, nz)``; result ``(3, 3, nx, ny, nz)``."""
    return np.stack([gradient(v[i], h) for i in range(3)])
