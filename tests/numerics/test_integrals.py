"""Membrane integrals (eqs 21, 23, 28) against closed forms, with asserted convergence orders.

Leading errors for an exact signed distance with ε = 1.5 Δx (module doc of vesiflow.numerics.integrals):
the regularisation biases the volume by (m₂ε²/2)∫H ds and the area by 4π m₂ ε² (genus 0), both
O(Δx²); the centred |∇φ| adds another O(Δx²) to the area, of the opposite sign, so the area's
error is smaller than its parts and can change sign (seen for spheres between 64³ and 128³).
"""

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.numerics import integrals, regularization

M2 = 1.0 / 3.0 - 2.0 / np.pi ** 2  # ∫ r² ζ(r) dr
OFFSET = np.array([0.0123, -0.0071, 0.0042])  # keeps shapes off the grid's symmetry planes


def sphere_phi(grid, radius, center=None):
    c = grid.center + OFFSET if center is None else np.asarray(center)
    X, Y, Z = grid.mesh()
    return np.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2) - radius


def torus_phi(grid, R, r, axis=2):
    """Exact signed distance of a torus with its symmetry axis along ``axis`` through the centre."""
    rel = [m - c for m, c in zip(grid.mesh(), grid.center)]
    along = rel[axis]
    rho = np.sqrt(sum(rel[a] ** 2 for a in range(3) if a != axis))
    return np.sqrt((rho - R) ** 2 + along ** 2) - r


def torus_willmore(R, r):
    """∫ H² dS of a torus (H = κ1 + κ2): 4π² R² / (r √(R² − r²)); 8π² for the Clifford torus."""
    return 4 * np.pi ** 2 * R ** 2 / (r * np.sqrt(R ** 2 - r ** 2))


def pairwise_rates(errors):
    return np.diff(-np.log(np.abs(errors))) / np.log(2.0)


def test_delta_partition_of_unity_for_grid_planes(rng):
    # ε/Δx = 1.5: the discrete 1D sum of the cosine kernel is exactly 1 for any offset (the
    # kernel's Fourier transform vanishes at all aliases); a generic ε/Δx = 1.3 is not.
    h = 1.0 / 64
    x = (np.arange(-20, 21)) * h
    for offset in rng.uniform(0, h, 5):
        s = regularization.cutoff((x - offset) / (1.5 * h)).sum() * h / (1.5 * h)
        assert s == pytest.approx(1.0, abs=1e-13)
    s = [regularization.cutoff((x - o) / (1.3 * h)).sum() / 1.3 for o in rng.uniform(0, h, 5)]
    assert np.ptp(s) > 1e-4


def test_heaviside_derivative_is_the_delta():
    r = np.linspace(-1.2, 1.2, 2001)
    dh = np.gradient(regularization.cutoff_integral(r), r)
    np.testing.assert_allclose(dh, regularization.cutoff(r), atol=2e-5)  # O(Δr²) of np.gradient
    assert regularization.cutoff_integral(-1.0) == 0.0 and regularization.cutoff_integral(1.0) == 1.0


@pytest.mark.parametrize("radius", [0.15, 0.2, 0.3])
def test_sphere_integrals_and_unit_energy(radius):
    grid = Grid(64)
    phi = sphere_phi(grid, radius)
    eps = 1.5 * grid.dx
    exact_s, exact_v = 4 * np.pi * radius ** 2, 4 / 3 * np.pi * radius ** 3
    # plain regularised volume: the predicted bias 3 m₂ ε²/R² (0.24–0.96 %) is matched to 1e-5
    v_raw = integrals.volume(phi, grid, corrected=False)
    assert v_raw / exact_v - 1 == pytest.approx(3 * M2 * eps ** 2 / radius ** 2, abs=1e-5)
    # plain area: within the bias bound m₂ε²/R² (the second-order |∇φ| error partly cancels it)
    assert abs(integrals.area(phi, grid, corrected=False) / exact_s - 1) < M2 * eps ** 2 / radius ** 2
    # corrected: the leading bias removed, what is left is the delta's quadrature error
    # (measured |dV/V| ≤ 1e-5, |dS/S| ≤ 3e-4 over N = 32…160, see test_corrected_integrals_accuracy)
    assert integrals.volume(phi, grid) / exact_v - 1 == pytest.approx(0.0, abs=2e-5)
    assert integrals.area(phi, grid) / exact_s - 1 == pytest.approx(0.0, abs=5e-4)
    assert integrals.reduced_volume(phi, grid) == pytest.approx(1.0, abs=1e-3)
    # e = 1 for every sphere: the O(Δx²) error at 64³ is 0.1–0.5 % for R = 0.3 … 0.15 cells.
    assert integrals.reduced_bending_energy(phi, grid) == pytest.approx(1.0, abs=6e-3)


