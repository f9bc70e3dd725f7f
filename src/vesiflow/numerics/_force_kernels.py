"""Numba kernels behind :mod:`vesiflow.numerics.forces` (private; use :class:`~vesiflow.numerics.forces.MembraneGeometry`
and the force functions, which call them while ``forces._KERNELS`` is True).

They fuse the pointwise chains of the numpy implementation of :mod:`vesiflow.numerics.forces` into a
few passes over the grid, with the same stencils as :mod:`vesiflow.numerics._stencils` (centred inside,
second-order one-sided in the first and last cell of each axis) and the same floating-point
operations in the same order, so that the results equal the numpy ones to round-off
(``tests/numerics/test_force_kernels.py``; on the grids measured so far they are bit for bit equal):

* :func:`first_order`: ∇φ, |∇φ| and n = ∇φ/max(|∇φ|, floor);
* :func:`curvatures`: H = Tr ∇n and G = Tr Cof ∇n (eq 16) from the Hessian of φ at each cell,
  ∇n = (∇²φ − n (nᵀ∇²φ))/|∇φ| (as :func:`vesiflow.numerics.levelset.normal_gradient_from`), without
  storing the Hessian or ∇n;
* :func:`delta`: the regularised delta (eq 21 or renormalised, §3.1) with the ``near`` mask;
* :func:`gradient`, then :func:`eq27_density` / :func:`eq27_force`: ``f = −S`` of eq 27,
  S = A H − Δ_Γ A' − A'(H² − 2G), Δ_Γ f = Δf − H ∂_n f − nᵀ(∇²f)n, from the arrays A(H),
  A'(H) (any law) and D A'(H), and the force ``f δ n`` (evaluated only where δ ≠ 0; 0 elsewhere);
* :func:`elastic_partials`, then :func:`elastic_variational_force`: the variational elastic
  force ``(∂_φ w + Dᵀ(∂_g w)) Dφ`` from the arrays W r0 and W' of the law.

Every array is C-contiguous float64 and passed *flat* (``a.reshape(-1)``; vector fields as
``(3, N)``) with the grid's ``shape = (nx, ny, nz)``; a cell's flat index is
``c = (i ny + j) nz + k``. Each stencil exists once, as a function of the cell c, its index p
along the axis and the axis tuple of :func:`axes` (length, stride, divisors):

* :func:`_d1`: first derivative (:func:`vesiflow.numerics._stencils.first_derivative`), through
  :func:`_first_rows` (which samples a row reads) and :func:`_first_apply` (its weights); the
  mixed Hessian entries D_b(D_a f) of :func:`vesiflow.numerics._stencils.hessian` are :func:`_d1` of
  the stored D_a f, as in numpy;
* :func:`_d2`: second derivative (:func:`vesiflow.numerics._stencils.second_derivative`);
* :func:`_d1t`: the transpose Dᵀ of the first derivative (as
  :func:`vesiflow.numerics.forces.gradient_transpose`, wall rows included).

The kernels are parallel over x-planes (``prange``) and cached on disk (``cache=True``); the
first call in a fresh environment compiles them (~20 s).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_HALF_PI = 0.5 * np.pi


# =====================================================================================
# stencils (one implementation each)
# =====================================================================================
# An axis is described by the tuple ``(n, s, d1, r1, d2, r2, t1)``: its length n, the flat
# stride s, the divisors of the numpy stencils d1 = 2h (D) and d2 = h·h (D²), their
# reciprocals r1, r2 where they are exact (d a power of two: x·(1/d) is then x/d correctly
# rounded, bit for bit, and a multiplication is cheaper than a division) or 0, and the factor
# t1 = 1/(2h) of the transposed stencil (``forces._first_derivative_transpose``). See :func:`axes`.
@njit(inline="always", cache=True)
def _scale(x, d, r):
    """``x / d``, as the multiplication ``x · r`` when ``r`` (= 1/d, exact) is given (≠ 0)."""
    if r != 0.0:
        return x * r
    return x / d


@njit(inline="always", cache=True)
def _first_rows(p, n, s):
    """The row of D at index ``p`` of an axis of length ``n`` (stride ``s``): ``(kind, o0, o1, o2)``
    with the flat offsets of the samples it reads; kind 0: first cell, (−3, 4, −1)/2h on
    (p, p+1, p+2); kind 2: last cell, (3, −4, 1)/2h on (p, p−1, p−2); kind 1: inside,
    (f[p+1] − f[p−1])/2h (o2 unused)."""
    if p == 0:
        return 0, 0, s, 2 * s
    if p == n - 1:
        return 2, 0, -s, -2 * s
    return 1, s, -s, 0


@njit(inline="always", cache=True)
def _first_apply(kind, a, b, c, ax):
    """The weights of the row of :func:`_first_rows` applied to its samples ``a, b, c``
    (in the order of the numpy stencil of :func:`vesiflow.numerics._stencils.first_derivative`)."""
    if kind == 0:
        x = -3.0 * a + 4.0 * b - c
    elif kind == 2:
        x = 3.0 * a - 4.0 * b + c
    else:
        x = a - b
    return _scale(x, ax[2], ax[3])


@njit(inline="always", cache=True)
def _d1(f, c, p, ax):
    """(D f) at flat cell ``c`` along the axis ``ax`` on which the cell has index ``p``."""
    kind, o0, o1, o2 = _first_rows(p, ax[0], ax[1])
    third = f[c + o2] if kind != 1 else 0.0
    return _first_apply(kind, f[c + o0], f[c + o1], third, ax)


@njit(inline="always", cache=True)
def _d2(f, c, p, ax):
    """(D² f) at cell ``c``: (f[p+1] − 2f[p] + f[p−1])/h² inside, (2, −5, 4, −1)/h² one-sided at the ends."""
    n, s = ax[0], ax[1]
    if p == 0:
        x = 2.0 * f[c] - 5.0 * f[c + s] + 4.0 * f[c + 2 * s] - f[c + 3 * s]
    elif p == n - 1:
        x = 2.0 * f[c] - 5.0 * f[c - s] + 4.0 * f[c - 2 * s] - f[c - 3 * s]
    else:
        x = f[c + s] - 2.0 * f[c] + f[c - s]
    return _scale(x, ax[4], ax[5])


@njit(inline="always", cache=True)
def _d1t(v, c, p, ax):
    """(Dᵀ v) at cell ``c`` along one axis: column ``p`` of D, i.e. Σ_rows D[row, p] v[row], in
    the order of :func:`vesiflow.numerics.forces._first_derivative_transpose` (interior rows p ∓ 1,
    then the first row (−3, 4, −1)w, then the last (3, −4, 1)w; w = 1/2h)."""
    n, s, w = ax[0], ax[1], ax[6]
    t = 0.0
    if 2 <= p <= n - 1:          # interior row p − 1 has +w at column p
        t += v[c - s] * w
    if p <= n - 3:               # interior row p + 1 has −w at column p
        t -= v[c + s] * w
    if p == 0:                   # first row: (−3, 4, −1) w on columns 0, 1, 2
        t -= 3.0 * w * v[c]
    elif p == 1:
        t += 4.0 * w * v[c - s]
    elif p == 2:
        t -= w * v[c - 2 * s]
    q = n - 1 - p                # last row: (3, −4, 1) w on columns n−1, n−2, n−3
    if q == 0:
        t += 3.0 * w * v[c]
    elif q == 1:
        t -= 4.0 * w * v[c + s]
    elif q == 2:
        t += w * v[c + 2 * s]
    return t


# =====================================================================================
# the cut-off ζ of §3.1 and its derivative
# =====================================================================================
@njit(inline="always", cache=True)
def _cutoff(r):
    """ζ(r) = ½(1 + cos πr) on [−1, 1], 0 elsewhere (:func:`vesiflow.numerics.regularization.cutoff`)."""
    if abs(r) <= 1.0:
        return 0.5 * (1.0 + np.cos(np.pi * r))
    return 0.0


@njit(inline="always", cache=True)
def _cutoff_derivative(r):
    """ζ'(r) = −(π/2) sin(πr) on [−1, 1], 0 elsewhere (``forces._cutoff_derivative``)."""
    if abs(r) <= 1.0:
        return -_HALF_PI * np.sin(np.pi * r)
    return 0.0


