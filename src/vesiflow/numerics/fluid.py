"""Incompressible Navier–Stokes on the MAC grid with FFT solvers (paper §3.1).

The fluid part of the model of Milcent 2011, §3.1, in dimensionless form on the box of the
:class:`~vesiflow.grid.Grid`::

    Re (u_t + (u·∇)u) − Δu + ∇p = f,    div u = 0,    u = 0 on the walls,

"with a projection method to decouple the pressure and the velocity", "the Poisson
equation for the pressure solved with FFT" and "an implicit scheme in time for the
diffusion to avoid a restrictive stability condition on the time step for low Reynolds
numbers"; the other terms are "classical centred schemes of order two".

Layout and shapes
-----------------
Scalars (pressure, divergence, a cell-centred force) live at the cell centres, shape
``grid.shape == (nx, ny, nz)``. A velocity is a **tuple of three face arrays**
``(u_x, u_y, u_z)``; component ``a`` lives on the faces normal to axis ``a``:

``boundary="wall"`` (default, the paper's closed box)
    ``u_x.shape == (nx + 1, ny, nz)``, ``u_y.shape == (nx, ny + 1, nz)``,
    ``u_z.shape == (nx, ny, nz + 1)``; face ``i`` sits at ``lower + i h`` and both wall
    faces (``i = 0`` and ``i = n``) are included and hold the no-penetration value 0. The
    wall-tangential no-slip condition is imposed through the ghost value ``−u`` beyond the
    wall (the wall value is the average of the cell and its ghost).
``boundary="periodic"`` (for comparison and tests)
    all three components have shape ``(nx, ny, nz)``; face ``i`` is the *lower* face of
    cell ``i``, at ``x_i − h/2``, and index ``n`` wraps to ``0``.

A cell-centred vector field (a force density, or :func:`faces_to_centers` of a velocity)
is one array of shape ``(3, nx, ny, nz)``.

Discrete operators
------------------
* ``G`` = :func:`gradient_to_faces` (``(p[i] − p[i−1]) / h`` on the interior faces, 0 on
  the walls: homogeneous Neumann), ``D`` = :func:`divergence` (the MAC divergence
  ``Σ_a (u_a[i+1] − u_a[i]) / h_a`` at the cell centres), so that ``L = D G`` is the
  7-point Laplacian with Neumann walls (:func:`laplacian`);
* ``Δ_h`` = :func:`vector_laplacian`, the 7-point Laplacian of each face component, with
  the wall faces (0) along the component's own axis and the ghost ``−u`` along the two
  tangential axes;
* ``N(u) = ∇·(u ⊗ u)`` = :func:`convection`, the divergence ("conservative") form of the
  MAC scheme of Harlow & Welch: ``∂_a(ū_a ū_a)`` with cell-centre averages and
  ``∂_b(ū_a ū_b)`` on the edges, each factor averaged along the other axis. It is second
  order, conserves momentum exactly (periodic) and, for a discretely divergence-free
  field, kinetic energy (``Σ u·N(u) = 0`` to round-off, walls or periodic; Morinishi et
  al. 1998). On the walls the edge fluxes vanish because the wall-normal velocity does, so
  no ghost value is needed. It equals ``(u·∇)u`` when ``div u = 0``.

FFT diagonalisation (exact to round-off)
----------------------------------------
``L`` is diagonalised by the DCT-II (FFTW ``REDFT10``, inverse ``REDFT01``) along every
axis; the Helmholtz operator ``α − Δ_h`` of component ``a`` by the DST-I (``RODFT00``,
``n − 1`` interior faces) along axis ``a`` and the DST-II (``RODFT10``, inverse ``RODFT01``)
along the two others (the DST-I by a real DFT of ``n`` points by default, see the ``dst1``
option of :class:`FluidSolver`). The eigenvalues used are those of the discrete operators (see
:mod:`vesiflow.numerics._r2r`). With ``boundary="periodic"`` every operator is diagonalised by the
real DFT (``rfftn``).

Time step (:meth:`FluidSolver.step`)
------------------------------------
Incremental pressure correction in rotational form (Timmermans et al. 1996; Guermond &
Shen 2004), backward Euler for the viscous term, explicit convection (first order in time,
like the explicit Euler transport of the level set in §3.1). With ``α = Re/dt``::

    (α − Δ_h) u*  = α uⁿ + f − G pⁿ − Re N(uⁿ)          3 Helmholtz solves (DST)
    L ψ           = D u*                                 1 Poisson solve (DCT)
    uⁿ⁺¹          = u* − G ψ                             D uⁿ⁺¹ = 0 to round-off
    pⁿ⁺¹          = pⁿ + α ψ − D u*                      (the "− D u*" is the rotational
                                                          correction; omit with rotational=False)

A steady state of the scheme is exactly the discrete (MAC) Stokes/Navier–Stokes system
``−Δ_h u + G p = f − Re N(u)``, ``D u = 0``; the pressure keeps the mean of ``pⁿ`` (zero
from a zero start). The scheme is second order in space for the velocity, slightly less for
the pressure near no-slip walls (the MAC wall layer); measured orders are in
docs/validation.md, "Fluid solver" (tests/numerics/test_fluid.py).

Typical use::

    solver = FluidSolver(grid, Re=0.01)           # plans here, once
    u = solver.zeros_velocity()
    for n in range(steps):
        force = membrane_force(faces_to_centers(u), ...)   # (3, nx, ny, nz), cell-centred
        u, p = solver.step(u, force, dt)

A solver owns its FFT buffers: one solver must not be stepped from two threads at once.

Implementation
--------------
All FFTW plans are made once in the constructor, in place, on buffers owned by the solver
(planner effort ``FFTW_MEASURE`` by default; FFTW keeps the wisdom in the process and,
optionally, in a file); a step only calls ``execute()``. The eigenvalue scalings are
computed from 1-D eigenvalue vectors by the scaling kernels into one 3-D multiplier per
buffer, kept for the last ``dt`` (a run's steps mostly share it; the stabilised symbol's
square root per mode was 1.2 ms of a 64³ component, the multiply is a third of that), so a
step multiplies each transformed buffer by it. The point-wise work of a walled step
(right-hand side with convection, divergence, correction) is fused into a few Numba
kernels; the periodic option uses plain NumPy. Everything is float64.
"""

from __future__ import annotations

import contextlib
import math
import os
import time

# Idle OpenMP threads (Numba's and pyFFTW's FFTW) must sleep, not spin: see vesiflow.numerics._r2r,
# which sets this too. It only takes effect if set before pyfftw is imported and before the
# first parallel Numba kernel runs, i.e. ideally at package import.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import pyfftw  # noqa: E402
from numba import njit, prange  # noqa: E402

from vesiflow._checks import nonnegative_finite, positive_finite  # noqa: E402
from vesiflow.grid import Grid  # noqa: E402
from vesiflow.numerics import _dst1, _r2r  # noqa: E402

__all__ = [
    "BOUNDARIES",
    "FluidSolver",
    "face_shapes",
    "zeros_faces",
    "faces_to_centers",
    "centers_to_faces",
    "divergence",
    "gradient_to_faces",
    "weighted_gradient_to_faces",
    "laplacian",
    "vector_laplacian",
    "convection",
    "velocity_summary",
    "subtract_scaled",
]

BOUNDARIES = ("wall", "periodic")

#: how a walled solver takes the DST-I of each velocity component along its own axis:
#: ``"rfft"`` through a real DFT of ``n`` points (:mod:`vesiflow.numerics._dst1`), ``"fftw"``
#: by FFTW's ``RODFT00`` inside the 3-D r2r plan, ``"auto"`` the first along an axis of at
#: least :data:`DST1_MIN_CELLS` cells and the second otherwise (u_x and u_y by the kernels'
#: plane loops, u_z, whose own axis is the arrays' innermost, by their line loops)
DST1_METHODS = ("auto", "rfft", "fftw")
#: below this many cells the five calls of the real-DFT path cost more than they save (16³:
#: 0.45 against 0.42 ms for the three solves; 24³: 1.55 against 1.76; bench/transforms.py)
DST1_MIN_CELLS = 24


# =============================================================================
# Validation helpers
# =============================================================================
def _check_boundary(boundary) -> str:
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
    return boundary


def _check_grid(grid) -> Grid:
    if not isinstance(grid, Grid):
        raise TypeError(f"grid must be a vesiflow.grid.Grid, got {type(grid).__name__}")
    return grid


