"""Level-set geometry (paper §1): normal, ∇n, H, G, tangential operators, Laplace–Beltrami.

Reference answers are analytic: the level sets of a sphere's distance function are spheres of
radius r, with H = 2/r, G = 1/r², Δ_Γ Y_l = −l(l+1) Y_l / r² for every r, so the comparisons hold
pointwise in a band around the membrane, not only on it.
"""

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.numerics import levelset

CENTER = np.array([0.5, 0.5, 0.5]) + np.array([0.0123, -0.0071, 0.0042])  # off the grid's symmetry
RADIUS = 0.25


def sphere(n, radius=RADIUS, center=CENTER):
    grid = Grid(n)
    X, Y, Z = grid.mesh()
    rel = np.stack([X - center[0], Y - center[1], Z - center[2]])
    r = np.sqrt((rel ** 2).sum(axis=0))
    return grid, r - radius, r, rel


def band(phi, grid, width=1.5):
    """Cells within the delta's support, |φ| < 1.5 Δx (where the forces live)."""
    return np.abs(phi) < width * grid.dx


def observed_rate(ns, errors):
    """Least-squares slope of log(error) against log(1/N)."""
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


NS = (32, 64, 128)


def test_normal_is_unit_and_gradient_is_tangent():
    grid, phi, r, rel = sphere(32)
    n = levelset.normal(phi, grid)
    grad_n = levelset.normal_gradient(phi, grid)
    b = band(phi, grid)
    # |n| = 1 and [∇n]ᵀn = 0 (eq 4) hold algebraically in the discrete formulas: round-off only.
    assert np.abs(np.sqrt((n ** 2).sum(0)) - 1)[b].max() < 1e-14
    assert np.abs(np.einsum("i...,ij...->j...", n, grad_n))[:, b].max() < 1e-12
    # n points outward: n·(x − c)/r = 1 − O(h²); at h = 1/32, r ≈ 0.25 the error is ~1e-3.
    assert np.abs((n * rel / r).sum(0) - 1)[b].max() < 2e-3


def test_sphere_curvatures_pointwise_second_order():
    err_h, err_g = [], []
    for n in NS:
        grid, phi, r, _ = sphere(n)
        H, G = levelset.curvatures(phi, grid)
        b = band(phi, grid)
        err_h.append(np.abs(H - 2 / r)[b].max() * RADIUS)       # relative to 2/R scale
        err_g.append(np.abs(G - 1 / r ** 2)[b].max() * RADIUS ** 2)
        np.testing.assert_allclose(levelset.mean_curvature(phi, grid), H, rtol=0, atol=1e-10)
        np.testing.assert_allclose(levelset.gaussian_curvature(phi, grid), G, rtol=0, atol=1e-10)
    # Centred second differences of a smooth distance: O(h²) pointwise. The measured rates are
    # ≈ 2.4–2.8 (32→64 is pre-asymptotic); 1.8 leaves room for the max-norm's jitter, not for first order.
    assert observed_rate(NS, err_h) > 1.8, err_h
    assert observed_rate(NS, err_g) > 1.8, err_g
    # At 64³ (R = 16 cells) the pointwise relative error is below 0.5 %.
    assert err_h[1] < 5e-3 and err_g[1] < 5e-3


def _quadric(n, axes):
    """φ = √(Σ (x_i/a_i)²) − 1: a non-distance level set whose level sets are ellipsoids.

    The curvatures of its level sets are those of the quadric q = Σ (x_i/a_i)² (same sets, same
    outward normal), computed exactly below; φ itself is not a polynomial, so the second
    differences are not exact.
    """
    grid = Grid(n)
    X, Y, Z = grid.mesh()
    x = np.stack([X - 0.5, Y - 0.5, Z - 0.5])
    a = np.asarray(axes)[:, None, None, None]
    q = (x ** 2 / a ** 2).sum(0) - 1
    grad = 2 * x / a ** 2
    g2 = (grad ** 2).sum(0)
    # exact div(∇q/|∇q|) with ∇²q = diag(2/a_i²): H = (|∇q|² tr∇²q − ∇qᵀ∇²q∇q)/|∇q|³
    hd = 2 / a ** 2
    mean = (g2 * hd.sum(0) - (grad ** 2 * hd).sum(0)) / g2 ** 1.5
    # exact G = ∇qᵀ adj(∇²q) ∇q / |∇q|⁴ for a diagonal Hessian
    adj = np.stack([hd[1] * hd[2], hd[0] * hd[2], hd[0] * hd[1]])
    gauss = (grad ** 2 * adj).sum(0) / g2 ** 2
    return grid, np.sqrt(q + 1) - 1, mean, gauss


def test_spheroid_surface_curvature_matches_closed_form():
    # On the surface of the oblate spheroid x²/a² + y²/a² + z²/c² = 1 at the pole (0, 0, c):
    # κ1 = κ2 = c/a², and on the equator (a, 0, 0): κ1 = 1/a, κ2 = a/c².
    a, c = 0.35, 0.2
    grid, q, mean, gauss = _quadric(64, (a, a, c))
    X, Y, Z = grid.mesh()
    H, G = levelset.curvatures(q, grid)
    for point, k1, k2 in (((0.5, 0.5, 0.5 + c), c / a ** 2, c / a ** 2), ((0.5 + a, 0.5, 0.5), 1 / a, a / c ** 2)):
        d2 = (X - point[0]) ** 2 + (Y - point[1]) ** 2 + (Z - point[2]) ** 2
        near = d2 < (1.0 * grid.dx) ** 2
        # the analytic field of the quadric at these cells vs the closed form: cells lie ≤ 1 Δx
        # from the point, where the level-set curvature changes by O(Δx·|∇H|) ~ 10 % at most.
        np.testing.assert_allclose(mean[near], k1 + k2, rtol=0.1)
        np.testing.assert_allclose(gauss[near], k1 * k2, rtol=0.2)
        # and the discrete curvature agrees with the analytic field to second order (≤ 1 %).
        np.testing.assert_allclose(H[near], mean[near], rtol=1e-2)
        np.testing.assert_allclose(G[near], gauss[near], rtol=2e-2)