@njit(inline="always", cache=True)
def _scaled_distance(phi, norm, near, c, eps, floor, eq21):
    """s of :func:`vesiflow.numerics.regularization.scaled_distance` at cell c: φ/ε (eq 21) or
    φ/(max(|∇φ|, floor) ε) where ``near``, else ±2 (the sign of φ, −2 for φ < 0)."""
    if not near[c]:
        return -2.0 if phi[c] < 0 else 2.0
    if eq21:
        return phi[c] / eps
    return phi[c] / (max(norm[c], floor) * eps)


# =====================================================================================
# geometry
# =====================================================================================
@njit(parallel=True, cache=True)
def gradient(f, shape, axes, out):
    """``out`` (3, N) ← Df (:func:`vesiflow.numerics._stencils.gradient`)."""
    nx, ny, nz = shape
    ax, ay, az = axes
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                out[0, c] = _d1(f, c, i, ax)
                out[1, c] = _d1(f, c, j, ay)
                out[2, c] = _d1(f, c, k, az)


@njit(parallel=True, cache=True)
def first_order(phi, shape, axes, floor, grad, norm, n):
    """``grad`` (3, N) ← Dφ, ``norm`` (N) ← |Dφ|, ``n`` (3, N) ← Dφ / max(|Dφ|, floor)."""
    nx, ny, nz = shape
    ax, ay, az = axes
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                gx = _d1(phi, c, i, ax)
                gy = _d1(phi, c, j, ay)
                gz = _d1(phi, c, k, az)
                r = np.sqrt(gx * gx + gy * gy + gz * gz)
                grad[0, c] = gx
                grad[1, c] = gy
                grad[2, c] = gz
                norm[c] = r
                q = max(r, floor)
                n[0, c] = gx / q
                n[1, c] = gy / q
                n[2, c] = gz / q


