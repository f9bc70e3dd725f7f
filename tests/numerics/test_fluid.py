"""Tests of the MAC projection / FFT Navier–Stokes solver (vesiflow.numerics.fluid, paper §3.1).

Tolerances. "Round-off" checks compare quantities that the discrete operators make equal
exactly (spectral solves with the exact discrete eigenvalues, the projection): they hold to
a few hundred ulps of the data, so 1e-10 relative (or 1e-10 · max|u|/h for a divergence)
leaves a margin of ~1e3–1e4 over what is observed (1e-14 … 1e-13) while still catching any
wrong eigenvalue or stencil, whose errors are O(h²) ≥ 1e-4 on these grids. Convergence
checks assert the observed order from errors on N = 16, 32, 64; a second-order scheme shows
1.95–2.05 there, so "> 1.9" (velocity) catches a first-order error term.
"""

from __future__ import annotations

import math
import os
import stat

import numpy as np
import pytest
from numba import njit

from vesiflow.grid import Grid
from vesiflow.numerics import _r2r
from vesiflow.numerics import fluid as F

PI = np.pi


# ----------------------------------------------------------------------------- helpers
def face_mesh(grid, axis, boundary="wall"):
    """Coordinates of the faces normal to ``axis`` (as in the module docstring)."""
    xs = []
    for b in range(3):
        if b != axis:
            xs.append(grid.centers(b))
        elif boundary == "wall":
            xs.append(grid.faces(b))
        else:
            xs.append(grid.faces(b)[:-1])
    return np.meshgrid(*xs, indexing="ij")


def sample_faces(grid, func, boundary="wall"):
    """Face arrays of component ``a`` of ``func(x, y, z) -> (3, ...)`` at its faces."""
    return tuple(func(*face_mesh(grid, a, boundary))[a] for a in range(3))


def max_faces(u):
    return max(float(np.abs(c).max()) for c in u)


def diff_faces(u, v):
    return max(float(np.abs(a - b).max()) for a, b in zip(u, v))


def discrete_eigenmode(grid, component, ks):
    """A discrete eigenmode of −Δ_h for a velocity component and its eigenvalue λ:
    sin(π k i / n) on the faces along its own axis (DST-I), sin(π k (j + 1/2) / n) at the cell
    centres along the others (DST-II)."""
    lam = 0.0
    mode = np.ones(())
    for b in range(3):
        n, h = grid.shape[b], grid.spacing[b]
        idx = np.arange(n + 1) if b == component else np.arange(n) + 0.5
        shape = [1, 1, 1]
        shape[b] = idx.size
        mode = mode * np.sin(PI * ks[b] * idx / n).reshape(shape)
        lam += 4.0 * math.sin(PI * ks[b] / (2 * n)) ** 2 / h**2
    return mode, lam


def rates(errors):
    return [math.log2(e0 / e1) for e0, e1 in zip(errors[:-1], errors[1:])]


def random_velocity(grid, rng, boundary="wall"):
    u = tuple(rng.standard_normal(s) for s in F.face_shapes(grid, boundary))
    if boundary == "wall":
        for a in range(3):
            u[a][F._sl(a, 0)] = 0.0
            u[a][F._sl(a, -1)] = 0.0
    return u


_SOLVERS = {}


def solver(grid, Re=0.01, boundary="wall", rotational=True, convection=True):
    """A solver on ``grid`` (a Grid or its ``n``), cached per grid and boundary.

    Re, rotational and convection are plain attributes of a solver (no plan depends on
    them), so one solver per grid serves every test. Plans: FFTW_ESTIMATE below 64 cells
    (they compute the same transforms; MEASURE planning of many small odd-sized DSTs costs
    more than it saves here), FFTW_MEASURE at 64³ where ESTIMATE plans run ~3x slower.
    """
    grid = grid if isinstance(grid, Grid) else Grid(grid)
    key = (grid, boundary)
    if key not in _SOLVERS:
        effort = "FFTW_MEASURE" if max(grid.shape) >= 64 else "FFTW_ESTIMATE"
        _SOLVERS[key] = F.FluidSolver(grid, boundary=boundary, threads=2, planner_effort=effort)
    s = _SOLVERS[key]
    s.Re, s.rotational, s.convection = Re, rotational, convection
    s.reset()
    return s


# ---------------------------------------------------------- a no-slip divergence-free field
# ψ = s(x) s(y) s(z) with s = sin²(πt) vanishes with its gradient on every wall, so
# u = ∇ψ × c is divergence free and zero (all three components) on the six walls.
C_VEC = np.array([1.0, -0.7, 0.4])


def _s(t, d=0):
    if d == 0:
        return np.sin(PI * t) ** 2
    if d == 1:
        return PI * np.sin(2 * PI * t)
    if d == 2:
        return 2 * PI**2 * np.cos(2 * PI * t)
    return -4 * PI**3 * np.sin(2 * PI * t)


def _psi_deriv(x, y, z, dx, dy, dz):
    return _s(x, dx) * _s(y, dy) * _s(z, dz)


def _cross_c(v):
    c = C_VEC
    return np.array([v[1] * c[2] - v[2] * c[1], v[2] * c[0] - v[0] * c[2], v[0] * c[1] - v[1] * c[0]])


def mms_velocity(x, y, z):
    g = [_psi_deriv(x, y, z, *np.eye(3, dtype=int)[a]) for a in range(3)]
    return _cross_c(g)


def mms_laplacian(x, y, z):
    # Δ(∇ψ × c) = ∇(Δψ) × c
    e = np.eye(3, dtype=int)
    g = []
    for a in range(3):
        g.append(sum(_psi_deriv(x, y, z, *(e[a] + 2 * e[b])) for b in range(3)))
    return _cross_c(g)


def mms_convection(x, y, z):
    # (u·∇)u = (H u) × c, H the Hessian of ψ
    u = mms_velocity(x, y, z)
    e = np.eye(3, dtype=int)
    hu = [sum(_psi_deriv(x, y, z, *(e[a] + e[b])) * u[b] for b in range(3)) for a in range(3)]
    return _cross_c(hu)


def mms_pressure(x, y, z):
    return np.cos(PI * x) * np.cos(PI * y) * np.cos(PI * z)


def mms_pressure_gradient(x, y, z):
    cx, cy, cz = np.cos(PI * x), np.cos(PI * y), np.cos(PI * z)
    sx, sy, sz = np.sin(PI * x), np.sin(PI * y), np.sin(PI * z)
    return -PI * np.array([sx * cy * cz, cx * sy * cz, cx * cy * sz])


