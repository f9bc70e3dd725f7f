"""Redistancing (vesiflow.numerics.redistance): the spline kernel against scipy, the distance of
a distorted sphere and ellipsoid (band error and its order in N), the zero-set shift in cells,
the area and volume change, the stretching energy kept by the r0 carry-over, bad input."""

import math
import warnings

import numpy as np
import pytest
from scipy import ndimage

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import _redistance_kernels, _stencils, forces, integrals, mesh, redistance, regularization


@pytest.fixture(autouse=True)
def _raise():
    with np.errstate(all="raise"):
        yield


def _case(n, kind="sphere"):
    """A level set whose zero set is a sphere (radius 0.3) or an ellipsoid (0.3, 0.22, 0.16) and
    whose |∇φ| varies by ±40 % along it and across it, its exact signed distance, and a
    reference stretch r0 = |∇φ|/s with the stretch s = 1 + 0.15 cos(4x + 1) sin(3z)."""
    grid = Grid(n)
    x, y, z = grid.mesh()
    if kind == "sphere":
        exact = np.sqrt((x - 0.5) ** 2 + (y - 0.47) ** 2 + (z - 0.52) ** 2) - 0.3
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # 5.1 cells across at 16³: the thin-shape warning
            exact = shapes.ellipsoid(grid, 0.3, 0.22, 0.16)
    phi = exact * (1 + 0.4 * np.sin(7 * x) * np.cos(5 * y))
    g = _stencils.gradient(phi, grid.spacing)
    stretch = 1 + 0.15 * np.cos(4 * x + 1) * np.sin(3 * z)
    r0 = np.sqrt(np.sum(g * g, axis=0)) / stretch
    return grid, phi, exact, r0, stretch


def test_spline_kernel_equals_scipy_and_its_derivatives():
    """Value against map_coordinates (same coefficients, mirror boundaries, points also outside
    the grid): round-off (measured 1e-14); gradient and Hessian against central differences of
    step 1e-5 of the kernel's own value and gradient (error ~ step² f''' + round-off/step,
    measured 9e-10 and 1.7e-9 on O(1) random data): 1e-7."""
    rng = np.random.default_rng(3)
    data = rng.standard_normal((12, 13, 11))
    coef = ndimage.spline_filter(data, order=5, mode="mirror")
    pts = np.concatenate([rng.uniform(0, 10, (3, 40)), rng.uniform(-1.5, 11.5, (3, 10))], axis=1)
    out = _redistance_kernels.evaluate(coef, pts)
    ref = ndimage.map_coordinates(coef, pts, order=5, prefilter=False, mode="mirror")
    np.testing.assert_allclose(out[0], ref, rtol=0, atol=1e-12)
    step = 1e-5
    hess_rows = ((4, 7, 8), (7, 5, 9), (8, 9, 6))        # (d/dx, d/dy, d/dz) of the gradient
    for a in range(3):
        e = np.zeros((3, 1))
        e[a] = step
        plus, minus = _redistance_kernels.evaluate(coef, pts + e), _redistance_kernels.evaluate(coef, pts - e)
        np.testing.assert_allclose(out[1 + a], (plus[0] - minus[0]) / (2 * step), rtol=0, atol=1e-7)
        np.testing.assert_allclose(out[list(hess_rows[a])], (plus[1:4] - minus[1:4]) / (2 * step), rtol=0, atol=1e-7)


@pytest.mark.parametrize("shape", [(17, 20, 23), (2, 5, 3), (40, 33, 36)])
def test_quintic_prefilter_is_scipys(shape):
    """:func:`_redistance_kernels.quintic_prefilter` (the redistancing's spline coefficients)
    against :func:`scipy.ndimage.spline_filter` of order 5 with mirror boundaries, on random
    data of odd, even and minimal (2-point) axes: round-off (measured ≤ 4.8e-16 of the largest
    coefficient). Bound 1e-13: each of the six recursions amplifies round-off by at most
    (1 + |z|)/(1 − |z|) < 2.6, so 2.6⁶ ε ≈ 7e-14."""
    rng = np.random.default_rng(11)
    data = rng.standard_normal(shape)
    ref = ndimage.spline_filter(data, order=5, mode="mirror")
    got = _redistance_kernels.quintic_prefilter(data)
    assert got.shape == shape and not np.shares_memory(got, data)
    assert float(np.abs(got - ref).max()) <= 1e-13 * float(np.abs(ref).max())