def face_shapes(grid: Grid, boundary: str = "wall") -> tuple:
    """Shapes of the three face arrays of a velocity on ``grid`` (see module docstring)."""
    _check_boundary(boundary)
    shape = tuple(grid.shape)
    if boundary == "periodic":
        return (shape, shape, shape)
    return tuple(tuple(n + (a == b) for b, n in enumerate(shape)) for a in range(3))


def zeros_faces(grid: Grid, boundary: str = "wall") -> tuple:
    """A zero velocity: a tuple of three float64 face arrays."""
    return tuple(np.zeros(s) for s in face_shapes(grid, boundary))


def _boundary_from_faces(u) -> str:
    shapes = [np.shape(c) for c in u]
    if len(shapes) == 3 and all(len(s) == 3 for s in shapes):
        if shapes[0] == shapes[1] == shapes[2]:
            return "periodic"
        n = (shapes[0][0] - 1, shapes[1][1] - 1, shapes[2][2] - 1)
        if all(face_shape == tuple(m + (a == b) for b, m in enumerate(n))
               for a, face_shape in enumerate(shapes)):
            return "wall"
    raise ValueError(f"a velocity must be three face arrays of MAC shapes, got shapes {shapes}")


def _as_faces(u, name: str, shapes=None) -> tuple:
    """``u`` as a tuple of three float64 arrays, checking the shapes."""
    try:
        comps = list(u)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of three face arrays") from None
    if len(comps) != 3:
        raise ValueError(f"{name} must have three components (u_x, u_y, u_z), got {len(comps)}")
    out = []
    for a, c in enumerate(comps):
        c = np.asarray(c, dtype=np.float64)
        if shapes is not None and c.shape != tuple(shapes[a]):
            raise ValueError(
                f"{name}[{a}] ({'xyz'[a]} component) must have shape {tuple(shapes[a])}, got {c.shape}")
        out.append(c)
    return tuple(out)


def _sl(axis: int, s) -> tuple:
    index = [slice(None)] * 3
    index[axis] = s
    return tuple(index)


_INNER = slice(1, -1)


# =============================================================================
# Discrete operators (NumPy reference implementations; also used by the periodic path)
# =============================================================================
def faces_to_centers(u, boundary: str | None = None, box: tuple | None = None) -> np.ndarray:
    """Cell-centred velocity, shape ``(3, nx, ny, nz)``: the average of each cell's two faces.

    This is the velocity the WENO transport of φ uses (paper §3.1). ``boundary`` is inferred
    from the face shapes when not given. ``box``: three slices ``slice(lo, hi)`` of the cells
    (explicit bounds); only those cells are averaged and the result has the box's shape.
    """
    boundary = _boundary_from_faces(u) if boundary is None else _check_boundary(boundary)
    u = _as_faces(u, "u")
    if _boundary_from_faces(u) != boundary:
        raise ValueError(f"u has face shapes {[c.shape for c in u]}, not those of boundary={boundary!r}")
    if boundary == "wall":
        shape = (u[1].shape[0], u[0].shape[1], u[0].shape[2])
    else:
        shape = u[0].shape
    if box is None:
        box = tuple(slice(0, n) for n in shape)
    else:
        box = tuple(box)
        if len(box) != 3 or any(not isinstance(b, slice) or b.start is None or b.stop is None
                                or not 0 <= b.start < b.stop <= n for b, n in zip(box, shape)):
            raise ValueError(f"box must be three slices slice(lo, hi) within the cells {shape}, got {box!r}")
    out = np.empty((3,) + tuple(b.stop - b.start for b in box))
    for a in range(3):
        lo, hi = box[a].start, box[a].stop
        if boundary == "wall":
            left = u[a][box[:a] + (slice(lo, hi),) + box[a + 1:]]
            right = u[a][box[:a] + (slice(lo + 1, hi + 1),) + box[a + 1:]]
            np.add(right, left, out=out[a])
        else:
            np.add(u[a][box], np.roll(u[a], -1, axis=a)[box], out=out[a])
        out[a] *= 0.5
    return out


def centers_to_faces(f, boundary: str = "wall") -> tuple:
    """Face arrays from a cell-centred vector field ``f`` of shape ``(3, nx, ny, nz)``.

    Each interior face gets the average of its two cells (how the cell-centred membrane
    force density is put on the faces). With walls, the wall faces get 0 (they carry no
    unknown). Periodic: face ``i`` gets ``(f[i-1] + f[i]) / 2``.
    """
    _check_boundary(boundary)
    f = np.asarray(f, dtype=np.float64)
    if f.ndim != 4 or f.shape[0] != 3:
        raise ValueError(f"f must have shape (3, nx, ny, nz), got {f.shape}")
    shape = f.shape[1:]
    out = []
    for a in range(3):
        if boundary == "wall":
            fa = np.zeros(tuple(n + (a == b) for b, n in enumerate(shape)))
            np.add(f[a][_sl(a, slice(1, None))], f[a][_sl(a, slice(None, -1))], out=fa[_sl(a, _INNER)])
            fa[_sl(a, _INNER)] *= 0.5
        else:
            fa = 0.5 * (f[a] + np.roll(f[a], 1, axis=a))
        out.append(fa)
    return tuple(out)


def divergence(u, grid: Grid, boundary: str | None = None) -> np.ndarray:
    """MAC divergence ``Σ_a (u_a[i+1] − u_a[i]) / h_a`` at the cell centres, shape ``grid.shape``.

    With walls the wall-face values of ``u`` are used as given (they are 0 for a velocity
    of this module).
    """
    _check_grid(grid)
    boundary = _boundary_from_faces(u) if boundary is None else _check_boundary(boundary)
    u = _as_faces(u, "u", face_shapes(grid, boundary))
    out = np.zeros(grid.shape)
    for a in range(3):
        ih = 1.0 / grid.spacing[a]
        if boundary == "wall":
            d = np.diff(u[a], axis=a)
        else:
            d = np.roll(u[a], -1, axis=a) - u[a]
        out += ih * d
    return out


def gradient_to_faces(p, grid: Grid, boundary: str = "wall") -> tuple:
    """MAC gradient ``G p``: ``(p[i] − p[i−1]) / h_a`` on the faces normal to each axis.

    With walls the wall faces get 0 (homogeneous Neumann), so ``divergence(G p) = L p`` is
    the Neumann Laplacian. Periodic: face ``i`` gets ``(p[i] − p[i−1]) / h`` with wrap-around.
    """
    _check_grid(grid)
    _check_boundary(boundary)
    p = np.asarray(p, dtype=np.float64)
    if p.shape != tuple(grid.shape):
        raise ValueError(f"p must have shape {grid.shape}, got {p.shape}")
    out = []
    for a, shape in enumerate(face_shapes(grid, boundary)):
        ih = 1.0 / grid.spacing[a]
        if boundary == "wall":
            g = np.zeros(shape)
            g[_sl(a, _INNER)] = ih * np.diff(p, axis=a)
        else:
            g = ih * (p - np.roll(p, 1, axis=a))
        out.append(g)
    return tuple(out)