# ============================================================================ operators
@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_face_shapes_and_helpers(boundary, rng):
    g = Grid((8, 10, 12))
    shapes = F.face_shapes(g, boundary)
    if boundary == "wall":
        assert shapes == ((9, 10, 12), (8, 11, 12), (8, 10, 13))
    else:
        assert shapes == ((8, 10, 12),) * 3
    f = rng.standard_normal((3, 8, 10, 12))
    faces = F.centers_to_faces(f, boundary)
    assert tuple(c.shape for c in faces) == shapes
    cen = F.faces_to_centers(faces, boundary)
    assert cen.shape == (3, 8, 10, 12)
    # both averages are exact for fields linear along the averaging axis
    x = [g.centers(a) for a in range(3)]
    lin = np.array(np.meshgrid(*x, indexing="ij")) * np.array([1.0, 2.0, 3.0])[:, None, None, None] + 0.5
    if boundary == "wall":
        faces = F.centers_to_faces(lin, boundary)
        for a in range(3):
            X = face_mesh(g, a)[a]
            inner = F._sl(a, slice(1, -1))
            np.testing.assert_allclose(faces[a][inner], (a + 1) * X[inner] + 0.5, rtol=0, atol=1e-13)
            assert np.all(faces[a][F._sl(a, 0)] == 0) and np.all(faces[a][F._sl(a, -1)] == 0)
        u = sample_faces(g, lambda X, Y, Z: np.array([X, 2 * Y, 3 * Z]) + 0.5)
        np.testing.assert_allclose(F.faces_to_centers(u), lin, rtol=0, atol=1e-13)
    # the two helpers infer or check the boundary from the face shapes
    assert F._boundary_from_faces(faces) == boundary


def test_helper_bad_inputs():
    g = Grid(8)
    with pytest.raises(ValueError, match="boundary"):
        F.face_shapes(g, "slip")
    with pytest.raises(ValueError, match="shape"):
        F.centers_to_faces(np.zeros((2, 8, 8, 8)))
    with pytest.raises(ValueError, match="face arrays"):
        F.faces_to_centers((np.zeros((9, 8, 8)), np.zeros((8, 8, 8)), np.zeros((8, 8, 9))))
    with pytest.raises(ValueError, match=r"u\[1\]"):
        F.divergence((np.zeros((9, 8, 8)), np.zeros((8, 8, 8)), np.zeros((8, 8, 9))), g, "wall")
    with pytest.raises(ValueError, match="p must have shape"):
        F.gradient_to_faces(np.zeros((8, 8, 7)), g)


@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_convection_conserves_energy(boundary, rng):
    """Σ u·N(u) = 0 for a discretely divergence-free u (skew-symmetric divergence form)."""
    g = Grid((12, 10, 14))
    s = solver(g, boundary=boundary)
    u = s.project(random_velocity(g, rng, boundary))
    n = F.convection(u, g, boundary)
    energy = sum(float((a * b).sum()) for a, b in zip(u, n))
    scale = sum(float(np.abs(a * b).sum()) for a, b in zip(u, n))
    assert abs(energy) < 1e-12 * scale
    if boundary == "periodic":  # and momentum (telescoping sums)
        for c in n:
            assert abs(float(c.sum())) < 1e-12 * float(np.abs(c).sum())


def test_convection_second_order():
    """N(u) of the no-slip field vs the analytic (u·∇)u on the interior faces, N = 16…64."""
    errs = []
    for n in (16, 32, 64):
        g = Grid(n)
        u = sample_faces(g, mms_velocity)
        exact = sample_faces(g, mms_convection)
        errs.append(diff_faces(F.convection(u, g), exact))
    assert min(rates(errs)) > 1.9, errs


# ============================================================================ Poisson
@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_poisson_discrete_exact(boundary, rng):
    """L p = rhs − mean(rhs) to round-off, anisotropic cells, non-unit box."""
    g = Grid((16, 20, 12), lower=(0.0, -0.5, 0.2), upper=(1.0, 0.8, 1.0))
    s = solver(g, Re=0.5, boundary=boundary)
    rhs = rng.standard_normal(g.shape)
    p = s.solve_poisson(rhs)
    assert abs(p.mean()) < 1e-14 * np.abs(p).max()
    resid = F.laplacian(p, g, boundary) - (rhs - rhs.mean())
    assert np.abs(resid).max() < 1e-10 * np.abs(rhs).max()


def _poisson_mms_error(n, perm=(0, 1, 2)):
    g = Grid(n)
    s = solver(n)
    X = g.mesh()
    k = np.array([1.0, 2.0, 1.0])[list(perm)]
    p = np.cos(k[0] * PI * X[0]) * np.cos(k[1] * PI * X[1]) * np.cos(k[2] * PI * X[2])
    ph = s.solve_poisson(-(k @ k) * PI**2 * p)
    return np.abs(ph - p).max(), ph


def test_poisson_manufactured_second_order_and_orientation():
    """p = cos(πx)cos(2πy)cos(πz) (∂p/∂n = 0, zero mean): order 2; x/y/z permutations agree."""
    errs = [_poisson_mms_error(n)[0] for n in (16, 32, 64)]
    assert min(rates(errs)) > 1.9, errs
    e0, p0 = _poisson_mms_error(32, (0, 1, 2))
    for perm in ((1, 0, 2), (0, 2, 1)):
        e1, p1 = _poisson_mms_error(32, perm)
        # the same problem with two axes swapped: the solution is the transposed array
        np.testing.assert_allclose(p1, np.transpose(p0, perm), rtol=0, atol=1e-12)
        assert e1 == pytest.approx(e0, rel=1e-10)


# ============================================================================ Helmholtz
@pytest.mark.parametrize("component", [0, 1, 2])
def test_helmholtz_discrete_exact_and_sine_mode_decay(component, rng):
    """(α − Δ_h) u = rhs to round-off; a discrete sine mode decays by exactly 1/(1 + dt λ_h/Re)."""
    g = Grid((16, 12, 20), upper=(1.0, 0.75, 1.2))
    Re, dt = 0.01, 3e-5
    s = solver(g, Re=Re)
    alpha = Re / dt
    rhs = rng.standard_normal(s.face_shapes[component])
    u = s.solve_helmholtz(rhs, alpha, component)
    field = [np.zeros(sh) for sh in s.face_shapes]
    field[component] = u
    resid = alpha * u - F.vector_laplacian(field, g)[component]
    inner = F._sl(component, slice(1, -1))
    assert np.abs(resid[inner] - rhs[inner]).max() < 1e-10 * np.abs(rhs).max()
    assert np.all(u[F._sl(component, 0)] == 0) and np.all(u[F._sl(component, -1)] == 0)

    # discrete eigenmode: sin(π k i / n) on the faces along its own axis (DST-I),
    # sin(π k (j + 1/2) / n) at the cell centres along the others (DST-II)
    mode, lam = discrete_eigenmode(g, component, ks=(3, 2, 5))
    new = s.solve_helmholtz(alpha * mode, alpha, component)
    factor = 1.0 / (1.0 + dt * lam / Re)
    assert np.abs(new - factor * mode).max() < 1e-12 * np.abs(mode).max()


def test_helmholtz_manufactured_second_order():
    """u_a = sin(πx) sin(2πy) sin(πz)-type fields, zero on the walls: order 2 for every component."""
    alpha = 50.0
    for component in range(3):
        errs = []
        for n in (16, 32, 64):
            g = Grid(n)
            s = solver(n)
            X = face_mesh(g, component)
            k = np.array([1.0, 1.0, 1.0])
            k[(component + 1) % 3] = 2.0
            u = np.sin(k[0] * PI * X[0]) * np.sin(k[1] * PI * X[1]) * np.sin(k[2] * PI * X[2])
            uh = s.solve_helmholtz((alpha + (k @ k) * PI**2) * u, alpha, component)
            errs.append(np.abs(uh - u).max())
        assert min(rates(errs)) > 1.9, (component, errs)


