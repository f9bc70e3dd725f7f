"""High-order low-pass filter of the advected fields φ and r0 (an addition to the paper's §3.1).

Why. The forces of :mod:`vesiflow.numerics.forces` are built from centred differences, whose symbols
vanish or saturate at the grid scale: a wrinkle of the level set two to three cells long is
nearly invisible to n, H and the eq-27 force, so nothing resists it, while the upwind WENO
transport keeps seeding it. Along a long relaxation the zero set roughens, and the bending
energy of the zero set rises faster than the regularised energy, which averages over the band.
Removing the grid-scale content after each transport step restores the energy law on the
paper's ellipsoid at 32³ (tests/runs/test_simulate.py). It does not at 48³–64³, where the eq-27
force's own inconsistency dominates, and it erodes parts thinner than ~3 cells: it is an option
(``Params.filter_order``, default 0), not the paper's scheme (docs/validation.md, "Long runs at
32³ and the filter" and "48³ and 64³").

Strength. A step applies ``F_σ f = f − σ (−δ²/4)^p f`` per axis with σ = min(1, dt/τ_f)
(``Params.filter_time`` τ_f): a hyperdiffusion of the grid-scale content with the time scale
τ_f, the same per unit time whatever the step. Applied at full strength once per step
(σ = 1) its effect would grow with the number of steps: with the large stabilised steps that
injects energy at 64³, and with the explicit scheme's tiny steps it eroded under-resolved
shapes.

What. The explicit filter of order 2p (Kennedy & Carpenter 1994, Appl. Numer. Math. 14, 397;
the explicit counterpart of the Padé filters of Lele 1992 and Visbal & Gaitonde 2002), applied
along x, then y, then z::

    F f = f − (−δ²/4)^p f,      δ² f_i = f_{i+1} − 2 f_i + f_{i−1},

a (2p+1)-point stencil ``f_i − Σ_m c_m f_{i+m}`` with ``c_m = (−1)^m C(2p, p+m) / 4^p``
(:func:`stencil`). Its transfer function is ``T(θ) = 1 − sin^{2p}(θ/2)`` per axis (θ = k Δx,
:func:`transfer`): T = 0 at the grid scale θ = π (the checkerboard is removed in one
application), 1 − 2⁻ᵖ at four cells per wavelength, 1 − O(θ^{2p}) for resolved modes (for
p = 8 a mode of eight cells per wavelength loses sin¹⁶(π/8) ≈ 2·10⁻⁷ per application). At a
wall the stencil reads ghost values from the quintic polynomial through the six nearest cells (exact for polynomials of degree ≤ 5, so the filter is
O(Δx⁶) there; :func:`extrapolation_weights`), periodic axes wrap. The filtered field keeps
the sign structure of a smooth φ and is not a redistancing: |∇φ| (the stretch of §3.1) is
changed only at the grid scale.

Arrays: ``f`` C-contiguous float64 ``(nx, ny, nz)``; each axis needs at least 6 cells.
"""

from __future__ import annotations

import math

import numpy as np

from vesiflow.numerics import _filter_kernels

__all__ = ["FILTER_ORDERS", "LowPass", "extrapolation_weights", "lowpass", "stencil", "transfer"]

#: Orders 2p offered (0: no filter).
FILTER_ORDERS = (0, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24)

#: Cells of the wall extrapolation (degree 5).
_EXTRAPOLATION_POINTS = 6


def _check_order(order) -> int:
    if isinstance(order, bool) or order not in FILTER_ORDERS:
        raise ValueError(f"filter order must be one of {FILTER_ORDERS} (0: off), got {order!r}")
    return int(order)


def stencil(order: int) -> np.ndarray:
    """The 2p + 1 weights ``c_m`` (m = −p … p) of ``(−δ²/4)^p``, order = 2p ≥ 2."""
    p = _check_order(order) // 2
    if p == 0:
        raise ValueError("order 0 has no stencil (no filter)")
    return np.array([(-1) ** m * math.comb(2 * p, p + m) for m in range(-p, p + 1)], dtype=np.float64) / 4.0 ** p


def transfer(theta, order: int, strength: float = 1.0) -> np.ndarray:
    """Transfer function ``1 − σ sin^{order}(θ/2)`` of one axis pass (θ = k Δx ∈ [0, π],
    σ = ``strength``)."""
    p = _check_order(order) // 2
    return 1.0 - strength * np.sin(0.5 * np.asarray(theta, dtype=np.float64)) ** (2 * p)