def weighted_gradient_to_faces(q, p, grid: Grid, boundary: str = "wall") -> tuple:
    """``q̄ G p`` on the faces: the MAC gradient of :func:`gradient_to_faces` times the average
    q̄ = (q[i] + q[i−1])/2 of the cell-centred weight ``q`` over the face's two cells (wall faces
    0 with walls; wrap-around when periodic). For a constant q it is G(q p), a discrete gradient
    that the projection takes up entirely (no flow): the balanced-force form of a normal force
    q ∇H (``Params.force_balance = "faces"``). ``q``, ``p``: shape ``grid.shape``."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape != tuple(grid.shape):
        raise ValueError(f"q must have shape {grid.shape}, got {q.shape}")
    out = []
    for a, g in enumerate(gradient_to_faces(p, grid, boundary)):
        if boundary == "wall":
            g[_sl(a, _INNER)] *= 0.5 * (q[_sl(a, slice(1, None))] + q[_sl(a, slice(None, -1))])
        else:
            g *= 0.5 * (q + np.roll(q, 1, axis=a))
        out.append(g)
    return tuple(out)


def laplacian(p, grid: Grid, boundary: str = "wall") -> np.ndarray:
    """7-point Laplacian ``L p = D G p`` of a cell-centred field (Neumann walls or periodic)."""
    return divergence(gradient_to_faces(p, grid, boundary), grid, boundary)


def vector_laplacian(u, grid: Grid, boundary: str | None = None) -> tuple:
    """``Δ_h u`` per face component (see module docstring); wall faces of the result are 0.

    Walls: along the component's own axis the wall faces count as 0 (whatever ``u`` holds
    there); along the tangential axes a ghost ``−u`` beyond the wall gives a zero wall value.
    """
    _check_grid(grid)
    boundary = _boundary_from_faces(u) if boundary is None else _check_boundary(boundary)
    u = _as_faces(u, "u", face_shapes(grid, boundary))
    out = []
    for a in range(3):
        if boundary == "periodic":
            lap = np.zeros(u[a].shape)
            for b in range(3):
                lap += (np.roll(u[a], 1, b) - 2.0 * u[a] + np.roll(u[a], -1, b)) / grid.spacing[b] ** 2
            out.append(lap)
            continue
        v = u[a].copy()
        v[_sl(a, 0)] = 0.0
        v[_sl(a, -1)] = 0.0
        lap = np.zeros(v.shape)
        lap[_sl(a, _INNER)] = np.diff(v, n=2, axis=a) / grid.spacing[a] ** 2
        for b in range(3):
            if b == a:
                continue
            lo, hi = -v[_sl(b, slice(0, 1))], -v[_sl(b, slice(-1, None))]
            pad = np.concatenate([lo, v, hi], axis=b)
            lap += np.diff(pad, n=2, axis=b) / grid.spacing[b] ** 2
        lap[_sl(a, 0)] = 0.0
        lap[_sl(a, -1)] = 0.0
        out.append(lap)
    return tuple(out)


def convection(u, grid: Grid, boundary: str | None = None) -> tuple:
    """``N(u) = ∇·(u ⊗ u)`` on the faces, MAC divergence form (see module docstring).

    Returns three face arrays (wall faces 0). Multiply by ``Re`` for the term of §3.1.
    """
    _check_grid(grid)
    boundary = _boundary_from_faces(u) if boundary is None else _check_boundary(boundary)
    u = _as_faces(u, "u", face_shapes(grid, boundary))
    h = grid.spacing
    periodic = boundary == "periodic"
    if not periodic:  # the wall faces carry 0 whatever the input holds
        u = tuple(c.copy() for c in u)
        for a in range(3):
            u[a][_sl(a, 0)] = 0.0
            u[a][_sl(a, -1)] = 0.0
    out = [np.zeros(c.shape) for c in u]
    cen = faces_to_centers(u, boundary)
    for a in range(3):
        c2 = cen[a] * cen[a]
        if periodic:
            out[a] += (c2 - np.roll(c2, 1, axis=a)) / h[a]
        else:
            out[a][_sl(a, _INNER)] += np.diff(c2, axis=a) / h[a]
    for a in range(3):
        for b in range(a + 1, 3):
            if periodic:
                # edge (face i along a, face j along b): mean of u_a along b times mean of u_b along a
                e = 0.25 * (np.roll(u[a], 1, b) + u[a]) * (np.roll(u[b], 1, a) + u[b])
                out[a] += (np.roll(e, -1, b) - e) / h[b]
                out[b] += (np.roll(e, -1, a) - e) / h[a]
                continue
            # interior edges only: on a wall edge one factor is a wall-normal velocity = 0
            ua = 0.5 * (u[a][_sl(b, slice(1, None))] + u[a][_sl(b, slice(None, -1))])
            ub = 0.5 * (u[b][_sl(a, slice(1, None))] + u[b][_sl(a, slice(None, -1))])
            e_shape = list(grid.shape)
            e_shape[a] += 1
            e_shape[b] += 1
            e = np.zeros(e_shape)
            inner = [slice(None)] * 3
            inner[a] = _INNER
            inner[b] = _INNER
            inner = tuple(inner)
            e[inner] = ua[_sl(a, _INNER)] * ub[_sl(b, _INNER)]
            out[a] += np.diff(e, axis=b) / h[b]
            out[b] += np.diff(e, axis=a) / h[a]
    if not periodic:
        for a in range(3):
            out[a][_sl(a, 0)] = 0.0
            out[a][_sl(a, -1)] = 0.0
    return tuple(out)


# =============================================================================
# Numba kernels of the walled step (buffers have zero wall faces)
# =============================================================================
@njit(parallel=True, cache=True, error_model="numpy")
def _scale_sep(a, lx, ly, lz, alpha, factor, o0, o1, o2):
    """``a[o0+i, o1+j, o2+k] *= factor / (alpha + lx[i] + ly[j] + lz[k])``.

    ``a`` is real or complex (a transformed field), the ``l*`` the 1-D eigenvalues of ``−D²``
    along each axis in transform order (their lengths give the extent), ``factor`` folds in
    the FFTW normalisation. The offsets let a face buffer be scaled on its interior while
    passed whole (C-contiguous, so the inner loop vectorises; a strided view does not).
    No branch and ``error_model="numpy"`` (no zero-division check) keep it vectorised: a
    zero denominator (the Poisson zero mode) gives inf/nan, which the caller overwrites.
    """
    for i in prange(lx.size):
        for j in range(ly.size):
            base = alpha + lx[i] + ly[j]
            for k in range(lz.size):
                a[o0 + i, o1 + j, o2 + k] *= factor / (base + lz[k])


@njit(parallel=True, cache=True, error_model="numpy")
def _scale_sep_stabilised(a, lx, ly, lz, alpha, c5, c3, k3, k1, factor, o0, o1, o2):
    """``a[...] *= factor / (alpha + λ + λ (c5 (λ^{3/2} − k3)₊ + c3 (λ^{1/2} − k1)₊))`` with
    ``λ = lx[i] + ly[j] + lz[k]``: :func:`_scale_sep` with the stabilising multiplier of
    :class:`FluidSolver` (``c5``, ``c3`` already multiplied by dt; ``k3`` = k_b³ and ``k1`` = k_s
    the cuts of the scale-selective symbol, already divided by dt; ``k3 = k1 = 0``: the
    isotropic symbol ``λ^{3/2} (c3 + c5 λ)``)."""
    for i in prange(lx.size):
        for j in range(ly.size):
            base = lx[i] + ly[j]
            for k in range(lz.size):
                lam = base + lz[k]
                root = np.sqrt(lam)
                damp = c5 * max(lam * root - k3, 0.0) + c3 * max(root - k1, 0.0)
                a[o0 + i, o1 + j, o2 + k] *= factor / (alpha + lam + lam * damp)


@njit(parallel=True, cache=True, error_model="numpy")
def _mul_sep(a, s, o0, o1, o2):
    """``a[o0+i, o1+j, o2+k] *= s[i, j, k]``: a transformed buffer times its cached multiplier
    (:meth:`FluidSolver._symbol`, the 1/symbol that :func:`_scale_sep` or
    :func:`_scale_sep_stabilised` computes point by point; bit-identical to them)."""
    ni, nj, nk = s.shape
    for i in prange(ni):
        for j in range(nj):
            for k in range(nk):
                a[o0 + i, o1 + j, o2 + k] *= s[i, j, k]


@njit(cache=True, inline="always")
def _sq_avg(a, b):
    """``((a + b) / 2)²``: the squared cell-centre average of a face component (``a``, ``b`` its
    two faces; 0.0 for a wall face)."""
    c = 0.5 * (a + b)
    return c * c


@njit(cache=True, inline="always")
def _edge(a, b, c, d):
    """``ū_a ū_b`` on an edge: ``(a + b)/2`` (u_a averaged along b) times ``(c + d)/2`` (u_b
    averaged along a), as ``0.25 (a + b) (c + d)``."""
    return 0.25 * (a + b) * (c + d)


@njit(parallel=True, cache=True)
def _rhs_wall(ux, uy, uz, fcen, fx, fy, fz, centred, p, alpha, re_conv, ihx, ihy, ihz, bx, by, bz):
    """Interior faces of ``b = α u + f − G p − re_conv · N(u)`` (wall faces of ``b`` untouched).

    ``u`` face arrays whose wall values are ignored (read as 0); the force either cell-centred
    (``fcen``, (3, nx, ny, nz), averaged to the faces) when ``centred`` or on the faces
    (``fx, fy, fz``). ``N`` is the divergence-form MAC convection of :func:`convection`: at each
    face the difference of the squared centre averages ``ū_a²`` (:func:`_sq_avg`) of the two
    cells along its axis and of the edge products ``ū_a ū_b`` (:func:`_edge`) of its four edges,
    the products formed where they are used (each twice, by the two faces that share it) instead
    of stored in six scratch arrays and read back: one pass over the velocity, without 25 MB of
    scratch traffic at 64³. On a wall edge (one factor a wall-normal velocity) the product is 0,
    and a wall face in a centre average is 0.0. The result is the point-by-point evaluation's
    bit for bit (the same products and sums in the same order; ``tests/numerics/test_fluid.py``
    compares it with the kernel that stored the products).
    """
    nx, ny, nz = p.shape
    conv = re_conv != 0.0
    # ---------------------------------------------------------------- x faces
    for i in prange(1, nx):
        for j in range(ny):
            for k in range(nz):
                n = 0.0
                if conv:
                    cp = _sq_avg(ux[i, j, k], ux[i + 1, j, k] if i + 1 < nx else 0.0)
                    cm = _sq_avg(ux[i - 1, j, k] if i > 1 else 0.0, ux[i, j, k])
                    yp = (_edge(ux[i, j, k], ux[i, j + 1, k], uy[i - 1, j + 1, k], uy[i, j + 1, k])
                          if j + 1 < ny else 0.0)
                    ym = _edge(ux[i, j - 1, k], ux[i, j, k], uy[i - 1, j, k], uy[i, j, k]) if j > 0 else 0.0
                    zp = (_edge(ux[i, j, k], ux[i, j, k + 1], uz[i - 1, j, k + 1], uz[i, j, k + 1])
                          if k + 1 < nz else 0.0)
                    zm = _edge(ux[i, j, k - 1], ux[i, j, k], uz[i - 1, j, k], uz[i, j, k]) if k > 0 else 0.0
                    n = (cp - cm) * ihx
                    n += (yp - ym) * ihy
                    n += (zp - zm) * ihz
                if centred:
                    f = 0.5 * (fcen[0, i - 1, j, k] + fcen[0, i, j, k])
                else:
                    f = fx[i, j, k]
                bx[i, j, k] = alpha * ux[i, j, k] + f - (p[i, j, k] - p[i - 1, j, k]) * ihx - re_conv * n
    # ---------------------------------------------------------------- y faces
    for i in prange(nx):
        for j in range(1, ny):
            for k in range(nz):
                n = 0.0
                if conv:
                    cp = _sq_avg(uy[i, j, k], uy[i, j + 1, k] if j + 1 < ny else 0.0)
                    cm = _sq_avg(uy[i, j - 1, k] if j > 1 else 0.0, uy[i, j, k])
                    xp = (_edge(ux[i + 1, j - 1, k], ux[i + 1, j, k], uy[i, j, k], uy[i + 1, j, k])
                          if i + 1 < nx else 0.0)
                    xm = _edge(ux[i, j - 1, k], ux[i, j, k], uy[i - 1, j, k], uy[i, j, k]) if i > 0 else 0.0
                    zp = (_edge(uy[i, j, k], uy[i, j, k + 1], uz[i, j - 1, k + 1], uz[i, j, k + 1])
                          if k + 1 < nz else 0.0)
                    zm = _edge(uy[i, j, k - 1], uy[i, j, k], uz[i, j - 1, k], uz[i, j, k]) if k > 0 else 0.0
                    n = (cp - cm) * ihy
                    n += (xp - xm) * ihx
                    n += (zp - zm) * ihz
                if centred:
                    f = 0.5 * (fcen[1, i, j - 1, k] + fcen[1, i, j, k])
                else:
                    f = fy[i, j, k]
                by[i, j, k] = alpha * uy[i, j, k] + f - (p[i, j, k] - p[i, j - 1, k]) * ihy - re_conv * n
    # ---------------------------------------------------------------- z faces
    for i in prange(nx):
        for j in range(ny):
            for k in range(1, nz):
                n = 0.0
                if conv:
                    cp = _sq_avg(uz[i, j, k], uz[i, j, k + 1] if k + 1 < nz else 0.0)
                    cm = _sq_avg(uz[i, j, k - 1] if k > 1 else 0.0, uz[i, j, k])
                    xp = (_edge(ux[i + 1, j, k - 1], ux[i + 1, j, k], uz[i, j, k], uz[i + 1, j, k])
                          if i + 1 < nx else 0.0)
                    xm = _edge(ux[i, j, k - 1], ux[i, j, k], uz[i - 1, j, k], uz[i, j, k]) if i > 0 else 0.0
                    yp = (_edge(uy[i, j + 1, k - 1], uy[i, j + 1, k], uz[i, j, k], uz[i, j + 1, k])
                          if j + 1 < ny else 0.0)
                    ym = _edge(uy[i, j, k - 1], uy[i, j, k], uz[i, j - 1, k], uz[i, j, k]) if j > 0 else 0.0
                    n = (cp - cm) * ihz
                    n += (xp - xm) * ihx
                    n += (yp - ym) * ihy
                if centred:
                    f = 0.5 * (fcen[2, i, j, k - 1] + fcen[2, i, j, k])
                else:
                    f = fz[i, j, k]
                bz[i, j, k] = alpha * uz[i, j, k] + f - (p[i, j, k] - p[i, j, k - 1]) * ihz - re_conv * n


@njit(cache=True, inline="always")
def _cell_div(wx, wy, wz, ihx, ihy, ihz, i, j, k):
    """The MAC divergence ``Σ_a (w_a[i+1] − w_a[i]) / h_a`` of cell ``(i, j, k)`` (walls: face arrays)."""
    return ((wx[i + 1, j, k] - wx[i, j, k]) * ihx
            + (wy[i, j + 1, k] - wy[i, j, k]) * ihy
            + (wz[i, j, k + 1] - wz[i, j, k]) * ihz)


@njit(parallel=True, cache=True)
def _div_wall(wx, wy, wz, ihx, ihy, ihz, rot, p, d, p_new):
    """``d = D w`` (w with zero wall faces) and ``p_new = p − rot · d``."""
    nx, ny, nz = d.shape
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                v = _cell_div(wx, wy, wz, ihx, ihy, ihz, i, j, k)
                d[i, j, k] = v
                p_new[i, j, k] = p[i, j, k] - rot * v


@njit(parallel=True, cache=True)
def _correct_wall(wx, wy, wz, psi, ihx, ihy, ihz, alpha, ox, oy, oz, p_new):
    """``o = w − G ψ`` on the interior faces (0 on the walls) and ``p_new += α ψ``."""
    nx, ny, nz = psi.shape
    for i in prange(nx + 1):
        for j in range(ny):
            for k in range(nz):
                if i == 0 or i == nx:
                    ox[i, j, k] = 0.0
                else:
                    ox[i, j, k] = wx[i, j, k] - (psi[i, j, k] - psi[i - 1, j, k]) * ihx
    for i in prange(nx):
        for j in range(ny + 1):
            for k in range(nz):
                if j == 0 or j == ny:
                    oy[i, j, k] = 0.0
                else:
                    oy[i, j, k] = wy[i, j, k] - (psi[i, j, k] - psi[i, j - 1, k]) * ihy
        for j in range(ny):
            oz[i, j, 0] = 0.0
            oz[i, j, nz] = 0.0
            for k in range(1, nz):
                oz[i, j, k] = wz[i, j, k] - (psi[i, j, k] - psi[i, j, k - 1]) * ihz
            for k in range(nz):
                p_new[i, j, k] += alpha * psi[i, j, k]


@njit(cache=True)
def _velocity_summary_wall(ux, uy, uz, ihx, ihy, ihz):
    """``(Σ u², max |u|, max |D u|)`` over the three face arrays (wall faces read as given)."""
    nx, ny, nz = ux.shape[0] - 1, uy.shape[1] - 1, uz.shape[2] - 1
    sq = 0.0
    top = 0.0
    for c in (ux, uy, uz):
        flat = c.ravel()
        for m in range(flat.size):
            v = flat[m]
            sq += v * v
            top = max(top, abs(v))
    div = 0.0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                div = max(div, abs(_cell_div(ux, uy, uz, ihx, ihy, ihz, i, j, k)))
    return sq, top, div


@njit(cache=True)
def _subtract_scaled(a, b, y):
    """``a −= y b`` in place over two flat arrays."""
    for m in range(a.size):
        a[m] = a[m] - y * b[m]


#: All bits of a float64 but its sign, as an int64 (``bits & _ABS_BITS`` are the bits of |x|)
_ABS_BITS = np.int64(0x7FFFFFFFFFFFFFFF)
#: The bits of +inf: the bits of |x| exceed them exactly when x is NaN
_INF_BITS = np.int64(0x7FF0000000000000)


@njit(cache=True)
def _max_abs_bits(bits):
    """``max |x|`` over a flat float64 array given as its int64 view ``bits`` (NaN if any entry
    is NaN). For non-negative doubles the order of their bit patterns, read as integers, is the
    order of the values (NaN's above +inf's), so the maximum is taken over integers: a reduction
    that the compiler vectorises, unlike a float ``max`` chain (whose NaN rules keep it scalar).
    Exact: the result is one of the entries."""
    top = np.int64(0)
    for m in range(bits.size):
        x = bits[m] & _ABS_BITS
        top = x if x > top else top
    if top > _INF_BITS:
        return np.nan
    out = np.empty(1, dtype=np.int64)
    out[0] = top
    return out.view(np.float64)[0]


def subtract_scaled(u, w, y: float) -> float:
    """``u_a −= y w_a`` in place for every array of the sequence ``u`` (the three faces of a
    velocity, or one pressure) with ``w`` of the same shapes, without a temporary; returns
    ``max |u|`` after the update (NaN if any entry is NaN), taken by a second pass over each
    updated array while it is still in cache (:func:`_max_abs_bits`). The rank-one
    correction of the implicit area constraint (:mod:`vesiflow.model.stepping`); equal bit for
    bit to NumPy's ``u_a -= y * w_a``."""
    top = 0.0
    for ua, wa in zip(u, w):
        if ua.shape != wa.shape or not ua.flags.c_contiguous or ua.dtype != np.float64:
            raise ValueError(f"subtract_scaled needs C-contiguous float64 arrays of equal shapes, got "
                             f"{ua.shape} {ua.dtype} and {wa.shape}")
        flat = ua.reshape(-1)
        _subtract_scaled(flat, np.ascontiguousarray(wa, dtype=np.float64).reshape(-1), float(y))
        m = _max_abs_bits(flat.view(np.int64))
        top = top if top != top else (m if m != m else max(top, m))   # NaN sticks
    return float(top)


