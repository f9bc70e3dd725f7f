"""The DST-I (FFTW ``RODFT00``) along one axis of a face buffer, through a real DFT of the
same length: private to :mod:`vesiflow.numerics.fluid`.

A velocity component ``u_a`` of the walled MAC grid is diagonalised by the DST-I along its own
axis (the ``n − 1`` interior faces between the two zero wall faces). FFTW computes ``RODFT00``
without SIMD codelets, through a real DFT of the odd extension (``2 n`` points); at 64³ that 1-D
pass was two thirds of a velocity transform. The classic algorithm (Numerical Recipes §12.3,
``sinft``; Makhoul 1980) needs a real DFT of ``n`` points only, which FFTW's ``r2c`` does with
SIMD codelets, and two O(n) passes. With ``f_0 = f_n = 0`` (the wall faces) and
``F_k = Σ_{j=1}^{n-1} f_j sin(π j k / n)`` (``k = 1 … n−1``; FFTW's ``RODFT00`` is ``2 F``):

* pre-processing: ``y_0 = 0``, ``y_j = sin(π j / n) (f_j + f_{n−j}) + ½ (f_j − f_{n−j})``;
* ``c_k = Σ_j y_j e^{−2πi jk/n}`` (FFTW ``r2c``, ``k = 0 … n//2``), ``R_k = Re c_k``,
  ``I_k = −Im c_k``;
* post-processing: ``F_{2k} = I_k`` and ``F_{2k+1} = F_{2k−1} + R_k`` from ``F_1 = R_0 / 2``.

(The symmetric part of ``y`` has no sine component and the antisymmetric one no cosine
component; ``2 sin(πj/n) cos(2πjk/n) = sin(π j (2k+1)/n) − sin(π j (2k−1)/n)`` gives the running
sum.) It holds for every ``n ≥ 2``, odd or even. The running sum adds a round-off of
O(n ε max|F|) at most; the measured error against FFTW's ``RODFT00`` is below 1e-15 relative
(``tests/numerics/test_dst1.py``).

Layout: the kernels take the face buffer as a 3-D view ``b`` whose axis 1 is the transform
axis (``n + 1`` faces, the walls at 0 and ``n``; :func:`transform_view` permutes the axes so
that the innermost axis of the view stays the buffer's innermost one where it can), and
C-contiguous real ``r`` of shape ``(O, n, I)`` and complex ``c`` of shape ``(O, n//2 + 1, I)``,
the ``r2c`` along axis 1. The DST-I is its own inverse up to the factor ``2 n``, so one pair of
kernels serves both directions; :func:`post_scale_pre` fuses the forward post-processing, the
solve's spectral multiplier and the inverse's pre-processing in one pass over ``b``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["PERMUTATIONS", "transform_view", "work_shapes", "weights", "pre", "post", "post_scale_pre"]

#: axes of a face buffer, per transform axis, in the order of :func:`transform_view` (the
#: transform axis in the middle; the innermost axis kept innermost unless it is the transform axis)
PERMUTATIONS = ((1, 0, 2), (0, 1, 2), (0, 2, 1))


def transform_view(buf: np.ndarray, axis: int) -> np.ndarray:
    """``buf`` (a face buffer, ``n + 1`` faces along ``axis``) with ``axis`` moved to axis 1."""
    return buf.transpose(PERMUTATIONS[axis])


def work_shapes(face_shape, axis: int) -> tuple:
    """Shapes ``(O, n, I)`` and ``(O, n//2 + 1, I)`` of the ``r2c`` buffers for ``axis``."""
    o, m, i = (tuple(face_shape)[p] for p in PERMUTATIONS[axis])
    n = m - 1
    return (o, n, i), (o, n // 2 + 1, i)


def weights(n: int) -> np.ndarray:
    """``sin(π j / n)``, ``j = 0 … n−1``: the pre-processing weights."""
    return np.sin(np.pi * np.arange(n) / n)


@njit(cache=True, inline="always")
def _pre_plane(b, r, w, o, n, n_i):
    """``r[o]`` ← the pre-processed interior faces of ``b[o]`` (see :func:`pre`)."""
    for i in range(n_i):
        r[o, 0, i] = 0.0
    for j in range(1, n):
        s = w[j]
        for i in range(n_i):
            p = b[o, j, i]
            q = b[o, n - j, i]
            r[o, j, i] = s * (p + q) + 0.5 * (p - q)


@njit(cache=True, inline="always")
def _post_plane(c, b, o, n, n_i, factor):
    """Interior faces of ``b[o]`` ← ``factor · F`` from the ``r2c`` ``c[o]`` (see :func:`post`):
    the even ones from ``Im c``, the odd ones by the running sum of ``Re c``."""
    half = 0.5 * factor
    for i in range(n_i):
        b[o, 1, i] = half * c[o, 0, i].real
    for k in range(1, n // 2 + 1):
        if 2 * k <= n - 1:
            for i in range(n_i):
                b[o, 2 * k, i] = -factor * c[o, k, i].imag
        if 2 * k + 1 <= n - 1:
            for i in range(n_i):
                b[o, 2 * k + 1, i] = b[o, 2 * k - 1, i] + factor * c[o, k, i].real


@njit(parallel=True, cache=True)
def pre(b, r, w):
    """``r[o, j, i] = w_j (f_j + f_{n−j}) + ½ (f_j − f_{n−j})`` with ``f_j = b[o, j, i]`` for the
    interior faces ``j = 1 … n−1`` and ``r[o, 0, i] = 0`` (the wall faces of ``b`` are not read)."""
    n_o, n1, n_i = b.shape
    for o in prange(n_o):
        _pre_plane(b, r, w, o, n1 - 1, n_i)


@njit(parallel=True, cache=True)
def post(c, b, factor):
    """Interior faces of ``b`` ← ``factor · F`` (``factor = 2``: FFTW's ``RODFT00``) from the
    ``r2c`` ``c`` of :func:`pre`'s output; the wall faces of ``b`` are not written."""
    n_o, n1, n_i = b.shape
    for o in prange(n_o):
        _post_plane(c, b, o, n1 - 1, n_i, factor)


@njit(parallel=True, cache=True)
def post_scale_pre(c, b, s, r, w, factor):
    """:func:`post` with ``factor``, times the multiplier ``s[o, k − 1, i]`` (the solve's
    1/symbol in the view's order, ``n − 1`` along axis 1), then :func:`pre` of the result into
    ``r``, one plane ``o`` at a time (the plane is still in cache for the second pass)."""
    n_o, n1, n_i = b.shape
    n = n1 - 1
    for o in prange(n_o):
        _post_plane(c, b, o, n, n_i, factor)
        for k in range(1, n):
            for i in range(n_i):
                b[o, k, i] *= s[o, k - 1, i]
        _pre_plane(b, r, w, o, n, n_i)