def extrapolation_weights(ghosts: int, points: int = _EXTRAPOLATION_POINTS) -> np.ndarray:
    """``w[m − 1, q]``: the value at −m (m = 1 … ghosts) of the polynomial of degree points − 1
    through the values at 0 … points − 1 is ``Σ_q w[m − 1, q] f_q`` (Lagrange weights)."""
    q = np.arange(points, dtype=np.float64)
    w = np.empty((ghosts, points))
    for m in range(1, ghosts + 1):
        x = -float(m)
        for j in range(points):
            others = np.delete(q, j)
            w[m - 1, j] = np.prod((x - others) / (q[j] - others))
    return w


class LowPass:
    """The filter :math:`F_z F_y F_x` (module docstring) for arrays of one shape, with its
    stencil, wall weights and two scratch arrays made once (a step filters φ and r0 with it).

    ``shape``: ``(nx, ny, nz)``, each ≥ 6; ``order`` = 2p, one of :data:`FILTER_ORDERS`
    except 0; ``periodic``: bool or one per axis.
    """

    def __init__(self, shape, order: int = 16, periodic=False):
        order = _check_order(order)
        if order == 0:
            raise ValueError("order 0 is no filter: do not build a LowPass")
        shape = tuple(int(n) for n in shape)
        if len(shape) != 3 or min(shape) < _EXTRAPOLATION_POINTS:
            raise ValueError(f"shape must have 3 axes of at least {_EXTRAPOLATION_POINTS} cells, got {shape}")
        flags = (bool(periodic),) * 3 if np.ndim(periodic) == 0 else tuple(bool(v) for v in periodic)
        if len(flags) != 3:
            raise ValueError(f"periodic must be a bool or three bools, got {periodic!r}")
        self.shape, self.order, self.periodic = shape, order, flags
        self._coef = stencil(order)
        self._ext = extrapolation_weights(order // 2)
        self._work = (np.empty(shape), np.empty(shape))

    def __call__(self, f: np.ndarray, out: np.ndarray | None = None, strength: float = 1.0) -> np.ndarray:
        """``F_σ f`` with σ = ``strength`` ∈ [0, 1] (module docstring; 1: the full filter),
        written to ``out`` (C-contiguous float64 of :attr:`shape`; may be ``f``) or to a new array."""
        sigma = float(strength)
        if not 0.0 <= sigma <= 1.0:
            raise ValueError(f"strength must be in [0, 1], got {strength!r}")
        f = np.ascontiguousarray(f, dtype=np.float64)
        if f.shape != self.shape:
            raise ValueError(f"f must have shape {self.shape}, got {f.shape}")
        if out is None:
            out = np.empty(self.shape)
        elif out.shape != self.shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float64 array of shape {self.shape}")
        coef = self._coef * sigma
        src = f
        for axis in range(3):
            n = self.shape[axis]
            outer = int(np.prod(self.shape[:axis], dtype=np.int64))
            inner = int(np.prod(self.shape[axis + 1:], dtype=np.int64))
            dst = out if axis == 2 else self._work[axis]
            _filter_kernels.filter_axis(src.reshape(outer, n, inner), dst.reshape(outer, n, inner),
                                        coef, self._ext, self.periodic[axis])
            src = dst
        return out


def lowpass(f: np.ndarray, order: int = 16, *, periodic=False, out: np.ndarray | None = None,
            strength: float = 1.0) -> np.ndarray:
    """The filtered field ``F_z F_y F_x f`` (module docstring), shape ``f.shape``: a one-off
    :class:`LowPass`. ``order`` = 2p, one of :data:`FILTER_ORDERS` (0 returns a copy of ``f``,
    or ``f`` written to ``out``); ``periodic``: bool or one per axis; ``out``: a C-contiguous
    float64 array of ``f.shape`` (may be ``f``); ``strength``: σ ∈ [0, 1] of ``F_σ``.
    """
    order = _check_order(order)
    f = np.asarray(f, dtype=np.float64)
    if f.ndim != 3:
        raise ValueError(f"f must be a 3-D array, got shape {f.shape}")
    if order == 0:
        if out is None:
            return f.copy()
        out[...] = f
        return out
    return LowPass(f.shape, order, periodic)(f, out, strength)