def velocity_summary(u, grid: Grid, boundary: str | None = None) -> tuple[float, float, float]:
    """``(Σ_faces u², max |u|, max |divergence(u)|)`` of a velocity in one pass (a diagnostics
    row's kinetic energy is ``Re/2 · Σ u² · cell volume``); with walls one Numba kernel, equal to
    the NumPy expressions up to the order of the summation."""
    _check_grid(grid)
    boundary = _boundary_from_faces(u) if boundary is None else _check_boundary(boundary)
    u = _as_faces(u, "u", face_shapes(grid, boundary))
    if boundary == "wall":
        ih = tuple(1.0 / h for h in grid.spacing)
        sq, top, div = _velocity_summary_wall(*(np.ascontiguousarray(c) for c in u), *ih)
        return float(sq), float(top), float(div)
    return (float(sum(np.sum(c * c) for c in u)), float(max(np.abs(c).max() for c in u)),
            float(np.abs(divergence(u, grid, boundary)).max()))


# =============================================================================
# The solver
# =============================================================================
class _Timer:
    """Accumulates ``perf_counter`` intervals into a dict (or does nothing)."""

    __slots__ = ("d", "t")

    def __init__(self, d):
        self.d = d
        self.t = time.perf_counter() if d is not None else 0.0

    def lap(self, name):
        if self.d is not None:
            t = time.perf_counter()
            self.d[name] = self.d.get(name, 0.0) + (t - self.t)
            self.t = t