def test_quadric_curvature_converges_second_order():
    # A level-set function that is not a distance: H and G are properties of its level sets.
    err_h, err_g = [], []
    for n in NS:
        grid, q, mean, gauss = _quadric(n, (0.35, 0.3, 0.2))
        H, G = levelset.curvatures(q, grid)
        b = np.abs(q) < 0.1
        err_h.append(np.abs(H - mean)[b].max() / np.abs(mean[b]).max())
        err_g.append(np.abs(G - gauss)[b].max() / np.abs(gauss[b]).max())
    # Measured pairwise rates 1.80 then 1.93 (H), approaching 2: the finest pair must show
    # second order, the coarse pair may still be pre-asymptotic but not first order.
    for err in (err_h, err_g):
        rates = np.diff(-np.log(err)) / np.log(2.0)
        assert rates[-1] > 1.9 and rates[0] > 1.7, err


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_curvature_errors_agree_between_orientations(axis):
    # The same quadric with its short axis along x, y or z: the cell-centred grid and the box
    # centre are symmetric under axis permutations, so the errors agree to round-off.
    axes = np.array([0.35, 0.35, 0.35])
    axes[axis] = 0.2
    grid, q, mean, _ = _quadric(32, axes)
    H = levelset.mean_curvature(q, grid)
    b = np.abs(q) < 0.1
    err = np.abs(H - mean)[b].max()
    grid, q, mean, _ = _quadric(32, (0.35, 0.35, 0.2))
    ref = np.abs(levelset.mean_curvature(q, grid) - mean)[np.abs(q) < 0.1].max()
    assert err == pytest.approx(ref, rel=1e-10)


def _spherical_harmonics(rel, r):
    """Two extensions-independent tests on spheres: f1 = x (l = 1), f2 = xy (l = 2), both times r^l."""
    return ((rel[0], 2.0), (rel[0] * rel[1], 6.0))


def test_laplace_beltrami_spherical_harmonics_second_order():
    # Δ_Γ (r^l Y_l) = −l(l+1)/r² · (r^l Y_l) on the sphere of radius r through each point.
    errs = {2.0: [], 6.0: []}
    for n in NS:
        grid, phi, r, rel = sphere(n)
        b = band(phi, grid)
        for f, ll in _spherical_harmonics(rel, r):
            exact = -ll / r ** 2 * f
            lb = levelset.laplace_beltrami(f, phi, grid)
            errs[ll].append(np.abs(lb - exact)[b].max() / np.abs(exact[b]).max())
    for ll, e in errs.items():
        # O(h²) pointwise; at 128³ the relative error is ~1e-4.
        assert observed_rate(NS, e) > 1.9, (ll, e)
        assert e[-1] < 1e-3


def test_laplace_beltrami_equals_div_gamma_of_grad_gamma():
    # The compact form Δf − H ∂_n f − nᵀ∇²f n and the composition div_Γ(∇_Γ f) of §1.2 are two
    # discretisations of one operator: their difference is O(h²) (four halvings of the gap at 2×N).
    gaps = []
    for n in (32, 64):
        grid, phi, r, rel = sphere(n)
        f = rel[0] * rel[1] + np.sin(3 * rel[2])
        b = band(phi, grid)
        composed = levelset.tangential_divergence(levelset.tangential_gradient(f, phi, grid), phi, grid)
        gaps.append(np.abs(composed - levelset.laplace_beltrami(f, phi, grid))[b].max())
    assert gaps[1] < gaps[0] / 3.0, gaps


def test_tangential_operators_identities():
    grid, phi, r, rel = sphere(32)
    b = band(phi, grid)
    n = levelset.normal(phi, grid)
    f = np.cos(4 * rel[0]) * rel[2]
    gt = levelset.tangential_gradient(f, phi, grid)
    # ∇_Γ f · n = 0 (eq 6) exactly in the discrete formula.
    assert np.abs((gt * n).sum(0))[b].max() < 1e-12
    # ∇_Γ φ = 0 (eq 5): exact for the discrete gradient of φ with the discrete normal.
    assert np.abs(levelset.tangential_gradient(phi, phi, grid))[:, b].max() < 1e-12
    # div_Γ n = H (eq 15): second order; at 32³ below 2 % of 2/R.
    H = levelset.mean_curvature(phi, grid)
    div_n = levelset.tangential_divergence(n, phi, grid)
    assert np.abs(div_n - H)[b].max() < 0.02 * 2 / RADIUS


def test_bad_input():
    grid = Grid(16)
    with pytest.raises(ValueError, match="phi must have the grid's shape"):
        levelset.mean_curvature(np.zeros((8, 8, 8)), grid)
    with pytest.raises(ValueError, match="v must have shape"):
        levelset.tangential_divergence(np.zeros((2,) + grid.shape), np.zeros(grid.shape), grid)
    with pytest.raises(ValueError, match="f must have the grid's shape"):
        levelset.laplace_beltrami(np.zeros(3), np.zeros(grid.shape), grid)
