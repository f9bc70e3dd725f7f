"""Membrane forces (paper §2.2–2.3, §3.1): bending (eqs 2, 27), elastic, their energies.

The checks of issue 3, each against an analytic reference or an identity of the paper:

1. sphere: the bending force vanishes in the limit (H² = 4G, Δ_Γ H = 0);
2. tori: the Clifford torus (R/r = √2) is a Willmore critical point, R/r = 2 is not — against
   the closed form R(R² − 2a²)/(a³ρ³) of 2Δ_Γ H + H(H² − 4G) on the level sets;
3. virtual work d/dt E = −∫F·u under φ_t = −u·Dφ, bending and elastic;
4. eq 2 against eq 27 (two independent discretisations of one shape derivative);
5. independence of the extension of φ off Γ;
6. Stokes formula for surfaces (eq 13), symmetry of Δ_Γ (eq 14).

Errors are measured by :mod:`vesiflow.analysis.verify` (its docstrings define every norm); the numbers
quoted in the comments are the measured values at N = 32, 64, 128 (``python -m vesiflow.analysis.verify``).
``observed_rate`` is the least-squares slope of log(error) against log(1/N).

About ε. The paper's shape derivative of the regularised energy (§2.3, eq 26) is exact at finite
ε for the eq-21 delta, so the virtual-work and Stokes identities are checked at a *fixed* ε
(:data:`vesiflow.analysis.verify.EPS_FIXED`, 1.5 Δx at N = 32): refining the grid then measures the
discretisation alone. At the production ε = 1.5 Δx the discrete energy also carries grid
aliasing of ζ (the Fourier transform of ζ at the lattice frequencies, which does not shrink
when ε/Δx is fixed), so d/dt E_h and −Σ F·u agree only to a floor of ~1–5 %; that floor is
bounded below, not hidden.
"""

import numpy as np
from scipy import ndimage
import pytest

from vesiflow.analysis import verify
from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import _stencils, forces, integrals, levelset, regularization

R_SPHERE = verify.SPHERE_R


def observed_rate(ns, errors):
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


def pair_rate(n0, n1, e0, e1):
    return np.log(e0 / e1) / np.log(n1 / n0)


def sphere(n, radius=R_SPHERE):
    grid = Grid(n)
    x = verify._rel(grid)
    r = np.sqrt((x ** 2).sum(0))
    return grid, r - radius, r


# =====================================================================================
# building blocks
# =====================================================================================
def test_gradient_transpose_is_the_exact_adjoint(rng):
    # Σ (Df)·v = Σ f (Dᵀv) for the centred gradient with its one-sided wall rows, on an
    # anisotropic, non-cubic grid: an algebraic identity, so round-off only.
    grid = Grid((8, 11, 9), lower=(0.0, -1.0, 0.5), upper=(1.0, 2.0, 1.0))
    f = rng.standard_normal(grid.shape)
    v = rng.standard_normal((3,) + grid.shape)
    lhs = np.sum(_stencils.gradient(f, grid.spacing) * v)
    rhs = np.sum(f * forces.gradient_transpose(v, grid))
    assert abs(lhs - rhs) < 1e-12 * np.sum(np.abs(_stencils.gradient(f, grid.spacing) * v))
    # Dᵀ = −div (centred) three cells from the walls (the wall rows reach columns 0–2, N−3…N−1)
    inner = (slice(3, -3),) * 3
    np.testing.assert_allclose(forces.gradient_transpose(v, grid)[inner],
                               -_stencils.divergence(v, grid.spacing)[inner], rtol=0, atol=1e-12)


def test_hessian_transpose_is_the_exact_adjoint(rng):
    # Σ_ij Σ (∇²f)_ij m_ij = Σ f (∇²)ᵀm with the wall rows of D² and the mixed D_b D_a, on an
    # anisotropic grid and a non-symmetric m: an algebraic identity, so round-off only.
    grid = Grid((9, 12, 10), lower=(0.0, -1.0, 0.5), upper=(1.0, 2.0, 1.0))
    f = rng.standard_normal(grid.shape)
    m = rng.standard_normal((3, 3) + grid.shape)
    terms = _stencils.hessian(f, grid.spacing) * m
    rhs = np.sum(f * forces.hessian_transpose(m, grid))
    assert abs(np.sum(terms) - rhs) < 1e-12 * np.sum(np.abs(terms))
    # away from the walls (D² rows reach 3 cells in, D_aᵀD_bᵀ 2) the adjoint of the diagonal
    # is the same (1, −2, 1) stencil
    diag = np.zeros_like(m)
    for a in range(3):
        diag[a, a] = m[a, a]
    inner = (slice(4, -4),) * 3
    expect = sum(_stencils.second_derivative(m[a, a], a, grid.spacing[a]) for a in range(3))
    np.testing.assert_allclose(forces.hessian_transpose(diag, grid)[inner], expect[inner], rtol=0,
                               atol=1e-12 * np.abs(expect).max())
    with pytest.raises(ValueError, match="m must have shape"):
        forces.hessian_transpose(m[0], grid)