# ============================================================================ projection
@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_projection(boundary, rng):
    g = Grid((16, 12, 20), upper=(1.0, 0.75, 1.2))
    s = solver(g, boundary=boundary)
    u = random_velocity(g, rng, boundary)
    pu, psi = s.project(u, return_potential=True)
    umax = max_faces(u)
    # divergence at round-off relative to the size of the divergence of a generic field
    assert np.abs(F.divergence(pu, g, boundary)).max() < 1e-10 * umax / min(g.spacing)
    # the removed part is exactly G ψ, and the result is orthogonal to gradients
    gpsi = F.gradient_to_faces(psi, g, boundary)
    assert diff_faces(pu, tuple(a - b for a, b in zip(u, gpsi))) < 1e-12 * umax
    q = rng.standard_normal(g.shape)
    gq = F.gradient_to_faces(q, g, boundary)
    inner = sum(float((a * b).sum()) for a, b in zip(pu, gq))
    assert abs(inner) < 1e-10 * sum(float(np.abs(a * b).sum()) for a, b in zip(pu, gq))
    # idempotent
    assert diff_faces(s.project(pu), pu) < 1e-12 * umax
    # a gradient field is removed completely
    assert max_faces(s.project(gq)) < 1e-10 * max_faces(gq)
    if boundary == "wall":
        for a in range(3):
            assert np.all(pu[a][F._sl(a, 0)] == 0) and np.all(pu[a][F._sl(a, -1)] == 0)


@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_weighted_gradient_of_a_constant_weight_is_a_gradient(boundary, rng):
    """q̄ G p (the balanced-force form of a normal force): for a constant q it is G(q p) to the
    bit's order, so the projection removes it entirely (round-off, as for ``gq`` above) and a
    fluid step at rest, with it as the force and its potential q p as the pressure, stays at
    rest (from a zero pressure the walled splitting would let a decaying flow through for a few
    steps); for a varying q it is not a
    gradient, and the projection keeps a part of the size of q's variation."""
    g = Grid((16, 12, 20), upper=(1.0, 0.75, 1.2))
    s = solver(g, boundary=boundary)
    p = rng.standard_normal(g.shape)
    faces = F.weighted_gradient_to_faces(np.full(g.shape, 2.5), p, g, boundary)
    assert diff_faces(faces, F.gradient_to_faces(2.5 * p, g, boundary)) < 1e-13 * max_faces(faces)
    assert max_faces(s.project(faces)) < 1e-10 * max_faces(faces)
    # at rest with the pressure that balances it, a step keeps the rest (no splitting error)
    u, _ = s.step(F.zeros_faces(g, boundary), faces, 1e-3, p=2.5 * p)
    assert max_faces(u) < 1e-10 * max_faces(faces) * 1e-3
    q = 1.0 + 0.5 * rng.standard_normal(g.shape)
    varying = F.weighted_gradient_to_faces(q, p, g, boundary)
    assert max_faces(s.project(varying)) > 1e-2 * max_faces(varying)
    with pytest.raises(ValueError, match="q must have shape"):
        F.weighted_gradient_to_faces(np.ones((3, 3, 3)), p, g, boundary)


# ============================================================================ time steps
def _reference_step(s, u, force_faces, p, dt):
    """The scheme of the module docstring written with the NumPy operators."""
    g, bc = s.grid, s.boundary
    alpha = s.Re / dt
    gp = F.gradient_to_faces(p, g, bc)
    nl = F.convection(u, g, bc) if s.convection else (0.0, 0.0, 0.0)
    rhs = [alpha * u[a] + force_faces[a] - gp[a] - s.Re * nl[a] for a in range(3)]
    ustar = [s.solve_helmholtz(rhs[a], alpha, a) for a in range(3)]
    d = F.divergence(ustar, g, bc)
    psi = s.solve_poisson(d)
    gpsi = F.gradient_to_faces(psi, g, bc)
    return tuple(ustar[a] - gpsi[a] for a in range(3)), p + alpha * psi - (d if s.rotational else 0.0)


@pytest.mark.parametrize("boundary", F.BOUNDARIES)
@pytest.mark.parametrize("rotational", [True, False])
def test_step_matches_reference_composition(boundary, rotational, rng):
    """The fused (Numba) step equals the composition of the public operators to round-off."""
    g = Grid((12, 10, 14))
    s = solver(g, Re=0.3, boundary=boundary, rotational=rotational)
    u = s.project(random_velocity(g, rng, boundary))
    f = rng.standard_normal((3,) + g.shape)
    p = rng.standard_normal(g.shape)
    p -= p.mean()
    dt = 2e-3
    ref_u, ref_p = _reference_step(s, u, F.centers_to_faces(f, boundary), p, dt)
    # cell-centred force
    new_u, new_p = s.step(u, f, dt, p=p)
    scale = max_faces(ref_u)
    assert diff_faces(new_u, ref_u) < 1e-12 * scale
    assert np.abs(new_p - ref_p).max() < 1e-12 * np.abs(ref_p).max()
    assert s.pressure is new_p
    # the same force given on the faces, and written in place over u
    ff = F.centers_to_faces(f, boundary)
    u_copy = tuple(c.copy() for c in u)
    out_u, out_p = s.step(u_copy, ff, dt, p=p, out=u_copy)
    assert out_u[0] is u_copy[0]
    assert diff_faces(out_u, ref_u) < 1e-12 * scale
    assert np.abs(out_p - ref_p).max() < 1e-12 * np.abs(ref_p).max()
    assert np.abs(F.divergence(out_u, g, boundary)).max() < 1e-10 * scale / min(g.spacing)


def _steady(s, u, force, dt, tol, max_steps=400):
    for it in range(max_steps):
        new, p = s.step(u, force, dt)
        change = diff_faces(new, u)
        u = new
        if change < tol:
            return u, p, it
    raise AssertionError(f"no steady state after {max_steps} steps (last change {change:.3g})")


def _steady_mms_errors(sizes, Re, convection):
    """Steady no-slip manufactured solution; the steady state of the scheme is the MAC system."""
    u_errs, p_errs = [], []
    for n in sizes:
        g = Grid(n)
        s = solver(n, Re=Re, convection=convection)

        def force(x, y, z):
            f = -mms_laplacian(x, y, z) + mms_pressure_gradient(x, y, z)
            return f + Re * mms_convection(x, y, z) if convection else f

        f = sample_faces(g, force)
        u, p, _ = _steady(s, s.zeros_velocity(), f, dt=0.1 * Re, tol=1e-7)
        assert np.abs(F.divergence(u, g)).max() < 1e-10 * max_faces(u) * n
        u_errs.append(diff_faces(u, sample_faces(g, mms_velocity)))
        p_errs.append(np.abs(p - mms_pressure(*g.mesh())).max())
    return u_errs, p_errs