@njit(parallel=True, cache=True)
def curvatures(phi, grad, n, norm, shape, axes, floor, H, G):
    """``H`` ← Tr ∇n, ``G`` ← ½((Tr ∇n)² − Tr (∇n)²), ∇n_ij = (∂_ijφ − n_i (nᵀ∇²φ)_j)/max(|∇φ|, floor).

    The Hessian as :func:`vesiflow.numerics._stencils.hessian`: D²_a φ on the diagonal, D_b(D_a φ)
    (a < b) off it, here D_b applied to the stored ``grad`` = Dφ of :func:`first_order`."""
    nx, ny, nz = shape
    ax, ay, az = axes
    gx, gy = grad[0], grad[1]
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                hxx = _d2(phi, c, i, ax)
                hyy = _d2(phi, c, j, ay)
                hzz = _d2(phi, c, k, az)
                hxy = _d1(gx, c, j, ay)
                hxz = _d1(gx, c, k, az)
                hyz = _d1(gy, c, k, az)
                n0, n1, n2 = n[0, c], n[1, c], n[2, c]
                q = max(norm[c], floor)
                # (nᵀ ∇²φ)_j, then ∇n_ij (levelset.normal_gradient_from), its trace and Tr (∇n)²
                m0 = n0 * hxx + n1 * hxy + n2 * hxz
                m1 = n0 * hxy + n1 * hyy + n2 * hyz
                m2 = n0 * hxz + n1 * hyz + n2 * hzz
                a00 = (hxx - n0 * m0) / q
                a01 = (hxy - n0 * m1) / q
                a02 = (hxz - n0 * m2) / q
                a10 = (hxy - n1 * m0) / q
                a11 = (hyy - n1 * m1) / q
                a12 = (hyz - n1 * m2) / q
                a20 = (hxz - n2 * m0) / q
                a21 = (hyz - n2 * m1) / q
                a22 = (hzz - n2 * m2) / q
                tr = a00 + a11 + a22
                tr_sq = (a00 * a00 + a01 * a10 + a02 * a20
                         + a10 * a01 + a11 * a11 + a12 * a21
                         + a20 * a02 + a21 * a12 + a22 * a22)
                H[c] = tr
                G[c] = 0.5 * (tr * tr - tr_sq)


#: Cells per parallel block of the kernels that work on the band cells |s| ≤ 1 only.
_BLOCK = 4096


@njit(inline="always", cache=True)
def _band_cells(phi, norm, near, eps, floor, eq21, lo, hi, idx, sv):
    """Collect the cells c of [lo, hi) with |s| ≤ 1 (s of :func:`_scaled_distance`; ζ and ζ'
    vanish elsewhere) in ``idx[:m]``, their s in ``sv[:m]``; returns m. Looping over these
    afterwards, instead of branching in a loop over all cells, keeps the compiler from
    vectorising the branch into ζ (cos, sin) evaluated at every cell under a mask."""
    m = 0
    for c in range(lo, hi):
        s = _scaled_distance(phi, norm, near, c, eps, floor, eq21)
        if abs(s) <= 1.0:
            idx[m] = c
            sv[m] = s
            m += 1
    return m


