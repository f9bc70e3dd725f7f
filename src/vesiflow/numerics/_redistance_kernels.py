"""Numba kernels behind :mod:`vesiflow.numerics.redistance` (private).

:func:`quintic_prefilter`: the quintic B-spline coefficients of a 3-D array with mirror ends,
those of :func:`scipy.ndimage.spline_filter` (order 5, ``mode="mirror"``) to round-off.

:func:`closest_points`: for each listed cell, the closest point on the zero set of the quintic
B-spline whose coefficients are ``coef``, found by Newton's method on the optimality system of
min ½|y − x|² subject to f(y) = 0,

    y − x + λ ∇f(y) = 0,   f(y) = 0,

with the spline's exact gradient and Hessian (:func:`_spline`), started from one projection
y ← y − f ∇f/|∇f|²; a Newton step is shortened to at most ``MAX_STEP`` cells. A cell whose Newton
iteration does not converge (a point near the medial axis, where I + λ∇²f is singular) falls back
to the damped iteration of Chopp (2001) (:func:`_chopp`). Coordinates are cell indices. The
projections and the fallback evaluate only the value and gradient (``second=False``).

:func:`scale_by_stretch`: the r0 factor |∇φ̃|/|∇φ| of
:func:`vesiflow.numerics.redistance.stretch_factor` applied in one pass, with the gradients computed only
where it is applied (a spread redistancing applies it at every step).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: longest Newton step, in cells
MAX_STEP = 0.5
#: convergence, either: the optimality residual |y − x + λ∇f(y)| and |f|/|∇f| below
#: ``RESIDUAL_TOL`` cells at the current point (checked before a Newton step is solved) ...
RESIDUAL_TOL = 1e-10
#: ... or the Newton step and |f|/|∇f| below ``TOL`` cells after it (the iteration converges
#: quadratically: the point is then off by about the square of that step). Measured on a 64³ run's
#: φ: 4.1 spline evaluations per cell against 5.0 with two projections and only the step test
#: at 1e-9, the distances moved by ≤ 1e-8 cells
TOL = 1e-6
#: cells per parallel task of :func:`closest_points` (its scratch arrays are made once per task)
_CHUNK = 256
#: LLVM flags of the spline and closest-point kernels: fused multiply-adds only (no reassociation,
#: no assumptions on NaN or infinity); the closest points move by round-off (< 1e-13 cells)
#: and the kernel is faster (docs/validation.md#speed-session-20)
_FAST = {"contract"}
#: poles of the quintic B-spline's prefilter (Unser 1999; scipy's ``ni_splines.c``)
QUINTIC_POLES = (-0.4305753470999738, -0.04309628820326465)


@njit(inline="always", cache=True, fastmath=_FAST)
def _mirror(k, n):
    """scipy's ``mirror`` extension (d c b | a b c d | c b a) of index k on an axis of n points."""
    if n == 1:
        return 0
    period = 2 * n - 2
    k = k % period
    if k < 0:
        k += period
    if k >= n:
        k = period - k
    return k


@njit(inline="always", cache=True, fastmath=_FAST)
def _basis(t, w, dw, d2w, second):
    """Quintic B-spline weights at the 6 knots k0 … k0+5 around t (t − k0 in [2, 3)), with their
    first derivatives, into ``w``, ``dw``, and with ``second`` their second derivatives into
    ``d2w`` (left as it was otherwise); returns k0."""
    k0 = int(np.floor(t)) - 2
    for m in range(6):
        x = t - (k0 + m)
        a = abs(x)
        s = 1.0 if x >= 0 else -1.0
        p3 = 3.0 - a
        p2 = 2.0 - a if a < 2.0 else 0.0
        p1 = 1.0 - a if a < 1.0 else 0.0
        w[m] = (p3 ** 5 - 6.0 * p2 ** 5 + 15.0 * p1 ** 5) / 120.0
        dw[m] = s * (-5.0 * p3 ** 4 + 30.0 * p2 ** 4 - 75.0 * p1 ** 4) / 120.0
        if second:
            d2w[m] = (20.0 * p3 ** 3 - 120.0 * p2 ** 3 + 300.0 * p1 ** 3) / 120.0
    return k0