def test_value_and_gradient_evaluation_is_the_full_ones_to_the_bit():
    """The projections evaluate the spline without its Hessian (``second=False``); their value
    and gradient are those of the full evaluation to the bit, inside the grid (knots not
    mirrored) and off it (mirrored). ``both`` is compiled with the kernels' LLVM flags
    (``_FAST``: fused multiply-adds), as the kernels that inline ``_spline`` are."""
    import numba

    @numba.njit(fastmath=_redistance_kernels._FAST)
    def both(coef, pts):
        out = np.empty((2, 4, pts.shape[1]))
        buf, ws, block = np.empty(10), np.empty((9, 6)), np.empty((6, 6, 6))
        for p in range(pts.shape[1]):
            for k, second in enumerate((True, False)):
                _redistance_kernels._spline(coef, pts[0, p], pts[1, p], pts[2, p], buf, ws, block, second)
                out[k, :, p] = buf[:4]
        return out

    rng = np.random.default_rng(5)
    coef = ndimage.spline_filter(rng.standard_normal((14, 15, 16)), order=5, mode="mirror")
    pts = np.concatenate([rng.uniform(3, 10, (3, 200)), rng.uniform(-2, 17, (3, 200))], axis=1)
    out = both(coef, pts)
    assert np.array_equal(out[0], out[1])
    np.testing.assert_allclose(out[0], _redistance_kernels.evaluate(coef, pts)[:4], rtol=0, atol=0)


def _band_error(n, kind):
    grid, phi, exact, _, _ = _case(n, kind)
    d, residual, _ = redistance.signed_distance(phi, grid)
    band = np.abs(exact) < 3 * grid.dx
    return float(np.abs(d - exact)[band].max()), residual


@pytest.mark.parametrize("kind, bound32", [("sphere", 2.5e-6), ("ellipsoid", 1.1e-4)])
def test_distance_of_a_distorted_shape_converges_at_high_order(kind, bound32):
    """Band error (|exact| < 3Δx), measured at 32³ / 64³: sphere 1.8e-6 / 2.4e-9 (rate 9.6),
    ellipsoid 8.2e-5 / 1.7e-6 (rate 5.6; its 0.16 semi-axis is 5 cells at 32³). The rate must
    exceed 4.5 (the quintic spline's zero set converges at 5–6); the 32³ bounds are the
    measured values with 30 % margin. (16³ is pre-asymptotic for the ellipsoid, 5.1 cells
    across: 9.9e-4. Before the spline's wall extension the sphere, 6.4 cells from the walls at
    32³, read 7.6e-5 there: the walls' ringing.)"""
    e32, residual = _band_error(32, kind)
    e64, _ = _band_error(64, kind)
    assert math.log2(e32 / e64) > 4.5, (e32, e64)
    assert e32 < bound32
    assert residual < 1e-8


def test_no_cell_changes_sign_and_the_far_field_is_clamped():
    grid, phi, exact, _, _ = _case(24)
    d, _, _ = redistance.signed_distance(phi, grid, band_cells=3.0)
    assert np.array_equal(d < 0, phi < 0)
    assert np.abs(d).max() <= 3.0 * grid.dx * (1 + 1e-15)
    far = np.abs(exact) > 5 * grid.dx
    np.testing.assert_array_equal(np.abs(d[far]), 3.0 * grid.dx)


