"""Tests of vesiflow.numerics.transport: WENO5 advection (paper §3.1; Jiang & Shu 1996; Jiang & Peng 2000).

Every tolerance is justified next to it. Rates are log2 of error ratios between grids that
differ by a factor 2. Reference numbers quoted in comments were measured with this code
(float64, numba 0.68, x86-64); they are deterministic, the margins cover compiler/platform
rounding differences only where the quantity is a round-off quantity, otherwise they are
stated relative to the measured value and to what a broken scheme gives.
"""

from __future__ import annotations

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.numerics import _weno_kernels as kernels
from vesiflow.numerics.transport import (
    EPS_WENO,
    EPS_WENO_Z,
    SCHEMES,
    WENO_WEIGHTS,
    adams_bashforth2,
    advect,
    advection_weno5,
    cfl_dt,
)

TWO_PI = 2.0 * np.pi


def _rates(errors) -> np.ndarray:
    errors = np.asarray(errors, dtype=float)
    return np.log2(errors[:-1] / errors[1:])


def _line_grid(n: int, axis: int) -> Grid:
    """n cells along ``axis``, 8 (the minimum) along the two others, unit box."""
    shape = [8, 8, 8]
    shape[axis] = n
    return Grid(tuple(shape))


def _uniform_velocity(grid: Grid, value) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    return np.ascontiguousarray(np.broadcast_to(value[:, None, None, None], (3,) + grid.shape))


# ------------------------------------------------------------------ independent reference
def _ref_pad(phi: np.ndarray, periodic) -> np.ndarray:
    """Ghost cells built with numpy, independently of the numba kernel."""
    out = phi
    for axis in range(3):
        if periodic[axis]:
            width = [(0, 0)] * 3
            width[axis] = (3, 3)
            out = np.pad(out, width, mode="wrap")
        else:
            n = out.shape[axis]
            take = lambda i: np.take(out, [i], axis=axis)  # noqa: E731
            low = [(1 + m) * take(0) - m * take(1) for m in (3, 2, 1)]
            high = [(1 + m) * take(n - 1) - m * take(n - 2) for m in (1, 2, 3)]
            out = np.concatenate(low + [out] + high, axis=axis)
    return out


def _ref_weno(v1, v2, v3, v4, v5, weights="js"):
    """Textbook HJ-WENO5 on divided differences (Jiang & Peng 2000; Osher & Fedkiw 2003, §3.4).

    ``weights``: "js" (Jiang & Shu 1996), "z" (WENO-Z, Borges et al. 2008, p = 2, written as
    the paper does, one division per weight) or "linear" (ω = d, the optimal fifth-order
    combination).
    """
    p1 = v1 / 3 - 7 * v2 / 6 + 11 * v3 / 6
    p2 = -v2 / 6 + 5 * v3 / 6 + v4 / 3
    p3 = v3 / 3 + 5 * v4 / 6 - v5 / 6
    s1 = 13 / 12 * (v1 - 2 * v2 + v3) ** 2 + 1 / 4 * (v1 - 4 * v2 + 3 * v3) ** 2
    s2 = 13 / 12 * (v2 - 2 * v3 + v4) ** 2 + 1 / 4 * (v2 - v4) ** 2
    s3 = 13 / 12 * (v3 - 2 * v4 + v5) ** 2 + 1 / 4 * (3 * v3 - 4 * v4 + v5) ** 2
    if weights == "js":
        a1 = 0.1 / (s1 + EPS_WENO) ** 2
        a2 = 0.6 / (s2 + EPS_WENO) ** 2
        a3 = 0.3 / (s3 + EPS_WENO) ** 2
    elif weights == "z":
        tau5 = np.abs(s1 - s3)
        a1 = 0.1 * (1.0 + (tau5 / (s1 + EPS_WENO_Z)) ** 2)
        a2 = 0.6 * (1.0 + (tau5 / (s2 + EPS_WENO_Z)) ** 2)
        a3 = 0.3 * (1.0 + (tau5 / (s3 + EPS_WENO_Z)) ** 2)
    else:
        assert weights == "linear"
        a1, a2, a3 = 0.1, 0.6, 0.3
    return (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)


def _ref_advection(phi, velocity, grid, periodic, weights="js") -> np.ndarray:
    p = _ref_pad(phi, periodic)
    result = np.zeros(grid.shape)
    for axis in range(3):
        h = grid.spacing[axis]
        n = grid.shape[axis]

        def shifted(s):  # φ_{i+s} at every interior cell
            index = [slice(3, -3)] * 3
            index[axis] = slice(3 + s, 3 + s + n)
            return p[tuple(index)]

        dplus = {s: (shifted(s + 1) - shifted(s)) / h for s in range(-3, 3)}  # D⁺φ_{i+s}
        d_minus = _ref_weno(dplus[-3], dplus[-2], dplus[-1], dplus[0], dplus[1], weights)
        d_plus = _ref_weno(dplus[2], dplus[1], dplus[0], dplus[-1], dplus[-2], weights)
        u = velocity[axis]
        result += u * np.where(u > 0, d_minus, d_plus)
    return result


# ------------------------------------------------------------------------- ghost cells
@pytest.mark.parametrize("periodic", [(True, True, True), (False, False, False),
                                      (True, False, True), (False, True, False)])
def test_ghost_cells_match_numpy_padding(rng, periodic):
    # Same arithmetic on the same numbers in the same order: bit-for-bit equality, edges and
    # corners of the padded block included (np.pad semantics, axis after axis).
    phi = rng.standard_normal((8, 9, 10))
    p = np.empty((14, 15, 16))
    kernels.fill_ghosts(phi, *periodic, p)
    np.testing.assert_array_equal(p, _ref_pad(phi, periodic))
    if all(periodic):
        np.testing.assert_array_equal(p, np.pad(phi, 3, mode="wrap"))


