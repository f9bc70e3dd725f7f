"""Convergence of area, volume, τ and bending energy on the paper's shapes (issue: foundation).

Exact values are closed forms (vesiflow.model.shapes.geometry) and, for ∫H² dS of a spheroid, a 1D
quadrature of its principal curvatures. Measured at N = 32, 64, 128 (bench/geometry_convergence.py):

  paper ellipsoid (c = 0.1 = 3.2 cells at 32³), corrected S, V, τ (vesiflow.numerics.integrals):
      relative errors S -5.3e-3, 4.0e-4, 4.6e-5; V 1.7e-3, 1.0e-5, -5.1e-7; τ 9.8e-3, -5.9e-4, -6.9e-5
      orders S 3.7/3.1, V 7.4/4.3, τ 4.1/3.1; e (plain ∫H²) -1.6e-1, -5.6e-2, -9.4e-3: 1.5/2.6
  spheroid a = b = 0.3, c = 0.2: corrected |dV/V| ≤ 1e-5, |dS/S| ≤ 3e-4 (no rate: see
      test_integrals.test_corrected_integrals_accuracy); plain V order 2.00/2.00; e 1.6/1.8
"""

import numpy as np
import pytest
from scipy.integrate import quad

import vesiflow as vf
from vesiflow.numerics import integrals

NS = (32, 64, 128)
M2 = 1.0 / 3.0 - 2.0 / np.pi ** 2


def spheroid_willmore(a, c):
    """∫H² dS of x²/a² + y²/a² + z²/c² = 1 by quadrature of κ_meridian + κ_parallel."""
    def integrand(t):
        s, co = np.sin(t), np.cos(t)
        w = np.sqrt(a ** 2 * co ** 2 + c ** 2 * s ** 2)
        return (a * c / w ** 3 + c / (a * w)) ** 2 * 2 * np.pi * a * s * w
    return quad(integrand, 0, np.pi, epsabs=1e-13, epsrel=1e-13, limit=200)[0]


def errors(axes, ns=NS):
    a, b, c = axes
    info = vf.shapes.geometry("ellipsoid", a=a, b=b, c=c)
    rows = []
    for n in ns:
        grid = vf.Grid(n)
        phi = vf.shapes.ellipsoid(grid, a=a, b=b, c=c)
        s, v = integrals.area_and_volume(phi, grid)
        rows.append([s / info.area - 1, v / info.volume - 1,
                     integrals.tau_from_area_volume(s, v) / info.tau - 1, vf.willmore_energy(phi, grid),
                     vf.volume(phi, grid, corrected=False) / info.volume - 1])
    return info, np.array(rows)


def rates(err):
    return np.log2(np.abs(err[:-1]) / np.abs(err[1:]))


@pytest.fixture(scope="module")
def paper_ellipsoid():
    return errors((0.35, 0.35, 0.1))


@pytest.fixture(scope="module")
def spheroid():
    return errors((0.3, 0.3, 0.2))


def test_paper_ellipsoid_second_order(paper_ellipsoid):
    info, rows = paper_ellipsoid
    e_exact = spheroid_willmore(0.35, 0.1)
    err_e = rows[:, 3] / e_exact - 1
    r_s, r_v, r_tau, r_e = rates(rows[:, 0]), rates(rows[:, 1]), rates(rows[:, 2]), rates(err_e)
    # Corrected S, V, τ: the leading bias is gone; measured orders ≥ 3 on both pairs. Asserted:
    # better than second order, and τ within 1e-3 from 64³ on.
    assert np.all(r_v > 2.5) and np.all(r_s > 2.5) and np.all(r_tau > 2.5), (r_s, r_v, r_tau)
    assert abs(rows[1, 2]) < 1e-3
    # ∫H² dS: the rim (radius of curvature c²/a = 0.029 = 0.9 cells at 32³) is unresolved at 32³,
    # so the coarse pair is pre-asymptotic (1.5); the fine pair must be second order.
    assert r_e[-1] > 1.8 and r_e[0] > 1.2, r_e
    assert abs(err_e[-1]) < 1.5e-2


def test_spheroid_second_order(spheroid):
    info, rows = spheroid
    e_exact = spheroid_willmore(0.3, 0.2)
    err_e = rows[:, 3] / e_exact - 1
    assert np.all(np.abs(rates(rows[:, 4]) - 2.0) < 0.05)          # plain volume: pure ε² bias
    assert np.all(np.abs(rows[:, 1]) < 1.5e-5), rows[:, 1]          # corrected volume
    assert np.all(np.abs(rows[:, 2]) < 5e-4), rows[:, 2]            # corrected τ
    assert np.all(rates(err_e) > 1.5) and abs(err_e[-1]) < 1e-3, err_e
    # corrected area: below the delta's quadrature-error bound 5e-4 (measured ≤ 1.6e-4)
    assert np.all(np.abs(rows[:, 0]) < 5e-4), rows[:, 0]


def test_paper_shapes_discrete_tau_tends_to_exact(paper_ellipsoid):
    # Closed forms: the paper's "τ = 0.6" and "0.77" are 0.643527 and 0.765277 rounded.
    assert vf.shapes.geometry("ellipsoid", **vf.shapes.PAPER_ELLIPSOID).tau == pytest.approx(0.643527, abs=5e-7)
    assert vf.shapes.geometry("dumbbell", **vf.shapes.PAPER_DUMBBELL).tau == pytest.approx(0.765277, abs=5e-7)
    info, rows = paper_ellipsoid
    # discrete τ at 128³ within 1e-4 of the exact τ (measured 6.9e-5), far from the paper's 0.6
    assert abs(rows[-1, 2]) < 1e-4
    dumb = vf.shapes.geometry("dumbbell", **vf.shapes.PAPER_DUMBBELL)
    plain, corrected = [], []
    for n in NS:
        grid = vf.Grid(n)
        phi = vf.shapes.dumbbell(grid, **vf.shapes.PAPER_DUMBBELL)
        plain.append(vf.reduced_volume(phi, grid, corrected=False) / dumb.tau - 1)
        corrected.append(vf.reduced_volume(phi, grid) / dumb.tau - 1)
    # plain τ: measured 2.8e-2, 8.1e-3, 1.6e-3 (orders 1.8, 2.3). The dumbbell's concave creases
    # (min of the three level sets) have unbounded curvature, outside the smooth-surface bias
    # expansion, so the corrected τ is only better than 2e-3 (measured 1.8e-3, 5.4e-4, -8.8e-4).
    assert np.all(rates(np.array(plain)) > 1.7), plain
    assert np.all(np.abs(corrected) < 2e-3), corrected


def test_orientations_agree():
    # The paper's ellipsoid with its short axis along x, y or z: the cell-centred grid is symmetric
    # under axis permutations about the box centre, so every integral agrees to round-off.
    grid = vf.Grid(48)
    values = []
    for axes in ((0.1, 0.35, 0.35), (0.35, 0.1, 0.35), (0.35, 0.35, 0.1)):
        phi = vf.shapes.ellipsoid(grid, *axes)
        values.append([vf.area(phi, grid), vf.volume(phi, grid), vf.willmore_energy(phi, grid)])
    values = np.array(values)
    np.testing.assert_allclose(values, values[[2, 2, 2]], rtol=1e-11)