@njit(inline="always", cache=True, fastmath=_FAST)
def _contract(block, ws, out, second):
    """The tensor contraction of :func:`_spline` on a (6, 6, 6) ``block`` of coefficients (a
    view of ``coef`` or a gathered copy) with the weights ``ws`` (9, 6) of :func:`_basis`."""
    wx = ws[0]; dx = ws[1]; ddx = ws[2]
    wy = ws[3]; dy = ws[4]; ddy = ws[5]
    wz = ws[6]; dz = ws[7]; ddz = ws[8]
    f = 0.0; fx = 0.0; fy = 0.0; fz = 0.0
    fxx = 0.0; fyy = 0.0; fzz = 0.0; fxy = 0.0; fxz = 0.0; fyz = 0.0
    for a in range(6):
        b00 = 0.0; b01 = 0.0; b02 = 0.0; b10 = 0.0; b11 = 0.0; b20 = 0.0
        for b in range(6):
            a0 = 0.0; a1 = 0.0; a2 = 0.0
            for c in range(6):
                v = block[a, b, c]
                a0 += wz[c] * v
                a1 += dz[c] * v
                if second:
                    a2 += ddz[c] * v
            b00 += wy[b] * a0
            b01 += wy[b] * a1
            b10 += dy[b] * a0
            if second:
                b02 += wy[b] * a2
                b11 += dy[b] * a1
                b20 += ddy[b] * a0
        f += wx[a] * b00
        fx += dx[a] * b00
        fy += wx[a] * b10
        fz += wx[a] * b01
        if second:
            fxx += ddx[a] * b00
            fyy += wx[a] * b20
            fzz += wx[a] * b02
            fxy += dx[a] * b10
            fxz += dx[a] * b01
            fyz += wx[a] * b11
    out[0] = f; out[1] = fx; out[2] = fy; out[3] = fz
    if second:
        out[4] = fxx; out[5] = fyy; out[6] = fzz; out[7] = fxy; out[8] = fxz; out[9] = fyz


@njit(inline="always", cache=True, fastmath=_FAST)
def _spline(coef, y0, y1, y2, out, ws, block, second):
    """Value and gradient of the spline at (y0, y1, y2) (index coordinates), with its Hessian
    when ``second``: ``out`` = [f, fx, fy, fz, fxx, fyy, fzz, fxy, fxz, fyz] (the last six left
    as they were without ``second``; the first four are the same to the bit either way). ``ws``
    (9, 6) and ``block`` (6, 6, 6) are scratch space. The 6³ coefficients around the point are
    contracted in place (a view) when they lie inside ``coef``, which is every point inside the
    grid (the coefficients extend ``redistance._PAD`` cells past each wall); otherwise they are
    gathered into ``block`` by :func:`_mirror` first."""
    nx, ny, nz = coef.shape
    i0 = _basis(y0, ws[0], ws[1], ws[2], second)
    j0 = _basis(y1, ws[3], ws[4], ws[5], second)
    k0 = _basis(y2, ws[6], ws[7], ws[8], second)
    if 0 <= i0 and i0 + 5 < nx and 0 <= j0 and j0 + 5 < ny and 0 <= k0 and k0 + 5 < nz:
        _contract(coef[i0:i0 + 6, j0:j0 + 6, k0:k0 + 6], ws, out, second)
        return
    for a in range(6):
        i = _mirror(i0 + a, nx)
        for b in range(6):
            j = _mirror(j0 + b, ny)
            for c in range(6):
                block[a, b, c] = coef[i, j, _mirror(k0 + c, nz)]
    _contract(block, ws, out, second)


@njit(cache=True, fastmath=_FAST)
def evaluate(coef, points):
    """The spline's value, gradient and Hessian at ``points`` (3, m): an array (10, m) in the
    order of :func:`_spline` (for the tests)."""
    m = points.shape[1]
    out = np.empty((10, m))
    buf = np.empty(10)
    ws = np.empty((9, 6))
    block = np.empty((6, 6, 6))
    for p in range(m):
        _spline(coef, points[0, p], points[1, p], points[2, p], buf, ws, block, True)
        out[:, p] = buf
    return out


