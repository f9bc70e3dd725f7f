"""Numba kernel behind :mod:`vesiflow.numerics.filtering` (private; use :func:`vesiflow.numerics.filtering.lowpass`).

:func:`filter_axis` applies the one-dimensional filter ``f − Σ_m c_m f_{i+m}`` (m = −g … g,
the coefficients of :func:`vesiflow.numerics.filtering.stencil`) along the middle axis of an array viewed
as ``(outer, n, inner)`` (a free reshape of a C-contiguous 3-D array, whatever the axis), with
``g`` ghost values per end: periodic copies, or the quintic polynomial through the six cells
nearest the wall evaluated ``m`` cells beyond it (the weights ``ext[m − 1, q]`` of
:func:`vesiflow.numerics.filtering.extrapolation_weights`). Parallel over ``outer``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Inner-axis cells per parallel work item (so that a filter along the first axis, which has
#: ``outer = 1``, still runs in parallel), and rows per work item along the last axis.
_BLOCK = 256
_ROWS = 64


@njit(inline="always", cache=True)
def _fill_ghosts(line, n, g, ext, periodic):
    """The g ghost rows per end of ``line`` ``(n + 2g, w)``, whose rows g … g + n − 1 hold the data."""
    nq = ext.shape[1]
    w = line.shape[1]
    for m in range(1, g + 1):
        for k in range(w):
            if periodic:
                lo = line[g + (n - m) % n, k]
                hi = line[g + (m - 1) % n, k]
            else:
                lo = 0.0
                hi = 0.0
                for q in range(nq):
                    lo += ext[m - 1, q] * line[g + q, k]
                    hi += ext[m - 1, q] * line[g + n - 1 - q, k]
            line[g - m, k] = lo
            line[g + n - 1 + m, k] = hi


@njit(inline="always", cache=True)
def _correction(line, acc, n, g, coef):
    """``acc[i] = Σ_m c_m line[g + i + m]``, with the symmetry c_{−m} = c_m, tap by tap so that
    the loops over the cells vectorise."""
    w = line.shape[1]
    for i in range(n):
        for k in range(w):
            acc[i, k] = coef[g] * line[g + i, k]
    for m in range(1, g + 1):
        cm = coef[g + m]
        for i in range(n):
            for k in range(w):
                acc[i, k] += cm * (line[g + i + m, k] + line[g + i - m, k])


@njit(parallel=True, cache=True)
def filter_axis(src, dst, coef, ext, periodic):
    """``dst = (1 − C) src`` along axis 1 of the 3-D arrays ``src``, ``dst`` ``(outer, n, inner)``
    (not the same array); ``coef``: the 2g + 1 weights of C; ``ext``: ``(g, q)`` extrapolation
    weights (ignored when ``periodic``); n ≥ q (walls). Parallel over the pairs (outer index,
    block of :data:`_BLOCK` inner cells); with ``inner == 1`` (the last axis of the 3-D array)
    over blocks of :data:`_ROWS` rows, each transposed into the columns of the buffer so that
    the same vectorised loops apply."""
    outer, n, inner = src.shape
    g = (coef.shape[0] - 1) // 2
    if inner == 1:   # a block of rows, transposed into the columns of the line buffer
        nb = (outer + _ROWS - 1) // _ROWS
        for item in prange(nb):
            o0 = item * _ROWS
            w = min(o0 + _ROWS, outer) - o0
            line = np.empty((n + 2 * g, w))
            acc = np.empty((n, w))
            for r in range(w):
                for i in range(n):
                    line[g + i, r] = src[o0 + r, i, 0]
            _fill_ghosts(line, n, g, ext, periodic)
            _correction(line, acc, n, g, coef)
            for r in range(w):
                for i in range(n):
                    dst[o0 + r, i, 0] = line[g + i, r] - acc[i, r]
        return
    nb = (inner + _BLOCK - 1) // _BLOCK
    for item in prange(outer * nb):
        o = item // nb
        k0 = (item % nb) * _BLOCK
        w = min(k0 + _BLOCK, inner) - k0
        line = np.empty((n + 2 * g, w))
        acc = np.empty((n, w))
        for i in range(n):
            for k in range(w):
                line[g + i, k] = src[o, i, k0 + k]
        _fill_ghosts(line, n, g, ext, periodic)
        _correction(line, acc, n, g, coef)
        for i in range(n):
            for k in range(w):
                dst[o, i, k0 + k] = line[g + i, k] - acc[i, k]
