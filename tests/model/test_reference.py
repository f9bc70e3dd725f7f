"""Tests of vesiflow.model.reference: the axisymmetric equilibrium branches (SBL 1991).

The default run computes one small table (prolate and oblate continued from the sphere
down to τ = 0.56, the stomatocyte from its seed on [0.56, 0.66] up to its fold) and reuses
it; the full τ grid, the
branch ends and the highest resolutions are ``slow``.
"""

import math

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import simpson

from vesiflow.grid import Grid
from vesiflow.model import _axisym
from vesiflow.model import reference as R

# the default grid's 0.01 spacing on [0.56, 1] (the continuation visits these anyway)
SMALL_TAUS = [round(0.56 + 0.01 * i, 2) for i in range(45)]


@pytest.fixture(scope="module")
def table():
    return R.tabulate_branches(SMALL_TAUS)


def _position_energy(shape, c0=0.0, n=40001):
    """Independent evaluation of e, S and τ from the resampled profile *positions* only:
    curvatures by second-order finite differences of (ρ(s), z(s)), Simpson's rule."""
    p = shape.profile(n, centred=False)
    r, z, s = p["rho"], p["z"], p["s"]
    h = s[1] - s[0]
    rp, zp = np.gradient(r, h, edge_order=2), np.gradient(z, h, edge_order=2)
    rpp, zpp = np.gradient(rp, h, edge_order=2), np.gradient(zp, h, edge_order=2)
    km = (rp * zpp - zp * rpp) / (rp ** 2 + zp ** 2) ** 1.5
    kp = np.empty_like(km)
    kp[1:-1] = zp[1:-1] / np.hypot(rp[1:-1], zp[1:-1]) / r[1:-1]
    kp[0], kp[-1] = km[0], km[-1]      # umbilic poles
    H = km + kp
    S = 2 * np.pi * simpson(r, x=s)
    V = np.pi * simpson(r ** 2 * zp, x=s)
    e = 2 * np.pi * simpson((H - c0) ** 2 * r, x=s) / (16 * np.pi)
    return e, S, V / (4 * np.pi / 3 * (S / (4 * np.pi)) ** 1.5)


# ----------------------------------------------------------------------- the sphere
@pytest.mark.parametrize("c0", [0.0, 0.5, -1.0])
def test_sphere_energy(c0):
    sph = R.sphere_shape(c0)
    S, V = sph.area_volume()
    # the sphere's integrands are trigonometric polynomials: Gauss–Legendre is exact up to
    # round-off (~1e-15 per node sum); ∫(H - c0)² dS / 16π = (2 - c0)²/4 at R0 = 1
    assert sph.tau == 1.0
    assert sph.energy == pytest.approx((2.0 - c0) ** 2 / 4.0, rel=1e-13, abs=1e-13)
    assert S == pytest.approx(4 * np.pi, rel=1e-13)
    assert V == pytest.approx(4 * np.pi / 3, rel=1e-13)


def test_table_sphere_row(table):
    # τ = 1 is the sphere on both symmetric branches, e = 1 to round-off
    for br in ("prolate", "oblate"):
        assert float(table.energy.sel(branch=br, tau=1.0)) == pytest.approx(1.0, abs=1e-13)
        assert R.branch_energy(br, 1.0, table) == pytest.approx(1.0, abs=1e-13)
    assert np.isnan(float(table.energy.sel(branch="stomatocyte", tau=1.0)))


def test_near_sphere_small_deformation_theory():
    """l = 2 deformations of a sphere: e - 1 = 3Δ, τ = (1 + Δ)^(-3/2), so
    e = 1 + 2(1 - τ) + c q³ + O(q⁴) (q = √(1 - τ)) with opposite signs of the cubic term on
    the two branches: their mean is 1 + 2(1 - τ) + O((1 - τ)²)."""
    taus = [0.999, 0.996]
    ep = [s.energy for s in R.trace_branch("prolate", taus)]
    eo = [s.energy for s in R.trace_branch("oblate", taus)]
    for t, a, b in zip(taus, ep, eo):
        mean_slope = (0.5 * (a + b) - 1.0) / (1.0 - t)
        # the O((1-τ)²) remainder is ≈ 0.3 (1 - τ) (from τ = 0.99); allow 3x that at 0.996
        assert mean_slope == pytest.approx(2.0, abs=1.0 * (1 - t))
        assert a < b  # the prolate is the lower branch next to the sphere
    # the splitting is cubic in q: (e_o - e_p)/q³ at the two τ agrees to O(q) ≈ 3 %
    split = [(b - a) / (1 - t) ** 1.5 for t, a, b in zip(taus, ep, eo)]
    assert split[0] == pytest.approx(split[1], rel=0.1)