def test_stokes_manufactured_second_order():
    """Steady Stokes in the walled box: velocity order 2, pressure ≳ 1.5 (wall layer of MAC)."""
    u_errs, p_errs = _steady_mms_errors((16, 32, 64), Re=1.0, convection=False)
    assert min(rates(u_errs)) > 1.9, u_errs
    assert min(rates(p_errs)) > 1.5, p_errs


@pytest.mark.slow
def test_navier_stokes_manufactured_second_order():
    """The same at Re = 1 with the convection term (its forcing included): order 2."""
    u_errs, p_errs = _steady_mms_errors((16, 32, 64), Re=1.0, convection=True)
    assert min(rates(u_errs)) > 1.9, u_errs
    assert min(rates(p_errs)) > 1.5, p_errs


def test_navier_stokes_manufactured_coarse():
    """Fast version of the above (N = 16, 32 only): the convection term does not spoil order 2."""
    u_errs, _ = _steady_mms_errors((16, 32), Re=1.0, convection=True)
    assert rates(u_errs)[0] > 1.9, u_errs


def test_hydrostatic_discrete_gradient_force():
    """f = G q: the exact steady state is u = 0, p = q − mean(q)."""
    n = 16
    g = Grid(n)
    X, Y, Z = g.mesh()
    q = np.cos(PI * X) * np.cos(2 * PI * Y) * np.cos(PI * Z) + 0.3 * X**2
    q0 = q - q.mean()
    s = solver(n)
    f = F.gradient_to_faces(q, g)
    # with the consistent pressure as pⁿ nothing moves: the step is exact to round-off
    u, p = s.step(s.zeros_velocity(), f, 1e-4, p=q0)
    assert max_faces(u) < 1e-12 * max_faces(f) * 1e-4 / s.Re
    assert np.abs(p - q0).max() < 1e-12
    # from rest with p⁰ = 0 the splitting error (O(dt) spurious flow) decays geometrically
    s.reset()
    u = s.zeros_velocity()
    for _ in range(100):
        u, p = s.step(u, f, 1e-4)
    assert max_faces(u) < 1e-12
    assert np.abs(p - q0).max() < 1e-9


def test_hydrostatic_centred_force():
    """f = ∇q sampled at the cell centres and averaged onto the faces: u = O(h²), p = q + O(h²)."""
    u_max, p_err = [], []
    for n in (16, 32):
        g = Grid(n)
        X, Y, Z = g.mesh()
        q = np.cos(PI * X) * np.cos(2 * PI * Y) * np.cos(PI * Z) + 0.3 * X**2
        grad_q = np.array([-PI * np.sin(PI * X) * np.cos(2 * PI * Y) * np.cos(PI * Z) + 0.6 * X,
                           -2 * PI * np.cos(PI * X) * np.sin(2 * PI * Y) * np.cos(PI * Z),
                           -PI * np.cos(PI * X) * np.cos(2 * PI * Y) * np.sin(PI * Z)])
        s = solver(n)
        u, p, _ = _steady(s, s.zeros_velocity(), grad_q, dt=1e-3, tol=1e-12)
        u_max.append(max_faces(u))
        p_err.append(np.abs(p - (q - q.mean())).max())
    # spurious currents are small (here ≈ 1e-4 of the force's velocity scale |∇q| ≈ 6) …
    assert u_max[0] < 1e-3
    # … and vanish at second order with the grid, as does the pressure error
    assert rates(u_max)[0] > 1.9 and rates(p_err)[0] > 1.9, (u_max, p_err)


def test_periodic_shear_mode_exact_decay():
    """u_x = sin(2π y): no convection, no pressure; decays by exactly 1/(1 + dt λ_h/Re) per step."""
    n, Re, dt = 16, 0.01, 2e-5
    g = Grid(n)
    s = solver(n, Re=Re, boundary="periodic")
    u0 = sample_faces(g, lambda x, y, z: np.array([np.sin(2 * PI * y), 0 * x, 0 * x]), "periodic")
    lam = 4.0 * math.sin(PI / n) ** 2 / g.spacing[1] ** 2
    u = u0
    for m in range(1, 6):
        dt_m = dt * m  # a different dt each step: exact for each, and nothing is re-planned
        u, p = s.step(u, None, dt_m)
        u0 = tuple(c / (1.0 + dt_m * lam / Re) for c in u0)
        assert diff_faces(u, u0) < 1e-12
        assert np.abs(p).max() < 1e-10


def test_periodic_taylor_green_decay():
    """2-D Taylor–Green vortex: the MAC convection of it is a discrete gradient, so it decays by
    exactly (1 + dt λ_h/Re)⁻¹ per step, λ_h = 8 sin²(πh)/h² → 8π²; the continuum decay
    exp(−8π² t/Re) is matched to O(h²) + O(dt); p → (Re/4)(cos 4πx + cos 4πy) A²."""
    Re, dt, steps = 1.0, 2e-5, 50
    amps = []
    for n in (16, 32):
        g = Grid(n)
        s = solver(n, Re=Re, boundary="periodic")

        def tg(x, y, z):
            return np.array([np.sin(2 * PI * x) * np.cos(2 * PI * y),
                             -np.cos(2 * PI * x) * np.sin(2 * PI * y), 0 * z])

        u0 = sample_faces(g, tg, "periodic")
        h = g.spacing[0]
        lam = 8.0 * math.sin(PI * h) ** 2 / h**2
        u = u0
        for _ in range(steps):
            u, p = s.step(u, None, dt)
        discrete = (1.0 / (1.0 + dt * lam / Re)) ** steps
        assert diff_faces(u, tuple(discrete * c for c in u0)) < 1e-12
        amps.append(discrete)
        X, Y, _ = g.mesh()
        p_exact = 0.25 * Re * (np.cos(4 * PI * X) + np.cos(4 * PI * Y)) * discrete**2
        assert np.abs(p - p_exact).max() < 0.05 * np.abs(p_exact).max()
    exact = math.exp(-8 * PI**2 * steps * dt / Re)
    errs = [abs(a - exact) / exact for a in amps]
    # O(h²) error of λ_h (t λ (πh)²/3 ≈ 1e-3 at N = 16) dominates the O(dt) one (≈ 6e-5)
    assert errs[0] < 2e-3 and errs[1] < errs[0] / 3, errs