@pytest.mark.parametrize("form", ["renormalised", "eq21"])
def test_sphere_convergence_second_order(form):
    ns = (32, 64, 128)
    radius = 0.25
    ev, ee = [], []
    for n in ns:
        grid = Grid(n)
        phi = sphere_phi(grid, radius)
        ev.append(integrals.volume(phi, grid, form=form, corrected=False) / (4 / 3 * np.pi * radius ** 3) - 1)
        ee.append(integrals.reduced_bending_energy(phi, grid, form=form) - 1)
    # plain volume: the ε² bias dominates, rate 2.00 ± 0.01 measured
    assert np.all(np.abs(pairwise_rates(ev) - 2) < 0.05), ev
    # bending energy: rates 2.05 then 1.7 measured (curvature and quadrature errors of both signs)
    assert np.all(pairwise_rates(ee) > 1.6), ee
    assert abs(ee[-1]) < 5e-4


def test_corrected_integrals_accuracy():
    # The corrected volume is free of its O(Δx²) bias: |dV/V| ≤ 1e-5 at every N tried (measured
    # 1e-5 … 1e-7), against 1.4e-2 … 5e-4 uncorrected. The area keeps a quadrature error of the
    # fixed-width (ε/Δx = 1.5) delta on curved surfaces that oscillates in sign with N and does not
    # converge (Engquist, Tornberg & Tsai, J. Comput. Phys. 207, 2005), ±(0.3–3)e-4 measured;
    # the bound 5e-4 is what a user of τ may rely on.
    radius = 0.25
    for n in (32, 48, 80):
        grid = Grid(n)
        phi = sphere_phi(grid, radius)
        s, v = integrals.area_and_volume(phi, grid)
        assert abs(v / (4 / 3 * np.pi * radius ** 3) - 1) < 1.5e-5, n
        assert abs(s / (4 * np.pi * radius ** 2) - 1) < 5e-4, n
        assert (s, v) == (integrals.area(phi, grid), integrals.volume(phi, grid))


def test_torus_willmore_energy_against_closed_form():
    grid = Grid(96)
    for ratio in (np.sqrt(2.0), 2.0):
        r = 0.12
        R = ratio * r
        phi = torus_phi(grid, R, r)
        # 0.12 = 11.5 cells across the tube radius: the measured relative error is 0.3–0.4 %.
        assert integrals.willmore_energy(phi, grid) == pytest.approx(torus_willmore(R, r), rel=6e-3)
        # corrected area/volume: genus 1 (∫G = 0), so only the volume's bias term acts
        assert integrals.area(phi, grid) == pytest.approx(4 * np.pi ** 2 * R * r, rel=1e-3)
        assert integrals.volume(phi, grid) == pytest.approx(2 * np.pi ** 2 * R * r ** 2, rel=1e-4)
    # The Clifford torus has e = π/2 (∫H² = 8π²), the minimum over tori.
    phi = torus_phi(grid, np.sqrt(2) * 0.12, 0.12)
    assert integrals.reduced_bending_energy(phi, grid) == pytest.approx(np.pi / 2, rel=6e-3)


