"""Closest-point signed distance of the zero set (vesiflow.numerics.closest_point): convergence on a
sphere described by a distorted φ, the bending energy of the zero set, signs, bad input."""

import math

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import closest_point, forces


def _sphere(n, distort=True):
    grid = Grid(n)
    x, y, z = grid.mesh()
    exact = np.sqrt((x - 0.5) ** 2 + (y - 0.47) ** 2 + (z - 0.52) ** 2) - 0.3
    # |∇φ| varies by ±40 % along the surface and across it; the zero set is the sphere
    phi = exact * (1 + 0.4 * np.sin(7 * x) * np.cos(5 * y)) if distort else exact
    return grid, phi, exact


def _band_errors(ns):
    errs = {}
    for n in ns:
        grid, phi, exact = _sphere(n)
        d, residual = closest_point.signed_distance(phi, grid)
        band = np.abs(exact) < 3 * grid.dx
        errs[n] = np.abs(d - exact)[band].max()
        assert residual < 1e-4
    return errs


def _rate(errs, a, b):
    return math.log(errs[a] / errs[b]) / math.log(b / a)


def test_distance_of_a_distorted_sphere_converges_at_high_order():
    """Band error (|exact| < 3Δx): measured 2.3e-3 and 7.6e-5 at 16³ and 32³ (rate 4.9; the
    quintic spline's zero set converges at ~6th order); the rate must exceed 4."""
    errs = _band_errors((16, 32))
    assert _rate(errs, 16, 32) > 4.0, errs
    assert errs[32] < 2e-4


@pytest.mark.slow
def test_distance_keeps_converging_at_48_and_64():
    """Measured 6.3e-6 at 48³ and 5.3e-7 at 64³ (rates 6.1 from 32³, 8.6 from 48³)."""
    errs = _band_errors((32, 48, 64))
    assert _rate(errs, 32, 48) > 4.0 and _rate(errs, 48, 64) > 4.0, errs
    assert errs[64] < 1e-5


def test_signs_and_the_clipped_far_field():
    grid, phi, exact = _sphere(24)
    d, _ = closest_point.signed_distance(phi, grid, band_cells=3.0)
    assert np.array_equal(d < 0, phi < 0)
    far = np.abs(exact) > 5 * grid.dx
    np.testing.assert_array_equal(np.abs(d[far]), 3.0 * grid.dx)


def test_bending_energy_of_the_zero_set_ignores_the_distortion():
    """On the distorted φ the regularised energy is off by 0.05 %; on its closest-point distance
    it equals the exact distance's to 1e-5 (measured 1.2e-5 at 32³: tolerance 1e-4)."""
    grid, phi, exact = _sphere(32)
    e_exact = forces.bending_energy(exact, grid)
    e_zero = closest_point.zero_set_bending_energy(phi, grid)
    assert abs(e_zero / e_exact - 1) < 1e-4
    assert abs(forces.bending_energy(phi, grid) / e_exact - 1) > 2 * abs(e_zero / e_exact - 1)


def test_a_prolate_keeps_its_energy():
    grid = Grid(32)
    phi = shapes.prolate(grid, 0.9, R0=0.2)          # an exact distance already
    e = forces.bending_energy(phi, grid)
    assert abs(closest_point.zero_set_bending_energy(phi, grid) / e - 1) < 2e-3   # measured 6e-4


def test_bad_input_is_refused():
    grid, phi, _ = _sphere(16)
    with pytest.raises(ValueError, match="band_cells must be in"):
        closest_point.signed_distance(phi, grid, band_cells=0.5)
    with pytest.raises(ValueError, match="iterations must be an integer"):
        closest_point.signed_distance(phi, grid, iterations=0)
    with pytest.raises(ValueError, match="grid's shape"):
        closest_point.signed_distance(phi[1:], grid)
    with pytest.raises(ValueError, match="equal spacings"):
        closest_point.signed_distance(np.zeros((16, 16, 8)), Grid((16, 16, 8)))