# ------------------------------------------------------------- discrete derivatives
@pytest.mark.parametrize("symmetric", [True, False])
def test_gradient_and_hessian(symmetric, rng):
    disc = _axisym.Discretisation(10, symmetric)
    b = 0.08 * rng.standard_normal(10) / np.arange(1, 11) ** 2
    sigma = np.zeros(6)
    sigma[1] = 0.2
    sigma[3] = -0.1
    if not symmetric:
        sigma[0] = 0.15
    c0 = 0.7
    e, tau, g, de, dtau, dg = disc.evaluate(b, c0, sigma=sigma)
    h = 1e-6
    for j in range(10):
        bp, bm = b.copy(), b.copy()
        bp[j] += h
        bm[j] -= h
        fp = disc.evaluate(bp, c0, grad=False, sigma=sigma)
        fm = disc.evaluate(bm, c0, grad=False, sigma=sigma)
        # central differences: truncation h² f''' ~ 1e-12, round-off eps/h ~ 1e-10
        for k, exact in ((0, de[j]), (1, dtau[j]), (2, dg[j])):
            assert (fp[k] - fm[k]) / (2 * h) == pytest.approx(exact, abs=1e-8)
    # analytic Hessians against complex-step differentiation of the analytic gradients
    # (no cancellation: agreement to round-off, here 1e-11 of the largest entry)
    for ha, hc in zip(disc.hessians(b, c0, sigma), disc.hessians_complex_step(b, c0, sigma)):
        scale = max(np.max(np.abs(hc)), 1e-3)
        assert np.max(np.abs(ha - hc)) < 1e-11 * scale


def test_underintegration_is_detected():
    """Too few quadrature nodes alias the top modes and the discrete functional acquires
    spurious minima below the Willmore bound e ≥ 1; the default nodes (2 k_max + 48) do
    not, and the continuation's admissibility test rejects such a solution."""
    good = _axisym.Discretisation(32, True)
    bad = _axisym.Discretisation(32, True, nodes=60)
    b0 = np.zeros(32)
    b0[0] = 0.05
    sol_good = _axisym.solve(good, 0.8, b0)
    sol_bad = _axisym.solve(bad, 0.8, sol_good.b)
    assert sol_good.energy > 1.0
    assert R._admissible("prolate", sol_good, good, None, 0.0, None, 0.8) is None
    assert sol_bad.energy < 1.0
    assert R._admissible("prolate", sol_bad, bad, None, 0.0, None, 0.8) is not None


# ----------------------------------------------------------------- resolution
def test_resolution_convergence_symmetric(table):
    """Energy of the discocyte and of the dumbbell-like prolate at τ = 0.56 against the
    number of modes K (wave numbers 2..2K): geometric convergence, 6 digits by K = 8; the
    default (32 modes) is converged to round-off."""
    for branch in ("oblate", "prolate"):
        ref = R.shape_from_table(table, branch, 0.56)
        errs = []
        for K in (2, 3, 4, 6, 8):
            d = _axisym.Discretisation(K, True)
            sol = _axisym.solve(d, 0.56, ref.coefficients[:K])
            assert sol.success
            errs.append(abs(sol.energy - ref.energy))
        assert all(a > b for a, b in zip(errs[:-1], errs[1:]))
        assert errs[-1] < 1e-6 * ref.energy
        # doubling the default resolution changes nothing beyond round-off (sums of ~200
        # O(10) terms: a few 1e-13)
        d = _axisym.Discretisation(2 * ref.modes, True)
        sol = _axisym.solve(d, 0.56, np.concatenate([ref.coefficients, np.zeros(ref.modes)]))
        assert sol.energy == pytest.approx(ref.energy, abs=5e-13)
        # and so does the quadrature: 50 % more nodes
        d = _axisym.Discretisation(ref.modes, True, nodes=int(1.5 * ref.nodes))
        sol = _axisym.solve(d, 0.56, ref.coefficients)
        assert sol.energy == pytest.approx(ref.energy, abs=5e-13)