def test_linear_extrapolation_ghosts_are_exact_for_linear_fields():
    # A linear φ is reproduced exactly by the extrapolation (up to rounding ~ 1e-15 of |φ|≈3).
    grid = Grid((8, 10, 12), lower=(0.0, -1.0, 0.5), upper=(1.0, 1.0, 2.0))
    lin = lambda x, y, z: 0.3 * x - 0.7 * y + 1.1 * z + 0.2  # noqa: E731
    x, y, z = grid.mesh()
    p = np.empty(tuple(n + 6 for n in grid.shape))
    kernels.fill_ghosts(lin(x, y, z), False, False, False, p)
    ext = [grid.lower[a] + (np.arange(-3, grid.shape[a] + 3) + 0.5) * grid.spacing[a] for a in range(3)]
    xe, ye, ze = np.meshgrid(*ext, indexing="ij")
    np.testing.assert_allclose(p, lin(xe, ye, ze), rtol=0, atol=1e-13)


# --------------------------------------------------------------- operator: exact checks
@pytest.mark.parametrize("periodic", [True, False])
def test_operator_matches_textbook_weno_on_rough_data(rng, periodic):
    # Random (non-smooth) φ exercises the nonlinear weights far from their linear values;
    # velocities of both signs plus exact zeros exercise the upwind selection per cell and
    # axis; an anisotropic grid exercises the per-axis spacing. The kernel uses undivided
    # differences with ε·h² and a one-division form of the weights, algebraically identical
    # to the textbook formula: differences are rounding, a few ulp of the terms |u||φ|/h
    # (≤ ~1e-14 relative here), so 1e-12 relative to max|A| is a round-off-level bound.
    grid = Grid((9, 10, 11), upper=(1.0, 2.0, 0.5))
    phi = rng.standard_normal(grid.shape)
    velocity = rng.standard_normal((3,) + grid.shape)
    velocity[rng.random(velocity.shape) < 0.1] = 0.0
    flags = (periodic,) * 3
    got = advection_weno5(phi, velocity, grid, periodic=periodic)
    ref = _ref_advection(phi, velocity, grid, flags)
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("weights", WENO_WEIGHTS)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_upwind_mirror_symmetry_is_exact(rng, axis, weights):
    # D⁺ of the mirrored data is the mirror of D⁻ with the opposite sign: the kernel evaluates
    # the very same floating-point operations, so the equality is bit-for-bit (both weight rules:
    # WENO-Z is odd in the differences as well).
    grid = _line_grid(16, axis)
    phi = rng.standard_normal(grid.shape)
    vel = np.zeros((3,) + grid.shape)
    vel[axis] = 1.0
    a_pos = advection_weno5(phi, vel, grid, periodic=True, weights=weights)
    a_neg = advection_weno5(np.flip(phi, axis), -vel, grid, periodic=True, weights=weights)
    np.testing.assert_array_equal(a_pos, np.flip(a_neg, axis))


@pytest.mark.parametrize("weights", WENO_WEIGHTS)
def test_linear_field_is_advected_exactly_up_to_the_walls(rng, weights):
    # WENO5 is exact on linear data (every candidate stencil is), and the wall ghosts are
    # linear extrapolations, so u·∇φ = u·a holds to rounding in every cell, the three next to
    # each wall included. Rounding: differences of |φ| ≈ 3 over h ≈ 0.1 → ~1e-14 on |A| ≈ 5.
    # (WENO-Z: S_k = τ₅ = 0, ω = d, the same.)
    grid = Grid((8, 10, 12), lower=(0.0, -1.0, 0.5), upper=(1.0, 1.0, 2.0))
    x, y, z = grid.mesh()
    grad = np.array([0.3, -0.7, 1.1])
    phi = grad[0] * x + grad[1] * y + grad[2] * z + 0.2
    velocity = rng.standard_normal((3,) + grid.shape)
    exact = np.einsum("a,a...->...", grad, velocity)
    got = advection_weno5(phi, velocity, grid, weights=weights)
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-12)


# --------------------------------------------------------------- operator: convergence
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_operator_fifth_order_1d_sine_every_axis_and_sign(axis):
    # φ = sin(2πx) along one axis, periodic, u = ±1 along it. Measured L∞ errors
    # 6.82e-3, 2.15e-4, 6.70e-6, 2.09e-7 at N = 16..128: rates 4.99, 5.01, 5.00 (L2: 4.86,
    # 4.94, 4.98). The bound 4.7 accepts fifth order and rejects fourth order or below.
    sizes = (16, 32, 64, 128)
    for sign in (1.0, -1.0):
        linf, l2 = [], []
        for n in sizes:
            grid = _line_grid(n, axis)
            s = grid.mesh()[axis]
            vel = np.zeros((3,) + grid.shape)
            vel[axis] = sign
            err = advection_weno5(np.sin(TWO_PI * s), vel, grid, periodic=True) \
                - sign * TWO_PI * np.cos(TWO_PI * s)
            linf.append(np.max(np.abs(err)))
            l2.append(np.sqrt(np.mean(err ** 2)))
        assert np.all(_rates(linf) >= 4.7), (sign, linf, _rates(linf))
        assert np.all(_rates(l2) >= 4.7), (sign, l2, _rates(l2))
        assert linf[-1] < 3e-7  # measured 2.09e-7 at N = 128: the constant is right too


def _smooth_3d(grid: Grid):
    """Periodic φ on [0,1]×[0,2]×[0,1] and a velocity whose three components change sign."""
    x, y, z = grid.mesh()
    phi = np.sin(TWO_PI * x + 0.3) * np.cos(np.pi * y) + 0.5 * np.sin(TWO_PI * z + 1.1) * np.cos(TWO_PI * x)
    phi_x = TWO_PI * np.cos(TWO_PI * x + 0.3) * np.cos(np.pi * y) \
        - 0.5 * TWO_PI * np.sin(TWO_PI * z + 1.1) * np.sin(TWO_PI * x)
    phi_y = -np.pi * np.sin(TWO_PI * x + 0.3) * np.sin(np.pi * y)
    phi_z = 0.5 * TWO_PI * np.cos(TWO_PI * z + 1.1) * np.cos(TWO_PI * x)
    vel = np.stack([np.sin(TWO_PI * z + 0.4), np.cos(TWO_PI * x), np.sin(np.pi * y) + 0.2])
    return phi, vel, vel[0] * phi_x + vel[1] * phi_y + vel[2] * phi_z


