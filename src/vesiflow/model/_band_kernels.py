"""Numba kernel behind :func:`vesiflow.model.stepping.band_box` (private).

:func:`band_bounds` finds, in a few passes over the grid, the bounding box of the cells where
the regularised delta can be non-zero: within ``reach`` cells (a Chebyshev ball, i.e. a
(2·reach+1)³ cube) of a sign change of φ between face neighbours (as
:func:`vesiflow.numerics.regularization.near_interface`) and with |φ| ≤ ε·max(|∇φ|, 1e-12)
(renormalised, §3.1) or |φ| ≤ ε (eq 21). |∇φ| uses the first-derivative stencil of
:mod:`vesiflow.numerics._force_kernels` (:func:`~vesiflow.numerics._force_kernels._d1`, the numpy stencil of
:func:`vesiflow.numerics._stencils.first_derivative` operation for operation), so the mask is the numpy
one (:func:`vesiflow.model.stepping.band_mask`) cell for cell (tests/model/test_stepping.py).

The near-sign-change mask is the dilation of the sign-change cells by the cube, taken as three
separable 1-D running maxima (running counts, the innermost loop over the contiguous axis)
restricted to the box of the sign changes grown by ``reach`` (outside it nothing is near), and
is written to ``near`` for the caller to reuse.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vesiflow.numerics._force_kernels import _d1


@njit(inline="always", cache=True)
def _cell_change(ins, i, im, ip, j, jm, jp, k, km, kp):
    """1 where ``ins`` at (i, j, k) differs from one of its six neighbours (im, ip, … their
    indices; a cell on a wall passes its own index for the missing one: ``s ^ s`` is 0)."""
    s = ins[i, j, k]
    return ((s ^ ins[im, j, k]) | (s ^ ins[ip, j, k]) | (s ^ ins[i, jm, k]) | (s ^ ins[i, jp, k])
            | (s ^ ins[i, j, km]) | (s ^ ins[i, j, kp]))


@njit(cache=True)
def _sign_changes(phi, change):
    """``change[c] = 1`` where φ < 0 differs from a face neighbour's; returns the box
    ``(lo, hi)`` of those cells (int64[3] each, hi exclusive; lo = shape, hi = 0 if none).
    φ needs ≥ 2 cells along z. The first and last cell of each row along z are taken apart,
    so that the loop over the row's inside has no branch (and vectorises)."""
    nx, ny, nz = phi.shape
    ins = np.empty((nx, ny, nz), dtype=np.uint8)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                ins[i, j, k] = 1 if phi[i, j, k] < 0.0 else 0
    kany = np.zeros(nz, dtype=np.uint8)
    lo = np.array([nx, ny, nz])
    hi = np.zeros(3, dtype=np.int64)
    last = nz - 1
    for i in range(nx):
        im, ip = max(i - 1, 0), min(i + 1, nx - 1)
        for j in range(ny):
            jm, jp = max(j - 1, 0), min(j + 1, ny - 1)
            c = _cell_change(ins, i, im, ip, j, jm, jp, 0, 0, 1)
            change[i, j, 0] = c
            kany[0] |= c
            row = c
            for k in range(1, last):
                c = _cell_change(ins, i, im, ip, j, jm, jp, k, k - 1, k + 1)
                change[i, j, k] = c
                kany[k] |= c
                row |= c
            c = _cell_change(ins, i, im, ip, j, jm, jp, last, last - 1, last)
            change[i, j, last] = c
            kany[last] |= c
            row |= c
            if row:
                lo[0] = min(lo[0], i)
                hi[0] = max(hi[0], i + 1)
                lo[1] = min(lo[1], j)
                hi[1] = max(hi[1], j + 1)
    for k in range(nz):
        if kany[k]:
            lo[2] = min(lo[2], k)
            hi[2] = max(hi[2], k + 1)
    return lo, hi