@pytest.mark.parametrize("kind", ["sphere", "ellipsoid"])
def test_zero_set_shift_area_volume_and_stretching_energy(kind):
    """At 32³ on the distorted shapes (measured, sphere / ellipsoid):

    * zero-set shift (at the trilinear crossings of φ, cells): max 0.014 / 0.012, rms 0.0032 /
      0.0028 — the crossings' own linear-interpolation error on the distorted φ (it falls as
      1/N: 0.047, 0.014, 0.0071 at 16, 32, 64 on the sphere); bound 0.02 cells max;
    * marching-cubes area and volume change: −2.6e-4 / −3.1e-4 and −3.4e-4 / −3.4e-4, towards
      the exact distance's (after: within 2e-5 of it); bounds 5e-4 each, and the new values
      within 5e-5 of the exact distance's;
    * stretching energy with r0 carried over: −1.8e-4 / +1.35e-3 relative (the delta's
      scaled distance φ/(|∇φ|ε) against d/ε; 64³: −9.7e-5 / +3.4e-4); bound 2e-3. Without
      the carry-over (r0 kept) it changes by a factor of 5 (+4.4 / +4.0): the control.
    """
    grid, phi, exact, r0, stretch = _case(32, kind)
    out = redistance.redistance(phi, grid, r0, keep_volume=False)
    assert out.shift_max < 0.02 and out.shift_rms < 0.005
    s0, v0 = mesh.area_volume(phi, grid)
    s1, v1 = mesh.area_volume(out.phi, grid)
    se, ve = mesh.area_volume(exact, grid)
    assert abs(s1 / s0 - 1) < 5e-4 and abs(v1 / v0 - 1) < 5e-4
    assert abs(s1 / se - 1) < 5e-5 and abs(v1 / ve - 1) < 5e-5
    e0 = forces.elastic_energy(phi, grid, r0=r0)
    e1 = forces.elastic_energy(out.phi, grid, r0=out.r0)
    kept = forces.elastic_energy(out.phi, grid, r0=r0)
    assert abs(e1 / e0 - 1) < 2e-3
    assert abs(kept / e0 - 1) > 1.0
    # the stretch |∇φ̃|/r̃0 is the old one pointwise where the factor applies
    g = _stencils.gradient(out.phi, grid.spacing)
    band = np.abs(out.phi) < 5 * grid.dx
    s_new = np.sqrt(np.sum(g * g, axis=0))[band] / out.r0[band]
    g_old = _stencils.gradient(phi, grid.spacing)
    s_old = np.sqrt(np.sum(g_old * g_old, axis=0))[band] / r0[band]
    np.testing.assert_allclose(s_new, s_old, rtol=1e-12)


def test_regularised_area_moves_to_the_exact_distances():
    """The bias-corrected ∫δ of the distorted sphere is 8.9e-4 above the exact distance's at
    32³; after redistancing 8e-6 (measured): bound 5e-5."""
    grid, phi, exact, _, _ = _case(32)
    out = redistance.redistance(phi, grid, keep_volume=False)
    a_exact = integrals.area(exact, grid)
    assert abs(integrals.area(phi, grid) / a_exact - 1) > 5e-4
    assert abs(integrals.area(out.phi, grid) / a_exact - 1) < 5e-5
    assert out.r0 is None


def test_an_exact_distance_is_left_nearly_alone():
    """On the exact distance of a prolate (shapes.prolate), redistancing changes φ on the band by
    at most 0.01 Δx (measured 2.6e-3 Δx at 32³: the spline's zero set against the exact one), the
    zero set by less than 0.01 cells (measured 2.0e-3) and r0 = 1 by less than 0.005 (8.8e-4)."""
    grid = Grid(32)
    phi = shapes.prolate(grid, 0.9, R0=0.2)
    out = redistance.redistance(phi, grid, np.ones(grid.shape))
    band = np.abs(phi) < 4 * grid.dx
    assert np.abs(out.phi - phi)[band].max() < 0.01 * grid.dx
    assert out.shift_max < 0.01
    assert np.abs(out.r0[band] - 1).max() < 0.005


@pytest.mark.parametrize("gap", [2.5, 3.5])
def test_a_surface_near_a_wall_keeps_its_distance(gap):
    """The exact distance of a sphere (R = 0.25, 32³) whose surface passes ``gap`` cells from a
    wall: redistancing changes φ on the 4-cell band by at most twice what it changes for the
    same sphere in the middle of the box (measured 8.3e-5 Δx in both places). With the spline
    fitted to φ mirrored at the walls, the distance's slope kink there rang back to the
    membrane: 2.9e-2 Δx (gap 2.5) and 1.2e-2 Δx (gap 3.5), the zero set moved as much
    (redistance.spline_coefficients extends φ past the walls instead)."""
    grid = Grid(32)
    x, y, z = grid.mesh()

    def change(cz):
        exact = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - cz) ** 2) - 0.25
        out = redistance.redistance(exact, grid, keep_volume=False)
        band = np.abs(exact) < 4 * grid.dx
        return float(np.abs(out.phi - exact)[band].max()) / grid.dx, out.shift_max

    middle, middle_shift = change(0.5)
    near, near_shift = change(1.0 - 0.25 - gap * grid.dx)
    assert middle < 2e-4
    assert near < 2 * middle
    assert near_shift < 2 * max(middle_shift, 1e-5)