def _smooth_3d_errors(sizes):
    linf, l2 = [], []
    for n in sizes:
        grid = Grid(n, upper=(1.0, 2.0, 1.0))  # dy = 2 dx: anisotropic spacing
        phi, vel, exact = _smooth_3d(grid)
        err = advection_weno5(phi, vel, grid, periodic=True) - exact
        linf.append(np.max(np.abs(err)))
        l2.append(np.sqrt(np.mean(err ** 2)))
    return linf, l2


def test_operator_fifth_order_3d_varying_velocity():
    # Measured L∞ 1.10e-2, 3.46e-4, 1.07e-5 at N = 16, 32, 64: rates 4.99, 5.01 (L2: 4.83,
    # 4.94). Bound 4.7 as above.
    linf, l2 = _smooth_3d_errors((16, 32, 64))
    assert np.all(_rates(linf) >= 4.7), (linf, _rates(linf))
    assert np.all(_rates(l2) >= 4.7), (l2, _rates(l2))


@pytest.mark.slow
def test_operator_fifth_order_3d_varying_velocity_fine():
    # Adds N = 128 (measured 3.34e-7, rate 5.00).
    linf, l2 = _smooth_3d_errors((32, 64, 128))
    assert np.all(_rates(linf) >= 4.7), (linf, _rates(linf))
    assert np.all(_rates(l2) >= 4.7), (l2, _rates(l2))


def test_operator_order_on_a_profile_with_critical_points():
    # φ = exp(sin 2πx): φ_x has critical points (φ_xx = 0) where φ_xxxx ≠ 0. There the
    # Jiang–Shu weights deviate from the linear ones by O(h) (Henrick, Aslam & Powers 2005,
    # J. Comput. Phys. 207, 542), so the pointwise error is O(h⁴) on an O(h)-wide set: the
    # asymptotic rates are 4 in L∞ and 4.5 in L2 (5 in L1). Measured L∞ rates 4.22, 4.78,
    # 4.46 and L2 rates 4.72, 4.81, 4.70 for N = 32..256. The bounds are those asymptotes
    # less 0.1: this is the documented limit of WENO-JS, while a degradation to third order
    # (a wrong candidate-stencil coefficient or linear weight) fails them.
    linf, l2 = [], []
    for n in (32, 64, 128, 256):
        grid = _line_grid(n, 0)
        x = grid.x[:, None, None] * np.ones(grid.shape)
        vel = _uniform_velocity(grid, (1.0, 0.0, 0.0))
        exact = TWO_PI * np.cos(TWO_PI * x) * np.exp(np.sin(TWO_PI * x))
        err = advection_weno5(np.exp(np.sin(TWO_PI * x)), vel, grid, periodic=True) - exact
        linf.append(np.max(np.abs(err)))
        l2.append(np.sqrt(np.mean(err ** 2)))
    assert np.all(_rates(linf) >= 3.9), (linf, _rates(linf))
    assert np.all(_rates(l2) >= 4.4), (l2, _rates(l2))


# ------------------------------------------------------------------------ time stepping
def test_advect_stages_match_explicit_composition(rng):
    # The fused kernel combinations equal the Shu–Osher formulas written out with the
    # operator; the only differences are the order of additions in a*φ0 + b*φ + c*A,
    # i.e. a few ulp of |φ| + dt|A| (bound: 1e-13 absolute on O(1) values).
    grid = Grid((10, 9, 8), upper=(1.0, 0.9, 0.8))
    phi = rng.standard_normal(grid.shape)
    vel = rng.standard_normal((3,) + grid.shape)
    dt = 0.3 * cfl_dt(vel, grid)
    a = lambda f: advection_weno5(f, vel, grid)  # noqa: E731
    euler = phi - dt * a(phi)
    s1 = phi - dt * a(phi)
    s2 = 0.75 * phi + 0.25 * (s1 - dt * a(s1))
    rk3 = phi / 3.0 + 2.0 / 3.0 * (s2 - dt * a(s2))
    np.testing.assert_allclose(advect(phi, vel, grid, dt, "euler"), euler, rtol=0, atol=1e-13)
    np.testing.assert_allclose(advect(phi, vel, grid, dt, "ssp-rk3"), rk3, rtol=0, atol=1e-13)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_out_may_alias_phi(rng, scheme):
    # Documented in-place use: out=phi must give bit-identical results to a fresh output.
    grid = Grid(8)
    phi = rng.standard_normal(grid.shape)
    vel = rng.standard_normal((3,) + grid.shape)
    dt = 0.2 * cfl_dt(vel, grid)
    expected = advect(phi, vel, grid, dt, scheme)
    work = phi.copy()
    result = advect(work, vel, grid, dt, scheme, out=work)
    assert result is work
    np.testing.assert_array_equal(work, expected)
    work = phi.copy()
    advection_weno5(work, vel, grid, out=work)
    np.testing.assert_array_equal(work, advection_weno5(phi, vel, grid))


def _run(phi, vel, grid, t_end, dt, scheme, periodic=True, weights="js"):
    steps = max(1, int(np.ceil(t_end / dt * (1.0 - 1e-12))))  # never a step above dt
    dt = t_end / steps
    out = phi.copy()
    for _ in range(steps):
        advect(out, vel, grid, dt, scheme, periodic=periodic, out=out, weights=weights)
    return out