def test_resolution_convergence_stomatocyte(table):
    ref = R.shape_from_table(table, "stomatocyte", 0.6)
    assert ref.speed is not None                 # the adapted parametrisation
    errs = []
    for K in (32, 48, 64):
        d = _axisym.Discretisation(K, False)
        b = _axisym.transform(ref._disc, ref.coefficients, ref.speed, d, ref.speed)
        sol = _axisym.solve(d, 0.6, b, sigma=ref.speed)
        assert sol.success
        errs.append(abs(sol.energy - ref.energy))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6 * ref.energy           # 6 digits with 64 of the 96 modes


@pytest.mark.slow
def test_resolution_convergence_stomatocyte_low_tau():
    ref = R.equilibrium_shape("stomatocyte", 0.5)
    d_hi = _axisym.Discretisation(160, False)
    b = _axisym.transform(ref._disc, ref.coefficients, ref.speed, d_hi, ref.speed)
    hi = _axisym.solve(d_hi, 0.5, b, sigma=ref.speed)
    assert abs(hi.energy - ref.energy) < 1e-9 * ref.energy
    # arclength parametrisation for comparison: far slower convergence (documented)
    d = _axisym.Discretisation(160, False)
    b = _axisym.transform(ref._disc, ref.coefficients, ref.speed, d, None)
    arc = _axisym.solve(d, 0.5, b)
    assert arc.spectral_tail > 100 * hi.spectral_tail


def test_independent_energy_evaluation(table):
    """The energy recomputed from the profile positions alone (finite-difference curvature,
    Simpson, 40001 points: O(h²) ≈ 1e-8) agrees with the spectral value."""
    for br, tau in (("prolate", 0.6), ("oblate", 0.6), ("stomatocyte", 0.58)):
        sh = R.shape_from_table(table, br, tau)
        e, S, t = _position_energy(sh)
        assert S == pytest.approx(4 * np.pi, rel=1e-7)
        assert t == pytest.approx(tau, abs=1e-7)
        assert e == pytest.approx(sh.energy, abs=1e-6)


# ------------------------------------------------------------ Euler–Lagrange
def test_euler_lagrange_residual(table):
    """The continuous shape equation (its first integral, and the full third-order one),
    with multipliers from the solver (nothing fitted), vanishes at the solutions."""
    for br, tau in (("prolate", 0.6), ("prolate", 0.9), ("oblate", 0.6), ("oblate", 0.9)):
        sh = R.shape_from_table(table, br, tau)
        el = sh.euler_lagrange()
        # symmetric shapes are resolved to round-off (tail < 1e-12); the 3rd derivative
        # amplifies round-off by ~k_max³
        assert el["first_integral_relative"] < 1e-9
        assert el["full_relative"] < 1e-8
    for tau in (0.58, 0.62):
        sh = R.shape_from_table(table, "stomatocyte", tau)
        el = sh.euler_lagrange()
        # spectral tail < 1e-8 (tail_tol); the residual involves ψ'' ~ k² b_k, k ≤ 96
        assert el["first_integral_relative"] < 1e-5
        assert el["full_relative"] < 1e-3


def test_euler_lagrange_residual_detects_non_solutions(table):
    sh = R.shape_from_table(table, "oblate", 0.7)
    b = sh.coefficients.copy()
    b[2] += 1e-4
    el = _axisym.euler_lagrange_residual(sh._disc, b, sh.multiplier)
    assert el["first_integral_relative"] > 1e-6     # 1e5 x the solution's residual
    # and a wrong pressure (5 % off) is detected too
    el = _axisym.euler_lagrange_residual(sh._disc, sh.coefficients, 1.05 * sh.multiplier)
    assert el["first_integral_relative"] > 1e-3