@njit(parallel=True, cache=True)
def delta(phi, norm, near, eps, floor, eq21, out):
    """``out`` ← δ_ε: ζ(s)/ε (renormalised) or |∇φ| ζ(s)/ε (eq 21), s of :func:`_scaled_distance`;
    0 where |s| > 1."""
    size = phi.shape[0]
    for b in prange((size + _BLOCK - 1) // _BLOCK):
        lo, hi = b * _BLOCK, min((b + 1) * _BLOCK, size)
        idx = np.empty(hi - lo, np.int64)
        sv = np.empty(hi - lo)
        m = _band_cells(phi, norm, near, eps, floor, eq21, lo, hi, idx, sv)
        out[lo:hi] = 0.0
        for t in range(m):
            c = idx[t]
            zeta = _cutoff(sv[t]) / eps
            out[c] = norm[c] * zeta if eq21 else zeta


# =====================================================================================
# bending, eq 27
# =====================================================================================
@njit(inline="always", cache=True)
def _eq27(a, da, gda, H, G, n, c, i, j, k, ax, ay, az):
    """f = −S at cell c, S = A H − Δ_Γ A' − A'(H² − 2G), Δ_Γ f = Δf − H ∂_n f − nᵀ(∇²f)n
    (f = A', ``gda`` = Df), in the order of ``forces.bending_density`` and
    ``MembraneGeometry.laplace_beltrami``; the Hessian of f as :func:`vesiflow.numerics._stencils.hessian`
    (D_b applied to D_a f off the diagonal)."""
    hxx = _d2(da, c, i, ax)
    hyy = _d2(da, c, j, ay)
    hzz = _d2(da, c, k, az)
    gx, gy = gda[0], gda[1]
    hxy = _d1(gx, c, j, ay)
    hxz = _d1(gx, c, k, az)
    hyz = _d1(gy, c, k, az)
    n0, n1, n2 = n[0, c], n[1, c], n[2, c]
    lap = hxx + hyy + hzz
    dn = gda[0, c] * n0 + gda[1, c] * n1 + gda[2, c] * n2
    nhn = (n0 * hxx * n0 + n0 * hxy * n1 + n0 * hxz * n2
           + n1 * hxy * n0 + n1 * hyy * n1 + n1 * hyz * n2
           + n2 * hxz * n0 + n2 * hyz * n1 + n2 * hzz * n2)
    h = H[c]
    lb = lap - h * dn - nhn
    return -(a[c] * h - lb - da[c] * (h * h - 2.0 * G[c]))


@njit(parallel=True, cache=True)
def eq27_density(a, da, gda, H, G, n, shape, axes, out):
    """``out`` ← f = −S of eq 27 at every cell (``a`` = A(H), ``da`` = A'(H), ``gda`` = D A'(H))."""
    nx, ny, nz = shape
    ax, ay, az = axes
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                out[c] = _eq27(a, da, gda, H, G, n, c, i, j, k, ax, ay, az)


@njit(parallel=True, cache=True)
def eq27_force(a, da, gda, H, G, n, dlt, shape, axes, out):
    """``out`` (3, N) ← (f δ) n with f of :func:`eq27_density`; 0 where δ = 0 (f is not evaluated there)."""
    nx, ny, nz = shape
    ax, ay, az = axes
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                d = dlt[c]
                if d == 0.0:
                    out[0, c] = 0.0
                    out[1, c] = 0.0
                    out[2, c] = 0.0
                    continue
                fd = _eq27(a, da, gda, H, G, n, c, i, j, k, ax, ay, az) * d
                out[0, c] = fd * n[0, c]
                out[1, c] = fd * n[1, c]
                out[2, c] = fd * n[2, c]


# =====================================================================================
# elastic, variational form
# =====================================================================================
@njit(parallel=True, cache=True)
def elastic_partials(phi, norm, near, n, w_r0, dw, r0, advect, eps, floor, eq21, w_phi, v, w_ref):
    """``w_phi`` ← ∂_φ w and ``v`` (3, N) ← (∂w/∂|g|) n of the elastic energy density w(φ, Dφ, r0)
    (``forces._elastic_density``), from ``w_r0`` = W(s) r0 and ``dw`` = W'(s), s = |∇φ|/r0; with
    ``advect``, ``w_ref`` ← ∂w/∂r0 = η (W − s W') from the field ``r0`` (else ``w_ref`` and ``r0``
    are not read or written).

    eq 21: η = ζ(σ)/ε, σ = φ/ε: w_φ = W r0 ζ'(σ)/ε², w_|g| = W' η;
    renormalised: η = ζ(σ)/(ε|g|), σ = φ/(|g|ε): with η' = ζ'(σ)/(ε|g|),
    w_φ = W r0 η'/(ε|g|), w_|g| = W' η − W r0 (η + σ η')/|g| (|g| floored).
    Where |σ| > 1 (ζ = ζ' = 0) both are 0 and are not evaluated (:func:`_band_cells`)."""
    size = phi.shape[0]
    for b in prange((size + _BLOCK - 1) // _BLOCK):
        lo, hi = b * _BLOCK, min((b + 1) * _BLOCK, size)
        idx = np.empty(hi - lo, np.int64)
        sv = np.empty(hi - lo)
        m = _band_cells(phi, norm, near, eps, floor, eq21, lo, hi, idx, sv)
        w_phi[lo:hi] = 0.0
        v[:, lo:hi] = 0.0
        if advect:
            w_ref[lo:hi] = 0.0
        for t in range(m):
            c, s = idx[t], sv[t]
            if eq21:
                zeta = _cutoff(s) / eps
                dzeta = _cutoff_derivative(s) / (eps * eps)
                wp = w_r0[c] * dzeta
                wn = dw[c] * zeta
            else:
                q = max(norm[c], floor)
                zeta = _cutoff(s) / (eps * q)
                dzeta = _cutoff_derivative(s) / (eps * q)
                wp = w_r0[c] * dzeta / (eps * q)
                wn = dw[c] * zeta - w_r0[c] * (zeta + s * dzeta) / q
            w_phi[c] = wp
            v[0, c] = wn * n[0, c]
            v[1, c] = wn * n[1, c]
            v[2, c] = wn * n[2, c]
            if advect:
                st = max(norm[c], floor) / r0[c]
                w_ref[c] = zeta * (w_r0[c] / r0[c] - st * dw[c])


@njit(parallel=True, cache=True)
def elastic_variational_force(w_phi, v, grad, w_ref, r0, advect, shape, axes, out):
    """``out`` (3, N) ← (w_phi + Dᵀv) Dφ, Dᵀv = Σ_a D_aᵀ v_a (:func:`_d1t`) summed over a = x, y, z;
    with ``advect``, plus ``w_ref`` D r0 (:func:`_d1`) where ``w_ref`` ≠ 0."""
    nx, ny, nz = shape
    ax, ay, az = axes
    vx, vy, vz = v[0], v[1], v[2]
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                c = (i * ny + j) * nz + k
                t = _d1t(vx, c, i, ax)
                t = t + _d1t(vy, c, j, ay)
                t = t + _d1t(vz, c, k, az)
                var = w_phi[c] + t
                out[0, c] = var * grad[0, c]
                out[1, c] = var * grad[1, c]
                out[2, c] = var * grad[2, c]
                if advect and w_ref[c] != 0.0:
                    wr = w_ref[c]
                    out[0, c] += wr * _d1(r0, c, i, ax)
                    out[1, c] += wr * _d1(r0, c, j, ay)
                    out[2, c] += wr * _d1(r0, c, k, az)


# =====================================================================================
# wrappers: shapes in, shapes out
# =====================================================================================
def _exact_reciprocal(d: float) -> float:
    """1/d if d is a power of two (then x·(1/d) == x/d bit for bit), else 0 (divide)."""
    return 1.0 / d if np.frexp(d)[0] == 0.5 else 0.0


def axes(shape, spacing) -> tuple:
    """The three axis tuples ``(n, s, d1, r1, d2, r2, t1)`` of the stencils (see the stencil
    section) for a C-ordered array of ``shape`` and the grid spacing."""
    shape = tuple(int(n) for n in shape)
    strides = (shape[1] * shape[2], shape[2], 1)
    out = []
    for n, s, h in zip(shape, strides, spacing):
        h = float(h)
        d1, d2 = 2.0 * h, h * h
        out.append((n, s, d1, _exact_reciprocal(d1), d2, _exact_reciprocal(d2), 1.0 / (2.0 * h)))
    return tuple(out)


# C-contiguous *writable* arrays only (a copy otherwise, e.g. of a read-only view): Numba
# types read-only arrays apart and would compile every kernel a second time for them.
def _flat(a: np.ndarray) -> np.ndarray:
    return np.require(a, np.float64, ("C", "W")).reshape(-1)


def _vec(a: np.ndarray) -> np.ndarray:
    return np.require(a, np.float64, ("C", "W")).reshape(3, -1)


def _mask(a: np.ndarray) -> np.ndarray:
    return np.require(a, np.bool_, ("C", "W")).reshape(-1)


def _shape(a: np.ndarray) -> tuple:
    if a.ndim != 3 or min(a.shape) < 4:
        raise ValueError(f"the kernels need a 3-d field at least 4 cells wide, got shape {a.shape}")
    return tuple(int(n) for n in a.shape)


def geometry_first_order(phi: np.ndarray, spacing, floor: float):
    """``(∇φ, |∇φ|, n)`` of shapes ``(3, *shape)``, ``shape``, ``(3, *shape)``."""
    shape = _shape(phi)
    grad = np.empty((3,) + shape)
    norm = np.empty(shape)
    n = np.empty((3,) + shape)
    first_order(_flat(phi), shape, axes(shape, spacing), float(floor), grad.reshape(3, -1), norm.reshape(-1),
                n.reshape(3, -1))
    return grad, norm, n


def geometry_curvatures(phi: np.ndarray, grad: np.ndarray, n: np.ndarray, norm: np.ndarray, spacing,
                        floor: float):
    """``(H, G)``, each of ``phi.shape``, from φ and its ∇φ, n, |∇φ| (:func:`geometry_first_order`)."""
    shape = _shape(phi)
    H = np.empty(shape)
    G = np.empty(shape)
    curvatures(_flat(phi), _vec(grad), _vec(n), _flat(norm), shape, axes(shape, spacing), float(floor),
               H.reshape(-1), G.reshape(-1))
    return H, G


def delta_field(phi: np.ndarray, norm: np.ndarray, near: np.ndarray, eps: float, floor: float, eq21: bool):
    """δ_ε of ``phi.shape`` (eq 21 or renormalised), restricted to ``near``."""
    out = np.empty(phi.shape)
    delta(_flat(phi), _flat(norm), _mask(near), float(eps), float(floor), bool(eq21), out.reshape(-1))
    return out


def bending_eq27(a, da, H, G, n, spacing, dlt=None):
    """f = −S of eq 27 (``dlt`` None, shape ``H.shape``) or the force (f δ) n (``(3, *H.shape)``)."""
    shape = _shape(H)
    ax = axes(shape, spacing)
    da = _flat(da)
    gda = np.empty((3, da.size))
    gradient(da, shape, ax, gda)
    args = (_flat(a), da, gda, _flat(H), _flat(G), _vec(n))
    if dlt is None:
        out = np.empty(shape)
        eq27_density(*args, shape, ax, out.reshape(-1))
    else:
        out = np.empty((3,) + shape)
        eq27_force(*args, _flat(dlt), shape, ax, out.reshape(3, -1))
    return out


def elastic_variational(phi, norm, near, n, grad, w_r0, dw, spacing, eps: float, floor: float, eq21: bool,
                        r0=None):
    """The variational elastic force ``(∂_φ w + Dᵀ(∂_g w)) Dφ``, ``(3, *phi.shape)``, plus
    ``(∂w/∂r0) D r0`` for a field ``r0`` (of ``phi.shape``; None: left out)."""
    shape = _shape(phi)
    w_phi = np.empty(shape)
    v = np.empty((3,) + shape)
    advect = r0 is not None
    r0f = _flat(r0) if advect else np.ones(1)
    w_ref = np.empty(int(np.prod(shape)) if advect else 1)
    elastic_partials(_flat(phi), _flat(norm), _mask(near), _vec(n), _flat(w_r0), _flat(dw), r0f, advect,
                     float(eps), float(floor), bool(eq21), w_phi.reshape(-1), v.reshape(3, -1), w_ref)
    out = np.empty((3,) + shape)
    elastic_variational_force(w_phi.reshape(-1), v.reshape(3, -1), _vec(grad), w_ref, r0f, advect, shape,
                              axes(shape, spacing), out.reshape(3, -1))
    return out