def test_ssp_rk3_full_transport_fifth_order():
    # sin(2πx) translated one period by u = 1 with dt = 0.5·h₁₆·(h/h₁₆)^{5/3}, so the O(dt³)
    # time error scales as h⁵ and the spatial order shows. Measured L∞ errors 8.44e-3,
    # 2.75e-4, 8.62e-6 at N = 16, 32, 64: rates 4.94, 4.99. Bound 4.7 as for the operator.
    errs = []
    for n in (16, 32, 64):
        grid = _line_grid(n, 0)
        x = grid.mesh()[0]
        dt = 0.5 / 16 * (16.0 / n) ** (5.0 / 3.0)
        phi = _run(np.sin(TWO_PI * x), _uniform_velocity(grid, (1.0, 0.0, 0.0)), grid, 1.0, dt, "ssp-rk3")
        errs.append(np.max(np.abs(phi - np.sin(TWO_PI * x))))
    assert np.all(_rates(errs) >= 4.7), (errs, _rates(errs))


def test_time_order_euler_first_and_ssp_rk3_third():
    # Fixed grid (32 cells), so the error against a semi-discrete reference (SSP-RK3 at
    # CFL 1/160) is the time error alone. Measured rates for CFL 0.4 → 0.05: Euler 1.06,
    # 1.03, 1.02; SSP-RK3 3.009, 3.007, 3.006 (the reference's own error, ~1e-9, is below
    # 0.3 % of the smallest measured one). Bounds ±0.15 around the theoretical orders.
    grid = _line_grid(32, 0)
    x = grid.mesh()[0]
    vel = _uniform_velocity(grid, (1.0, 0.0, 0.0))
    phi0 = np.sin(TWO_PI * x) + 0.3 * np.cos(2 * TWO_PI * x)
    h = grid.spacing[0]
    ref = _run(phi0, vel, grid, 0.25, h / 160, "ssp-rk3")
    for scheme, order in (("euler", 1.0), ("ssp-rk3", 3.0)):
        errs = [np.max(np.abs(_run(phi0, vel, grid, 0.25, c * h, scheme) - ref)) for c in (0.4, 0.2, 0.1, 0.05)]
        rates = _rates(errs)
        assert np.all(np.abs(rates - order) <= 0.15), (scheme, errs, rates)


def _ab2_decay(rate, dts, y0):
    """y' = -rate·y through the steps ``dts`` with adams_bashforth2 on Euler steps (the
    first step Euler), elementwise on the array y0."""
    y, prev, dt_prev = y0, None, None
    for dt in dts:
        euler = y - dt * rate * y
        y, prev = adams_bashforth2(euler, y, dt, prev, dt_prev)
        dt_prev = dt
    return y


def test_adams_bashforth2_is_second_order_with_variable_steps():
    """On y' = -r y (r = 1, 3 on two elements) to t = 1 with steps alternating h and 1.5 h,
    the error against exp(-r t) falls 4x per halving of h (variable-step AB2; the Euler first
    step's local error is O(h²), within the second-order global error). Measured rates 2.09,
    2.04, 2.02 for m = 20 … 160 steps; bound ±0.1. Euler on the same steps: 0.99, 1.00, 1.00."""
    rate = np.array([1.0, 3.0])
    errs_ab2, errs_euler = [], []
    for m in (20, 40, 80, 160):
        h = 1.0 / (1.25 * m)
        dts = np.array([h if k % 2 == 0 else 1.5 * h for k in range(m)])   # sum = 1
        assert dts.sum() == pytest.approx(1.0)
        exact = np.exp(-rate)
        errs_ab2.append(np.max(np.abs(_ab2_decay(rate, dts, np.ones(2)) - exact)))
        y = np.ones(2)
        for dt in dts:
            y = y - dt * rate * y
        errs_euler.append(np.max(np.abs(y - exact)))
    assert np.all(np.abs(_rates(errs_ab2) - 2.0) <= 0.1), errs_ab2
    assert np.all(np.abs(_rates(errs_euler) - 1.0) <= 0.1), errs_euler


def test_adams_bashforth2_formula_and_first_step(rng):
    y = rng.standard_normal((4, 5))
    t_now, t_before = rng.standard_normal((4, 5)), rng.standard_normal((4, 5))
    dt, dt_prev = 0.3, 0.2
    euler = y + dt * t_now
    first, tendency = adams_bashforth2(euler, y, dt)
    np.testing.assert_array_equal(first, euler)            # no history: the Euler step
    np.testing.assert_allclose(tendency, t_now, rtol=1e-12, atol=1e-14)
    out, _ = adams_bashforth2(euler, y, dt, t_before, dt_prev)
    w = dt / dt_prev
    np.testing.assert_allclose(out, y + dt * ((1 + w / 2) * t_now - (w / 2) * t_before), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kwargs, match", [
    ({"dt": 0.0}, "dt"), ({"dt": np.nan}, "dt"),
    ({"previous": np.zeros(3), "dt_previous": 0.1}, "previous"),
    ({"previous": np.zeros((2, 2)), "dt_previous": -1.0}, "dt_previous"),
    ({"old": np.zeros(3)}, "one shape"),
])
def test_adams_bashforth2_bad_input_names_the_argument(kwargs, match):
    args = {"euler": np.ones((2, 2)), "old": np.zeros((2, 2)), "dt": 0.1, **kwargs}
    with pytest.raises(ValueError, match=match):
        adams_bashforth2(args.pop("euler"), args.pop("old"), args.pop("dt"), **args)


def test_ssp_rk3_at_cfl_dt_is_stable_over_many_periods():
    # Ten periods at dt = cfl_dt(cfl=0.5) with the sum criterion on a 3-D field: the WENO5 +
    # SSP-RK3 scheme is dissipative, so max|φ| must not grow (measured: 0.943 → 0.795);
    # forward Euler at this same step reaches 1.9 after
    # two periods and 1.6e17 after ten, so an unstable scheme or a too-large CFL fails.
    grid = Grid(16)
    x, y, z = grid.mesh()
    phi0 = np.sin(TWO_PI * x) * np.cos(TWO_PI * y) * np.sin(TWO_PI * z)
    vel = _uniform_velocity(grid, (1.0, 1.0, 1.0))
    dt = cfl_dt(vel, grid, 0.5)
    phi = _run(phi0, vel, grid, 10.0, dt, "ssp-rk3")
    assert np.max(np.abs(phi)) <= np.max(np.abs(phi0))