def test_multiplier_is_energy_slope(table):
    """p/12 = de/dτ: the KKT multiplier against centred differences of directly solved
    energies, Richardson-extrapolated (δ = 1e-3 and 5e-4: error O(δ⁴ e⁽⁵⁾) + round-off
    1e-15/δ ≈ 1e-12; the unextrapolated δ = 1e-3 difference is off by ~1e-5 at the
    prolate's τ = 0.7, where the third derivative of e is ≈ 60)."""
    for br, tau in (("prolate", 0.7), ("oblate", 0.7), ("stomatocyte", 0.6)):
        d1, d2 = 1e-3, 5e-4
        pts = [tau - d1, tau - d2, tau, tau + d2, tau + d1]
        s = [R.equilibrium_shape(br, t, table=table) for t in pts]
        D1 = (s[4].energy - s[0].energy) / (2 * d1)
        D2 = (s[3].energy - s[1].energy) / (2 * d2)
        slope = (4 * D2 - D1) / 3
        assert s[2].multiplier == pytest.approx(slope, abs=1e-8)
        assert s[2].pressure == pytest.approx(12 * s[2].multiplier, rel=1e-12)
        # c0 = 0 scaling identity 2σS = 3pV at S = 4π, V = 4πτ/3
        assert s[2].tension == pytest.approx(s[2].pressure * tau / 2, rel=1e-12)


# ---------------------------------------------------------- the phase diagram
def test_energy_increases_as_tau_decreases(table):
    for br in R.BRANCHES:
        e = table.energy.sel(branch=br).values
        ok = np.isfinite(e)
        assert ok.sum() >= 6
        # τ ascending in the table: e must strictly decrease with τ
        assert np.all(np.diff(e[ok]) < 0), br


def test_willmore_bound_and_stability(table):
    e = table.energy.values
    assert np.all(e[np.isfinite(e)] >= 1.0 - 1e-13)
    ok = np.isfinite(table.energy.values) & (table.tau.values < 1.0)[None, :]
    assert np.all(table.stable.values[ok] == 1)       # local minima within their classes
    assert np.all(table.spectral_tail.values[ok] < 1e-8)


def test_transitions(table):
    """SBL (c0 = 0): prolate/oblate energies cross near τ ≈ 0.652, oblate/stomatocyte near
    0.592 (values quoted to 3 digits in 1991). We get 0.651 and 0.591 (the refined roots are
    0.65108 and 0.59119); allow 2 units in the third digit against SBL."""
    t_po = R.crossing("prolate", "oblate", table)
    t_os = R.crossing("oblate", "stomatocyte", table)
    assert abs(t_po - 0.652) < 2e-3
    assert abs(t_os - 0.592) < 2e-3
    # the refined root and the root of the interpolants agree (spline error ≪ 1e-4)
    assert R.crossing("prolate", "oblate", table, refine=False) == pytest.approx(t_po, abs=1e-4)
    # who is lowest: prolate above the first crossing, oblate between, stomatocyte below
    e = lambda br, t: R.branch_energy(br, t, table)  # noqa: E731
    assert e("prolate", 0.7) < e("oblate", 0.7)
    assert e("oblate", 0.62) < min(e("prolate", 0.62), e("stomatocyte", 0.62))
    assert e("stomatocyte", 0.57) < e("oblate", 0.57)


def test_branch_energy_interpolation(table):
    """Quintic spline in q = ±√(1 - τ) through values 0.01 apart: measured errors against
    direct solves are ≤ 1e-7 (h⁶ scaling); 1e-6 leaves a margin. Next to the sphere the
    prolate and oblate halves are one analytic curve in q, interpolated together."""
    for br, tau in (("prolate", 0.615), ("oblate", 0.615), ("stomatocyte", 0.605),
                    ("prolate", 0.995), ("oblate", 0.995)):
        direct = R.equilibrium_shape(br, tau, table=table).energy
        assert R.branch_energy(br, tau, table) == pytest.approx(direct, abs=1e-6)
    vals = R.branch_energy("oblate", np.array([0.6, 0.65]), table)
    assert vals.shape == (2,)
    assert vals[0] == pytest.approx(float(table.energy.sel(branch="oblate", tau=0.6)), abs=1e-14)
    with pytest.raises(ValueError):
        R.branch_energy("stomatocyte", 0.8, table)      # beyond the tabulated branch
    with pytest.raises(ValueError):
        R.branch_energy("prolate", 0.3, table)


