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

Layouts. The kernels take the face buffer as a view ``b`` in one of two layouts, with the
C-contiguous real ``r`` and complex ``c`` of the ``r2c`` (:func:`work_shapes`) in the same one:

* *planes* (3-D, ``b`` of shape ``(O, n + 1, I)``, ``r`` ``(O, n, I)``, ``c`` ``(O, n//2 + 1, I)``,
  the transform along axis 1): :func:`transform_view` permutes the buffer's axes so that the
  transform axis is in the middle and the innermost axis of the view stays the buffer's innermost
  one; the loops run over the ``I`` points of a plane ``o`` innermost, each line ``i`` of the
  plane transformed at once, which suits a transform axis that is not the buffer's innermost
  (u_x, u_y);
* *lines* (2-D, ``b`` of shape ``(L, n + 1)``, ``r`` ``(L, n)``, ``c`` ``(L, n//2 + 1)``, the
  transform along the contiguous axis 1): the transform axis is the buffer's innermost (u_z), the
  buffer is taken as its ``L`` lines (``transform_view(buf, axis, lines=True)``), and the loops
  run along each line, the running sum carried in a scalar (in a scratch row for the planes),
  and the multiplier of :func:`post_scale_pre` applied as each face is written. A plane view of
  such a buffer would
  put a strided axis innermost (FFTW's 3-D plan was faster than that; docs/validation.md,
  "The velocity's DST-I by a real DFT of n points"); the 3-D indexing ``[o, j, 0]`` of a plane
  view with ``I = 1`` is twice as slow as these 2-D kernels.

The formulas are written once, as inlined scalar helpers (:func:`_pre_value`, :func:`_first`,
:func:`_even`, :func:`_odd`) that both loop orders call, and both give the same numbers to the
bit (the same operations on the same operands; ``tests/numerics/test_dst1.py``). The public
kernels :func:`pre`, :func:`post` and :func:`post_scale_pre` pick the loop order from the view's
dimension. The DST-I is its own inverse up to the factor ``2 n``, so one pair of kernels serves
both directions; :func:`post_scale_pre` fuses the forward post-processing, the solve's spectral
multiplier and the inverse's pre-processing in one pass over ``b`` (one plane or line at a time).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["PERMUTATIONS", "transform_view", "work_shapes", "weights", "pre", "post", "post_scale_pre"]

#: axes of a face buffer, per transform axis, in the order of :func:`transform_view` (the
#: transform axis in the middle; the innermost axis kept innermost unless it is the transform axis)
PERMUTATIONS = ((1, 0, 2), (0, 1, 2), (0, 2, 1))


def transform_view(buf: np.ndarray, axis: int, lines: bool = False) -> np.ndarray:
    """``buf`` (a face buffer, ``n + 1`` faces along ``axis``) as the kernels' view: with ``axis``
    moved to axis 1 (planes), or, with ``lines``, as the 2-D array of its lines along ``axis``,
    which must then be the innermost axis of a C-contiguous ``buf`` (a view, not a copy)."""
    if not lines:
        return buf.transpose(PERMUTATIONS[axis])
    if axis != buf.ndim - 1 or not buf.flags.c_contiguous:
        raise ValueError("the lines layout needs the transform axis innermost in a C-contiguous buffer")
    return buf.reshape(-1, buf.shape[-1])


def work_shapes(face_shape, axis: int, lines: bool = False) -> tuple:
    """Shapes of the ``r2c`` buffers for ``axis``: ``(O, n, I)`` and ``(O, n//2 + 1, I)`` (planes)
    or ``(L, n)`` and ``(L, n//2 + 1)`` (lines, ``L`` the product of the other axes)."""
    shape = tuple(face_shape)
    if lines:
        n = shape[axis] - 1
        lines_ = int(np.prod(shape)) // shape[axis]
        return (lines_, n), (lines_, n // 2 + 1)
    o, m, i = (shape[p] for p in PERMUTATIONS[axis])
    n = m - 1
    return (o, n, i), (o, n // 2 + 1, i)


def weights(n: int) -> np.ndarray:
    """``sin(π j / n)``, ``j = 0 … n−1``: the pre-processing weights."""
    return np.sin(np.pi * np.arange(n) / n)


# ----------------------------------------------------------------- the formulas, once
@njit(cache=True, inline="always")
def _pre_value(s, p, q):
    """``y_j`` from ``s = sin(π j / n)``, ``p = f_j``, ``q = f_{n−j}``."""
    return s * (p + q) + 0.5 * (p - q)


@njit(cache=True, inline="always")
def _first(half, re):
    """``factor · F_1`` from ``half = factor / 2`` and ``R_0``."""
    return half * re


@njit(cache=True, inline="always")
def _even(factor, im):
    """``factor · F_{2k}`` from ``Im c_k``."""
    return -factor * im


@njit(cache=True, inline="always")
def _odd(prev, factor, re):
    """``factor · F_{2k+1}`` from ``factor · F_{2k−1}`` and ``R_k``."""
    return prev + factor * re


# ----------------------------------------------------- planes: the points of a plane innermost
@njit(cache=True, inline="always")
def _pre_plane(b, r, w, o, n, n_i):
    """``r[o]`` ← the pre-processed interior faces of ``b[o]`` (see :func:`pre`)."""
    for i in range(n_i):
        r[o, 0, i] = 0.0
    for j in range(1, n):
        s = w[j]
        for i in range(n_i):
            r[o, j, i] = _pre_value(s, b[o, j, i], b[o, n - j, i])


@njit(cache=True, inline="always")
def _post_plane(c, b, o, n, n_i, factor, s, scaled, odd):
    """Interior faces of ``b[o]`` ← ``factor · F`` from the ``r2c`` ``c[o]`` (see :func:`post`):
    the even ones from ``Im c``, the odd ones by the running sum of ``Re c``, carried unscaled
    in the row ``odd`` (length ``n_i``, scratch); times ``s[o, k − 1, i]`` at face ``k`` if
    ``scaled`` (a literal at every call, so the branch is compiled away)."""
    half = 0.5 * factor
    for i in range(n_i):
        v = _first(half, c[o, 0, i].real)
        odd[i] = v
        b[o, 1, i] = v * s[o, 0, i] if scaled else v
    for k in range(1, n // 2 + 1):
        if 2 * k <= n - 1:
            for i in range(n_i):
                e = _even(factor, c[o, k, i].imag)
                b[o, 2 * k, i] = e * s[o, 2 * k - 1, i] if scaled else e
        if 2 * k + 1 <= n - 1:
            for i in range(n_i):
                v = _odd(odd[i], factor, c[o, k, i].real)
                odd[i] = v
                b[o, 2 * k + 1, i] = v * s[o, 2 * k, i] if scaled else v


@njit(parallel=True, cache=True)
def _pre_planes(b, r, w):
    n_o, n1, n_i = b.shape
    for o in prange(n_o):
        _pre_plane(b, r, w, o, n1 - 1, n_i)


@njit(parallel=True, cache=True)
def _post_planes(c, b, factor):
    n_o, n1, n_i = b.shape
    for o in prange(n_o):
        odd = np.empty(n_i)
        _post_plane(c, b, o, n1 - 1, n_i, factor, b, False, odd)


@njit(parallel=True, cache=True)
def _post_scale_pre_planes(c, b, s, r, w, factor):
    n_o, n1, n_i = b.shape
    n = n1 - 1
    for o in prange(n_o):
        odd = np.empty(n_i)
        _post_plane(c, b, o, n, n_i, factor, s, True, odd)
        _pre_plane(b, r, w, o, n, n_i)


# ------------------------------------------------------------ lines: along each line innermost
@njit(cache=True, inline="always")
def _pre_line(b, r, w, o, n):
    """``r[o]`` ← the pre-processed interior faces of the line ``b[o]`` (see :func:`pre`)."""
    r[o, 0] = 0.0
    for j in range(1, n):
        r[o, j] = _pre_value(w[j], b[o, j], b[o, n - j])


@njit(cache=True, inline="always")
def _post_line(c, b, o, n, factor, s, scaled):
    """Interior faces of the line ``b[o]`` ← ``factor · F`` from ``c[o]`` (see :func:`post`),
    times ``s[o, k − 1]`` at face ``k`` if ``scaled`` (a literal at every call, so the branch is
    compiled away); the running sum is carried unscaled."""
    odd = _first(0.5 * factor, c[o, 0].real)
    b[o, 1] = odd * s[o, 0] if scaled else odd
    for k in range(1, n // 2 + 1):
        if 2 * k <= n - 1:
            even = _even(factor, c[o, k].imag)
            b[o, 2 * k] = even * s[o, 2 * k - 1] if scaled else even
        if 2 * k + 1 <= n - 1:
            odd = _odd(odd, factor, c[o, k].real)
            b[o, 2 * k + 1] = odd * s[o, 2 * k] if scaled else odd


@njit(parallel=True, cache=True)
def _pre_lines(b, r, w):
    n_o, n1 = b.shape
    for o in prange(n_o):
        _pre_line(b, r, w, o, n1 - 1)


@njit(parallel=True, cache=True)
def _post_lines(c, b, factor):
    n_o, n1 = b.shape
    for o in prange(n_o):
        _post_line(c, b, o, n1 - 1, factor, b, False)


@njit(parallel=True, cache=True)
def _post_scale_pre_lines(c, b, s, r, w, factor):
    n_o, n1 = b.shape
    for o in prange(n_o):
        _post_line(c, b, o, n1 - 1, factor, s, True)
        _pre_line(b, r, w, o, n1 - 1)


# ------------------------------------------------------------------------ the public kernels
def pre(b, r, w):
    """``r[…, j, …] = w_j (f_j + f_{n−j}) + ½ (f_j − f_{n−j})`` with ``f_j`` the face ``j`` of
    ``b`` along its transform axis (axis 1), for the interior faces ``j = 1 … n−1``, and
    ``r[…, 0, …] = 0`` (the wall faces of ``b`` are not read). Planes (3-D) or lines (2-D)."""
    (_pre_planes if b.ndim == 3 else _pre_lines)(b, r, w)


def post(c, b, factor):
    """Interior faces of ``b`` ← ``factor · F`` (``factor = 2``: FFTW's ``RODFT00``) from the
    ``r2c`` ``c`` of :func:`pre`'s output; the wall faces of ``b`` are not written."""
    (_post_planes if b.ndim == 3 else _post_lines)(c, b, factor)


def post_scale_pre(c, b, s, r, w, factor):
    """:func:`post` with ``factor``, times the multiplier ``s`` (the solve's 1/symbol in the
    view's order, ``n − 1`` along axis 1: ``s[o, k − 1, i]`` or ``s[o, k − 1]`` at face ``k``),
    then :func:`pre` of the result into ``r``, one plane or line ``o`` at a time (it is still in
    cache for the second pass)."""
    (_post_scale_pre_planes if b.ndim == 3 else _post_scale_pre_lines)(c, b, s, r, w, factor)