@njit(inline="always", cache=True, fastmath=_FAST)
def _solve4(A, r, x):
    """x = A⁻¹ r for a 4×4 A (Gaussian elimination with partial pivoting, A and r overwritten);
    False when A is singular to working precision."""
    for k in range(4):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, 4):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if big < 1e-14:
            return False
        if p != k:
            for j in range(4):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            r[k], r[p] = r[p], r[k]
        for i in range(k + 1, 4):
            f = A[i, k] / A[k, k]
            for j in range(k, 4):
                A[i, j] -= f * A[k, j]
            r[i] -= f * r[k]
    for k in range(3, -1, -1):
        s = r[k]
        for j in range(k + 1, 4):
            s -= A[k, j] * x[j]
        x[k] = s / A[k, k]
    return True


@njit(cache=True, fastmath=_FAST)
def _newton(coef, x0, x1, x2, y, iterations, buf, ws, block, lin):
    """Newton's method of the module docstring from y (in place); True when converged, and then
    ``buf`` holds the spline's value and gradient at y (:func:`_spline`)."""
    A = lin[:, :4]
    r = lin[:, 4]
    d = lin[:, 5]
    _spline(coef, y[0], y[1], y[2], buf, ws, block, False)      # one projection onto f = 0
    g2 = buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3]
    if g2 < 1e-30:
        return False
    for a in range(3):
        y[a] -= buf[0] * buf[1 + a] / g2
    _spline(coef, y[0], y[1], y[2], buf, ws, block, True)
    g2 = buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3]
    lam = ((x0 - y[0]) * buf[1] + (x1 - y[1]) * buf[2] + (x2 - y[2]) * buf[3]) / g2
    for _ in range(iterations):
        g = (buf[1], buf[2], buf[3])
        r[0] = -(y[0] - x0 + lam * g[0])
        r[1] = -(y[1] - x1 + lam * g[1])
        r[2] = -(y[2] - x2 + lam * g[2])
        r[3] = -buf[0]
        if (r[0] * r[0] + r[1] * r[1] + r[2] * r[2] < RESIDUAL_TOL * RESIDUAL_TOL
                and abs(buf[0]) < RESIDUAL_TOL * np.sqrt(g2)):
            return True
        A[0, 0] = 1.0 + lam * buf[4]; A[1, 1] = 1.0 + lam * buf[5]; A[2, 2] = 1.0 + lam * buf[6]
        A[0, 1] = A[1, 0] = lam * buf[7]
        A[0, 2] = A[2, 0] = lam * buf[8]
        A[1, 2] = A[2, 1] = lam * buf[9]
        for a in range(3):
            A[a, 3] = A[3, a] = g[a]
        A[3, 3] = 0.0
        if not _solve4(A, r, d):
            return False
        size = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        scale = 1.0 if size <= MAX_STEP else MAX_STEP / size
        for a in range(3):
            y[a] += scale * d[a]
        lam += scale * d[3]
        # After a step below TOL the point has most likely converged: its convergence test needs
        # only f and ∇f (the same to the bit as with the Hessian), which is all this evaluation
        # takes then; the Hessian is added only if the test fails and another step follows.
        small = scale == 1.0 and size < TOL
        _spline(coef, y[0], y[1], y[2], buf, ws, block, not small)
        g2 = buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3]
        if small:
            if abs(buf[0]) < TOL * np.sqrt(g2):
                return True
            _spline(coef, y[0], y[1], y[2], buf, ws, block, True)
    return False


@njit(cache=True, fastmath=_FAST)
def _chopp(coef, x0, x1, x2, y, iterations, buf, ws, block):
    """The damped closest-point iteration of Chopp (2001) from y (in place): a projection onto
    f = 0, then half the tangential offset towards x (at most ¼ cell)."""
    x = (x0, x1, x2)
    for _ in range(iterations):
        _spline(coef, y[0], y[1], y[2], buf, ws, block, False)
        g2 = max(buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3], 1e-30)
        for a in range(3):
            y[a] -= buf[0] * buf[1 + a] / g2
        _spline(coef, y[0], y[1], y[2], buf, ws, block, False)
        gn = max(np.sqrt(buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3]), 1e-30)
        rn = 0.0
        for a in range(3):
            rn += (x[a] - y[a]) * buf[1 + a] / gn
        t0 = (x0 - y[0]) - rn * buf[1] / gn
        t1 = (x1 - y[1]) - rn * buf[2] / gn
        t2 = (x2 - y[2]) - rn * buf[3] / gn
        size = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        step = 0.5 * min(1.0, 0.5 / max(size, 1e-30))
        y[0] += step * t0
        y[1] += step * t1
        y[2] += step * t2