def test_bad_input_is_refused():
    grid, phi, _, r0, _ = _case(16)
    with pytest.raises(ValueError, match="band_cells must be in"):
        redistance.signed_distance(phi, grid, band_cells=0.5)
    with pytest.raises(ValueError, match="iterations must be an integer"):
        redistance.signed_distance(phi, grid, iterations=0)
    with pytest.raises(ValueError, match="grid's shape"):
        redistance.redistance(phi[1:], grid)
    with pytest.raises(ValueError, match="r0 must have the grid's shape"):
        redistance.redistance(phi, grid, r0[1:])
    with pytest.raises(ValueError, match="stretch_cells must be in"):
        redistance.redistance(phi, grid, r0, stretch_cells=9.0)
    with pytest.raises(ValueError, match="finite"):
        redistance.redistance(np.where(phi > 0.2, np.nan, phi), grid)
    with pytest.raises(ValueError, match="equal spacings"):
        redistance.signed_distance(np.zeros((16, 16, 8)), Grid((16, 16, 8)))
    with pytest.raises(ValueError, match="keep_cells must be >= 0"):
        redistance.redistance(phi, grid, keep_cells=-1.0)
    with pytest.raises(ValueError, match="ramp_cells must be > 0"):
        redistance.redistance(phi, grid, ramp_cells=0.0)
    with pytest.raises(ValueError, match="medial_angle must be in"):
        redistance.redistance(phi, grid, medial_angle=180.0)


@pytest.mark.parametrize("delta", ["renormalised", "eq21"])
def test_the_r0_factor_keeps_the_energy_per_unit_area_pointwise(delta):
    """The derivation of the module docstring: the stretching-energy density is
    w = (W(s)/s) δ_ε with s = |∇φ|/r0, so with r̃0 = r0 |∇φ̃|/|∇φ| the density changes
    pointwise only by the delta's ratio, w̃/w = δ̃_ε/δ_ε (round-off: 1e-12), for both delta forms."""
    grid, phi, _, r0, _ = _case(24)
    out = redistance.redistance(phi, grid, r0)
    law = forces.LinearElasticLaw(1.0)
    old = forces.MembraneGeometry(phi, grid, delta=delta)
    new = forces.MembraneGeometry(out.phi, grid, delta=delta)
    w_old = forces._elastic_density(old, law, r0, derivatives=False)
    w_new = forces._elastic_density(new, law, out.r0, derivatives=False)
    both = (old.delta_field > 1e-3 * old.delta_field.max()) & (new.delta_field > 1e-3 * new.delta_field.max())
    assert both.sum() > 1000
    np.testing.assert_allclose(w_new[both] / w_old[both], new.delta_field[both] / old.delta_field[both], rtol=1e-12)