# -------------------------------------------------------------- sphere: rigid motions
SPHERE_R = 0.2
SPHERE_C = np.array([0.4, 0.5, 0.5])
BOX_C = np.array([0.5, 0.5, 0.5])


def _heaviside(phi, eps):
    """Regularised Heaviside ½(1 + φ/ε + sin(πφ/ε)/π) on |φ| < ε."""
    out = np.where(phi > eps, 1.0, 0.0)
    band = np.abs(phi) < eps
    p = phi[band] / eps
    out[band] = 0.5 * (1.0 + p + np.sin(np.pi * p) / np.pi)
    return out


def _volume(phi, grid):
    return float(np.sum(1.0 - _heaviside(phi, 1.5 * grid.dx)) * grid.cell_volume)


def _rotate(v, axis, angle):
    """Rodrigues' rotation of vector v about the unit vector axis."""
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * np.dot(axis, v) * (1 - np.cos(angle))


def _sphere_motion(n: int, motion: str, weights: str = "js"):
    """Move the sphere |x − c| − R with SSP-RK3 at cfl_dt(0.5), wall boundaries.

    translation: u = (0.3, 0.2, 0.1) for t = 0.5; rotation: angular velocity π about the
    (1,1,1) axis through the box centre for t = 1 (half a turn). Every point within 0.5 of
    the box centre stays there under the rotation, so no wall value can reach the sphere;
    under the translation the inflow region is 0.15 deep, the sphere ≥ 0.35 from the walls.

    Returns (band error, relative volume error, relative volume change).
    """
    grid = Grid(n)
    pts = np.stack(grid.mesh(), axis=-1)
    phi = np.linalg.norm(pts - SPHERE_C, axis=-1) - SPHERE_R
    if motion == "translation":
        speed = np.array([0.3, 0.2, 0.1])
        t_end = 0.5
        vel = _uniform_velocity(grid, speed)
        centre = SPHERE_C + speed * t_end
    else:
        axis = np.ones(3) / np.sqrt(3.0)
        omega, t_end = np.pi, 1.0
        vel = np.ascontiguousarray(np.moveaxis(omega * np.cross(axis, pts - BOX_C), -1, 0))
        centre = BOX_C + _rotate(SPHERE_C - BOX_C, axis, omega * t_end)
    v0 = _volume(phi, grid)
    phi = _run(phi, vel, grid, t_end, cfl_dt(vel, grid, 0.5), "ssp-rk3", periodic=False, weights=weights)
    exact = np.linalg.norm(pts - centre, axis=-1) - SPHERE_R
    band = np.abs(exact) < 2.0 * grid.dx
    v_exact = _volume(exact, grid)
    return (float(np.max(np.abs(phi - exact)[band])),
            abs(_volume(phi, grid) - v_exact) / v_exact,
            abs(_volume(phi, grid) - v0) / v0)


# Measured at N = 32 (band error max|φ − φ_exact| on |φ_exact| < 2Δx / |V − V_exact|/V_exact
# / |V − V0|/V0, V from the regularised Heaviside with ε = 1.5Δx):
#   translation 1.17e-4 / 1.65e-4 / 2.06e-4,   rotation 2.36e-4 / 4.70e-4 / 4.69e-4;
# for contrast, at the same step, first-order upwind gives band errors 2.1e-2 (translation)
# and 7.5e-2 (rotation) with |V − V0|/V0 = 0.19 and 0.54, and forward Euler + WENO5 gives
# 6.8e-3 / 4.3e-2 (translation) and 2.7e-3 / 6.8e-3 (rotation).
# Bounds are ~1.3× the measured WENO5/SSP-RK3 values: tight enough that the degraded schemes
# fail by one to two orders of magnitude. (The grid-offset noise of the volume measure
# itself, |V_exact(t) − V0|/V0, is 4e-5 at N = 32, 4e-6 at N = 64.)
SPHERE_BOUNDS_32 = {
    "translation": (1.5e-4, 2.2e-4, 2.7e-4),
    "rotation": (3.0e-4, 6.0e-4, 6.0e-4),
}


@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_sphere_rigid_motion_n32(motion):
    band_err, dv_exact, dv0 = _sphere_motion(32, motion)
    b_band, b_exact, b_0 = SPHERE_BOUNDS_32[motion]
    assert band_err <= b_band, band_err
    assert dv_exact <= b_exact, dv_exact
    assert dv0 <= b_0, dv0


@pytest.mark.slow
@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_sphere_rigid_motion_converges(motion):
    # Band error N = 32 → 64 measured 1.17e-4 → 3.08e-6 (translation, rate 5.2) and
    # 2.36e-4 → 5.5e-6 (rotation, 5.4). Bound: rate ≥ 4 — the sphere is only 6.4 cells in
    # radius at N = 32 and the distance function has a kink at the centre (0.2 from the
    # band), so the fifth-order asymptote is not assumed; a first-order scheme gives rate
    # ≈ 1 here (1.2 translation, 0.9 rotation). |V − V_exact| must fall by ≥ 8 (measured
    # 21 and 23; at N = 64 it approaches the 4e-6 grid-offset noise of the volume measure).
    coarse = _sphere_motion(32, motion)
    fine = _sphere_motion(64, motion)
    assert np.log2(coarse[0] / fine[0]) >= 4.0, (coarse, fine)
    assert coarse[1] / fine[1] >= 8.0, (coarse, fine)