@njit(parallel=True, cache=True, fastmath=_FAST)
def closest_points(coef, cells, start, iterations, fallback_iterations):
    """Closest points (3, m) on the spline's zero set of the cells ``cells`` (3, m, integer
    indices), each started from ``start`` (3, m); returns ``(points, gradient, residual,
    fell_back)`` with the spline's gradient (3, m) at each point (index units), the residual
    |f(y)|/|∇f(y)| (cells) and a flag per cell for the Chopp fallback."""
    m = cells.shape[1]
    points = np.empty((3, m))
    gradient = np.empty((3, m))
    residual = np.empty(m)
    fell_back = np.zeros(m, dtype=np.bool_)
    for q in prange((m + _CHUNK - 1) // _CHUNK):
        buf = np.empty(10)
        y = np.empty(3)
        ws = np.empty((9, 6))
        block = np.empty((6, 6, 6))
        lin = np.empty((4, 6))
        for p in range(q * _CHUNK, min(m, (q + 1) * _CHUNK)):
            x0, x1, x2 = float(cells[0, p]), float(cells[1, p]), float(cells[2, p])
            for a in range(3):
                y[a] = start[a, p]
            if not _newton(coef, x0, x1, x2, y, iterations, buf, ws, block, lin):
                for a in range(3):
                    y[a] = start[a, p]
                _chopp(coef, x0, x1, x2, y, fallback_iterations, buf, ws, block)
                fell_back[p] = True
                _spline(coef, y[0], y[1], y[2], buf, ws, block, False)
            gn = max(np.sqrt(buf[1] * buf[1] + buf[2] * buf[2] + buf[3] * buf[3]), 1e-30)
            residual[p] = abs(buf[0]) / gn
            for a in range(3):
                points[a, p] = y[a]
                gradient[a, p] = buf[1 + a]
    return points, gradient, residual, fell_back


@njit(cache=True)
def _pole(c, z):
    """One pole ``z`` of the B-spline prefilter along axis 1 of the 3-D array (or view) ``c``
    (n0, n, m), in place, with mirror boundaries (d c b | a b c d | c b a): the causal
    recursion c⁺ᵢ = cᵢ + z c⁺ᵢ₋₁ started from the exact sum over the mirrored period 2n − 2,
    the anticausal one c⁻ᵢ = z (c⁻ᵢ₊₁ − c⁺ᵢ) from c⁻ₙ₋₁ = z (c⁺ₙ₋₁ + z c⁺ₙ₋₂)/(z² − 1), each
    step vectorised over axis 2 (the arithmetic of scipy's ``ni_splines.c``, line by line)."""
    n0, n, m = c.shape
    zn1 = z ** (n - 1)
    scale = 1.0 / (1.0 - zn1 * zn1)
    last = z / (z * z - 1.0)
    for a in range(n0):
        p = c[a]
        zi = z
        for k in range(m):
            p[0, k] = p[0, k] + zn1 * p[n - 1, k]
        for i in range(1, n - 1):
            for k in range(m):
                p[0, k] += zi * (p[i, k] + zn1 * p[n - 1 - i, k])
            zi *= z
        for k in range(m):
            p[0, k] *= scale
        for i in range(1, n):
            for k in range(m):
                p[i, k] += z * p[i - 1, k]
        for k in range(m):
            p[n - 1, k] = (z * p[n - 2, k] + p[n - 1, k]) * last
        for i in range(n - 2, -1, -1):
            for k in range(m):
                p[i, k] = z * (p[i + 1, k] - p[i, k])


@njit(cache=True)
def quintic_prefilter(x):
    """The quintic B-spline coefficients of the 3-D array ``x`` (float64, C-contiguous, at least
    2 points per axis) with mirror boundaries: :func:`scipy.ndimage.spline_filter` of order 5,
    ``mode="mirror"``, to round-off (``tests/numerics/test_redistance.py``), each axis's
    recursions vectorised over the contiguous axis or over the planes rather than line by line
    (its cost: docs/validation.md#speed-session-20). Returns a new array."""
    c = x.copy()
    gain = 1.0
    for z in QUINTIC_POLES:
        gain *= (1.0 - z) * (1.0 - 1.0 / z)
    n0, n1, n2 = c.shape
    c *= gain
    flat = c.reshape((1, n0, n1 * n2))         # axis 0, over the (1, 2) planes
    for z in QUINTIC_POLES:
        _pole(flat, z)
    c *= gain
    for z in QUINTIC_POLES:                   # axis 1, over axis 2
        _pole(c, z)
    c *= gain
    swapped = c.transpose((0, 2, 1))          # axis 2, over axis 1 (strided)
    for z in QUINTIC_POLES:
        _pole(swapped, z)
    return c


@njit(cache=True)
def flag_kinks(index, normal, shallow, cos_max, flagged):
    """The kink test of :func:`vesiflow.numerics.redistance.medial_cells` on a list of cells:
    ``index`` (the grid's shape) holds each listed cell's position in the list, −1 elsewhere;
    ``normal`` (3, m) their unit normals, ``shallow`` (m,) whether each takes part. Every pair of
    face neighbours, both listed and shallow, whose normals' dot product is below ``cos_max`` has
    both cells set in ``flagged`` (boolean, the grid's shape; in place)."""
    nx, ny, nz = index.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                p = index[i, j, k]
                if p < 0 or not shallow[p]:
                    continue
                for a in range(3):
                    ii = i + 1 if a == 0 else i
                    jj = j + 1 if a == 1 else j
                    kk = k + 1 if a == 2 else k
                    if ii >= nx or jj >= ny or kk >= nz:
                        continue
                    q = index[ii, jj, kk]
                    if q < 0 or not shallow[q]:
                        continue
                    dot = normal[0, p] * normal[0, q] + normal[1, p] * normal[1, q] + normal[2, p] * normal[2, q]
                    if dot < cos_max:
                        flagged[i, j, k] = True
                        flagged[ii, jj, kk] = True


@njit(inline="always", cache=True)
def _derivative(f, i, j, k, axis, n, h):
    """∂f/∂x_axis at cell (i, j, k): the arithmetic of
    :func:`vesiflow.numerics._stencils.first_derivative` (centred inside, one-sided second order
    at the ends), so the two agree to the bit."""
    m = (i, j, k)[axis]
    di = 1 if axis == 0 else 0
    dj = 1 if axis == 1 else 0
    dk = 1 if axis == 2 else 0
    if m == 0:
        return (-3.0 * f[i, j, k] + 4.0 * f[i + di, j + dj, k + dk] - f[i + 2 * di, j + 2 * dj, k + 2 * dk]) / (2.0 * h)
    if m == n - 1:
        return (3.0 * f[i, j, k] - 4.0 * f[i - di, j - dj, k - dk] + f[i - 2 * di, j - 2 * dj, k - 2 * dk]) / (2.0 * h)
    return (f[i + di, j + dj, k + dk] - f[i - di, j - dj, k - dk]) / (2.0 * h)


@njit(inline="always", cache=True)
def _norm(f, i, j, k, nx, ny, nz, hx, hy, hz):
    g0 = _derivative(f, i, j, k, 0, nx, hx)
    g1 = _derivative(f, i, j, k, 1, ny, hy)
    g2 = _derivative(f, i, j, k, 2, nz, hz)
    return np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)


@njit(cache=True)
def scale_by_stretch(old, new, hx, hy, hz, limit, out):
    """``out`` *= |∇new|/|∇old| where |new| < ``limit`` and |∇old| > 1e-12 (in place; arrays of
    one shape; gradients by the centred stencil of :mod:`vesiflow.numerics._stencils`, computed
    only there)."""
    nx, ny, nz = old.shape
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if abs(new[i, j, k]) < limit:
                    n_old = _norm(old, i, j, k, nx, ny, nz, hx, hy, hz)
                    if n_old > 1e-12:
                        out[i, j, k] *= _norm(new, i, j, k, nx, ny, nz, hx, hy, hz) / n_old