class FluidSolver:
    """Projection solver for the dimensionless Navier–Stokes equations of paper §3.1.

    Parameters
    ----------
    grid : Grid
    Re : float
        Reynolds number, finite and > 0 (the paper uses 0.01).
    boundary : {"wall", "periodic"}
        ``"wall"``: zero velocity on the six walls of the box (the paper); ``"periodic"``:
        periodic in every direction (comparison and tests). Sets the face-array shapes,
        see :func:`face_shapes`.
    threads : int, optional
        Threads of the FFTW plans and of this solver's Numba kernels (capped by
        ``NUMBA_NUM_THREADS``; the caller's Numba setting is restored after each call);
        default: the cores this process may use. Idle OpenMP threads must not spin
        (``OMP_WAIT_POLICY=PASSIVE``, set on import unless already set; see
        :mod:`vesiflow.numerics._r2r`).
    rotational : bool
        Rotational pressure correction (default) or the standard incremental one.
    convection : bool
        Include the explicit ``Re N(u)`` term (default); ``False`` gives unsteady Stokes.
    stabiliser : (s5, s3)
        Coefficients of the implicit stabilising term ``dt (s5 (−Δ_h)^{5/2} + s3 (−Δ_h)^{3/2})
        uⁿ⁺¹`` added to the left of the momentum equation (the semi-implicit membrane scheme
        of :mod:`vesiflow.model.stepping`). The fractional powers are taken mode by mode in the
        Helmholtz transforms (same eigenvalues as ``−Δ_h``), so it costs nothing. It vanishes
        with the velocity, so steady states are unchanged. Default ``(0, 0)``: the paper's
        scheme, bit for bit.
    stabiliser_cut : (Cb, Cs)
        Cuts of the scale-selective symbol: the term becomes ``dt (s5 λ (λ^{3/2} − k_b³)₊ +
        s3 λ (λ^{1/2} − k_s)₊) uⁿ⁺¹`` per mode of eigenvalue λ of ``−Δ_h`` with ``k_b³ = Cb/dt``
        and ``k_s = Cs/dt``: no damping below the wavenumbers at which the explicit step is
        stable, the isotropic symbol's growth above them
        (:func:`vesiflow.model.stepping.stabiliser_cut`). Default ``(0, 0)``: the
        isotropic symbol ``dt (s5 λ^{5/2} + s3 λ^{3/2})``.
    planner_effort : str
        FFTW planner flag, one of ``FFTW_ESTIMATE``, ``FFTW_MEASURE`` (default),
        ``FFTW_PATIENT``, ``FFTW_EXHAUSTIVE``.
    wisdom_file : None, bool or path
        Where FFTW wisdom is kept across processes: ``None`` → ``$VESIFLOW_FFTW_WISDOM`` if
        set, else in memory only; ``True`` → ``$VESIFLOW_FFTW_WISDOM`` if set, else a file in
        the user cache directory (what :func:`vesiflow.runs.simulate.simulate` passes by
        default); ``False`` → memory only; a path → that file. Within a process FFTW always
        reuses its wisdom.
    dst1 : {"auto", "rfft", "fftw"}
        With walls, how the DST-I of each velocity component along its own axis is taken:
        ``"rfft"`` by a real DFT of ``n`` points with O(n) pre- and post-processing
        (:mod:`vesiflow.numerics._dst1`; FFTW's ``r2c`` has SIMD codelets, its ``RODFT00`` has
        none and works on the ``2 n``-point odd extension), the DST-II pair over the tangential
        axes by FFTW; u_x and u_y by the kernels' plane loops, u_z, whose own axis is the
        arrays' innermost, by their line loops (:mod:`vesiflow.numerics._dst1`, "Layouts");
        ``"fftw"``: one FFTW 3-D r2r plan per component and direction (the path before);
        ``"auto"`` (default): ``"rfft"`` along axes of at least :data:`DST1_MIN_CELLS` cells,
        ``"fftw"`` along shorter ones. The same velocity to round-off whichever
        (``tests/numerics/test_fluid.py``).

    Attributes
    ----------
    pressure : ndarray, shape ``grid.shape``
        The pressure of the last step (zero initially), the ``pⁿ`` of the next
        :meth:`step` unless one is passed.
    plans : dict
        The :class:`pyfftw.FFTW` objects, made once here and never re-planned.
    Re, rotational, convection
        May be changed between steps (nothing cached depends on them; ``Re`` is checked).
    """

    def __init__(self, grid: Grid, Re: float = 0.01, boundary: str = "wall", threads: int | None = None,
                 *, rotational: bool = True, convection: bool = True, stabiliser=(0.0, 0.0),
                 stabiliser_cut=(0.0, 0.0),
                 planner_effort: str = "FFTW_MEASURE", wisdom_file=None, dst1: str = "auto"):
        self.grid = _check_grid(grid)
        self.stabiliser = stabiliser
        self.stabiliser_cut = stabiliser_cut
        self.Re = Re
        self.boundary = _check_boundary(boundary)
        if threads is None:
            threads = _r2r.default_threads()
        try:
            ok = not isinstance(threads, bool) and float(threads).is_integer() and int(threads) >= 1
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        self.threads = int(threads)
        if planner_effort not in _r2r.PLANNER_EFFORTS:
            raise ValueError(f"planner_effort must be one of {_r2r.PLANNER_EFFORTS}, got {planner_effort!r}")
        self.planner_effort = planner_effort
        if dst1 not in DST1_METHODS:
            raise ValueError(f"dst1 must be one of {DST1_METHODS}, got {dst1!r}")
        self.dst1 = dst1
        #: per component: its DST-I by a real DFT of n points (True) or by FFTW's 3-D r2r plan
        self._rfft_axes = tuple(dst1 == "rfft" or (dst1 == "auto" and grid.shape[a] >= DST1_MIN_CELLS)
                                for a in range(3))
        self.rotational = bool(rotational)
        self.convection = bool(convection)
        self.shape = tuple(grid.shape)
        self.face_shapes = face_shapes(grid, boundary)
        self._ih = tuple(1.0 / h for h in grid.spacing)
        self._wisdom_path = _r2r.resolve_wisdom_file(wisdom_file)
        self.pressure = np.zeros(self.shape)
        self.plans: dict = {}
        self._symbols: dict = {}
        n_before = _r2r.plan_count()
        _r2r.load_wisdom(self._wisdom_path)
        if boundary == "wall":
            self._setup_wall()
        else:
            self._setup_periodic()
        if _r2r.plan_count() > n_before:
            _r2r.save_wisdom(self._wisdom_path)

    @property
    def stabiliser(self) -> tuple:
        """``(s5, s3)`` of the stabilising term (see the class docstring), both finite, ≥ 0."""
        return self._stabiliser

    @stabiliser.setter
    def stabiliser(self, value) -> None:
        try:
            s5, s3 = value
        except (TypeError, ValueError):
            raise ValueError(f"stabiliser must be a pair (s5, s3) of numbers >= 0, got {value!r}") from None
        self._stabiliser = (nonnegative_finite("stabiliser[0] (s5)", s5), nonnegative_finite("stabiliser[1] (s3)", s3))

    @property
    def stabiliser_cut(self) -> tuple:
        """``(Cb, Cs)`` of the scale-selective stabiliser (see the class docstring), both finite,
        ≥ 0; ``(0, 0)``: the isotropic symbol."""
        return self._stabiliser_cut

    @stabiliser_cut.setter
    def stabiliser_cut(self, value) -> None:
        try:
            cb, cs = value
        except (TypeError, ValueError):
            raise ValueError(f"stabiliser_cut must be a pair (Cb, Cs) of numbers >= 0, got {value!r}") from None
        self._stabiliser_cut = (nonnegative_finite("stabiliser_cut[0] (Cb)", cb),
                                nonnegative_finite("stabiliser_cut[1] (Cs)", cs))

    @property
    def Re(self) -> float:
        """Reynolds number of §3.1 (finite, > 0)."""
        return self._Re

    @Re.setter
    def Re(self, value) -> None:
        self._Re = positive_finite("Re", value)

    # ------------------------------------------------------------------ setup
    def _plan(self, name, inp, out, axes, direction):
        self.plans[name] = _r2r.plan(inp, out, axes, direction, threads=self.threads,
                                     effort=self.planner_effort)
        return self.plans[name]

    def _setup_wall(self):
        nx, ny, nz = self.shape
        h = self.grid.spacing
        n = self.shape
        # per component a: full face buffer (zero walls), interior view, 1-D eigenvalues
        self._buf = []
        self._view = []
        self._eig = []
        self._rfft = {}
        pool = {}
        dst1_work = []
        for a, shape in enumerate(self.face_shapes):
            buf = pyfftw.empty_aligned(shape, dtype=np.float64)
            view = buf[_sl(a, _INNER)]
            if not self._rfft_axes[a]:
                fwd = ["FFTW_RODFT00" if b == a else "FFTW_RODFT10" for b in range(3)]
                inv = ["FFTW_RODFT00" if b == a else "FFTW_RODFT01" for b in range(3)]
                self._plan(f"helmholtz_fwd_{'xyz'[a]}", view, view, (0, 1, 2), fwd)
                self._plan(f"helmholtz_inv_{'xyz'[a]}", view, view, (0, 1, 2), inv)
                dst1_work.append(None)
            else:
                # the DST-II pair over the two tangential axes by FFTW, the DST-I along the
                # component's own axis by a real DFT of n points (vesiflow.numerics._dst1): u_x
                # and u_y as planes, u_z (its own axis the innermost) as lines. The r2c plan is
                # shared by the components whose work arrays have one shape, and the memory of
                # the work arrays by those whose arrays have one size (one set on a cube, the
                # components being solved one after the other)
                tang = tuple(b for b in range(3) if b != a)
                self._plan(f"helmholtz_fwd_{'xyz'[a]}", view, view, tang, ["FFTW_RODFT10"] * 2)
                self._plan(f"helmholtz_inv_{'xyz'[a]}", view, view, tang, ["FFTW_RODFT01"] * 2)
                lines = a == 2
                rshape, cshape = _dst1.work_shapes(shape, a, lines)
                if rshape not in self._rfft:
                    sizes = (math.prod(rshape), math.prod(cshape))
                    if sizes not in pool:
                        pool[sizes] = (pyfftw.empty_aligned(sizes[0], dtype=np.float64),
                                       pyfftw.empty_aligned(sizes[1], dtype=np.complex128))
                    r, c = pool[sizes][0].reshape(rshape), pool[sizes][1].reshape(cshape)
                    key = f"dst1_r2c_{len(self._rfft)}"
                    self._rfft[rshape] = (r, c, self._plan(key, r, c, (1,), "FFTW_FORWARD"))
                    r[...] = 0.0
                dst1_work.append((_dst1.transform_view(buf, a, lines), *self._rfft[rshape],
                                  _dst1.weights(n[a])))
            buf[...] = 0.0
            self._buf.append(buf)
            self._view.append(view)
            self._eig.append(tuple(
                _r2r.eig_dst1(n[b], h[b]) if b == a else _r2r.eig_dst2(n[b], h[b]) for b in range(3)))
        self._offsets = tuple(tuple(int(b == a) for b in range(3)) for a in range(3))
        #: per component on the real-DFT path: the buffer's DST-I view (planes, 3-D, or lines,
        #: 2-D: vesiflow.numerics._dst1), the r2c buffers and plan,
        #: the weights (None for a component on FFTW's 3-D plan)
        self._dst1_work = tuple(dst1_work)
        self._pbuf = pyfftw.empty_aligned(self.shape, dtype=np.float64)
        self._plan("poisson_fwd", self._pbuf, self._pbuf, (0, 1, 2), ["FFTW_REDFT10"] * 3)
        self._plan("poisson_inv", self._pbuf, self._pbuf, (0, 1, 2), ["FFTW_REDFT01"] * 3)
        self._pbuf[...] = 0.0
        self._peig = tuple(_r2r.eig_dct2(n[b], h[b]) for b in range(3))
        #: FFTW normalisation: 2n per axis for every r2r pair used here
        self._norm = 8.0 * nx * ny * nz

    def _setup_periodic(self):
        nx, ny, nz = self.shape
        h = self.grid.spacing
        half = (nx, ny, nz // 2 + 1)
        self._vbuf = pyfftw.empty_aligned((3,) + self.shape, dtype=np.float64)
        self._vhat = pyfftw.empty_aligned((3,) + half, dtype=np.complex128)
        self._plan("helmholtz_fwd", self._vbuf, self._vhat, (1, 2, 3), "FFTW_FORWARD")
        self._plan("helmholtz_inv", self._vhat, self._vbuf, (1, 2, 3), "FFTW_BACKWARD")
        self._pbuf = pyfftw.empty_aligned(self.shape, dtype=np.float64)
        self._phat = pyfftw.empty_aligned(half, dtype=np.complex128)
        self._plan("poisson_fwd", self._pbuf, self._phat, (0, 1, 2), "FFTW_FORWARD")
        self._plan("poisson_inv", self._phat, self._pbuf, (0, 1, 2), "FFTW_BACKWARD")
        self._vbuf[...] = 0.0
        self._pbuf[...] = 0.0
        self._peig = (_r2r.eig_periodic(nx, h[0]), _r2r.eig_periodic(ny, h[1]),
                      _r2r.eig_periodic(nz, h[2], half=True))
        self._eig = [self._peig] * 3
        self._norm = float(nx * ny * nz)

    # ---------------------------------------------------------------- helpers
    def zeros_velocity(self) -> tuple:
        """A zero velocity of this solver's face shapes."""
        return zeros_faces(self.grid, self.boundary)

    def reset(self) -> None:
        """Forget the pressure of the previous step (back to zero)."""
        self.pressure = np.zeros(self.shape)

    def _check_scalar(self, p, name):
        p = np.asarray(p, dtype=np.float64)
        if p.shape != self.shape:
            raise ValueError(f"{name} must be a cell-centred array of shape {self.shape}, got {p.shape}")
        return p

    def _check_force(self, force):
        """Return ``(fcen, faces)``: exactly one is not None (or both None for no force)."""
        if force is None:
            return None, None
        if isinstance(force, np.ndarray):
            if force.shape != (3,) + self.shape:
                raise ValueError(
                    f"force must be a cell-centred array of shape {(3,) + self.shape} or a tuple of "
                    f"three face arrays of shapes {self.face_shapes}, got an array of shape {force.shape}")
            return np.asarray(force, dtype=np.float64), None
        try:
            comps = list(force)
        except TypeError:
            raise ValueError("force must be an array of shape (3, nx, ny, nz) or three face arrays") from None
        if len(comps) != 3:
            raise ValueError(f"force must have three components, got {len(comps)}")
        return None, _as_faces(comps, "force", self.face_shapes)

    @contextlib.contextmanager
    def _numba_threads(self):
        """Run this solver's Numba kernels on ``self.threads`` threads, then restore."""
        old = numba.get_num_threads()
        new = min(self.threads, numba.config.NUMBA_NUM_THREADS)
        if new != old:
            numba.set_num_threads(new)
        try:
            yield
        finally:
            if new != old:
                numba.set_num_threads(old)

    # ------------------------------------------------------ spectral solves
    def _poisson_inplace(self):
        """``_pbuf ← L⁻¹ _pbuf`` (zero mode of the result set to 0)."""
        self.plans["poisson_fwd"].execute()
        hat = self._pbuf if self.boundary == "wall" else self._phat
        _mul_sep(hat, self._symbol("poisson", self._peig, 0.0, factor=-1.0 / self._norm), 0, 0, 0)
        hat[0, 0, 0] = 0.0  # the zero mode (eigenvalue 0): zero-mean solution
        self.plans["poisson_inv"].execute()

    def _helmholtz_inplace(self, alpha, c5=0.0, c3=0.0, k3=0.0, k1=0.0):
        """Each velocity buffer ← ``(α − Δ_h + c5 (−Δ_h)^{5/2} + c3 (−Δ_h)^{3/2})⁻¹`` of itself
        (interior faces); ``c5 = c3 = 0`` is the plain Helmholtz solve."""
        if self.boundary == "wall":
            for a in range(3):
                self._helmholtz_component(a, alpha, c5, c3, k3, k1)
        else:
            self.plans["helmholtz_fwd"].execute()
            for a in range(3):
                self._scale("periodic", self._vhat[a], self._peig, (0, 0, 0), alpha, c5, c3, k3, k1)
            self.plans["helmholtz_inv"].execute()

    def _helmholtz_component(self, a, alpha, c5=0.0, c3=0.0, k3=0.0, k1=0.0):
        """Velocity buffer ``a`` ← the Helmholtz solve of itself (walls; interior faces)."""
        fwd, inv = self.plans[f"helmholtz_fwd_{'xyz'[a]}"], self.plans[f"helmholtz_inv_{'xyz'[a]}"]
        if not self._rfft_axes[a]:
            fwd.execute()
            self._scale(a, self._buf[a], self._eig[a], self._offsets[a], alpha, c5, c3, k3, k1)
            inv.execute()
            return
        # DST-II ⊗ DST-II over the tangential axes, the DST-I along axis a (pre, r2c, post), the
        # multiplier, the DST-I again (its own inverse) and the DST-III ⊗ DST-III: the post of
        # the first DST-I, the multiplier and the pre of the second are one pass
        view, r, c, r2c, w = self._dst1_work[a]
        fwd.execute()
        _dst1.pre(view, r, w)
        r2c.execute()
        _dst1.post_scale_pre(c, view, self._symbol_dst1(a, alpha, c5, c3, k3, k1), r, w, 2.0)
        r2c.execute()
        _dst1.post(c, view, 2.0)
        inv.execute()

    def _symbol_dst1(self, a, alpha, c5, c3, k3, k1):
        """:meth:`_symbol` of component ``a`` in the order of its DST-I view
        (:func:`vesiflow.numerics._dst1.transform_view`), C-contiguous, cached alike."""
        key = (alpha, c5, c3, k3, k1)
        hit = self._symbols.get(("dst1", a))
        if hit is not None and hit[0] == key:
            return hit[1]
        s = self._symbol(a, self._eig[a], alpha, c5, c3, k3, k1)
        s = s.reshape(-1, s.shape[-1]) if self._dst1_work[a][0].ndim == 2 else \
            np.ascontiguousarray(_dst1.transform_view(s, a))
        self._symbols.pop(a)  # only the view's order is kept on this path
        self._symbols[("dst1", a)] = (key, s)
        return s

    def solve_poisson(self, rhs) -> np.ndarray:
        """Solve ``L p = rhs − mean(rhs)`` (7-point Laplacian, Neumann walls or periodic).

        ``rhs`` and the returned ``p`` are cell-centred, shape ``grid.shape``; ``p`` has zero
        mean (the zero mode is fixed; the mean of ``rhs`` is the part that no Neumann/
        periodic solution can match and is discarded).
        """
        self._pbuf[...] = self._check_scalar(rhs, "rhs")
        with self._numba_threads():
            self._poisson_inplace()
        return self._pbuf.copy()

    def solve_helmholtz(self, rhs, alpha: float, component: int, *, c5: float = 0.0, c3: float = 0.0) -> np.ndarray:
        """Solve ``(α − Δ_h + c5 (−Δ_h)^{5/2} + c3 (−Δ_h)^{3/2}) u = rhs`` for one velocity
        component (see :func:`vector_laplacian`; ``c5``, ``c3`` ≥ 0: the stabilising term of a
        step, ``dt · stabiliser``, default 0).

        ``rhs``: face array of that component (shape ``face_shapes[component]``; wall-face
        values ignored). Returns a new face array (walls 0). ``α = Re/dt`` in a step;
        ``α ≥ 0`` with walls, ``α > 0`` periodic (the mean would be undetermined).
        """
        if component not in (0, 1, 2):
            raise ValueError(f"component must be 0, 1 or 2, got {component!r}")
        try:
            alpha = float(alpha)
        except (TypeError, ValueError):
            raise ValueError(f"alpha must be a finite number >= 0, got {alpha!r}") from None
        if not math.isfinite(alpha) or alpha < 0.0 or (alpha == 0.0 and self.boundary == "periodic"):
            bound = "> 0 (periodic)" if self.boundary == "periodic" else ">= 0"
            raise ValueError(f"alpha must be a finite number {bound}, got {alpha!r}")
        rhs = np.asarray(rhs, dtype=np.float64)
        if rhs.shape != self.face_shapes[component]:
            raise ValueError(f"rhs must have shape {self.face_shapes[component]}, got {rhs.shape}")
        c5, c3 = nonnegative_finite("c5", c5), nonnegative_finite("c3", c3)
        with self._numba_threads():
            return self._solve_helmholtz(rhs, alpha, component, c5, c3)

    def _scale(self, slot, arr, eig, offsets, alpha, c5, c3, k3=0.0, k1=0.0):
        """``arr`` (a transformed buffer) ← itself over the symbol of the Helmholtz operator."""
        _mul_sep(arr, self._symbol(slot, eig, alpha, c5, c3, k3, k1), *offsets)

    def _symbol(self, slot, eig, alpha, c5=0.0, c3=0.0, k3=0.0, k1=0.0, factor=None):
        """The 3-D multiplier ``factor / symbol`` of one transformed buffer (``factor``: the FFTW
        normalisation ``1/norm`` by default), cached per ``slot`` (a velocity component, the
        Poisson solve) for the last ``(α, c5, c3, k3, k1)``: a run's steps mostly share their dt,
        and the constraint's response solve the step's. Computed by the point-wise kernels
        (:func:`_scale_sep`, :func:`_scale_sep_stabilised`) on ones, so that the step's
        ``arr *= multiplier`` (:func:`_mul_sep`) is bit-identical to scaling ``arr`` by them.
        Memory: one array of the buffer's shape per slot (four at most with walls)."""
        factor = 1.0 / self._norm if factor is None else factor
        key = (alpha, c5, c3, k3, k1, factor)
        hit = self._symbols.get(slot)
        if hit is not None and hit[0] == key:
            return hit[1]
        s = np.ones(tuple(e.size for e in eig))
        if c5 != 0.0 or c3 != 0.0:
            _scale_sep_stabilised(s, *eig, alpha, c5, c3, k3, k1, factor, 0, 0, 0)
        else:
            _scale_sep(s, *eig, alpha, factor, 0, 0, 0)
        self._symbols[slot] = (key, s)
        return s

    def _solve_helmholtz(self, rhs, alpha, component, c5=0.0, c3=0.0):
        if self.boundary == "wall":
            view = self._view[component]
            view[...] = rhs[_sl(component, _INNER)]
            self._helmholtz_component(component, alpha, c5, c3)
            return self._buf[component].copy()
        self._pbuf[...] = rhs
        self.plans["poisson_fwd"].execute()
        self._scale("periodic_scalar", self._phat, self._peig, (0, 0, 0), alpha, c5, c3)
        self.plans["poisson_inv"].execute()
        return self._pbuf.copy()

    def project(self, u, *, return_potential: bool = False):
        """Discrete Leray projection ``u − G L⁻¹ D u``: MAC divergence zero to round-off.

        ``u``: face arrays of this solver's shapes (with walls, the wall faces are taken
        as 0). Returns new face arrays, and the potential ``ψ`` (cell-centred, zero mean)
        if ``return_potential``.
        """
        u = _as_faces(u, "u", self.face_shapes)
        if self.boundary == "wall":
            u = tuple(c.copy() for c in u)
            for a in range(3):
                u[a][_sl(a, 0)] = 0.0
                u[a][_sl(a, -1)] = 0.0
        self._pbuf[...] = divergence(u, self.grid, self.boundary)
        with self._numba_threads():
            self._poisson_inplace()
        psi = self._pbuf.copy()
        g = gradient_to_faces(psi, self.grid, self.boundary)
        out = tuple(c - gc for c, gc in zip(u, g))
        return (out, psi) if return_potential else out

    # ------------------------------------------------------------------ step
    def step(self, u, force, dt: float, p=None, *, out=None, timings: dict | None = None):
        """Advance the velocity by one time step ``dt`` (scheme in the module docstring).

        Parameters
        ----------
        u : tuple of three face arrays
            ``uⁿ``, shapes :attr:`face_shapes` (with walls, wall-face values are read as 0).
        force : ndarray (3, nx, ny, nz), tuple of three face arrays, or None
            The force density ``f`` of §3.1 (membrane forces). A 4-D array is cell-centred
            and averaged onto the faces (:func:`centers_to_faces`); a tuple/list is taken
            as face values (wall faces ignored).
        dt : float
            Time step, finite and > 0.
        p : ndarray (nx, ny, nz), optional
            ``pⁿ``; default :attr:`pressure`, the pressure of this solver's previous step.
        out : tuple of three face arrays, optional
            Where to write ``uⁿ⁺¹`` (may be ``u`` itself).
        timings : dict, optional
            If given, seconds spent in each part are added to it under ``"rhs"``
            (assembly incl. convection), ``"helmholtz"``, ``"divergence"``, ``"poisson"``,
            ``"correction"``.

        Returns
        -------
        (u_new, p_new)
            ``uⁿ⁺¹`` (face arrays, MAC divergence zero to round-off, walls 0) and ``pⁿ⁺¹``
            (cell-centred, zero mean), which also becomes :attr:`pressure`.
        """
        dt = positive_finite("dt", dt)
        # C-contiguous float64 (no copy when already so): one compiled kernel signature
        u = tuple(np.ascontiguousarray(c) for c in _as_faces(u, "u", self.face_shapes))
        fcen, ffaces = self._check_force(force)
        if fcen is not None:
            fcen = np.ascontiguousarray(fcen)
        if ffaces is not None:
            ffaces = tuple(np.ascontiguousarray(c) for c in ffaces)
        p = np.ascontiguousarray(self.pressure if p is None else self._check_scalar(p, "p"))
        if out is None:
            out = tuple(np.empty(s) for s in self.face_shapes)
        else:
            out = tuple(out)
            if len(out) != 3 or any(not isinstance(o, np.ndarray) or o.dtype != np.float64
                                    or o.shape != s or not o.flags.c_contiguous
                                    for o, s in zip(out, self.face_shapes)):
                raise ValueError(
                    f"out must be three C-contiguous float64 arrays of shapes {self.face_shapes}")
        alpha = self.Re / dt
        re_conv = self.Re if self.convection else 0.0
        rot = 1.0 if self.rotational else 0.0
        timer = _Timer(timings)
        p_new = np.empty(self.shape)
        self._stab_dt = (dt * self.stabiliser[0], dt * self.stabiliser[1],
                         self.stabiliser_cut[0] / dt, self.stabiliser_cut[1] / dt)
        with self._numba_threads():
            self._step(u, fcen, ffaces, p, alpha, re_conv, rot, out, p_new, timer)
        self.pressure = p_new
        return out, p_new

    def _step(self, u, fcen, ffaces, p, alpha, re_conv, rot, out, p_new, timer):
        if self.boundary == "wall":
            ihx, ihy, ihz = self._ih
            bx, by, bz = self._buf
            if fcen is None and ffaces is None:
                ffaces = self._zero_faces()
            dummy = self._dummy()
            if fcen is not None:
                _rhs_wall(u[0], u[1], u[2], fcen, dummy, dummy, dummy, True, p, alpha, re_conv,
                          ihx, ihy, ihz, bx, by, bz)
            else:
                _rhs_wall(u[0], u[1], u[2], dummy.reshape(1, 1, 1, 1), ffaces[0], ffaces[1], ffaces[2],
                          False, p, alpha, re_conv, ihx, ihy, ihz, bx, by, bz)
            timer.lap("rhs")
            self._helmholtz_inplace(alpha, *self._stab_dt)
            timer.lap("helmholtz")
            _div_wall(bx, by, bz, ihx, ihy, ihz, rot, p, self._pbuf, p_new)
            timer.lap("divergence")
            self._poisson_inplace()
            timer.lap("poisson")
            _correct_wall(bx, by, bz, self._pbuf, ihx, ihy, ihz, alpha, out[0], out[1], out[2], p_new)
            timer.lap("correction")
        else:
            self._step_periodic(u, fcen, ffaces, p, alpha, re_conv, rot, out, p_new, timer)

    def _zero_faces(self):
        z = getattr(self, "_zf", None)
        if z is None:
            z = self._zf = zeros_faces(self.grid, self.boundary)
        return z

    def _dummy(self):
        d = getattr(self, "_dm", None)
        if d is None:
            d = self._dm = np.zeros((1, 1, 1))
        return d

    def _step_periodic(self, u, fcen, ffaces, p, alpha, re_conv, rot, out, p_new, timer):
        g = self.grid
        b = self._vbuf
        gp = gradient_to_faces(p, g, "periodic")
        if fcen is not None:
            ffaces = centers_to_faces(fcen, "periodic")
        nl = convection(u, g, "periodic") if re_conv != 0.0 else None
        for a in range(3):
            np.multiply(u[a], alpha, out=b[a])
            if ffaces is not None:
                b[a] += ffaces[a]
            b[a] -= gp[a]
            if nl is not None:
                b[a] -= re_conv * nl[a]
        timer.lap("rhs")
        self._helmholtz_inplace(alpha, *self._stab_dt)
        timer.lap("helmholtz")
        d = divergence(tuple(b), g, "periodic")
        np.subtract(p, rot * d, out=p_new)
        self._pbuf[...] = d
        timer.lap("divergence")
        self._poisson_inplace()
        timer.lap("poisson")
        psi = self._pbuf
        gpsi = gradient_to_faces(psi, g, "periodic")
        for a in range(3):
            np.subtract(b[a], gpsi[a], out=out[a])
        p_new += alpha * psi
        timer.lap("correction")

    def __repr__(self) -> str:
        return (f"FluidSolver({self.grid!r}, Re={self.Re:g}, boundary={self.boundary!r}, "
                f"threads={self.threads}, rotational={self.rotational}, convection={self.convection})")