@pytest.mark.parametrize("delta", regularization.DELTA_FORMS)
def test_bending_variation_is_the_exact_gradient_of_the_discrete_energy(delta):
    # ∂E_h/∂φ by the transposed stencils against central differences of E_h along a rough
    # direction ψ in the band: the relative difference is the O(h²) FD error (measured
    # 1.8e-4 / 1.8e-6 / 1.8e-8 at h = 1e-4 / 1e-5 / 1e-6, renormalised; 3.2e-5 / 1.5e-6 /
    # 1.5e-8, eq 21), so it falls ≥ 1000× over two decades of h: no term is missing.
    grid = Grid(24)
    x = verify._rel(grid)
    # an ellipsoid (not a distance function: |∇φ| varies along the membrane)
    phi = np.sqrt((x[0] / 0.3) ** 2 + (x[1] / 0.22) ** 2 + (x[2] / 0.18) ** 2) - 1.0
    psi = np.random.default_rng(7).standard_normal(grid.shape) * (np.abs(phi) < 0.5)
    var = forces.bending_variation(phi, grid, delta=delta)
    pred = np.sum(var * psi) * grid.cell_volume
    E = lambda p: forces.bending_energy(p, grid, delta=delta)  # noqa: E731
    errs = [abs((E(phi + h * psi) - E(phi - h * psi)) / (2 * h) - pred) / abs(pred) for h in (1e-4, 1e-6)]
    assert errs[1] < 1e-7 and errs[1] < 1e-3 * errs[0], errs
    # the force is that gradient times Dφ
    F = forces.bending_force(phi, grid, delta=delta, form="variational")
    np.testing.assert_allclose(F, var * _stencils.gradient(phi, grid.spacing), rtol=0, atol=0)


def test_variational_bending_force_needs_a_resolved_band():
    # Why the runs use eq 27 (measured): ∂E_h/∂φ involves the derivatives of δ_ε, whose scale
    # is ε. At a fixed ε they are resolved as N grows and the variational force converges to
    # the eq-27 force (the two are equal in the continuum): ‖Fv − F27‖/‖F27‖ = 14.2, 10.9, 6.6,
    # 4.7 at N = 24, 32, 48, 64, order ≈ 1.1 (slow: the band is 1.1–3 cells wide). At the
    # production ε = 1.5Δx it never is, and the difference *grows* with N: 6.7, 10.9, 22.6,
    # 38.7. Coupled to the fluid (bench/energy_budget.py --bending variational) the run lowers
    # the discrete energy below the sphere's by exploiting that noise (E_c/Wc 166 → 148 on the
    # 32³ prolate) with velocities 10–30× those of eq 27.
    fixed, production = [], []
    for n in (24, 48):
        grid = Grid(n)
        phi = shapes.ellipsoid(grid, 0.3, 0.22, 0.18)
        for eps, out in ((verify.EPS_FIXED, fixed), (None, production)):
            F27 = forces.bending_force(phi, grid, delta="eq21", eps=eps)
            Fv = forces.bending_force(phi, grid, delta="eq21", eps=eps, form="variational")
            out.append(np.linalg.norm(Fv - F27) / np.linalg.norm(F27))
    assert pair_rate(24, 48, *fixed) > 0.9, fixed
    assert production[1] > 2.0 * production[0] > 10.0, production


