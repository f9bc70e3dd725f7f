"""Numba kernels behind :mod:`vesiflow.numerics.transport` (private; use the public wrappers).

Two kernels, both on C-contiguous float64 arrays:

* :func:`fill_ghosts` copies ``phi`` (shape ``(nx, ny, nz)``) into the interior of a padded
  buffer of shape ``(nx + 6, ny + 6, nz + 6)`` and fills the three ghost layers per side,
  axis by axis (x, then y over all x-planes, then z over everything), exactly as successive
  ``np.pad`` calls would: periodic copies (``np.pad(mode="wrap")``) or linear extrapolation
  from the two cells next to the wall.
* :func:`weno5_stage` evaluates the fifth-order WENO (Jiang & Shu 1996; Hamilton–Jacobi form
  of Jiang & Peng 2000) upwind advection term ``A = u·∇φ`` at every cell centre of the padded
  buffer and writes the fused combination ``out = a·phi0 + b·φ + c·A``, for a stack of fields
  that share the velocity, on a whole grid or on a box inside a padded block. The plain operator is
  ``(a, b, c) = (0, 0, 1)``; an explicit Euler step is ``(0, 1, −dt)``; the Shu–Osher SSP-RK3
  stages are combinations of the same form. This is the only implementation of the stencil.

The nonlinear weights are selected by the integer ``weights`` argument of
:func:`weno5_stage`: :data:`WEIGHTS_JS` (0) for Jiang & Shu (1996), :data:`WEIGHTS_Z` (1)
for the WENO-Z weights of Borges, Carmona, Costa & Don (2008), "An improved weighted
essentially non-oscillatory scheme for hyperbolic conservation laws", J. Comput. Phys. 227,
3191. Candidates and smoothness indicators are shared; only the three α_k differ.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Ghost layers per side needed by the WENO5 stencil (φ_{i-3} … φ_{i+3}).
GHOST = 3

#: ε of the Jiang–Shu weights, α_k = d_k / (ε + S_k)², with S_k built from the *divided*
#: differences of Jiang & Peng (units of (∂φ)², O(1) for a distance function).
EPS_WENO = 1e-6

#: ε of the WENO-Z weights α_k = d_k (1 + (τ₅ / (S_k + ε))²) (exponent p = 2, fixed), in
#: the same divided-difference units as :data:`EPS_WENO` and with the same value.
EPS_WENO_Z = 1e-6

#: Values of the ``weights`` argument of :func:`weno5_stage`.
WEIGHTS_JS = 0
WEIGHTS_Z = 1

_C13_12 = 13.0 / 12.0


@njit(inline="always", cache=True, fastmath=False)
def _weno5(v1, v2, v3, v4, v5, eps, z):
    """WENO5 combination of five consecutive first differences ``v1..v5`` (Jiang & Peng 2000).

    The three third-order candidates, the Jiang–Shu smoothness indicators S_k and the
    linear weights d = (1/10, 6/10, 3/10); then, for ``z`` false (Jiang & Shu 1996)
    α_k = d_k / (eps + S_k)², for ``z`` true (WENO-Z, Borges et al. 2008, p = 2)
    α_k = d_k (1 + (τ₅ / (eps + S_k))²) with τ₅ = |S₁ − S₃|; ω_k = α_k / Σα.

    Scaling. Under v → λv the S_k and τ₅ scale as λ²; with eps → λ²·eps the Jiang–Shu α_k
    scale as λ⁻⁴ (a common factor, cancelled by ω = α/Σα), the WENO-Z α_k are invariant
    (τ₅/(eps + S_k) is a ratio of like quantities). Either way ω is unchanged and
    WENO(λv; λ²ε) = λ·WENO(v; ε): feeding *undivided* differences ``Δφ`` with
    ``eps = ε·h²`` (ε = EPS_WENO or EPS_WENO_Z) returns ``h`` times the result for the
    divided differences ``Δφ/h`` with ε (up to rounding), for both weight rules.
    """
    q1 = v1 / 3.0 - 7.0 * v2 / 6.0 + 11.0 * v3 / 6.0
    q2 = -v2 / 6.0 + 5.0 * v3 / 6.0 + v4 / 3.0
    q3 = v3 / 3.0 + 5.0 * v4 / 6.0 - v5 / 6.0
    t = v1 - 2.0 * v2 + v3
    r = v1 - 4.0 * v2 + 3.0 * v3
    s1 = _C13_12 * t * t + 0.25 * r * r
    t = v2 - 2.0 * v3 + v4
    r = v2 - v4
    s2 = _C13_12 * t * t + 0.25 * r * r
    t = v3 - 2.0 * v4 + v5
    r = 3.0 * v3 - 4.0 * v4 + v5
    s3 = _C13_12 * t * t + 0.25 * r * r
    if z:
        # WENO-Z, α_k = d_k (1 + τ₅² / e_k) with e_k = (ε + S_k)². Multiplying every α_k by
        # e₁e₂e₃ (as for Jiang–Shu below) gives the same weights with one division instead
        # of four (measured: WENO-Z then costs ~3 % more than Jiang–Shu at 64³, ~15 % with
        # the four divisions). The products are of degree 12 in the differences: they stay
        # normal for h ≳ 3e-23 (e_k ≥ eps² = 1e-12·h⁴) and overflow only for |Δφ| ≳ 1e22
        # (S_k ≲ 33·max|Δφ|²), far outside any level-set data. Where the data are linear,
        # S_k = τ₅ = 0 and ω = d exactly.
        tau = s1 - s3
        tau = tau * tau
        e1 = eps + s1
        e1 = e1 * e1
        e2 = eps + s2
        e2 = e2 * e2
        e3 = eps + s3
        e3 = e3 * e3
        a1 = 0.1 * ((e1 + tau) * (e2 * e3))
        a2 = 0.6 * ((e2 + tau) * (e1 * e3))
        a3 = 0.3 * ((e3 + tau) * (e1 * e2))
    else:
        # ω_k = α_k / Σα with α_k = d_k / e_k, e_k = (ε + S_k)²; multiplying every α_k by
        # e₁e₂e₃ gives the same weights with one division instead of four. e_k ≥ eps² with
        # eps = 1e-6·h², so the products e_j·e_l ≥ 1e-24·h⁸ stay normal for any h ≳ 1e-30;
        # overflow would need S_k ≳ 1e68.
        e1 = eps + s1
        e1 = e1 * e1
        e2 = eps + s2
        e2 = e2 * e2
        e3 = eps + s3
        e3 = e3 * e3
        a1 = 0.1 * (e2 * e3)
        a2 = 0.6 * (e1 * e3)
        a3 = 0.3 * (e1 * e2)
    return (a1 * q1 + a2 * q2 + a3 * q3) / (a1 + a2 + a3)


@njit(inline="always", cache=True, fastmath=False)
def _upwind_term(m3, m2, m1, c0, p1, p2, p3, vel, ih, eps, z, k):
    """``vel[k] · D^±φ[k]`` for cell ``k`` of a row (see :func:`_add_axis`)."""
    u = vel[k]
    pos = u > 0.0
    a0 = m3[k] if pos else p3[k]
    a1 = m2[k] if pos else p2[k]
    a2 = m1[k] if pos else p1[k]
    a3 = c0[k]
    a4 = p1[k] if pos else m1[k]
    a5 = p2[k] if pos else m2[k]
    d = _weno5(a1 - a0, a2 - a1, a3 - a2, a4 - a3, a5 - a4, eps, z)
    s = ih if pos else -ih
    return u * (s * d)


@njit(inline="always", cache=True, fastmath=False)
def _add_axis(m3, m2, m1, c0, p1, p2, p3, vel, ih, eps, z, acc):
    """``acc[k] += vel[k] · D^±φ[k]`` along one axis for one row of cells.

    ``m3 … p3`` are the rows of φ at offsets −3 … +3 along the axis (1-D, length n). Where
    ``vel > 0`` the left-biased D⁻ uses (φ₋₃ … φ₊₂); otherwise the right-biased D⁺ uses
    (φ₊₃ … φ₋₂): its differences are the negated differences of that reversed row, and the
    WENO combination is odd, so D⁺ = −WENO5(reversed differences) exactly. The differences
    are undivided; ``eps = EPS_WENO·h²`` and the final factor ``ih = 1/h`` make this the
    divided-difference Jiang–Peng scheme with ε = EPS_WENO (EPS_WENO_Z for ``z``). The stencil
    values are selected per cell, so the loop vectorises (one WENO evaluation per cell).

    The weight rule is chosen once per row: each loop passes a literal flag to the (inlined)
    cell term, so both compile without a per-cell branch (a branch inside the loop slowed the
    Jiang–Shu path; docs/validation.md, "Cost").
    """
    if z:
        for k in range(acc.shape[0]):
            acc[k] += _upwind_term(m3, m2, m1, c0, p1, p2, p3, vel, ih, eps, True, k)
    else:
        for k in range(acc.shape[0]):
            acc[k] += _upwind_term(m3, m2, m1, c0, p1, p2, p3, vel, ih, eps, False, k)


@njit(inline="always", cache=True, fastmath=False)
def _stage_plane(i, p, vel, ihx, ihy, ihz, ex, ey, ez, z, phi0, a, b, c, out, acc, o0, o1, o2):
    """One x-plane ``i`` of :func:`weno5_stage` for every field ``f`` of the stack; ``acc`` is a
    scratch row of length nz."""
    ny, nz = out.shape[2], out.shape[3]
    ii = i + 3 + o0
    for j in range(ny):
        jj = j + 3 + o1
        k0 = 3 + o2
        for f in range(out.shape[0]):
            q = p[f]
            acc[:] = 0.0
            c0 = q[ii, jj, k0:k0 + nz]
            _add_axis(q[ii - 3, jj, k0:k0 + nz], q[ii - 2, jj, k0:k0 + nz], q[ii - 1, jj, k0:k0 + nz], c0,
                      q[ii + 1, jj, k0:k0 + nz], q[ii + 2, jj, k0:k0 + nz], q[ii + 3, jj, k0:k0 + nz],
                      vel[0, i, j], ihx, ex, z, acc)
            _add_axis(q[ii, jj - 3, k0:k0 + nz], q[ii, jj - 2, k0:k0 + nz], q[ii, jj - 1, k0:k0 + nz], c0,
                      q[ii, jj + 1, k0:k0 + nz], q[ii, jj + 2, k0:k0 + nz], q[ii, jj + 3, k0:k0 + nz],
                      vel[1, i, j], ihy, ey, z, acc)
            _add_axis(q[ii, jj, k0 - 3:k0 - 3 + nz], q[ii, jj, k0 - 2:k0 - 2 + nz], q[ii, jj, k0 - 1:k0 - 1 + nz], c0,
                      q[ii, jj, k0 + 1:k0 + 1 + nz], q[ii, jj, k0 + 2:k0 + 2 + nz], q[ii, jj, k0 + 3:k0 + 3 + nz],
                      vel[2, i, j], ihz, ez, z, acc)
            for k in range(nz):
                res = c * acc[k]
                if b != 0.0:
                    res += b * c0[k]
                if a != 0.0:
                    res += a * phi0[f, i, j, k]
                out[f, i, j, k] = res


@njit(parallel=True, cache=True, fastmath=False)
def weno5_stage(p, vel, ihx, ihy, ihz, phi0, a, b, c, out, weights, o0, o1, o2):
    """``out = a·phi0 + b·φ + c·(u·∇φ)_WENO5`` at every cell (see module docstring), for a stack
    of ``m`` fields advected by the same velocity (one pass: each row of the velocity is read
    once for all of them).

    p     : (m, ≥ nx+6+o0, ≥ ny+6+o1, ≥ nz+6+o2) padded φ (ghosts filled); the cell (i, j, k)
            of ``out`` is ``p[:, o0+3+i, o1+3+j, o2+3+k]`` (``o = 0`` for a whole padded grid;
            a box inside a larger padded block has its offset there);
    vel   : (3, nx, ny, nz) cell-centre velocity;
    ihx.. : 1/dx, 1/dy, 1/dz;
    phi0  : (m, nx, ny, nz), read only when ``a != 0``;
    out   : (m, nx, ny, nz); may be the same array as ``phi0`` (each cell reads its own
            ``phi0`` value before writing it), never a view of ``p``;
    weights : WEIGHTS_JS (Jiang–Shu, ε = EPS_WENO) or WEIGHTS_Z (WENO-Z, ε = EPS_WENO_Z,
            p = 2); any other value is treated as WEIGHTS_JS (the public wrappers validate).

    Upwinding: along each axis the left-biased D⁻ is used where the velocity component at
    the cell centre is > 0, the right-biased D⁺ otherwise (its product with a zero velocity
    is zero). Parallel over x-planes; rows along z (contiguous) are processed one at a time.
    """
    nx, nz = out.shape[1], out.shape[3]
    z = weights == WEIGHTS_Z
    eps = EPS_WENO_Z if z else EPS_WENO
    ex = eps / (ihx * ihx)
    ey = eps / (ihy * ihy)
    ez = eps / (ihz * ihz)
    for i in prange(nx):
        acc = np.empty(nz)
        _stage_plane(i, p, vel, ihx, ihy, ihz, ex, ey, ez, z, phi0, a, b, c, out, acc, o0, o1, o2)


@njit(inline="always", cache=True, fastmath=False)
def _fill_plane(pi, phi, px, py, pz, p):
    """Plane ``p[pi]`` of :func:`fill_ghosts`."""
    nx, ny, nz = phi.shape
    my = p.shape[1]
    # interior (y, z) of plane pi: copy (x-interior plane) or x ghost
    if 3 <= pi < nx + 3:
        for j in range(ny):
            for k in range(nz):
                p[pi, j + 3, k + 3] = phi[pi - 3, j, k]
    elif px:
        src = (pi - 3) % nx
        for j in range(ny):
            for k in range(nz):
                p[pi, j + 3, k + 3] = phi[src, j, k]
    else:
        if pi < 3:
            m = 3 - pi
            e0 = 0
            e1 = 1
        else:
            m = pi - nx - 2
            e0 = nx - 1
            e1 = nx - 2
        for j in range(ny):
            for k in range(nz):
                p[pi, j + 3, k + 3] = (1.0 + m) * phi[e0, j, k] - m * phi[e1, j, k]
    # y ghosts of the plane, interior z
    for m in range(1, 4):
        for k in range(3, nz + 3):
            if py:
                p[pi, 3 - m, k] = p[pi, ny + 3 - m, k]
                p[pi, ny + 2 + m, k] = p[pi, 2 + m, k]
            else:
                p[pi, 3 - m, k] = (1.0 + m) * p[pi, 3, k] - m * p[pi, 4, k]
                p[pi, ny + 2 + m, k] = (1.0 + m) * p[pi, ny + 2, k] - m * p[pi, ny + 1, k]
    # z ghosts of the plane, every row
    for j in range(my):
        for m in range(1, 4):
            if pz:
                p[pi, j, 3 - m] = p[pi, j, nz + 3 - m]
                p[pi, j, nz + 2 + m] = p[pi, j, 2 + m]
            else:
                p[pi, j, 3 - m] = (1.0 + m) * p[pi, j, 3] - m * p[pi, j, 4]
                p[pi, j, nz + 2 + m] = (1.0 + m) * p[pi, j, nz + 2] - m * p[pi, j, nz + 1]


@njit(parallel=True, cache=True, fastmath=False)
def fill_ghosts(phi, px, py, pz, p):
    """Copy ``phi`` into ``p[3:-3, 3:-3, 3:-3]`` and fill the 3 ghost layers per side.

    ``px, py, pz`` select per axis periodic copies (True) or linear extrapolation from the
    two cells nearest the wall (False): ghost ``m`` cells beyond the first/last cell gets
    ``(1 + m)·φ_edge − m·φ_next``. The result is that of padding x, then y, then z (np.pad
    semantics, edges and corners included); the planes ``p[I]`` are independent (an x-ghost
    plane's interior comes from ``phi`` alone, its y/z ghosts from the plane itself), so one
    parallel loop over them does it.
    """
    for pi in prange(p.shape[0]):
        _fill_plane(pi, phi, px, py, pz, p)
    return p


@njit(inline="always", cache=True, fastmath=False)
def _rate_plane(i, vel, ihx, ihy, ihz):
    """Max of |u|/dx + |v|/dy + |w|/dz over the x-plane i; −1.0 if a value there is not finite."""
    best = 0.0
    bad = False
    for j in range(vel.shape[2]):
        for k in range(vel.shape[3]):
            r = abs(vel[0, i, j, k]) * ihx + abs(vel[1, i, j, k]) * ihy + abs(vel[2, i, j, k]) * ihz
            if not np.isfinite(r):
                bad = True
            elif r > best:
                best = r
    return -1.0 if bad else best


@njit(parallel=True, cache=True, fastmath=False)
def max_rate(vel, ihx, ihy, ihz):
    """``max over cells of |u|/dx + |v|/dy + |w|/dz``; ``-1.0`` if any component is not finite."""
    nx = vel.shape[1]
    plane = np.empty(nx)
    for i in prange(nx):
        plane[i] = _rate_plane(i, vel, ihx, ihy, ihz)
    best = 0.0
    for i in range(nx):
        if plane[i] < 0.0:
            return -1.0
        best = max(best, plane[i])
    return best