# ============================================================================ plans, API
def test_plans_made_once(rng):
    g = Grid((12, 10, 8))
    count0 = _r2r.plan_count()
    s = F.FluidSolver(g, Re=0.01, threads=2)
    # dst1="auto" on axes below DST1_MIN_CELLS: FFTW's 3-D r2r pair per component, the Poisson pair
    assert _r2r.plan_count() - count0 == len(s.plans) == 8 and s._rfft_axes == (False, False, False)
    kw = dict(threads=1, planner_effort="FFTW_ESTIMATE")
    # u_x and u_y by the real DFT (nz = 16 < DST1_MIN_CELLS): the tangential DST-II pair and
    # one r2c per distinct work shape (two here), u_z its 3-D r2r pair
    big = F.FluidSolver(Grid((24, 26, 16)), **kw)
    assert len(big.plans) == 4 + 2 + 2 + 2 and big._rfft_axes == (True, True, False)
    # a cube: all three by the real DFT; u_x and u_y share one r2c (planes), u_z has its own
    # (lines), and the three share the memory of one pair of work arrays
    cube = F.FluidSolver(Grid(24), **kw)
    assert len(cube.plans) == 6 + 2 + 2 and cube._rfft_axes == (True, True, True)
    work = cube._dst1_work
    assert work[0][0].ndim == 3 and work[1][0].ndim == 3 and work[2][0].ndim == 2
    assert work[0][1] is work[1][1] and work[2][1].shape == (24 * 24, 24)
    assert all(np.shares_memory(work[2][k], work[0][k]) for k in (1, 2))
    assert all(np.shares_memory(work[a][0], cube._buf[a]) for a in range(3))
    assert len(F.FluidSolver(g, dst1="rfft", **kw).plans) == 6 + 3 + 2
    assert len(F.FluidSolver(g, dst1="fftw", **kw).plans) == 8
    count0 = _r2r.plan_count()
    s = F.FluidSolver(g, Re=0.01, threads=2, dst1="rfft")
    assert _r2r.plan_count() - count0 == len(s.plans) == 11
    plans = dict(s.plans)
    count1 = _r2r.plan_count()
    u = s.zeros_velocity()
    f = rng.standard_normal((3,) + g.shape)
    for dt in (1e-6, 1e-5, 3e-5, 1e-4, 1e-5):
        u, p = s.step(u, f, dt)
    s.project(u)
    s.solve_poisson(p)
    s.solve_helmholtz(u[0], 3.0, 0)
    assert _r2r.plan_count() == count1
    assert all(s.plans[k] is v for k, v in plans.items()) and s.plans.keys() == plans.keys()
    ps = F.FluidSolver(g, Re=0.01, boundary="periodic", threads=1)
    assert len(ps.plans) == 4 and _r2r.plan_count() == count1 + 4


@pytest.mark.parametrize("method", ["rfft", "auto"])
@pytest.mark.parametrize("shape", [(12, 10, 14), (24, 9, 11), (9, 25, 11), (10, 9, 26)])
def test_dst1_rfft_is_the_fftw_path(shape, method, rng):
    """The DST-I by a real DFT of n points (``dst1="rfft"`` for every component, ``"auto"``, the
    default, along axes of ≥ 24 cells: u_x on 24×9×11, u_y on 9×25×11, u_z on 10×9×26, by the
    line loops) gives the velocity and pressure of FFTW's 3-D r2r plans (``dst1="fftw"``, the
    path before) to round-off, through stabilised steps at changing dt and
    Helmholtz solves of each component. Observed ≤ 5e-15 relative (the transforms differ in
    their roundings only); 1e-12 is the issue's bound."""
    g = Grid(shape, upper=(1.0, 0.8, 1.1))
    kw = dict(Re=0.05, threads=1, stabiliser=(2e-6, 3e-4), stabiliser_cut=(0.02, 0.3),
              planner_effort="FFTW_ESTIMATE")
    new, old = F.FluidSolver(g, dst1=method, **kw), F.FluidSolver(g, dst1="fftw", **kw)
    u = old.project(random_velocity(g, rng))
    f = rng.standard_normal((3,) + g.shape)
    for dt in (1e-4, 1e-4, 3e-4, 1e-4):
        a, pa = new.step(u, f, dt)
        b, pb = old.step(u, f, dt)
        scale = max_faces(b)
        assert diff_faces(a, b) <= 1e-12 * scale
        assert np.abs(pa - pb).max() <= 1e-12 * np.abs(pb).max()
        u = b
    for comp in range(3):
        rhs = rng.standard_normal(g.shape[:comp] + (g.shape[comp] + 1,) + g.shape[comp + 1:])
        x, y = new.solve_helmholtz(rhs, 40.0, comp, c5=1e-5), old.solve_helmholtz(rhs, 40.0, comp, c5=1e-5)
        assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max()
    with pytest.raises(ValueError, match="dst1"):
        F.FluidSolver(g, dst1="r2r")


@pytest.mark.parametrize("shape", [(24, 24, 24), (9, 11, 25), (8, 10, 32)])
def test_dst1_lines_solve_is_the_fftw_solve(shape, rng):
    """u_z's Helmholtz solve by the line loops (``dst1="auto"`` along ≥ 24 cells) against FFTW's
    3-D r2r plan (``"fftw"``), plain and stabilised (the scale-selective symbol), repeated so
    that the cached multiplier (in the lines' order) is reused and then remade for a new α.
    Tolerance 1e-13 relative: each path is a forward and an inverse 3-D transform of O(ε log n)
    round-off each, plus the running sum of the real-DFT path (≤ n/2 roundings, 16 ε at 32
    cells, docs of tests/numerics/test_dst1.py), with a multiplier that is the same array in
    both (the same kernels on ones); a few ε·10 in all, observed ≤ 2e-15. A wrong weight, index
    or multiplier order is an O(1) error."""
    g = Grid(shape, upper=(1.0, 0.9, 1.2))
    kw = dict(Re=0.05, threads=1, stabiliser=(2e-6, 3e-4), stabiliser_cut=(0.02, 0.3),
              planner_effort="FFTW_ESTIMATE")
    new, old = F.FluidSolver(g, **kw), F.FluidSolver(g, dst1="fftw", **kw)
    assert new._rfft_axes[2] and new._dst1_work[2][0].ndim == 2 and not old._rfft_axes[2]
    rhs = rng.standard_normal(g.shape[:2] + (g.shape[2] + 1,))
    for alpha, c5, c3 in ((40.0, 0.0, 0.0), (40.0, 0.0, 0.0), (40.0, 1e-5, 2e-4), (7.0, 1e-5, 2e-4)):
        x = new.solve_helmholtz(rhs, alpha, 2, c5=c5, c3=c3)
        y = old.solve_helmholtz(rhs, alpha, 2, c5=c5, c3=c3)
        assert np.abs(x - y).max() <= 1e-13 * np.abs(y).max()
        assert np.all(x[:, :, [0, -1]] == 0.0)


def test_wisdom_file(tmp_path, monkeypatch):
    path = tmp_path / "sub" / "wisdom.txt"
    monkeypatch.setattr(_r2r, "_wisdom_loaded", set())
    monkeypatch.delenv(_r2r.WISDOM_ENV, raising=False)
    old = os.umask(0o027)
    try:
        F.FluidSolver(Grid(8), threads=1, wisdom_file=path)
    finally:
        os.umask(old)
    assert path.exists() and path.read_bytes().startswith(b"(fftw-3")
    # written like vesiflow.runs.io.atomic_path: mode 0666 & ~umask, no temporary left beside it
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert [p.name for p in path.parent.iterdir()] == ["wisdom.txt"]
    assert _r2r.load_wisdom(path)
    assert _r2r.resolve_wisdom_file(False) is None
    assert _r2r.resolve_wisdom_file(None) is None
    assert _r2r.resolve_wisdom_file(True).name.startswith("fftw-wisdom-")
    monkeypatch.setenv(_r2r.WISDOM_ENV, str(path))
    assert _r2r.resolve_wisdom_file(None) == path
    assert _r2r.resolve_wisdom_file(True) == path
    assert _r2r.resolve_wisdom_file(False) is None