def test_geometry_takes_a_precomputed_near_mask():
    """A ``near`` passed in is the one used (δ is zero off it); a wrong shape or dtype is refused."""
    grid, phi, _ = sphere(16)
    own = forces.MembraneGeometry(phi, grid)
    given = forces.MembraneGeometry(phi, grid, near=own.near.copy())
    np.testing.assert_array_equal(given.delta_field, own.delta_field)
    half = own.near.copy()
    half[: grid.shape[0] // 2] = False
    cut = forces.MembraneGeometry(phi, grid, near=half)
    assert not cut.delta_field[: grid.shape[0] // 2].any() and cut.delta_field.any()
    with pytest.raises(ValueError, match="near must be a boolean array of shape"):
        forces.MembraneGeometry(phi, grid, near=own.near[1:])
    with pytest.raises(ValueError, match="near must be a boolean array"):
        forces.MembraneGeometry(phi, grid, near=own.near.astype(np.uint8))


def test_geometry_cache_matches_levelset_module():
    grid, phi, _ = sphere(24)
    geo = forces.MembraneGeometry(phi, grid)
    H, G = levelset.curvatures(phi, grid)
    f = verify._rel(grid)[0] * np.cos(3 * verify._rel(grid)[1])
    # the cache reuses the same discretisation: equal up to round-off (not just to O(h²))
    np.testing.assert_allclose(geo.n, levelset.normal(phi, grid), rtol=0, atol=1e-14)
    np.testing.assert_allclose(geo.H, H, rtol=0, atol=1e-9)
    np.testing.assert_allclose(geo.G, G, rtol=0, atol=1e-7)
    np.testing.assert_allclose(geo.laplace_beltrami(f), levelset.laplace_beltrami(f, phi, grid), rtol=0, atol=1e-8)
    np.testing.assert_allclose(geo.tangential_gradient(f), levelset.tangential_gradient(f, phi, grid),
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(geo.delta_field, regularization.delta(phi, grid))


def test_helfrich_force_is_the_paper_formula():
    # §3.1: F_c = α(2Δ_Γ H + H(H² − 4G)) n δ at c0 = 0, assembled here from levelset's own
    # operators; and the eq-27 general form −(A H − Δ_Γ A' − A'(H² − 2G)) with A = αH².
    grid = Grid(32)
    phi = verify.ellipsoid_phi(grid, *verify.ELLIPSOID_MILD)
    alpha = 0.37
    H, G = levelset.curvatures(phi, grid)
    paper = alpha * (2 * levelset.laplace_beltrami(H, phi, grid) + H * (H * H - 4 * G))
    F_ref = paper * regularization.delta(phi, grid) * levelset.normal(phi, grid)
    F = forces.bending_force(phi, grid, alpha=alpha)
    assert F.shape == (3,) + grid.shape
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-9 * np.abs(F_ref).max())
    # zero outside the delta's band
    assert np.all(F[:, regularization.delta(phi, grid) == 0] == 0)


def test_general_law_is_one_code_path():
    grid = Grid(32)
    phi = verify.torus_phi(grid, 0.26, 0.13)
    custom = forces.BendingLaw(A=lambda H: 2.0 * (H - 0.5) ** 2, dA=lambda H: 4.0 * (H - 0.5))
    for form in forces.BENDING_FORMS:
        a = forces.bending_force(phi, grid, 2.0, 0.5, form=form)
        b = forces.bending_force(phi, grid, law=custom, form=form)
        np.testing.assert_array_equal(a, b)
    assert forces.bending_energy(phi, grid, law=custom) == forces.bending_energy(phi, grid, 2.0, 0.5)


def test_bending_energy_is_the_willmore_integral():
    # E_c = ∫ A(H) δ_ε (§3.1) is the integrals module's generalised Willmore energy (eq 23).
    grid, phi, _ = sphere(32)
    for delta in regularization.DELTA_FORMS:
        e = forces.bending_energy(phi, grid, alpha=1.3, c0=2.0, delta=delta)
        assert e == pytest.approx(integrals.willmore_energy(phi, grid, 1.3, 2.0, form=delta), rel=1e-13)
    # and → 16πα for a sphere at c0 = 0: O(h²), 0.3 % at 32³ (R = 8 cells)
    assert forces.bending_energy(phi, grid) == pytest.approx(16 * np.pi, rel=5e-3)


@pytest.mark.parametrize("form", forces.BENDING_FORMS)
def test_sphere_closed_forms_for_other_laws(form):
    # On the level set of radius r of a sphere's distance (H = 2/r, G = 1/r², Δ_Γ H = 0):
    #   Helfrich with c0:  f = −S = α c0 H (H − c0);
    #   A(H) = H⁴:         f = −(A H − A'(H² − 2G)) = −(32 − 64)/r⁵ = 32/r⁵.
    # Pointwise in the band (max), relative to the size of the terms that cancel (α H³ = α 8/R³,
    # and 64/R⁵), second order. Measured, N = 32/64/128: c0 0.15, 0.024, 5.0e-3 (eq 27) and
    # 0.20, 0.033, 7.0e-3 (eq 2); H⁴ 1.2, 0.14, 0.027 and 1.4, 0.19, 0.037 (a steeper law
    # amplifies the curvature error: Δ_Γ(4H³)).
    quartic = forces.BendingLaw(A=lambda H: H ** 4, dA=lambda H: 4 * H ** 3)
    errs = {"c0": [], "quartic": []}
    for n in (32, 64):
        grid, phi, r = sphere(n)
        geo = forces.MembraneGeometry(phi, grid)
        band = geo.delta_field > 0
        H = 2 / r
        f = forces.bending_density(None, grid, 0.7, 3.0, form=form, geometry=geo)
        errs["c0"].append(np.abs(f - 0.7 * 3.0 * H * (H - 3.0))[band].max() / (0.7 * 8 / R_SPHERE ** 3))
        f = forces.bending_density(None, grid, law=quartic, form=form, geometry=geo)
        errs["quartic"].append(np.abs(f - 32 / r ** 5)[band].max() / (64 / R_SPHERE ** 5))
    for key, e in errs.items():
        assert pair_rate(32, 64, *e) > 1.8, (key, e)
    assert errs["c0"][1] < 0.05 and errs["quartic"][1] < 0.3, errs


def test_bad_input():
    grid, phi, _ = sphere(16)
    with pytest.raises(ValueError, match="bending form"):
        forces.bending_force(phi, grid, form="eq18")
    with pytest.raises(ValueError, match="elastic form"):
        forces.elastic_force(phi, grid, form="direct")
    with pytest.raises(ValueError, match="delta form"):
        forces.bending_force(phi, grid, delta="smooth")
    with pytest.raises(ValueError, match="alpha"):
        forces.bending_force(phi, grid, alpha=-1.0)
    with pytest.raises(ValueError, match="lam"):
        forces.elastic_force(phi, grid, lam=0.0)
    with pytest.raises(ValueError, match="r0"):
        forces.elastic_force(phi, grid, r0=np.ones((4, 4, 4)))
    with pytest.raises(ValueError, match="r0"):
        forces.elastic_energy(phi, grid, r0=-1.0)
    with pytest.raises(TypeError, match="BendingLaw"):
        forces.bending_force(phi, grid, law=lambda H: H)
    with pytest.raises(ValueError, match="grid's shape"):
        forces.bending_force(phi[:-1], grid)
    geo = forces.MembraneGeometry(phi, grid, delta="eq21")
    with pytest.raises(ValueError, match="delta"):
        forces.bending_force(phi, grid, delta="renormalised", geometry=geo)
    with pytest.raises(ValueError, match="different phi"):
        forces.bending_force(phi + 0.01, grid, geometry=geo)
    with pytest.raises(ValueError, match="different grid"):
        forces.bending_force(None, Grid(16, upper=2.0), geometry=geo)
    with pytest.raises(ValueError, match="phi is required"):
        forces.elastic_force(None, grid)
    # a geometry is reused as is: same numbers as without it
    np.testing.assert_array_equal(forces.bending_force(None, grid, geometry=geo),
                                  forces.bending_force(phi, grid, delta="eq21"))


# =====================================================================================
# check 1: sphere
# =====================================================================================
def test_sphere_bending_force_vanishes_second_order():
    # Measured ‖f‖_δ/(8/R³): eq 27 2.8e-2, 6.6e-3, 1.6e-3; eq 2 4.1e-2, 9.8e-3, 2.4e-3;
    # max over the band (eq 27) 0.15, 2.5e-2, 5.2e-3. Rates 2.05–2.6.
    res = [verify.check_sphere(n) for n in (32, 64)]
    for key in ("sphere_eq27_rms", "sphere_eq2_rms", "sphere_eq27_max", "sphere_eq2_max"):
        e = [r[key] for r in res]
        assert pair_rate(32, 64, *e) > 1.9, (key, e)
    assert res[1]["sphere_eq27_rms"] < 1e-2


@pytest.mark.slow
def test_sphere_bending_force_vanishes_second_order_to_128():
    ns = (32, 64, 128)
    res = [verify.check_sphere(n) for n in ns]
    for key in ("sphere_eq27_rms", "sphere_eq2_rms", "sphere_eq27_max"):
        e = [r[key] for r in res]
        assert observed_rate(ns, e) > 1.95, (key, e)
    assert res[2]["sphere_eq27_rms"] < 2e-3


# =====================================================================================
# check 2: tori
# =====================================================================================
def test_torus_closed_form_reference():
    # The closed form itself: at the outer equator of a torus, a = r, ρ = R + r; by hand,
    # H = 1/r + 1/(R + r), G = 1/(r(R + r)), Δ_Γ H = −R(R + r)/(r² (R + r)³).
    R, r = 0.26, 0.13
    lb = -R * (R + r) / (r ** 2 * (R + r) ** 3)
    H, G = 1 / r + 1 / (R + r), 1 / (r * (R + r))
    assert 2 * lb + H * (H * H - 4 * G) == pytest.approx(R * (R * R - 2 * r * r) / (r ** 3 * (R + r) ** 3), rel=1e-12)
    # total normal force of R/r = 2 by quadrature of the closed form over the surface
    theta = np.linspace(0, 2 * np.pi, 4001)[:-1]
    rho = R + r * np.cos(theta)
    integrand = R * (R * R - 2 * r * r) / (r ** 3 * rho ** 3) * r * rho * 2 * np.pi
    grid = Grid(32)
    assert np.mean(integrand) * 2 * np.pi == pytest.approx(verify.torus_exact(grid, R, r)["total"], rel=1e-10)


def test_tori_bending_density_against_closed_form():
    # R/r = 2, pointwise ‖f − f_exact‖_δ/‖H³‖_δ: 0.35, 0.064, 0.015 (rates 2.4, 2.1); total normal
    # force error / ∫|H|³: 1.3e-2, 1.9e-3, 4.1e-4.
    # Clifford: 6.9, 0.52, 0.099 (its hole R − r = 0.066 spans 2 cells at N = 32: unresolved,
    # hence N = 48 here); ‖f‖_δ/‖H³‖_δ → 0 (1.33 at 48, 0.66, 0.22) while for R/r = 2 it stays
    # ≈ 0.78: the Clifford torus is a critical point, R/r = 2 is not.
    t32, t48, t64 = (verify.check_torus(n) for n in (32, 48, 64))
    assert pair_rate(32, 64, t32["torus2_pointwise"], t64["torus2_pointwise"]) > 2.0
    assert pair_rate(32, 64, t32["torus2_total"], t64["torus2_total"]) > 2.0
    assert t64["torus2_total"] < 3e-3
    assert pair_rate(48, 64, t48["clifford_pointwise"], t64["clifford_pointwise"]) > 2.0
    assert t64["clifford_total"] < 3e-3
    assert t64["clifford_rms"] < 0.6 * t48["clifford_rms"]
    assert 0.7 < t64["torus2_rms"] < 0.9 and abs(t64["torus2_rms"] / t48["torus2_rms"] - 1) < 0.03


@pytest.mark.slow
def test_tori_bending_density_against_closed_form_to_128():
    t64, t128 = verify.check_torus(64), verify.check_torus(128)
    assert pair_rate(64, 128, t64["torus2_pointwise"], t128["torus2_pointwise"]) > 1.9
    assert pair_rate(64, 128, t64["clifford_pointwise"], t128["clifford_pointwise"]) > 2.0
    assert t128["clifford_rms"] < 0.4 * t64["clifford_rms"]
    assert t128["clifford_total"] < 1.5e-3 and t128["torus2_total"] < 6e-4
    assert abs(t128["torus2_rms"] / t64["torus2_rms"] - 1) < 0.01


# =====================================================================================
# check 3: virtual work
# =====================================================================================
@pytest.mark.parametrize("form", forces.BENDING_FORMS)
def test_bending_virtual_work_converges_at_fixed_eps(form):
    # eq-21 delta at ε = 1.5/32, torus R/r = 2. Errors |dE/dt + ∫F·u| / Σ|F||u|Δx³:
    #   eq 27: solenoidal 1.1e-2, 3.1e-3, 5.2e-4; compressive 5.1e-3, 7.7e-4, 9.3e-5;
    #          translation 1.2e-3, 4.8e-3, 7.6e-5; rotation 1.4e-3, 2.1e-4, 8.8e-6;
    #   eq 2:  solenoidal 4.6e-2, 1.5e-2, 2.4e-3; compressive 5.3e-2, 2.5e-2, 6.4e-3.
    # For the non-rigid fields the virtual work is ~50 % (solenoidal) and ~20 % (compressive)
    # of Σ|F||u|, so the error is a relative error of a non-zero quantity.
    r32, r64 = (verify.check_virtual_work(n, "bending", form) for n in (32, 64))
    assert r64["solenoidal_work"] > 0.3 and r64["compressive_work"] > 0.1
    assert pair_rate(32, 64, r32["solenoidal"], r64["solenoidal"]) > 1.5
    # eq 2 is pre-asymptotic for the compressive field at N = 32 (rate 1.1, then 1.95)
    assert pair_rate(32, 64, r32["compressive"], r64["compressive"]) > (1.5 if form == "eq27" else 0.9)
    # rigid motions: both sides vanish; the net force/torque is below 1 % of Σ|F||u| and so is
    # the mismatch (the translation error is not monotone at fixed ε: grid aliasing with a
    # phase that depends on N; it is 7.6e-5 at N = 128)
    for field in ("translation", "rotation"):
        assert max(r32[field], r64[field]) < 1e-2, (field, r32[field], r64[field])
        assert r64[f"{field}_work"] < 1e-2


@pytest.mark.slow
@pytest.mark.parametrize("form", forces.BENDING_FORMS)
def test_bending_virtual_work_converges_at_fixed_eps_to_128(form):
    r64, r128 = (verify.check_virtual_work(n, "bending", form) for n in (64, 128))
    for field in ("solenoidal", "compressive"):
        assert pair_rate(64, 128, r64[field], r128[field]) > 1.8, (field, r64[field], r128[field])
    for field in ("translation", "rotation"):
        assert r128[field] < 2e-4 and r128[f"{field}_work"] < 2e-3


def test_bending_virtual_work_production_eps_floor():
    # At ε = 1.5 Δx (renormalised delta, the paper's runs) the discrete energy is aliased on the
    # grid: the mismatch does not decrease with N (measured, N = 32/64/128: translation 6.6e-4,
    # 1.5e-2, 3.0e-3; rotation 9.0e-4, 5.2e-3, 5.5e-4; solenoidal 4.8e-2, 2.3e-3, 4.6e-2;
    # compressive 2.0e-2, 9.4e-3, 3.1e-2). Bound it at N = 64.
    r64 = verify.check_virtual_work(64, "bending", "eq27", "renormalised", None)
    for field in ("translation", "rotation", "solenoidal", "compressive"):
        assert r64[field] < 3e-2, (field, r64[field])


def test_elastic_paper_form_virtual_work_modulo_gradient():
    # §3.1's F_e = (∇_Γσ − σHn)δ is the virtual-work force only modulo a gradient:
    #   d/dt E_e = −∫(F_e − ∇p)·u,  p = (σ|∇φ| − E)(1/ε)ζ(φ/ε)   (eq-21 delta, r0 = 1).
    # So the identity converges for rigid and divergence-free u (3.5e-3, 4.4e-4, 6.3e-5 for the
    # translation; solenoidal 1.1e-2, 2.0e-4, 1.0e-4), fails at O(1) for a compressive u
    # (1.0, 1.0, 1.0), and the gradient term accounts for the failure (9.8e-3, 1.8e-3, 4.9e-4).
    r32, r64 = (verify.check_virtual_work(n, "elastic", "paper") for n in (32, 64))
    for field in ("translation", "rotation", "solenoidal"):
        assert pair_rate(32, 64, r32[field], r64[field]) > 2.0, field
        assert r64[field] < 1e-3, field
    assert r32["compressive"] > 0.5 and r64["compressive"] > 0.5
    assert pair_rate(32, 64, r32["compressive_pressure"], r64["compressive_pressure"]) > 2.0
    assert r64["compressive_pressure"] < 3e-3


@pytest.mark.parametrize("delta", regularization.DELTA_FORMS)
@pytest.mark.parametrize("eps", [None, verify.EPS_FIXED])
def test_elastic_variational_form_identity_to_round_off(delta, eps):
    # The exact discrete gradient: d/dt E_h = −Σ F·u Δx³ under φ_t = −u·Dφ for every u. The
    # finite difference in t of the C¹ energy limits what can be seen to ~1e-11 (measured
    # 8e-15 – 2e-11); the §3.1 form misses by 1e-4 – 1 on the same fields.
    res = verify.check_virtual_work(32, "elastic", "variational", delta, eps)
    for field in ("translation", "rotation", "solenoidal", "compressive"):
        assert res[field] < 1e-9, (field, res[field])


def test_elastic_variational_identity_with_walls_and_reference_stretch(rng):
    # A wavy sheet crossing four walls (the wall rows of D and Dᵀ are in play), a reference
    # stretch field r0 held fixed and a non-linear law: still the exact discrete gradient.
    grid = Grid((20, 16, 18))
    X, Y, Z = grid.mesh()
    phi = (Z - 0.5 + 0.05 * np.sin(2 * np.pi * X)) * (1.2 + 0.1 * np.cos(2 * np.pi * Y))
    r0 = 1.0 + 0.2 * np.sin(2 * np.pi * (X + Y))
    law = forces.ElasticLaw(W=lambda s: (s - 1.0) ** 2 + 0.5 * (s - 1.0) ** 4,
                            dW=lambda s: 2 * (s - 1.0) + 2.0 * (s - 1.0) ** 3)
    u = rng.standard_normal((3,) + grid.shape)     # any (even rough) velocity
    for delta in regularization.DELTA_FORMS:
        F = forces.elastic_force(phi, grid, law=law, form="variational", r0=r0, delta=delta, advected_r0=False)
        band = regularization.delta(phi, grid, form=delta) > 0
        assert band[0].any() and band[:, 0].any()  # the band meets the walls x = 0 and y = 0
        phi_t = -np.einsum("i...,i...->...", u, _stencils.gradient(phi, grid.spacing))
        E = lambda p: forces.elastic_energy(p, grid, law=law, r0=r0, delta=delta)  # noqa: E731
        lhs = verify.energy_rate(E, phi, phi_t, 1e-5 * grid.dx / np.abs(phi_t).max())
        work = np.sum(F * u) * grid.cell_volume
        assert abs(lhs + work) < 1e-9 * verify._work_scale(F, u, grid), (delta, lhs, -work)


def test_elastic_variational_identity_with_the_reference_stretch_transported(rng):
    """r0 is a material field, transported with φ: under φ_t = −u·Dφ and r0_t = −u·D r0 the
    variational force with ``advected_r0`` (``Params.elastic_r0_transport``), its r0 part
    η (W − sW′) D r0 included, is the exact gradient (the same
    sheet, walls, r0 and law as above; bound 1e-9 of Σ|F||u|, the finite difference's floor).
    Without the r0 part the rate misses by the work of that part (measured 3e-4 of Σ|F||u| with
    the renormalised delta), far above that floor."""
    grid = Grid((20, 16, 18))
    X, Y, Z = grid.mesh()
    phi = (Z - 0.5 + 0.05 * np.sin(2 * np.pi * X)) * (1.2 + 0.1 * np.cos(2 * np.pi * Y))
    r0 = 1.0 + 0.2 * np.sin(2 * np.pi * (X + Y)) + 0.1 * np.cos(2 * np.pi * Z)
    law = forces.ElasticLaw(W=lambda s: (s - 1.0) ** 2 + 0.5 * (s - 1.0) ** 4,
                            dW=lambda s: 2 * (s - 1.0) + 2.0 * (s - 1.0) ** 3)
    u = rng.standard_normal((3,) + grid.shape)
    for delta in regularization.DELTA_FORMS:
        F = forces.elastic_force(phi, grid, law=law, form="variational", r0=r0, delta=delta, advected_r0=True)
        F_fixed = forces.elastic_force(phi, grid, law=law, form="variational", r0=r0, delta=delta, advected_r0=False)
        both = np.stack([phi, r0])
        rates = np.stack([-np.einsum("i...,i...->...", u, _stencils.gradient(f, grid.spacing)) for f in both])
        E = lambda pr: forces.elastic_energy(pr[0], grid, law=law, r0=pr[1], delta=delta)  # noqa: E731
        lhs = verify.energy_rate(E, both, rates, 1e-5 * grid.dx / np.abs(rates).max())
        scale = verify._work_scale(F, u, grid)
        assert abs(lhs + np.sum(F * u) * grid.cell_volume) < 1e-9 * scale, delta
        assert abs(lhs + np.sum(F_fixed * u) * grid.cell_volume) > 1e-5 * scale, delta
    # a scalar r0 has no transport: the two forces are the same
    F1 = forces.elastic_force(phi, grid, law=law, form="variational", r0=1.1, advected_r0=True)
    np.testing.assert_array_equal(F1, forces.elastic_force(phi, grid, law=law, form="variational", r0=1.1))


def _area_rates(n, u_of):
    """(exact rate of S_h = Σ δ_ε Δx³ under φ_t = −u·Dφ, Σ g·u Δx³ for both gradient forms)."""
    grid = Grid(n)
    phi = shapes.ellipsoid(grid, 0.3, 0.25, 0.2)
    u = u_of(*grid.mesh())
    phi_t = -np.einsum("i...,i...->...", u, _stencils.gradient(phi, grid.spacing))
    S = lambda p: float(np.sum(regularization.delta(p, grid)) * grid.cell_volume)  # noqa: E731
    exact = verify.energy_rate(S, phi, phi_t, 1e-5 * grid.dx / np.abs(phi_t).max())
    work = {form: float(np.sum(forces.area_gradient(phi, grid, form=form) * u) * grid.cell_volume)
            for form in forces.AREA_GRADIENT_FORMS}
    return exact, work


def _strain(X, Y, Z):
    return np.stack([X - 0.5, 0.5 - Y, 0.0 * Z])


def _swirl(X, Y, Z):
    return np.stack([np.sin(2 * np.pi * Y), X * np.cos(2 * np.pi * Z), Z * np.sin(np.pi * X)])


@pytest.mark.parametrize("n", [24, 32])
@pytest.mark.parametrize("u_of", [_strain, _swirl])
def test_variational_area_gradient_is_the_exact_rate_of_the_discrete_area(n, u_of):
    # dS_h/dt = Σ g·u Δx³ to the finite difference's round-off (measured ≤ 1e-10 relative).
    exact, work = _area_rates(n, u_of)
    assert abs(work["variational"] - exact) < 1e-8 * abs(exact), (exact, work)


def test_shape_area_gradient_misses_the_discrete_rate_by_the_aliasing_of_zeta():
    # H δ_ε n is the continuum gradient: for the smooth swirl its rate is within 1.1 % of the
    # exact rate of S_h at 32³ and 0.6 % at 64³, but for the straining flow (the m = 2 motion
    # of an axisymmetric shape) it is 11 % below it at 32³ and 30 % above it at 64³, the grid
    # aliasing of ζ at ε = 1.5Δx, which does not shrink with N; its own rate hardly changes
    # with N (6.31e-2, 6.33e-2), i.e. it is the discrete area whose rate is off.
    rel = {}
    for n in (32, 64):
        exact, work = _area_rates(n, _strain)
        rel[n] = work["shape"] / exact - 1.0
        assert abs(work["variational"] / exact - 1.0) < 1e-8
    assert -0.15 < rel[32] < -0.07 and 0.2 < rel[64] < 0.4, rel
    exact, work = _area_rates(32, _swirl)
    assert abs(work["shape"] / exact - 1.0) < 0.02


def test_area_gradient_forms_are_checked():
    grid = Grid(16)
    phi = shapes.ellipsoid(grid, 0.3, 0.25, 0.2)
    geo = forces.MembraneGeometry(phi, grid)
    np.testing.assert_array_equal(forces.area_gradient(phi, grid), (geo.H * geo.delta_field) * geo.n)
    with pytest.raises(ValueError, match="area gradient form must be one of"):
        forces.area_gradient(phi, grid, form="exact")


def test_elastic_reference_stretch_gives_zero_initial_tension():
    # r0 = |Dφ0|: the stretch is exactly 1, W(1) = W'(1) = 0, so both forms vanish exactly.
    grid = Grid(32)
    X = grid.mesh()[0]
    phi = verify.torus_phi(grid, 0.26, 0.13) * (1.2 + 0.2 * np.sin(2 * np.pi * X))
    r0 = levelset.grad_norm(phi, grid)
    for form in forces.ELASTIC_FORMS:
        assert np.all(forces.elastic_force(phi, grid, form=form, r0=r0) == 0.0), form
        assert np.abs(forces.elastic_force(phi, grid, form=form)).max() > 0, form
    assert forces.elastic_energy(phi, grid, r0=r0) == 0.0


def test_elastic_energy_is_the_paper_integral():
    # eq-21 delta, r0 = 1: E_e = Σ E(|∇φ|)(1/ε)ζ(φ/ε)Δx³ with E(r) = λ(r − 1)²/2 (§3.1).
    grid = Grid(24)
    phi = 1.3 * verify.sphere_phi(grid)
    norm = levelset.grad_norm(phi, grid)
    eps = regularization.epsilon(grid)
    ref = np.sum(0.5 * 2.0 * (norm - 1) ** 2 * regularization.cutoff(phi / eps) / eps) * grid.cell_volume
    assert forces.elastic_energy(phi, grid, lam=2.0, delta="eq21") == pytest.approx(ref, rel=1e-13)
    # uniform stretch 1.3 of a sphere: E_e → λ/2 (0.3)² · area/1.3 (coarea: ∫ζ_ε(φ) = area/|∇φ|).
    # Second order; the O(h²) error of |Dφ| is amplified by 2·1.3/0.3 in (|Dφ| − 1)²: measured
    # 4.3 %, 1.1 % (eq21 and renormalised alike) at N = 24, 48.
    area = 4 * np.pi * verify.SPHERE_R ** 2
    for delta in regularization.DELTA_FORMS:
        e = []
        for n in (24, 48):
            g = Grid(n)
            e.append(abs(forces.elastic_energy(1.3 * verify.sphere_phi(g), g, lam=2.0, delta=delta)
                         / (0.09 * area / 1.3) - 1))
        assert pair_rate(24, 48, *e) > 1.8 and e[1] < 0.015, (delta, e)


# =====================================================================================
# check 4: eq 2 against eq 27
# =====================================================================================
def test_eq2_and_eq27_converge_to_each_other():
    # ‖f_eq2 − f_eq27‖_δ/‖f_eq27‖_δ. Mild ellipsoid (0.3, 0.25, 0.2): 0.31, 0.083, 0.021 (rate 1.9).
    # Paper dumbbell away from its creases (> 0.06): 1.2, 0.079, 0.021 — at N = 32 and 48 the
    # stencils still reach the creases, so N = 64 → 96 here (0.079 → 0.036, rate 1.94).
    e = [verify.check_eq2_vs_eq27(n)["ellipsoid"] for n in (32, 64)]
    assert pair_rate(32, 64, *e) > 1.8 and e[1] < 0.1, e
    d = []
    for n in (64, 96):
        grid = Grid(n)
        phi = verify.dumbbell_phi(grid, *verify.PAPER_DUMBBELL)
        geo = forces.MembraneGeometry(phi, grid)
        f27 = forces.bending_density(None, grid, geometry=geo)
        f2 = forces.bending_density(None, grid, form="eq2", geometry=geo)
        far = verify.dumbbell_crease_distance(grid, *verify.PAPER_DUMBBELL) > verify.DUMBBELL_CREASE_MARGIN
        w = geo.delta_field * far
        d.append(verify._rms(f2 - f27, w) / verify._rms(f27, w))
    assert pair_rate(64, 96, *d) > 1.7, d


@pytest.mark.slow
def test_eq2_and_eq27_on_the_paper_shapes_to_128():
    # N = 64 → 128. Mild ellipsoid 0.083 → 0.021; dumbbell away from creases 0.079 → 0.021.
    # The paper ellipsoid (0.35, 0.35, 0.1) is far from resolved: its rim radius c²/a = 0.029
    # is 1.8 cells at N = 64, and the signed distance has its focal disc that close inside the
    # rim. The two forms still differ by 0.94 → 0.49 (signed distance) and 0.50 → 0.19 (smooth
    # quadric extension); they do converge (0.094 at N = 192 for the quadric, measured once).
    # Across the creases the dumbbell's density is singular and the forms disagree at O(1).
    r64, r128 = verify.check_eq2_vs_eq27(64), verify.check_eq2_vs_eq27(128)
    for key in ("ellipsoid", "paper_dumbbell_smooth"):
        assert pair_rate(64, 128, r64[key], r128[key]) > 1.8, key
        assert r128[key] < 0.03, key
    assert r128["paper_ellipsoid"] < 0.6 * r64["paper_ellipsoid"]
    assert r128["paper_ellipsoid_quadric"] < 0.5 * r64["paper_ellipsoid_quadric"]
    assert r128["paper_dumbbell"] > 0.3   # the crease: reported, not a convergence claim


# =====================================================================================
# check 5: extension
# =====================================================================================
def test_shape_derivative_is_independent_of_the_extension():
    # φ → φ·(1 + 0.3 sin 2πx) on the torus R/r = 2. The virtual-work functional u ↦ ∫F·u moves by
    # 5.6e-3, 2.5e-3, 7.2e-4 of Σ|F||u| and the total normal force by 1.3e-3, 2.5e-4, 7.8e-5 of
    # ∫|H|³, while |∇φ| in the band changes by 0.30 and eq 2's tangential flux
    # P∇(A'|∇φ|)/|∇φ| by 32 % (RMS): only their divergence combination is intrinsic. Pointwise the
    # densities differ at O(Δx) (6.8e-2, 3.8e-2, 1.9e-2): the level sets differ off Γ.
    r32, r64 = verify.check_extension(32), verify.check_extension(64)
    assert r64["stretch"] > 0.25 and r64["eq2_flux"] > 0.25
    assert pair_rate(32, 64, r32["total"], r64["total"]) > 2.0 and r64["total"] < 5e-4
    assert r32["weak"] < 1e-2 and r64["weak"] < 0.6 * r32["weak"]
    assert 0.6 < pair_rate(32, 64, r32["pointwise"], r64["pointwise"]) < 1.4
    assert r64["weak"] < 0.1 * r64["pointwise"]


@pytest.mark.slow
def test_shape_derivative_is_independent_of_the_extension_to_128():
    r64, r128 = verify.check_extension(64), verify.check_extension(128)
    assert pair_rate(64, 128, r64["weak"], r128["weak"]) > 1.5
    assert pair_rate(64, 128, r64["total"], r128["total"]) > 1.5
    assert r128["stretch"] > 0.25 and r128["eq2_flux"] > 0.25


# =====================================================================================
# check 6: Stokes formula (eq 13) and symmetry of Δ_Γ (eq 14)
# =====================================================================================
def test_stokes_formula_and_laplace_beltrami_symmetry():
    # Mild ellipsoid, smooth f, g, v. Eq-21 delta at fixed ε (exact at finite ε, Appendix 1):
    # eq 13 1.3e-3, 3.3e-4, 8.7e-5 (rate 2.0); eq 14 2.6e-3, 8.6e-4, 2.3e-4 (1.6, 1.9).
    # Renormalised at ε = 1.5 Δx: eq 13 1.3e-3, 2.9e-4, 1.5e-4; eq 14 2.8e-3, 1.0e-3, 3.8e-4.
    r32, r64 = verify.check_stokes(32), verify.check_stokes(64)
    assert pair_rate(32, 64, r32["stokes"], r64["stokes"]) > 1.8
    assert pair_rate(32, 64, r32["symmetry"], r64["symmetry"]) > 1.4
    assert r64["stokes_production"] < 1e-3 and r64["symmetry_production"] < 2e-3


@pytest.mark.slow
def test_stokes_formula_and_laplace_beltrami_symmetry_to_128():
    r64, r128 = verify.check_stokes(64), verify.check_stokes(128)
    assert pair_rate(64, 128, r64["stokes"], r128["stokes"]) > 1.8
    assert pair_rate(64, 128, r64["symmetry"], r128["symmetry"]) > 1.7


# =====================================================================================
# normal extension and the Heaviside of the balanced-force form (Params.force_balance)
# =====================================================================================
def test_normal_extension_takes_the_value_on_the_zero_set_at_second_order():
    """On a sphere (φ the exact distance) a field that varies along and across the membrane,
    q = g(x/r)(1 + 3(r − R)/R), extended from the zero set: on the band (δ_ε ≠ 0 and its face
    neighbours) q̃ = g(x/r), the value at the closest point, to the trilinear interpolation's
    and the centred |∇φ|'s O(Δx²): errors 0.24, 2.3e-2, 4.4e-3 at N = 16, 32, 64 (measured;
    fitted order 2.9, bound 1.8), against the unextended q's 2.8, 1.4, 0.70 (its own variation
    across the band); 0 off the band."""
    errs = []
    for n in (16, 32, 64):
        grid, phi, r = sphere(n)
        x = verify._rel(grid)
        g = 1.0 + 0.5 * (x[0] * x[1] / r ** 2 + x[2] / r)
        q = g * (1.0 + 3.0 * phi / R_SPHERE)
        geo = forces.MembraneGeometry(phi, grid)
        ext = forces.normal_extension(q, geo)
        region = ndimage.binary_dilation(geo.delta_field != 0)
        errs.append(float(np.abs(ext - g)[region].max()))
        assert np.all(ext[~region] == 0.0)
        assert np.abs(q - g)[region].max() > 5 * errs[-1]
    assert observed_rate([16, 32, 64], errs) > 1.8, errs
    with pytest.raises(ValueError, match="geometry's shape"):
        forces.normal_extension(np.ones((3, 3, 3)), geo)


def test_heaviside_field_is_the_deltas_integral():
    """H_ε of the renormalised distance: 0 inside and 1 outside the band, and its gradient's
    magnitude integrates to the sphere's area (co-area: ∫|∇H_ε| = ∫δ_ε|∇d| ≈ 4πR², within
    1 % at 32³, measured 0.70 %); with the eq-21 delta likewise (0.70 %)."""
    grid, phi, r = sphere(32)
    for delta in ("renormalised", "eq21"):
        geo = forces.MembraneGeometry(phi, grid, delta=delta)
        h = forces.heaviside_field(geo)
        band = np.abs(phi) < geo.eps
        assert np.all(h[(phi <= -geo.eps) & ~band] == 0.0) and np.all(h[(phi >= geo.eps) & ~band] == 1.0)
        grad = _stencils.gradient(h, grid.spacing)
        area = float(np.sqrt((grad ** 2).sum(0)).sum() * grid.cell_volume)
        assert abs(area / (4 * np.pi * R_SPHERE ** 2) - 1) < 1e-2, (delta, area)