@njit(cache=True)
def _dilate(src, dst, r, lo, hi, axis):
    """``dst = max of src over p−r … p+r along axis``, for the cells of the box [lo, hi) (dst
    untouched elsewhere); src is read along the whole axis. Running counts, with the loops
    ordered so that the innermost index is the contiguous last one."""
    nx, ny, nz = src.shape
    if axis == 2:
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                count = 0
                for q in range(max(lo[2] - r, 0), min(lo[2] + r, nz - 1) + 1):
                    count += src[i, j, q]
                for k in range(lo[2], hi[2]):
                    dst[i, j, k] = 1 if count > 0 else 0
                    if k - r >= 0:
                        count -= src[i, j, k - r]
                    if k + r + 1 < nz:
                        count += src[i, j, k + r + 1]
    elif axis == 1:
        count = np.empty(nz, dtype=np.int32)
        for i in range(lo[0], hi[0]):
            count[:] = 0
            for q in range(max(lo[1] - r, 0), min(lo[1] + r, ny - 1) + 1):
                for k in range(lo[2], hi[2]):
                    count[k] += src[i, q, k]
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    dst[i, j, k] = 1 if count[k] > 0 else 0
                if j - r >= 0:
                    for k in range(lo[2], hi[2]):
                        count[k] -= src[i, j - r, k]
                if j + r + 1 < ny:
                    for k in range(lo[2], hi[2]):
                        count[k] += src[i, j + r + 1, k]
    else:
        count = np.zeros((ny, nz), dtype=np.int32)
        for q in range(max(lo[0] - r, 0), min(lo[0] + r, nx - 1) + 1):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    count[j, k] += src[q, j, k]
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    dst[i, j, k] = 1 if count[j, k] > 0 else 0
            if i - r >= 0:
                for j in range(lo[1], hi[1]):
                    for k in range(lo[2], hi[2]):
                        count[j, k] -= src[i - r, j, k]
            if i + r + 1 < nx:
                for j in range(lo[1], hi[1]):
                    for k in range(lo[2], hi[2]):
                        count[j, k] += src[i + r + 1, j, k]


@njit(cache=True)
def band_bounds(phi, axes, eps, reach, renormalised, near):
    """Box ``(lo, hi)`` (int64[3] each, hi exclusive) of the band cells of the module
    docstring, lo = shape and hi = 0 when there are none. ``phi``: C-contiguous float64
    ``(nx, ny, nz)``, each ≥ 3; ``axes``: :func:`vesiflow.numerics._force_kernels.axes` of its shape
    and spacing (|∇φ| by that module's stencil :func:`~vesiflow.numerics._force_kernels._d1`);
    ``near``: uint8 of the same shape, overwritten with the near-sign-change mask."""
    nx, ny, nz = phi.shape
    flat = phi.reshape(-1)
    ax, ay, az = axes
    change = np.empty((nx, ny, nz), dtype=np.uint8)
    clo, chi = _sign_changes(phi, change)
    near[...] = 0
    lo = np.array([nx, ny, nz])
    hi = np.zeros(3, dtype=np.int64)
    if chi[0] == 0:
        return lo, hi
    r = reach
    grown_lo = np.array([max(clo[0] - r, 0), max(clo[1] - r, 0), max(clo[2] - r, 0)])
    grown_hi = np.array([min(chi[0] + r, nx), min(chi[1] + r, ny), min(chi[2] + r, nz)])
    # separable dilation: along z on the rows that hold a change, then along y, then x
    t1 = np.zeros((nx, ny, nz), dtype=np.uint8)
    _dilate(change, t1, r, np.array([clo[0], clo[1], grown_lo[2]]), np.array([chi[0], chi[1], grown_hi[2]]), 2)
    t2 = np.zeros((nx, ny, nz), dtype=np.uint8)
    _dilate(t1, t2, r, np.array([clo[0], grown_lo[1], grown_lo[2]]), np.array([chi[0], grown_hi[1], grown_hi[2]]), 1)
    _dilate(t2, near, r, grown_lo, grown_hi, 0)
    a0, a1, a2 = grown_lo[0], grown_lo[1], grown_lo[2]
    b0, b1, b2 = grown_hi[0], grown_hi[1], grown_hi[2]
    for i in range(a0, b0):
        for j in range(a1, b1):
            for k in range(a2, b2):
                if near[i, j, k] == 0:
                    continue
                if lo[0] <= i < hi[0] and lo[1] <= j < hi[1] and lo[2] <= k < hi[2]:
                    continue   # inside the box so far: cannot widen it
                f = phi[i, j, k]
                if renormalised:
                    c = (i * ny + j) * nz + k
                    gx = _d1(flat, c, i, ax)
                    gy = _d1(flat, c, j, ay)
                    gz = _d1(flat, c, k, az)
                    inside = abs(f) <= eps * max(np.sqrt(gx * gx + gy * gy + gz * gz), 1e-12)
                else:
                    inside = abs(f) <= eps
                if inside:
                    lo[0] = min(lo[0], i)
                    lo[1] = min(lo[1], j)
                    lo[2] = min(lo[2], k)
                    hi[0] = max(hi[0], i + 1)
                    hi[1] = max(hi[1], j + 1)
                    hi[2] = max(hi[2], k + 1)
    return lo, hi