# ---------------------------------------------------------------- c0 ≠ 0
@pytest.mark.parametrize("c0,branch", [(0.5, "prolate"), (-0.5, "oblate"), (-1.0, "prolate")])
def test_spontaneous_curvature(c0, branch):
    sh = R.equilibrium_shape(branch, 0.85, c0)
    el = sh.euler_lagrange()
    assert el["first_integral_relative"] < 1e-9
    e, S, t = _position_energy(sh, c0)
    # c0 enters through ∫H dS scaled to area 4π: checked against the position-based value
    assert e == pytest.approx(sh.energy, abs=1e-6)


# -------------------------------------------------------------- the dataset
def test_dataset_metadata_and_roundtrip(table, tmp_path):
    for name, var in list(table.data_vars.items()) + list(table.coords.items()):
        assert "long_name" in var.attrs and "units" in var.attrs, name
    assert table.energy.dims == ("branch", "tau")
    assert table.rho.dims == ("branch", "tau", "s")
    for key in ("method", "resolution", "references", "c0"):
        assert key in table.attrs
    path = tmp_path / "ref.nc"
    table.to_netcdf(path)
    with xr.open_dataset(path) as back:
        back = back.load()
    sh = R.shape_from_table(back, "stomatocyte", 0.6)
    d = sh._disc
    e = d.evaluate(sh.coefficients, grad=False, sigma=sh.speed)[0]
    assert e == pytest.approx(float(table.energy.sel(branch="stomatocyte", tau=0.6)), abs=1e-13)
    assert R.branch_energy("oblate", 0.63, path) == pytest.approx(
        R.branch_energy("oblate", 0.63, table), abs=1e-15)
    # the stored profile is the resampled exact one, centred in z
    p = sh.profile(table.sizes["s"])
    assert np.allclose(p["rho"], table.rho.sel(branch="stomatocyte", tau=0.6).values, atol=1e-13)
    z = table.z.sel(branch="prolate", tau=0.7).values
    assert z.max() == pytest.approx(-z.min(), abs=1e-12)


# -------------------------------------------------------------- level sets
def test_level_set_sphere():
    grid = Grid(32)
    phi = R.sphere_shape().level_set(grid, scale=0.3)
    X, Y, Z = grid.mesh()
    exact = np.sqrt((X - 0.5) ** 2 + (Y - 0.5) ** 2 + (Z - 0.5) ** 2) - 0.3
    # polyline with spacing ≤ dx/16: chord error κ h²/8 ≈ 1e-6 dx
    assert np.max(np.abs(phi - exact)) < 1e-5 * grid.dx