def test_torus_convergence_and_orientations_agree():
    R, r = 0.28, 0.14
    exact = np.array([4 * np.pi ** 2 * R * r, 2 * np.pi ** 2 * R * r ** 2, torus_willmore(R, r)])
    ns = (32, 64, 128)
    errs = []
    for n in ns:
        grid = Grid(n)
        per_axis = []
        for axis in range(3):
            phi = torus_phi(grid, R, r, axis)
            per_axis.append([integrals.area(phi, grid, corrected=False),
                             integrals.volume(phi, grid, corrected=False),
                             integrals.willmore_energy(phi, grid)])
        per_axis = np.array(per_axis)
        # the cell-centred grid is symmetric under axis permutations about the box centre:
        # the three orientations give the same integrals to round-off
        np.testing.assert_allclose(per_axis, per_axis[[0, 0, 0]], rtol=1e-11)
        errs.append(np.abs(per_axis[0] / exact - 1))
    errs = np.array(errs)
    rates = np.diff(-np.log(errs), axis=0) / np.log(2.0)
    # plain area, volume, ∫H²: second order; the coarse pair at r = 4.5 cells is
    # pre-asymptotic, the fine pair must be at least 1.8.
    assert np.all(rates[-1] > 1.8), (errs, rates)
    assert np.all(errs[-1] < 2e-3), errs


def test_tau_helper_and_bad_input():
    assert integrals.tau_from_area_volume(4 * np.pi, 4 * np.pi / 3) == pytest.approx(1.0, rel=1e-15)
    with pytest.raises(ValueError, match="must be positive"):
        integrals.tau_from_area_volume(0.0, 1.0)
    grid = Grid(16)
    phi = sphere_phi(grid, 0.3)
    with pytest.raises(ValueError, match="alpha"):
        integrals.willmore_energy(phi, grid, alpha=-1.0)
    with pytest.raises(ValueError, match="eps"):
        integrals.area(phi, grid, eps=0.0)
    with pytest.raises(ValueError, match="delta form"):
        integrals.area(phi, grid, form="gaussian")


def _sphere_with_ghost_band(grid):
    """A sphere's signed distance, and the same φ with a steep positive valley (0.004 + 4|z − 0.87|)
    beyond 6 cells from the sphere's top: φ/|∇φ| < ε there without any zero crossing, as when the
    flow squeezes the far-field level sets of a run without redistancing."""
    clean = sphere_phi(grid, 0.2, center=grid.center)
    Z = grid.mesh()[2]
    return clean, np.minimum(clean, 0.004 + 4.0 * np.abs(Z - 0.87))


@pytest.mark.parametrize("form", regularization.DELTA_FORMS)
def test_no_ghost_membrane_away_from_the_zero_set(form):
    grid = Grid(32)
    clean, ghost = _sphere_with_ghost_band(grid)
    eps = 1.5 * grid.dx
    assert np.all(ghost > 0) == np.all(clean > 0)  # the valley adds no zero crossing
    assert np.sum(np.abs(ghost) < eps) > np.sum(np.abs(clean) < eps)  # ... but cells with |φ| < ε
    np.testing.assert_array_equal(regularization.delta(ghost, grid, form=form),
                                  regularization.delta(clean, grid, form=form))
    np.testing.assert_array_equal(regularization.heaviside(ghost, grid, form=form),
                                  regularization.heaviside(clean, grid, form=form))
    assert integrals.area(ghost, grid, form=form) == integrals.area(clean, grid, form=form)


def test_near_interface_reach():
    """Cells within INTERFACE_REACH_CELLS of a sign change (per axis) and no others."""
    phi = np.ones((20, 20, 20))
    phi[10, 10, 10] = -1.0
    near = regularization.near_interface(phi)
    r = regularization.INTERFACE_REACH_CELLS
    idx = np.argwhere(near)
    assert idx.min(axis=0).tolist() == [9 - r] * 3 and idx.max(axis=0).tolist() == [11 + r] * 3
    assert not regularization.near_interface(np.ones((8, 8, 8))).any()