def test_bad_inputs():
    g = Grid(8)
    for Re in (0.0, -1.0, float("nan"), float("inf"), "x"):
        with pytest.raises(ValueError, match=r"Re must be a finite number > 0"):
            F.FluidSolver(g, Re=Re)
    with pytest.raises(ValueError, match="boundary must be one of"):
        F.FluidSolver(g, boundary="slip")
    with pytest.raises(ValueError, match="threads"):
        F.FluidSolver(g, threads=0)
    with pytest.raises(ValueError, match="planner_effort"):
        F.FluidSolver(g, planner_effort="FFTW_FAST")
    with pytest.raises(TypeError, match="Grid"):
        F.FluidSolver((8, 8, 8))
    s = solver(8)
    u = s.zeros_velocity()
    f = np.zeros((3, 8, 8, 8))
    for dt in (0.0, -1e-5, float("nan"), float("inf"), None):
        with pytest.raises(ValueError, match=r"dt must be a finite number > 0"):
            s.step(u, f, dt)
    with pytest.raises(ValueError, match=r"force must be a cell-centred array of shape \(3, 8, 8, 8\)"):
        s.step(u, np.zeros((3, 8, 8, 9)), 1e-5)
    with pytest.raises(ValueError, match=r"force\[2\] \(z component\) must have shape \(8, 8, 9\)"):
        s.step(u, (np.zeros((9, 8, 8)), np.zeros((8, 9, 8)), np.zeros((8, 8, 8))), 1e-5)
    with pytest.raises(ValueError, match=r"force must have three components"):
        s.step(u, [np.zeros((9, 8, 8))], 1e-5)
    with pytest.raises(ValueError, match=r"u\[0\] \(x component\) must have shape \(9, 8, 8\)"):
        s.step((np.zeros((8, 8, 8)),) + u[1:], f, 1e-5)
    with pytest.raises(ValueError, match=r"p must be a cell-centred array"):
        s.step(u, f, 1e-5, p=np.zeros((8, 8)))
    with pytest.raises(ValueError, match="out must be"):
        s.step(u, f, 1e-5, out=(np.zeros((9, 8, 8)),) * 3)
    with pytest.raises(ValueError, match="alpha"):
        s.solve_helmholtz(u[0], -1.0, 0)
    with pytest.raises(ValueError, match="component"):
        s.solve_helmholtz(u[0], 1.0, 3)
    with pytest.raises(ValueError, match="rhs must be a cell-centred array"):
        s.solve_poisson(np.zeros((8, 8, 9)))
    with pytest.raises(ValueError, match="alpha"):
        solver(8, boundary="periodic").solve_helmholtz(np.zeros((8, 8, 8)), 0.0, 0)


def test_threads_and_timings(rng):
    """threads=1 runs the kernels on one Numba thread and restores the caller's setting."""
    import numba

    g = Grid(8)
    s = F.FluidSolver(g, threads=1, planner_effort="FFTW_ESTIMATE")
    before = numba.get_num_threads()
    timings = {}
    u, p = s.step(s.zeros_velocity(), rng.standard_normal((3,) + g.shape), 1e-4, timings=timings)
    assert numba.get_num_threads() == before
    assert set(timings) == {"rhs", "helmholtz", "divergence", "poisson", "correction"}
    assert all(v >= 0.0 for v in timings.values())
    assert F.FluidSolver(g, planner_effort="FFTW_ESTIMATE").threads == _r2r.default_threads()


# ----------------------------------------------------------------- stabiliser
@pytest.mark.parametrize("component", [0, 1, 2])
def test_stabilised_helmholtz_eigenmode(component):
    """With the stabilising term, a discrete eigenmode (eigenvalue λ of −Δ_h) is divided by
    exactly α + λ + λ^{3/2}(c3 + c5 λ): the fractional powers act mode by mode."""
    g = Grid((16, 12, 20), upper=(1.0, 0.75, 1.2))
    s = solver(g)
    alpha, c5, c3 = 300.0, 2e-6, 3e-4
    mode, lam = discrete_eigenmode(g, component, ks=(3, 2, 5))
    new = s.solve_helmholtz(mode, alpha, component, c5=c5, c3=c3)
    factor = 1.0 / (alpha + lam + lam**1.5 * (c3 + c5 * lam))
    assert np.abs(new - factor * mode).max() < 1e-12 * factor * np.abs(mode).max()
    # no stabiliser: the plain Helmholtz solve, bit for bit
    assert np.array_equal(s.solve_helmholtz(mode, alpha, component, c5=0.0, c3=0.0),
                          s.solve_helmholtz(mode, alpha, component))


def test_periodic_shear_mode_stabilised_decay():
    """u_x = sin(2π y) under the stabilised step decays by exactly
    1/(1 + dt (λ + dt (s5 λ^{5/2} + s3 λ^{3/2}))/Re) per step, for any dt."""
    n, Re = 16, 0.01
    g = Grid(n)
    s5, s3 = 1.5, 40.0
    s = F.FluidSolver(g, Re=Re, boundary="periodic", stabiliser=(s5, s3), threads=1)
    u0 = sample_faces(g, lambda x, y, z: np.array([np.sin(2 * PI * y), 0 * x, 0 * x]), "periodic")
    lam = 4.0 * math.sin(PI / n) ** 2 / g.spacing[1] ** 2
    u = u0
    for dt in (1e-5, 1e-3, 0.1):
        u, p = s.step(u, None, dt)
        u0 = tuple(c / (1.0 + dt * (lam + dt * (s5 * lam**2.5 + s3 * lam**1.5)) / Re) for c in u0)
        assert diff_faces(u, u0) < 1e-12
        assert np.abs(p).max() < 1e-10


def test_zero_stabiliser_is_the_plain_step(rng):
    g = Grid(12)
    u = tuple(rng.standard_normal(sh) for sh in F.face_shapes(g))
    f = rng.standard_normal((3, 12, 12, 12))
    kw = dict(Re=0.01, threads=1, planner_effort="FFTW_ESTIMATE")
    a = F.FluidSolver(g, **kw).step(u, f, 1e-4, p=np.zeros(g.shape))
    b = F.FluidSolver(g, stabiliser=(0.0, 0.0), **kw).step(u, f, 1e-4, p=np.zeros(g.shape))
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0])) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize("bad", [(-1.0, 0.0), (0.0, float("nan")), (1.0,), "ab", None])
def test_bad_stabiliser(bad):
    with pytest.raises(ValueError, match="stabiliser"):
        F.FluidSolver(Grid(8), stabiliser=bad)
    with pytest.raises(ValueError, match="c5"):
        solver(Grid(8)).solve_helmholtz(np.zeros((9, 8, 8)), 1.0, 0, c5=-1.0)