def test_level_set_matches_brute_force(table, rng):
    sh = R.shape_from_table(table, "stomatocyte", 0.6)
    grid = Grid((24, 28, 32), lower=(-2.0, -2.0, -2.0), upper=(2.0, 2.0, 2.4))
    scale = 1.5
    phi = sh.level_set(grid, scale)
    p = sh.profile(2049)
    P = np.stack([p["rho"], p["z"]], axis=1) * scale
    X, Y, Z = (a.ravel() for a in grid.mesh())
    c = grid.center
    pick = rng.choice(X.size, 300, replace=False)
    for i in pick:
        q = np.array([math.hypot(X[i] - c[0], Y[i] - c[1]), Z[i] - c[2]])
        a, d = P[:-1], P[1:] - P[:-1]
        u = np.clip(np.einsum("ij,ij->i", q - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        dist = np.min(np.hypot(*(q - a - u[:, None] * d).T))
        # the same curve resampled more coarsely (2049 vs the level set's finer polyline):
        # chord errors κ h²/8 with h ≈ L·scale/2048, κ ≤ 1/(0.2 scale)
        assert abs(abs(phi.ravel()[i]) - dist) < 2e-5
    # signs against an independent point-in-polygon test of the meridian closed along the
    # axis (points within 1e-9 of the surface excluded)
    from matplotlib.path import Path as MplPath
    poly = MplPath(np.concatenate([P, P[:1]]))
    q = np.stack([np.hypot(X[pick] - c[0], Y[pick] - c[1]), Z[pick] - c[2]], axis=1)
    inside = poly.contains_points(q)
    far = np.abs(phi.ravel()[pick]) > 1e-9
    assert np.all((phi.ravel()[pick] < 0)[far] == inside[far])
    assert inside.any() and (~inside).any()
    # the invagination (on the axis, between the inner pole and the top) is outside
    prof = sh.profile(4097)
    z_top = prof["z"].max()
    z_mouth = 0.5 * (z_top + prof["z"][-1]) * scale + c[2]
    k = np.argmin(np.abs(Z - z_mouth) + np.hypot(X - c[0], Y - c[1]))
    assert phi.ravel()[k] > 0


def test_level_set_volume_converges(table):
    """Volume from a smoothed Heaviside of φ (half-width one cell): second-order accurate for
    a signed distance, so the error must drop ~4x from 24³ to 48³ and be < 1 % at 48³."""
    sh = R.shape_from_table(table, "oblate", 0.6)
    errs = []
    for n in (24, 48):
        grid = Grid(n, lower=-1.6, upper=1.6)
        phi = sh.level_set(grid, 1.0)
        x = np.clip(-phi / grid.dx, -1.0, 1.0)
        heav = 0.5 * (1.0 + x + np.sin(np.pi * x) / np.pi)
        errs.append(abs(heav.sum() * grid.cell_volume / (4 * np.pi / 3 * 0.6) - 1.0))
    assert errs[0] / errs[1] > 3.0
    assert errs[1] < 1e-2


def test_level_set_orientation_and_fit(table):
    sh = R.shape_from_table(table, "oblate", 0.6)
    p = sh.profile(3001)
    grid = Grid(24, lower=-1.6, upper=1.6)
    a = R.profile_level_set(p["rho"], p["z"], grid)
    b = R.profile_level_set(p["rho"][::-1], p["z"][::-1], grid)   # clockwise polyline
    assert np.max(np.abs(a - b)) < 1e-12
    assert np.min(a) < 0 < np.max(a)
    with pytest.raises(ValueError, match="does not fit"):
        sh.level_set(Grid(16), scale=0.45)          # radius 1.24 R0 = 0.56 > 0.5
    with pytest.raises(ValueError, match="does not fit"):
        sh.level_set(grid, scale=1.0, margin=0.5)
    with pytest.raises(ValueError):
        R.profile_level_set(p["rho"] + 0.1, p["z"], grid)   # does not end on the axis


# ------------------------------------------------------------------- errors
def test_invalid_arguments():
    with pytest.raises(ValueError):
        R.trace_branch("pear", [0.8])
    with pytest.raises(ValueError):
        R.trace_branch("prolate", [1.2])
    with pytest.raises(ValueError):
        R.trace_branch("oblate", [0.0])
    with pytest.raises(ValueError):
        R.trace_branch("oblate", [0.8], c0=float("nan"))
    with pytest.raises(ValueError):
        R.sphere_shape().euler_lagrange()                # multipliers undefined


# ---------------------------------------------------------------------- slow
@pytest.mark.slow
def test_full_table():
    ds = R.tabulate_branches()
    ok = np.isfinite(ds.energy.values)
    with pytest.raises(ValueError):
        R.equilibrium_shape("stomatocyte", 0.7, table=ds)    # beyond the fold
    with pytest.raises(ValueError):
        R.equilibrium_shape("oblate", 0.45)                  # beyond the self-contact
    # prolate on all of [0.5, 1]; oblate ends by self-contact in (0.50, 0.51); the
    # stomatocyte at a fold in (0.66, 0.67)
    assert ok[0].all()
    lo = float(ds.tau_low_end.sel(branch="oblate"))
    assert 0.5 < lo < 0.51
    hi = float(ds.tau_high_end.sel(branch="stomatocyte"))
    assert 0.66 < hi < 0.67
    assert abs(R.crossing("prolate", "oblate", ds) - 0.652) < 2e-3
    assert abs(R.crossing("oblate", "stomatocyte", ds) - 0.592) < 2e-3
    inner = ok & (ds.tau.values < 1.0)[None, :]
    assert np.all(ds.el_residual.values[inner] < 1e-5)
    for br in R.BRANCHES:
        e = ds.energy.sel(branch=br).values
        assert np.all(np.diff(e[np.isfinite(e)]) < 0)