# ------------------------------------------------------------ WENO-Z weights ("z")
# Borges, Carmona, Costa & Don (2008), J. Comput. Phys. 227, 3191: τ₅ = |S₁ − S₃|,
# α_k = d_k (1 + (τ₅ / (S_k + ε))²), ε = EPS_WENO_Z on divided differences. The Jiang–Shu
# path ("js", the default) is covered by the tests above, which are unchanged.
@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("amplitude", [1.0, 1e-3])
def test_weno_z_matches_textbook_on_rough_data(rng, periodic, amplitude):
    # As the Jiang–Shu test above, against the paper's form (one division per weight) of
    # the WENO-Z weights on divided differences. The kernel uses undivided differences with
    # ε·h² and a one-division form; both are algebraically identical, so the difference is
    # rounding (measured ≤ 7.4e-16 relative; bound 1e-12, as above). amplitude = 1e-3 makes
    # the divided differences ~1e-3 and the S_k ~1e-6…1e-4, comparable to ε = 1e-6: there a
    # mis-scaled ε (ε/h² or ε·h² in divided units, i.e. an undivided ε of ε or ε·h⁴) changes
    # the result by 1.4e-2 to 0.47 relative (measured on this data with the reference), so
    # the check covers the ε scaling of the undivided kernel too.
    grid = Grid((9, 10, 11), upper=(1.0, 2.0, 0.5))
    phi = amplitude * grid.dx * rng.standard_normal(grid.shape)
    velocity = rng.standard_normal((3,) + grid.shape)
    velocity[rng.random(velocity.shape) < 0.1] = 0.0
    got = advection_weno5(phi, velocity, grid, periodic=periodic, weights="z")
    ref = _ref_advection(phi, velocity, grid, (periodic,) * 3, weights="z")
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    # and the two weight rules do differ on such data (|A_z − A_js| is O(|A|))
    js = advection_weno5(phi, velocity, grid, periodic=periodic)
    assert np.max(np.abs(got - js)) >= 1e-2 * np.max(np.abs(ref))


def test_weights_js_is_the_default_bit_for_bit(rng):
    # weights="js" is the default: same call, same arrays.
    grid = Grid((9, 10, 11))
    phi = rng.standard_normal(grid.shape)
    vel = rng.standard_normal((3,) + grid.shape)
    dt = 0.3 * cfl_dt(vel, grid)
    np.testing.assert_array_equal(advection_weno5(phi, vel, grid, weights="js"),
                                  advection_weno5(phi, vel, grid))
    for scheme in SCHEMES:
        np.testing.assert_array_equal(advect(phi, vel, grid, dt, scheme, weights="js"),
                                      advect(phi, vel, grid, dt, scheme))


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_weno_z_fifth_order_1d_sine_every_axis_and_sign(axis):
    # As the Jiang–Shu sine test. Measured WENO-Z L∞ errors 9.54e-4, 3.04e-5, 9.54e-7,
    # 2.98e-8 at N = 16..128: rates 4.97, 4.99, 5.00 (L2: 5.00, 5.00, 5.00). These are the
    # errors of the linear (optimal) weights to 5 digits, and 7.0–7.2 times below the
    # Jiang–Shu errors at every N (6.82e-3 … 2.09e-7). Bounds: rate 4.7 as above; the
    # N = 128 error below 4e-8 (measured 2.98e-8) and at least 5 times below Jiang–Shu's.
    sizes = (16, 32, 64, 128)
    for sign in (1.0, -1.0):
        linf, l2, linf_js = [], [], []
        for n in sizes:
            grid = _line_grid(n, axis)
            s = grid.mesh()[axis]
            vel = np.zeros((3,) + grid.shape)
            vel[axis] = sign
            exact = sign * TWO_PI * np.cos(TWO_PI * s)
            err = advection_weno5(np.sin(TWO_PI * s), vel, grid, periodic=True, weights="z") - exact
            err_js = advection_weno5(np.sin(TWO_PI * s), vel, grid, periodic=True) - exact
            linf.append(np.max(np.abs(err)))
            l2.append(np.sqrt(np.mean(err ** 2)))
            linf_js.append(np.max(np.abs(err_js)))
        assert np.all(_rates(linf) >= 4.7), (sign, linf, _rates(linf))
        assert np.all(_rates(l2) >= 4.7), (sign, l2, _rates(l2))
        assert linf[-1] < 4e-8, linf
        assert np.all(5.0 * np.array(linf) <= np.array(linf_js)), (linf, linf_js)


@pytest.mark.parametrize("weights", WENO_WEIGHTS)
def test_operator_error_identical_on_the_three_axes_and_both_signs(weights):
    # For each weight rule: along x, y or z the kernel evaluates the same floating-point
    # operations (the other two axes add exact zeros), so the arrays and their errors agree to
    # round-off (bound 1e-12 relative; measured bit-identical).
    # Between u = +1 and u = -1 the problems are mirror images; sin evaluated at mirrored
    # points differs by an ulp, which the operator amplifies to ~ Σ|coef|·eps·|φ|/h ≈ 1e-13
    # at N = 128 (measured 8e-16): an absolute bound of 1e-12 on the L∞ errors.
    for n in (32, 128):
        results, errs = {}, {}
        for axis in range(3):
            grid = _line_grid(n, axis)
            s = grid.mesh()[axis]
            for sign in (1.0, -1.0):
                vel = np.zeros((3,) + grid.shape)
                vel[axis] = sign
                a = advection_weno5(np.sin(TWO_PI * s), vel, grid, periodic=True, weights=weights)
                results[axis, sign] = np.moveaxis(a, axis, 0)  # the varying axis first
                errs[axis, sign] = np.max(np.abs(a - sign * TWO_PI * np.cos(TWO_PI * s)))
        for sign in (1.0, -1.0):
            scale = np.max(np.abs(results[0, sign]))
            for axis in (1, 2):
                assert np.max(np.abs(results[axis, sign] - results[0, sign])) <= 1e-12 * scale
                assert abs(errs[axis, sign] - errs[0, sign]) <= 1e-12 * errs[0, sign]
        assert abs(errs[0, 1.0] - errs[0, -1.0]) <= 1e-12


def _smooth_3d_errors_weights(sizes, weights):
    linf, l2 = [], []
    for n in sizes:
        grid = Grid(n, upper=(1.0, 2.0, 1.0))
        phi, vel, exact = _smooth_3d(grid)
        err = advection_weno5(phi, vel, grid, periodic=True, weights=weights) - exact
        linf.append(np.max(np.abs(err)))
        l2.append(np.sqrt(np.mean(err ** 2)))
    return linf, l2