def _slab(n, cells, distortion=0.2):
    """A sheet ``cells`` cells thick across the box, normal to z, centred on a cell centre:
    φ = ((z − c)² − (T/2)²)/T · (1 + a sin(2πx + 0.3) cos 2πy), whose zero set is exactly the
    planes z = c ± T/2 and whose |∇φ| is off by ±a; its exact signed distance |z − c| − T/2 has
    a kink on the mid-plane z = c."""
    grid = Grid(n)
    h = grid.dx
    x, y, z = grid.mesh()
    c = (n // 2 + 0.5) * h
    thick = cells * h
    phi = ((z - c) ** 2 - (thick / 2) ** 2) / thick * (1 + distortion * np.sin(2 * np.pi * x + 0.3) * np.cos(2 * np.pi * y))
    return grid, phi, np.abs(z - c) - thick / 2, np.abs(z - c)


def _edge_shift(old, new):
    """Largest distance (cells) between the linear zero crossings of ``old`` and ``new`` on the
    grid edges where ``old`` changes sign (``new`` has the same signs: no cell changes sign)."""
    shifts = []
    for a in range(3):
        lo, hi = [slice(None)] * 3, [slice(None)] * 3
        lo[a], hi[a] = slice(None, -1), slice(1, None)
        f0, f1 = old[tuple(lo)], old[tuple(hi)]
        cross = (f0 < 0) != (f1 < 0)
        g0, g1 = new[tuple(lo)][cross], new[tuple(hi)][cross]
        shifts.append(np.abs(f0[cross] / (f0[cross] - f1[cross]) - g0 / (g0 - g1)))
    return float(np.concatenate(shifts).max())


def _second_difference_z(f, h):
    return np.abs(f[:, :, 2:] - 2 * f[:, :, 1:-1] + f[:, :, :-2]) / h


@pytest.mark.parametrize("cells", [3, 4, 5, 7])
def test_the_middle_of_a_thin_sheet_gets_its_distance(cells):
    """Without the safeguard the distance in a sheet is the exact one to 1e-4 Δx within 6 cells
    of it (measured 2.8e-5, 5e-50, 3.8e-5, 6.3e-5 Δx for 3, 4, 5, 7 cells). Before the closest
    points of the mid-plane cells were started from their nearest sign-change cell, the
    projection from the cell itself (where ∇φ nearly vanishes) sent Newton's method to the
    mirror images of the zero set outside the box and about a thousand cells got −8Δx instead of
    −T/2 (error 6 Δx in the 4-cell sheet)."""
    grid, phi, exact, _ = _slab(32, cells)
    out = redistance.redistance(phi, grid, keep_thin=False)
    band = np.abs(exact) < 6 * grid.dx
    assert np.abs(out.phi - exact)[band].max() < 1e-4 * grid.dx
    assert out.kept == 0.0


@pytest.mark.parametrize("cells", [3, 4, 5, 7])
def test_thin_sheet_safeguard_keeps_phi_without_the_kink(cells):
    """In a sheet thinner than 8 cells φ is kept on the delta band (``kept`` 0.9995 measured;
    bound 0.99): φ̃ is φ on the sheet to 1.3e-3, 3.2e-3, 7.8e-3, 3.1e-2 Δx for 3, 4, 5, 7 cells
    (bound 0.05 Δx), so its second difference across the mid-plane is φ's (0.800, 0.601, 0.485,
    0.360 /Δx against φ's 0.799, 0.600, 0.480, 0.343; bound φ's + 10 %) where the plain distance
    has its kink, 2/Δx (the control). The linear zero crossings move by 0.0039, 0, 0.012, 0.024
    cells, less than with the plain distance (0.083, 0, 0.050, 0.036: the crossings' own
    interpolation error); bounds: no more than the plain distance's, and 0.03 cells."""
    grid, phi, exact, mid = _slab(32, cells)
    h = grid.dx
    safe = redistance.redistance(phi, grid)
    plain = redistance.redistance(phi, grid, keep_thin=False)
    assert safe.kept > 0.99
    assert np.array_equal(safe.phi < 0, phi < 0)
    sheet = mid <= cells * h / 2
    assert np.abs(safe.phi - phi)[sheet].max() < 0.05 * h
    inner = sheet[:, :, 1:-1]
    d2_phi = _second_difference_z(phi, h)[inner].max()
    assert _second_difference_z(safe.phi, h)[inner].max() <= 1.1 * d2_phi
    assert _second_difference_z(plain.phi, h)[inner].max() > 1.9
    shift = _edge_shift(phi, safe.phi)
    assert shift <= _edge_shift(phi, plain.phi) + 1e-9 and shift < 0.03


@pytest.mark.parametrize("cells", [8, 12, 16])
def test_a_sheet_of_8_cells_or_more_is_redistanced(cells):
    """From 8 cells on the mid-plane is 4 cells deep, outside the force stencils of the delta
    band (MEDIAL_DEPTH_CELLS): the safeguard does nothing (kept 0, the plain result exactly)."""
    grid, phi, exact, _ = _slab(32, cells)
    safe = redistance.redistance(phi, grid)
    plain = redistance.redistance(phi, grid, keep_thin=False)
    assert safe.kept == 0.0
    np.testing.assert_array_equal(safe.phi, plain.phi)


def _medial_cells_by_arrays(shape, idx, grad, depth, angle_deg, depth_cells):
    """The array formulation of ``medial_cells`` (before its kernel): normals on the grid, NaN
    off the computed cells and below the depth, the dot product of face neighbours per axis."""
    flagged = np.zeros(shape, dtype=bool)
    normal = np.full((3,) + tuple(shape), np.nan)
    normal[(slice(None),) + idx] = grad / np.maximum(np.sqrt(np.einsum("im,im->m", grad, grad)), 1e-30)
    normal[:, depth >= depth_cells - redistance._DEPTH_SLACK] = np.nan
    for a in range(3):
        lo, hi = [slice(None)] * 4, [slice(None)] * 4
        lo[a + 1], hi[a + 1] = slice(None, -1), slice(1, None)
        with np.errstate(invalid="ignore"):
            kink = np.einsum("i...,i...->...", normal[tuple(lo)], normal[tuple(hi)]) < np.cos(np.radians(angle_deg))
        flagged[tuple(lo[1:])] |= kink
        flagged[tuple(hi[1:])] |= kink
    return flagged


@pytest.mark.parametrize("cells", [3, 5, 7])
def test_the_kink_kernel_flags_what_the_array_formulation_flags(cells):
    """``medial_cells`` (a Numba pass over the computed cells) flags exactly the cells of the
    array formulation it replaced, on thin sheets (kinks in the band) and, at a smaller angle,
    on a distorted sphere (kinks near its centre only when the angle is small)."""
    for grid, phi in [_slab(32, cells)[:2], _case(32)[:2]]:
        d, idx, _, grad, _, _ = redistance._closest(phi, grid, 8.0, redistance._MAX_ITERATIONS)
        depth = np.abs(d) / grid.dx
        for angle, deep in [(redistance.MEDIAL_ANGLE_DEG, redistance.MEDIAL_DEPTH_CELLS), (20.0, 9.0)]:
            fast = redistance.medial_cells(phi.shape, idx, grad, depth, angle, deep)
            np.testing.assert_array_equal(fast, _medial_cells_by_arrays(phi.shape, idx, grad, depth, angle, deep))
            if grid.n == 32 and angle == 20.0:
                assert fast.any()


def test_keep_weight_is_smooth_and_local():
    """Across a medial plane (keep 2 cells, ramp 4 cells, then a Gaussian of σ = 1 cell), k is
    0.9989, 0.9921, 0.9438, 0.7847, 0.5, 0.2153, 0.0562, 0.0079, 5e-4, 0 at 0 … 9 cells
    (measured): k ≥ 0.99 within a cell of the plane, k = ½ at keep + ramp/2, k < 1e-3 from 8
    cells, in [0, 1], and its largest jump between neighbours 0.285 (bound 0.3: the ramp is
    resolved); without medial cells k = 0."""
    medial = np.zeros((24, 24, 24), dtype=bool)
    medial[:, :, 12] = True
    k = redistance.keep_weight(medial)
    z = np.abs(np.arange(24) - 12)
    col = k[5, 7]
    assert np.all(col[z <= 1] >= 0.99) and np.all(col[z >= 8] < 1e-3)
    assert abs(col[16] - 0.5) < 1e-9
    assert np.all((k >= 0) & (k <= 1))
    assert np.abs(np.diff(col)).max() < 0.3
    assert not redistance.keep_weight(np.zeros((8, 8, 8), dtype=bool)).any()


@pytest.mark.parametrize("kind", ["sphere", "ellipsoid"])
def test_keep_volume_holds_the_marching_cubes_volume(kind):
    """With ``keep_volume`` (the default) φ̃ is shifted by a constant to the marching-cubes volume
    of φ: at 32³ on the distorted shapes the volume changes by −4.0e-6 / −6.7e-9 (sphere /
    ellipsoid; a few cells within the shift of zero keep their value) instead of −3.4e-4 /
    −3.4e-4 without it (the control); bound 1e-5. The shift is 1.1e-3 / 7.6e-4 cells (bound
    2e-3) and the zero-set shift stays below the 0.02 cells of the plain redistancing
    (0.013 / 0.012). In a run it removes a volume gain of +2e-5 per redistancing (the 32³
    prolate redistanced every 25 steps, docs/validation.md)."""
    grid, phi, _, r0, _ = _case(32, kind)
    out = redistance.redistance(phi, grid, r0)
    plain = redistance.redistance(phi, grid, r0, keep_volume=False)
    _, v0 = mesh.area_volume(phi, grid)
    _, v1 = mesh.area_volume(out.phi, grid)
    _, v2 = mesh.area_volume(plain.phi, grid)
    assert abs(v1 / v0 - 1) < 1e-5
    assert abs(v2 / v0 - 1) > 2e-4
    assert 0 < abs(out.volume_shift) < 2e-3
    assert out.shift_max < 0.02
    assert np.array_equal(out.phi < 0, phi < 0)


def test_keep_volume_leaves_a_surface_cut_by_the_walls_alone():
    """A sheet across the box has no closed marching-cubes surface: no shift."""
    grid, phi, _, _ = _slab(32, 10)
    assert redistance.redistance(phi, grid).volume_shift == 0.0


def test_band_distortion_reads_the_spacing_of_the_level_sets():
    """On the exact distance of a sphere (R = 0.3, 32³) the band distortion is the centred
    stencil's own error on |∇d| = 1, of order (Δx/R)²/2 = 5.4e-3 (measured 4.6e-3; bound
    6e-3); on 1.3 d it is 0.3 to that error (measured 0.29995); without a band it is 0."""
    grid = Grid(32)
    x, y, z = grid.mesh()
    d = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) - 0.3
    assert 0 <= redistance.band_distortion(d, grid) < 6e-3
    assert abs(redistance.band_distortion(1.3 * d, grid) - 0.3) < 4e-3
    assert redistance.band_distortion(d + 1.0, grid) == 0.0