@pytest.mark.parametrize("above", [False, True])
def test_periodic_shear_mode_selective_symbol(above):
    """With the cuts of the scale-selective symbol above the mode (k_b³ > λ^{3/2}, k_s > λ^{1/2})
    the stabilised step of u_x = sin(2π y) is the plain step, 1/(1 + dt λ/Re) per step; with them
    below, the decay is 1/(1 + dt (λ + dt λ (s5 (λ^{3/2} − k_b³) + s3 (λ^{1/2} − k_s)))/Re)."""
    n, Re = 16, 0.01
    g = Grid(n)
    s5, s3 = 1.5, 40.0
    lam = 4.0 * math.sin(PI / n) ** 2 / g.spacing[1] ** 2
    scale = 2.0 if above else 0.5                      # cuts at twice / half the mode's k
    cut = (scale ** 3 * lam ** 1.5, scale * lam ** 0.5)   # k_b³ dt, k_s dt at dt = 1
    u0 = sample_faces(g, lambda x, y, z: np.array([np.sin(2 * PI * y), 0 * x, 0 * x]), "periodic")
    u = u0
    for dt in (1e-5, 1e-3, 0.1):
        s = F.FluidSolver(g, Re=Re, boundary="periodic", stabiliser=(s5, s3), threads=1,
                          stabiliser_cut=(cut[0] * dt, cut[1] * dt))
        u, p = s.step(u, None, dt)
        damp = 0.0 if above else dt * lam * (s5 * (lam ** 1.5 - cut[0]) + s3 * (lam ** 0.5 - cut[1]))
        u0 = tuple(c / (1.0 + dt * (lam + damp) / Re) for c in u0)
        assert diff_faces(u, u0) < 1e-12
        assert np.abs(p).max() < 1e-10


@pytest.mark.parametrize("bad", [(-1.0, 0.0), (0.0, float("inf")), (1.0,), None])
def test_bad_stabiliser_cut(bad):
    with pytest.raises(ValueError, match="stabiliser_cut"):
        F.FluidSolver(Grid(8), stabiliser_cut=bad)


# ------------------------------------------------------- cached spectral multipliers
@pytest.mark.parametrize("stabiliser", [(0.0, 0.0), (2e-6, 3e-4)])
def test_cached_multiplier_is_the_pointwise_scaling(stabiliser, rng):
    """The cached 3-D multiplier (``FluidSolver._symbol``, applied by ``_mul_sep``) scales each
    transformed buffer bit for bit as the point-wise kernels do (``_scale_sep``,
    ``_scale_sep_stabilised``: the path before the cache), and follows a change of the step."""
    g = Grid((12, 10, 14))
    s = F.FluidSolver(g, Re=0.3, threads=1, stabiliser=stabiliser, stabiliser_cut=(0.02, 0.3))
    c5, c3 = stabiliser
    for alpha, k3, k1 in ((300.0, 0.0, 0.0), (150.0, 7.0, 2.0), (300.0, 0.0, 0.0)):
        for a in range(3):
            buf = rng.standard_normal(s._buf[a].shape)
            new, old = buf.copy(), buf.copy()
            s._scale(a, new, s._eig[a], s._offsets[a], alpha, c5, c3, k3, k1)
            if c5 or c3:
                F._scale_sep_stabilised(old, *s._eig[a], alpha, c5, c3, k3, k1, 1.0 / s._norm, *s._offsets[a])
            else:
                F._scale_sep(old, *s._eig[a], alpha, 1.0 / s._norm, *s._offsets[a])
            assert np.array_equal(new, old)
    # the Poisson multiplier, and whole steps at alternating dt against fresh solvers
    p = rng.standard_normal(g.shape)
    ref = p.copy()
    lx, ly, lz = s._peig
    with np.errstate(divide="ignore", invalid="ignore"):
        F._scale_sep(ref, lx, ly, lz, 0.0, -1.0 / s._norm, 0, 0, 0)
        F._mul_sep(p, s._symbol("poisson", s._peig, 0.0, factor=-1.0 / s._norm), 0, 0, 0)
    assert np.array_equal(p[1:], ref[1:])
    u = s.project(random_velocity(g, rng))
    f = rng.standard_normal((3,) + g.shape)
    for dt in (2e-3, 1e-3, 2e-3):
        fresh = F.FluidSolver(g, Re=0.3, threads=1, stabiliser=stabiliser, stabiliser_cut=(0.02, 0.3))
        a, pa = s.step(u, f, dt, p=np.zeros(g.shape))
        b, pb = fresh.step(u, f, dt, p=np.zeros(g.shape))
        assert all(np.array_equal(x, y) for x, y in zip(a, b)) and np.array_equal(pa, pb)


@pytest.mark.parametrize("boundary", F.BOUNDARIES)
def test_velocity_summary(boundary, rng):
    """One pass gives Σ u², max |u| and max |D u| of the NumPy expressions (the sum to the
    round-off of its order: 1e-13 relative is ~100 ulps of a sum of 3·10⁴ squares; the maxima
    exactly, or to the round-off of the divergence's three terms)."""
    g = Grid((12, 10, 14), upper=(1.0, 0.9, 1.3))
    u = random_velocity(g, rng, boundary)
    sq, top, div = F.velocity_summary(u, g)
    assert abs(sq - sum(np.sum(c * c) for c in u)) < 1e-13 * sq
    assert top == max(np.abs(c).max() for c in u)
    ref = np.abs(F.divergence(u, g, boundary)).max()
    assert abs(div - ref) < 1e-13 * ref
    with pytest.raises(ValueError, match="u"):
        F.velocity_summary(u[:2], g)


def test_subtract_scaled(rng):
    """The constraint's rank-one update in one pass: u −= y w bit for bit as NumPy's, and the
    returned max |u| is NumPy's of the result exactly (a maximum has no round-off); NaN
    anywhere gives NaN (the run's blow-up check relies on it); bad arrays are refused."""
    g = Grid((12, 10, 14))
    u = random_velocity(g, rng)
    w = random_velocity(g, rng)
    ref = tuple(a - 0.37 * b for a, b in zip(u, w))
    got = tuple(a.copy() for a in u)
    top = F.subtract_scaled(got, w, 0.37)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref))
    assert top == max(np.abs(c).max() for c in ref)
    got[1][3, 4, 5] = np.nan
    assert math.isnan(F.subtract_scaled(got, w, 0.0))
    with pytest.raises(ValueError, match="C-contiguous"):
        F.subtract_scaled((u[0][:, ::2],), (w[0][:, ::2],), 1.0)



def test_max_abs_bits_is_numpys_max(rng):
    """The maximum over the int64 bit patterns of |x| is NumPy's ``np.abs(x).max()`` exactly
    (a maximum has no round-off: the same entry is picked) on random data of mixed signs and
    scales, signed zeros, subnormals and infinities; any NaN (either sign, any payload) gives
    NaN; an array of zeros gives 0."""
    x = rng.standard_normal(10_001) * 10.0 ** rng.integers(-300, 300, 10_001)
    assert F._max_abs_bits(x.view(np.int64)) == np.abs(x).max()
    y = np.array([-0.0, 0.0, 5e-324, -2.2e-308, -1.5, 1.25])
    assert F._max_abs_bits(y.view(np.int64)) == 1.5
    assert F._max_abs_bits(np.zeros(7).view(np.int64)) == 0.0
    for top in (np.inf, -np.inf):
        z = x.copy()
        z[17] = top
        assert F._max_abs_bits(z.view(np.int64)) == np.inf
    for bits in (0x7FF8000000000000, 0xFFF8000000000000, 0x7FF0000000000001, 0xFFFFFFFFFFFFFFFF):
        z = x.copy()
        z.view(np.uint64)[4321] = bits
        assert np.isnan(z[4321])
        assert math.isnan(F._max_abs_bits(z.view(np.int64)))