def test_weno_z_fifth_order_3d_varying_velocity():
    # The 3-D problem of test_operator_fifth_order_3d_varying_velocity with WENO-Z.
    # Measured L∞ 1.56e-3, 4.91e-5, 1.53e-6 at N = 16, 32, 64: rates 4.99, 5.00 (L2: 5.00,
    # 5.00), errors 7× below Jiang–Shu's (1.10e-2, 3.46e-4, 1.07e-5). Bound 4.7 as above;
    # the N = 64 error below 2e-6 (measured 1.53e-6; Jiang–Shu's is 1.07e-5).
    linf, l2 = _smooth_3d_errors_weights((16, 32, 64), "z")
    assert np.all(_rates(linf) >= 4.7), (linf, _rates(linf))
    assert np.all(_rates(l2) >= 4.7), (l2, _rates(l2))
    assert linf[-1] < 2e-6, linf


def test_weno_z_keeps_fifth_order_at_critical_points():
    # φ = exp(sin 2πx) as in test_operator_order_on_a_profile_with_critical_points, where the
    # Jiang–Shu L∞ rate drops toward 4. With p = 2 the WENO-Z weights deviate from d by
    # O(h²) there (Borges et al. 2008), so the scheme stays fifth order. Measured for
    # N = 32, 64, 128, 256:
    #   L∞  z  4.03e-3, 7.90e-5, 2.50e-6, 7.85e-8  rates 5.67, 4.98, 5.00 (L2 5.37, 5.07, 4.98)
    #       js 9.73e-3, 5.21e-4, 1.89e-5, 8.60e-7  rates 4.22, 4.78, 4.46 (L2 4.72, 4.81, 4.70)
    #   linear weights (ω = d): 2.39e-3, 7.90e-5, 2.50e-6, 7.85e-8.
    # Bounds: WENO-Z rates ≥ 4.7 (fifth order, as the other tests; its smallest measured rate
    # is 4.98, Jiang–Shu's L∞ rates go down to 4.22); WENO-Z error below Jiang–Shu's by a
    # factor ≥ 2 at every N (measured 2.4, 6.6, 7.6, 11: the gap widens with the rate
    # difference); from N = 64 on, WENO-Z's L∞ error is within 1 % of the linear-weight error
    # (measured: equal to 5 digits). The Jiang–Shu rate below 4.5 is checked too, so the
    # problem does discriminate between the two rules.
    sizes = (32, 64, 128, 256)
    errs = {w: ([], []) for w in ("z", "js", "linear")}
    for n in sizes:
        grid = _line_grid(n, 0)
        x = grid.x[:, None, None] * np.ones(grid.shape)
        vel = _uniform_velocity(grid, (1.0, 0.0, 0.0))
        phi = np.exp(np.sin(TWO_PI * x))
        exact = TWO_PI * np.cos(TWO_PI * x) * phi
        for w in ("z", "js", "linear"):
            if w == "linear":
                a = _ref_advection(phi, vel, grid, (True,) * 3, weights="linear")
            else:
                a = advection_weno5(phi, vel, grid, periodic=True, weights=w)
            errs[w][0].append(np.max(np.abs(a - exact)))
            errs[w][1].append(np.sqrt(np.mean((a - exact) ** 2)))
    z_linf, z_l2 = (np.array(e) for e in errs["z"])
    js_linf = np.array(errs["js"][0])
    lin_linf = np.array(errs["linear"][0])
    assert np.all(_rates(z_linf) >= 4.7), (z_linf, _rates(z_linf))
    assert np.all(_rates(z_l2) >= 4.7), (z_l2, _rates(z_l2))
    assert np.all(2.0 * z_linf <= js_linf), (z_linf, js_linf)
    assert np.all(np.abs(z_linf[1:] - lin_linf[1:]) <= 1e-2 * lin_linf[1:]), (z_linf, lin_linf)
    assert np.min(_rates(js_linf)) < 4.5, (js_linf, _rates(js_linf))


@pytest.mark.parametrize("weights", WENO_WEIGHTS)
def test_no_overshoot_at_a_kink(weights):
    # φ = periodic distance to a point c (kinks at c and c + 1/2; φ_x = ±1 elsewhere). Both
    # nonlinear rules select the one-sided smooth stencils at the kinks: measured
    # max|∂φ| − 1 ≤ 7e-11 at N = 32, 64, 128 (the residual weight of the crossing stencil,
    # ~(ε/S)² — for JS and Z alike), where the linear weights overshoot by 0.14, 0.26, 0.07.
    # Bound 1e-9. Cells whose upwind stencil does not reach a kink see linear data: exact
    # to rounding (measured ≤ 1.1e-14; bound 1e-12).
    for n in (32, 64, 128):
        grid = _line_grid(n, 0)
        h = grid.spacing[0]
        c = 0.3 + 0.37 * h  # off the cell centres and faces
        x = grid.x[:, None, None] * np.ones(grid.shape)
        signed = (x - c + 0.5) % 1.0 - 0.5
        phi = np.abs(signed)
        for sign in (1.0, -1.0):
            vel = _uniform_velocity(grid, (sign, 0.0, 0.0))
            slope = advection_weno5(phi, vel, grid, periodic=True, weights=weights) / sign
            assert np.max(np.abs(slope)) - 1.0 <= 1e-9, (n, sign, np.max(np.abs(slope)))
            far = np.minimum(np.abs(signed), 0.5 - np.abs(signed)) > 3.5 * h
            assert np.max(np.abs(slope - np.sign(signed))[far]) <= 1e-12