def _stretch_factor_numpy(phi, phi_new, grid, stretch_cells=6.0):
    """The r0 factor written with the forces' numpy stencils (the reference of the kernel)."""
    def norm(f):
        g = _stencils.gradient(f, grid.spacing)
        return np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
    n_old, n_new = norm(phi), norm(phi_new)
    inside = (np.abs(phi_new) < stretch_cells * grid.dx) & (n_old > 1e-12)
    out = np.ones(grid.shape)
    out[inside] = n_new[inside] / n_old[inside]
    return out


def test_the_r0_factor_kernel_is_the_numpy_stencil_to_the_bit():
    """``stretch_factor`` (one Numba pass) against the numpy stencils of
    :mod:`vesiflow.numerics._stencils`: identical to the bit, on a redistancing of the distorted
    sphere and on random fields of an anisotropic box (unequal spacings and sizes, the walls'
    one-sided stencils, a field whose gradient vanishes somewhere)."""
    grid, phi, _, _, _ = _case(24)
    new = redistance.redistance(phi, grid).phi
    assert np.array_equal(redistance.stretch_factor(phi, new, grid), _stretch_factor_numpy(phi, new, grid))
    box = Grid((9, 12, 14), upper=(0.9, 1.3, 1.2))
    rng = np.random.default_rng(11)
    a = 0.05 * rng.standard_normal(box.shape)
    a[3:6, 3:6, 3:6] = 0.01                                  # |∇a| = 0 in the middle of the cube
    b = a + 0.01 * rng.standard_normal(box.shape)
    for cells in (1.0, 6.0):
        got = redistance.stretch_factor(a, b, box, cells)
        assert np.array_equal(got, _stretch_factor_numpy(a, b, box, cells))
        assert np.count_nonzero(got != 1.0) > 10
    with pytest.raises(ValueError, match="grid's shape"):
        redistance.stretch_factor(a[:-1], b[:-1], box)