# ================================================ the right-hand side against the stored products
@njit
def _rhs_wall_stored(ux, uy, uz, fcen, fx, fy, fz, centred, p, alpha, re_conv, ihx, ihy, ihz, bx, by, bz,
              cx, cy, cz, exy, exz, eyz):
    """The right-hand-side kernel of the walled step before session 11 (kept here as the
    reference): the squared centre averages and the edge products of the convection stored in
    six scratch arrays (``cx, cy, cz`` cell-centred, ``exy, exz, eyz`` edges, zero on the wall
    edges), then differenced on the faces."""
    nx, ny, nz = p.shape
    conv = re_conv != 0.0
    if conv:
        for i in range(nx):
            for j in range(ny):
                for k in range(nz):
                    left = ux[i, j, k] if i > 0 else 0.0
                    right = ux[i + 1, j, k] if i + 1 < nx else 0.0
                    c = 0.5 * (left + right)
                    cx[i, j, k] = c * c
                    left = uy[i, j, k] if j > 0 else 0.0
                    right = uy[i, j + 1, k] if j + 1 < ny else 0.0
                    c = 0.5 * (left + right)
                    cy[i, j, k] = c * c
                for k in range(1, nz - 1):
                    c = 0.5 * (uz[i, j, k] + uz[i, j, k + 1])
                    cz[i, j, k] = c * c
                c = 0.5 * uz[i, j, 1] if nz > 1 else 0.0
                cz[i, j, 0] = c * c
                if nz > 1:
                    c = 0.5 * uz[i, j, nz - 1]
                    cz[i, j, nz - 1] = c * c
        for i in range(1, nx + 1):
            for j in range(ny + 1):
                if i < nx and 0 < j < ny:       # edge (x face i, y face j)
                    for k in range(nz):
                        exy[i, j, k] = 0.25 * (ux[i, j - 1, k] + ux[i, j, k]) * (uy[i - 1, j, k] + uy[i, j, k])
                if i < nx and j < ny:           # edge (x face i, z face k)
                    for k in range(1, nz):
                        exz[i, j, k] = 0.25 * (ux[i, j, k - 1] + ux[i, j, k]) * (uz[i - 1, j, k] + uz[i, j, k])
                if 0 < j < ny:                  # edge (y face j, z face k) of cell column i - 1
                    for k in range(1, nz):
                        eyz[i - 1, j, k] = (0.25 * (uy[i - 1, j, k - 1] + uy[i - 1, j, k])
                                            * (uz[i - 1, j - 1, k] + uz[i - 1, j, k]))
    # ---------------------------------------------------------------- x faces
    for i in range(1, nx):
        for j in range(ny):
            for k in range(nz):
                n = 0.0
                if conv:
                    n = (cx[i, j, k] - cx[i - 1, j, k]) * ihx
                    n += (exy[i, j + 1, k] - exy[i, j, k]) * ihy
                    n += (exz[i, j, k + 1] - exz[i, j, k]) * ihz
                if centred:
                    f = 0.5 * (fcen[0, i - 1, j, k] + fcen[0, i, j, k])
                else:
                    f = fx[i, j, k]
                bx[i, j, k] = alpha * ux[i, j, k] + f - (p[i, j, k] - p[i - 1, j, k]) * ihx - re_conv * n
    # ---------------------------------------------------------------- y faces
    for i in range(nx):
        for j in range(1, ny):
            for k in range(nz):
                n = 0.0
                if conv:
                    n = (cy[i, j, k] - cy[i, j - 1, k]) * ihy
                    n += (exy[i + 1, j, k] - exy[i, j, k]) * ihx
                    n += (eyz[i, j, k + 1] - eyz[i, j, k]) * ihz
                if centred:
                    f = 0.5 * (fcen[1, i, j - 1, k] + fcen[1, i, j, k])
                else:
                    f = fy[i, j, k]
                by[i, j, k] = alpha * uy[i, j, k] + f - (p[i, j, k] - p[i, j - 1, k]) * ihy - re_conv * n
    # ---------------------------------------------------------------- z faces
    for i in range(nx):
        for j in range(ny):
            for k in range(1, nz):
                n = 0.0
                if conv:
                    n = (cz[i, j, k] - cz[i, j, k - 1]) * ihz
                    n += (exz[i + 1, j, k] - exz[i, j, k]) * ihx
                    n += (eyz[i, j + 1, k] - eyz[i, j, k]) * ihy
                if centred:
                    f = 0.5 * (fcen[2, i, j, k - 1] + fcen[2, i, j, k])
                else:
                    f = fz[i, j, k]
                bz[i, j, k] = alpha * uz[i, j, k] + f - (p[i, j, k] - p[i, j, k - 1]) * ihz - re_conv * n


@pytest.mark.parametrize("shape", [(12, 10, 14), (9, 13, 8), (16, 16, 16)])
def test_rhs_wall_is_the_stored_products_kernel(shape, rng):
    """The walled step's right-hand side ``α u + f − G p − Re N(u)`` with the convection's
    products formed where they are used (:func:`fluid._rhs_wall`) is the kernel that stored them
    in scratch arrays (the path before, kept above), bit for bit: the same products and sums in
    the same order. Random velocity with garbage on the wall faces (read as 0 by both), the force
    cell-centred and on the faces, the convection on and off; the wall faces of the output are
    not written."""
    g = Grid(shape)
    nx, ny, nz = shape
    u = tuple(rng.standard_normal(s) for s in F.face_shapes(g))
    p = rng.standard_normal(shape)
    fcen = rng.standard_normal((3,) + shape)
    ffaces = tuple(rng.standard_normal(s) for s in F.face_shapes(g))
    ih = tuple(1.0 / h for h in g.spacing)
    dummy = np.zeros((1, 1, 1))
    for centred in (True, False):
        for re_conv in (0.0, 0.3):
            force = (fcen, dummy, dummy, dummy) if centred else (dummy.reshape(1, 1, 1, 1), *ffaces)
            new = tuple(np.full(s, 7.0) for s in F.face_shapes(g))
            old = tuple(np.full(s, 7.0) for s in F.face_shapes(g))
            scratch = (np.empty(shape), np.empty(shape), np.empty(shape), np.zeros((nx + 1, ny + 1, nz)),
                       np.zeros((nx + 1, ny, nz + 1)), np.zeros((nx, ny + 1, nz + 1)))
            F._rhs_wall(*u, *force, centred, p, 40.0, re_conv, *ih, *new)
            _rhs_wall_stored(*u, *force, centred, p, 40.0, re_conv, *ih, *old, *scratch)
            for a in range(3):
                assert np.array_equal(new[a], old[a])
                walls = [slice(None)] * 3
                walls[a] = [0, -1]
                assert np.all(new[a][tuple(walls)] == 7.0)