# Measured at N = 32 with weights="z" (same quantities as SPHERE_BOUNDS_32):
#   translation 1.12e-4 / 1.35e-6 / 4.24e-5,   rotation 1.80e-4 / 2.17e-6 / 3.29e-6;
# with Jiang–Shu (above) 1.17e-4 / 1.65e-4 / 2.06e-4 and 2.36e-4 / 4.70e-4 / 4.69e-4: the
# band error is similar, the volume error |V − V_exact| is 120× (translation) and 220×
# (rotation) smaller. |V − V0|/V0 of the translation is then the 4e-5 grid-offset noise of
# the volume measure itself. Bounds ~1.3× the measured values, as for Jiang–Shu; the
# volume bounds are 75× (translation) and 170× (rotation) below the Jiang–Shu values.
SPHERE_BOUNDS_32_Z = {
    "translation": (1.5e-4, 1.8e-6, 5.5e-5),
    "rotation": (2.4e-4, 2.8e-6, 4.3e-6),
}


@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_sphere_rigid_motion_n32_weno_z(motion):
    band_err, dv_exact, dv0 = _sphere_motion(32, motion, weights="z")
    b_band, b_exact, b_0 = SPHERE_BOUNDS_32_Z[motion]
    assert band_err <= b_band, band_err
    assert dv_exact <= b_exact, dv_exact
    assert dv0 <= b_0, dv0


# --------------------------------------------------------------------------- cfl_dt
def test_cfl_dt_value(rng):
    # dt = cfl / max(|u|/dx + |v|/dy + |w|/dz); same formula in numpy, rounding only.
    grid = Grid((8, 10, 12), upper=(1.0, 2.0, 0.6))
    vel = rng.standard_normal((3,) + grid.shape)
    h = np.asarray(grid.spacing)[:, None, None, None]
    expected = 0.5 / np.max(np.sum(np.abs(vel) / h, axis=0))
    assert cfl_dt(vel, grid) == pytest.approx(expected, rel=1e-14)
    assert cfl_dt(vel, grid, cfl=0.25) == pytest.approx(0.5 * expected, rel=1e-14)
    vel[:, 3, 4, 5] = [40.0, -30.0, 20.0]  # one fast cell sets the limit
    fast = 40.0 / grid.spacing[0] + 30.0 / grid.spacing[1] + 20.0 / grid.spacing[2]
    assert cfl_dt(vel, grid, cfl=0.8) == pytest.approx(0.8 / fast, rel=1e-14)


def test_cfl_dt_zero_velocity_is_infinite():
    grid = Grid(8)
    assert cfl_dt(np.zeros((3,) + grid.shape), grid) == np.inf


# ------------------------------------------------------------------------- bad input
def _inputs():
    grid = Grid(8)
    return grid, np.zeros(grid.shape), np.zeros((3,) + grid.shape)


@pytest.mark.parametrize("bad_shape", [(3, 8, 8, 9), (8, 8, 8), (2, 8, 8, 8), (3, 8, 8, 8, 1)])
def test_velocity_shape_mismatch_raises(bad_shape):
    grid, phi, _ = _inputs()
    bad = np.zeros(bad_shape)
    with pytest.raises(ValueError, match="velocity"):
        advection_weno5(phi, bad, grid)
    with pytest.raises(ValueError, match="velocity"):
        advect(phi, bad, grid, 0.01)
    with pytest.raises(ValueError, match="velocity"):
        cfl_dt(bad, grid)


def test_phi_shape_mismatch_raises():
    grid, _, vel = _inputs()
    with pytest.raises(ValueError, match="phi"):
        advection_weno5(np.zeros((8, 8, 9)), vel, grid)
    with pytest.raises(ValueError, match="phi"):
        advect(np.zeros((8, 8)), vel, grid, 0.01)


@pytest.mark.parametrize("dt", [np.nan, np.inf, -np.inf, -0.1, 0.0, None, "0.1x"])
def test_bad_dt_raises(dt):
    grid, phi, vel = _inputs()
    with pytest.raises(ValueError, match="dt"):
        advect(phi, vel, grid, dt)


@pytest.mark.parametrize("scheme", ["rk4", "Euler", "", None, "ssp_rk3"])
def test_unknown_scheme_raises(scheme):
    grid, phi, vel = _inputs()
    with pytest.raises(ValueError, match="scheme"):
        advect(phi, vel, grid, 0.01, scheme)


@pytest.mark.parametrize("weights", ["JS", "Z", "weno-z", "", None, 1, ("js",)])
def test_unknown_weights_raises(weights):
    grid, phi, vel = _inputs()
    with pytest.raises(ValueError, match="weights must be one of"):
        advection_weno5(phi, vel, grid, weights=weights)
    with pytest.raises(ValueError, match="weights"):
        advect(phi, vel, grid, 0.01, weights=weights)
    with pytest.raises(ValueError, match="weights"):
        advect(phi, vel, grid, 0.01, "ssp-rk3", weights=weights)


@pytest.mark.parametrize("cfl", [0.0, -0.5, np.nan, np.inf, "half"])
def test_bad_cfl_raises(cfl):
    grid, _, vel = _inputs()
    with pytest.raises(ValueError, match="cfl"):
        cfl_dt(vel, grid, cfl)


def test_non_finite_velocity_raises_in_cfl_dt():
    grid, _, vel = _inputs()
    vel[1, 2, 3, 4] = np.nan
    with pytest.raises(ValueError, match="velocity"):
        cfl_dt(vel, grid)


@pytest.mark.parametrize("periodic", ["yes", (True, False), 1, (1, 0, 0)])
def test_bad_periodic_raises(periodic):
    grid, phi, vel = _inputs()
    with pytest.raises(ValueError, match="periodic"):
        advection_weno5(phi, vel, grid, periodic=periodic)


@pytest.mark.parametrize("out", [np.zeros((8, 8, 9)), np.zeros((8, 8, 8), dtype=np.float32),
                                 np.zeros((8, 8, 16))[:, :, ::2], [0.0]])
def test_bad_out_raises(out):
    grid, phi, vel = _inputs()
    with pytest.raises(ValueError, match="out"):
        advection_weno5(phi, vel, grid, out=out)
    with pytest.raises(ValueError, match="out"):
        advect(phi, vel, grid, 0.01, out=out)
