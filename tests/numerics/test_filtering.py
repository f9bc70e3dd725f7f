"""The low-pass filter of φ and r0 (vesiflow.numerics.filtering): transfer function, exactness on
polynomials, order of accuracy at the walls and inside, stability under repetition, the
checkerboard, and its use by the stepper."""

import math

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import params as params_module
from vesiflow.model.params import Params
from vesiflow.numerics import filtering


def pair_rate(n0, n1, e0, e1):
    return math.log(e0 / e1) / math.log(n1 / n0)


@pytest.mark.parametrize("order", [4, 8, 16, 24])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_transfer_function_of_a_periodic_mode(order, axis):
    """A periodic Fourier mode is an eigenfunction: multiplied by 1 − sin^{2p}(θ/2), θ = kΔx."""
    shape = (24, 20, 16)
    n = shape[axis]
    for k in (1, 3, n // 4, n // 2 - 1, n // 2):
        idx = np.indices(shape)[axis]
        f = np.cos(2 * np.pi * k * idx / n + 0.3)
        g = filtering.lowpass(f, order, periodic=True)
        theta = 2 * np.pi * k / n
        np.testing.assert_allclose(g, filtering.transfer(theta, order) * f, rtol=0, atol=1e-13)


@pytest.mark.parametrize("strength", [0.0, 0.3, 1.0])
def test_transfer_function_at_a_strength(strength):
    """F_σ = 1 − σ(−δ²/4)^p: a periodic mode is multiplied by 1 − σ sin^{2p}(θ/2) per axis."""
    n = 16
    i, j, k = np.indices((n, n, n))
    f = np.cos(2 * np.pi * 5 * i / n) * np.cos(2 * np.pi * 7 * k / n)
    g = filtering.LowPass(f.shape, 16, periodic=True)(f, strength=strength)
    expected = (filtering.transfer(2 * np.pi * 5 / n, 16, strength) * filtering.transfer(0.0, 16, strength)
                * filtering.transfer(2 * np.pi * 7 / n, 16, strength))
    np.testing.assert_allclose(g, expected * f, rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match=r"strength must be in \[0, 1\]"):
        filtering.LowPass(f.shape, 16)(f, strength=1.5)


def test_stencil_is_the_binomial_power_of_the_second_difference():
    c = filtering.stencil(16)
    assert c.shape == (17,) and np.allclose(c, c[::-1])
    assert math.isclose(c.sum(), 0.0, abs_tol=1e-15)                      # kills constants
    assert math.isclose(np.sum(c * (-1.0) ** np.arange(-8, 9)), 1.0)       # and all of the checkerboard
    assert c[8] == math.comb(16, 8) / 4 ** 8


def test_quintic_polynomials_pass_unchanged_with_walls():
    grid = Grid((12, 14, 16))
    x, y, z = grid.mesh()
    f = 1 + x ** 5 - 2 * y ** 4 * z + z ** 3 * x ** 2 - 3 * x * y * z
    np.testing.assert_allclose(filtering.lowpass(f, 16), f, rtol=0, atol=1e-13)


@pytest.mark.parametrize("periodic", [True, False])
def test_checkerboard_is_removed_in_one_application(periodic):
    """Periodic: everywhere. With walls: at least p cells from them (nearer, the stencil reads
    the quintic extrapolation of the oscillation, and one application only damps it)."""
    grid = Grid(24)
    x, y, z = grid.mesh()
    w = 2 * np.pi
    smooth = np.sin(w * x) * np.cos(w * y) + np.cos(w * z)   # periodic on the box
    i, j, k = np.indices(grid.shape)
    g = filtering.lowpass(smooth + 0.1 * (-1.0) ** (i + j + k), 16, periodic=periodic)
    region = (slice(None),) * 3 if periodic else (slice(8, 16),) * 3
    # what is left is the filter's error on the smooth part: sin^16(π/24) ~ 1e-14 here
    assert np.abs(g - smooth)[region].max() < 1e-10
    if not periodic:
        assert np.abs(g - smooth).max() < 0.1


def test_order_of_accuracy_inside_and_at_the_walls():
    """|F f − f| on a smooth non-periodic f: O(Δx⁶) overall (quintic wall ghosts) and O(Δx^{2p})
    away from the walls; the x, y and z passes give the same errors."""
    wall_err, inner_err, per_axis = {}, {}, {}
    for n in (16, 32, 64):
        grid = Grid(n)
        x, y, z = grid.mesh()
        errs = []
        for a, c in enumerate((x, y, z)):
            f = np.exp(np.sin(3 * c + 0.2))
            d = np.abs(filtering.lowpass(f, 8) - f)
            errs.append(d.max())
            if a == 0:
                wall_err[n] = d.max()
                inner_err[n] = d[n // 4: 3 * n // 4].max()
        per_axis[n] = errs
        np.testing.assert_allclose(errs, errs[0], rtol=0, atol=1e-14)
    assert pair_rate(16, 32, wall_err[16], wall_err[32]) > 5.5
    assert pair_rate(32, 64, wall_err[32], wall_err[64]) > 5.5
    assert pair_rate(16, 32, inner_err[16], inner_err[32]) > 7.5     # order 2p = 8


def test_repeated_application_is_stable_and_keeps_resolved_modes():
    """1000 applications (a long run's worth of steps) with walls: noise stays bounded and its
    near-grid-scale part (θ > 3π/4 along an axis) is gone, while a resolved smooth field
    moves by at most 1000 times its O(Δx⁶) error per application."""
    rng = np.random.default_rng(7)
    grid = Grid(24)
    x, y, z = grid.mesh()
    smooth = np.cos(2 * np.pi * x) * (y - 0.5) + 0.3 * np.sin(np.pi * z)
    noise = 0.05 * rng.standard_normal(grid.shape)
    F = filtering.LowPass(grid.shape, 16)
    g, s = noise.copy(), smooth.copy()
    once = np.abs(F(smooth) - smooth).max()
    for _ in range(1000):
        F(g, out=g)
        F(s, out=s)
    assert np.abs(g).max() <= np.abs(noise).max()
    from scipy.fft import dctn
    high = np.zeros(grid.shape, dtype=bool)
    for a in range(3):
        high |= (np.indices(grid.shape)[a] > 3 * grid.shape[a] // 4)
    before, after = (np.sum(dctn(v, norm="ortho")[high] ** 2) for v in (noise, g))
    assert after < 1e-2 * before
    assert np.abs(s - smooth).max() <= 1000 * once + 1e-12
    assert np.abs(s - smooth).max() < 1e-3


def test_order_zero_is_the_identity_and_bad_input_is_refused():
    f = np.random.default_rng(1).standard_normal((8, 8, 8))
    np.testing.assert_array_equal(filtering.lowpass(f, 0), f)
    with pytest.raises(ValueError, match="filter order must be one of"):
        filtering.lowpass(f, 5)
    with pytest.raises(ValueError, match="at least 6 cells"):
        filtering.LowPass((8, 8, 5))
    with pytest.raises(ValueError, match="must have shape"):
        filtering.LowPass((8, 8, 8))(np.zeros((8, 8, 9)))
    with pytest.raises(ValueError, match="periodic must be"):
        filtering.LowPass((8, 8, 8), periodic=(True, False))


def test_stepper_filters_with_the_strength_dt_over_filter_time():
    """One step with the filter equals the unfiltered step followed by F_σ, σ = dt/τ_f."""
    import dataclasses

    from vesiflow.model import shapes, stepping
    grid = Grid(16)
    phi = shapes.sphere(grid, 0.3)
    p = Params(time_stepping="stabilised", filter_order=16, filter_time=1.0)
    raw = stepping.Stepper(grid, dataclasses.replace(p, filter_order=0))
    fil = stepping.Stepper(grid, p)
    s0, s1 = raw.initial_state(phi), fil.initial_state(phi)
    dt = raw.stable_dt(s0)
    a, b = raw.step(s0, dt), fil.step(s1, dt)
    F = filtering.LowPass(grid.shape, 16)
    np.testing.assert_array_equal(b.phi, F(a.phi, strength=dt / 1.0))
    np.testing.assert_array_equal(b.r0, F(a.r0, strength=dt / 1.0))
    assert not np.array_equal(a.phi, b.phi)


def test_params_offer_the_filter_orders_of_the_module():
    assert params_module._FILTER_ORDERS == filtering.FILTER_ORDERS
    assert Params().filter_order == 0 and Params(filter_order=16).filter_order == 16
    with pytest.raises(ValueError, match="filter_time"):
        Params(filter_time=0.0)
    with pytest.raises(ValueError, match="filter_order = 7 is not allowed"):
        Params(filter_order=7)
    with pytest.raises(ValueError, match="filter_order"):
        Params(filter_order=True)