def test_the_band_and_volume_boxes_give_the_full_grids_answers():
    """Two shortcuts of :func:`redistance.redistance`: the distance transform that selects the
    band runs on the box of the sign-change cells only (:func:`redistance._reach`), and the
    volume is kept by marching cubes on the box around the inside (:func:`redistance._keep_volume`).
    Against the full grid on the distorted ellipsoid at 32³: the band's reach and nearest cells
    identical; the volume shift the same to round-off: the sums of the two meshes differ by a few
    ulps of V, which moves c = ΔV/S by about 1e-16 V/S (measured 3e-17 against V/S = 0.07;
    bound 1e-14 V/S)."""
    grid, phi, _, _, _ = _case(32, "ellipsoid")
    change = regularization.sign_change_cells(phi)
    cells = 9.0
    reach, nearest = redistance._reach(change, cells)
    full, full_near = ndimage.distance_transform_edt(~change, return_indices=True)
    band = full <= cells
    assert band.sum() > 5000 and np.array_equal(reach <= cells, band)
    assert np.array_equal(reach[band], full[band])
    assert np.array_equal(nearest[:, band], full_near[:, band])
    new = redistance.redistance(phi, grid, keep_volume=False).phi
    shifted, c = redistance._keep_volume(phi, new, grid)
    _, target = mesh.area_volume(phi, grid)
    c_full = 0.0
    for _ in range(2):
        area, vol = mesh.area_volume(new - c_full, grid)
        c_full += (target - vol) / area
    assert abs(c * grid.dx - c_full) <= 1e-14 * target / area
    assert abs(c) > 1e-5
