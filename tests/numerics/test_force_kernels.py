"""The Numba kernels of :mod:`vesiflow.numerics._force_kernels` against the numpy path of
:mod:`vesiflow.numerics.forces` (``forces._KERNELS = False``), which stays the reference.

The kernels use the same stencils and the same order of the floating-point operations, so the
two agree to round-off: every comparison is ``|kernel − numpy| ≤ 1e-12 · max|numpy|``. The cases:
a sphere, the paper's ellipsoid and dumbbell, an anisotropic non-cubic grid, a band touching
the walls (the one-sided wall stencils inside the band), both deltas, full grids and the band
boxes of :class:`vesiflow.model.stepping.BandGeometry`, and random fields, whose wall cells exercise
every end row of the stencils.
"""

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes, stepping
from vesiflow.model.params import Params
from vesiflow.numerics import _force_kernels, _stencils, forces

RTOL = 1e-12
DELTAS = ("renormalised", "eq21")


def assert_roundoff(actual, reference, name=""):
    reference = np.asarray(reference)
    assert actual.shape == reference.shape, name
    scale = float(np.max(np.abs(reference)))
    np.testing.assert_allclose(actual, reference, rtol=0, atol=RTOL * max(scale, 1e-300), err_msg=name)


def _fields(phi, grid, delta, kernels, monkeypatch, *, law=None, r0=None, elastic_law=None, advected_r0=False):
    """Everything the kernels compute, by the kernels (``kernels``) or the numpy path."""
    monkeypatch.setattr(forces, "_KERNELS", kernels)
    geo = forces.MembraneGeometry(phi, grid, delta=delta)
    out = {name: getattr(geo, name) for name in ("grad", "norm", "n", "H", "G", "delta_field")}
    out["density"] = forces.bending_density(None, grid, law=law, geometry=geo)
    out["bending"] = forces.bending_force(None, grid, law=law, geometry=geo)
    out["elastic"] = forces.elastic_force(None, grid, law=elastic_law, form="variational", r0=r0, geometry=geo,
                                          advected_r0=advected_r0)
    return out


def assert_paths_agree(phi, grid, delta, monkeypatch, **kw):
    fast = _fields(phi, grid, delta, True, monkeypatch, **kw)
    ref = _fields(phi, grid, delta, False, monkeypatch, **kw)
    for name in ref:
        assert_roundoff(fast[name], ref[name], name)
    return fast, ref


def _sphere(grid, radius, center):
    x, y, z = grid.mesh()
    return np.sqrt((x - center[0]) ** 2 + (y - center[1]) ** 2 + (z - center[2]) ** 2) - radius


def _case(name):
    if name == "sphere":
        grid = Grid(32)
        return grid, shapes.sphere(grid, 0.3)
    if name == "ellipsoid":
        grid = Grid(32)
        return grid, shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)
    if name == "dumbbell":
        grid = Grid(32)
        return grid, shapes.dumbbell(grid, **shapes.PAPER_DUMBBELL)
    if name == "anisotropic":
        # non-cubic, Δx ≠ Δy ≠ Δz (none of them a power of two); a tilted ellipsoid-like φ
        grid = Grid((20, 27, 23), lower=(-0.1, 0.0, 0.2), upper=(0.9, 1.3, 1.3))
        x, y, z = grid.mesh()
        u = (x - 0.42) + 0.3 * (y - 0.66)
        return grid, np.sqrt((u / 0.22) ** 2 + ((y - 0.66) / 0.3) ** 2 + ((z - 0.74) / 0.2) ** 2) - 1.0
    if name == "walls":
        # a sphere cut by two walls: the band reaches the first and last cells of x and z
        grid = Grid((24, 20, 22))
        return grid, _sphere(grid, 0.55, (0.1, 0.5, 0.95))
    raise ValueError(name)


CASES = ("sphere", "ellipsoid", "dumbbell", "anisotropic", "walls")


# =====================================================================================
# full grids
# =====================================================================================
@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("case", CASES)
def test_kernels_equal_numpy_on_full_grids(case, delta, monkeypatch):
    grid, phi = _case(case)
    fast, _ = assert_paths_agree(phi, grid, delta, monkeypatch)
    assert np.any(fast["bending"] != 0) and np.any(fast["elastic"] != 0)


def test_wall_case_puts_the_band_on_the_wall_cells(monkeypatch):
    grid, phi = _case("walls")
    geo = forces.MembraneGeometry(phi, grid)
    d = geo.delta_field
    assert d[0].any() and d[:, :, -1].any()          # δ ≠ 0 in wall cells: one-sided stencils in the band
    assert_paths_agree(phi, grid, "renormalised", monkeypatch)


# =====================================================================================
# band boxes, as the stepper uses them
# =====================================================================================
@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("case", ["ellipsoid", "dumbbell", "walls", "anisotropic"])
def test_kernels_equal_numpy_on_band_boxes(case, delta, monkeypatch):
    grid, phi = _case(case)
    params = Params(delta_form=delta)
    bg = stepping.BandGeometry(phi, grid, params)
    box = bg.box_grid
    if case != "walls":
        assert box.shape != grid.shape                # a proper sub-box
    assert_paths_agree(bg.geometry.phi, box, delta, monkeypatch)

    # what the stepper scatters: box_force of each path
    def scattered(kernels):
        monkeypatch.setattr(forces, "_KERNELS", kernels)
        b = stepping.BandGeometry(phi, grid, params)
        return b.scatter(b.box_force())

    assert_roundoff(scattered(True), scattered(False), "box_force")


@pytest.mark.parametrize("case", ["ellipsoid", "walls"])
def test_kernels_equal_numpy_with_a_reference_stretch(case, monkeypatch):
    """A scalar and a field r0; the field's transport term (∂w/∂r0) D r0 included, with the
    wall rows of D in the band for the walls case."""
    grid, phi = _case(case)
    x, y, z = grid.mesh()
    r0_field = 1.0 + 0.05 * np.sin(7 * x + 3 * y) * np.cos(5 * z)
    for r0 in (0.9, r0_field):
        for advected in (False, True):
            assert_paths_agree(phi, grid, "renormalised", monkeypatch, r0=r0, advected_r0=advected)
            assert_paths_agree(phi, grid, "eq21", monkeypatch, r0=r0, advected_r0=advected)
    # the transport term is in both paths and not negligible
    monkeypatch.setattr(forces, "_KERNELS", True)
    with_term = forces.elastic_force(phi, grid, form="variational", r0=r0_field, advected_r0=True)
    without = forces.elastic_force(phi, grid, form="variational", r0=r0_field, advected_r0=False)
    assert np.abs(with_term - without).max() > 1e-3 * np.abs(without).max()


def test_kernels_take_any_bending_and_elastic_law(monkeypatch):
    # laws given as arbitrary vectorised callables (the kernels receive their values), one of
    # them returning a scalar
    grid, phi = _case("ellipsoid")
    quartic = forces.BendingLaw(A=lambda H: 0.3 * H ** 4 + H ** 2, dA=lambda H: 1.2 * H ** 3 + 2.0 * H)
    constant = forces.BendingLaw(A=lambda H: 0.25, dA=lambda H: np.zeros_like(H))
    cubic = forces.ElasticLaw(W=lambda s: (s - 1.0) ** 2 + (s - 1.0) ** 3,
                              dW=lambda s: 2 * (s - 1.0) + 3 * (s - 1.0) ** 2)
    for law in (quartic, constant, forces.HelfrichLaw(2.0, c0=-3.0)):
        assert_paths_agree(phi, grid, "renormalised", monkeypatch, law=law, elastic_law=cubic)


def test_a_law_without_real_values_takes_the_numpy_path(monkeypatch):
    grid, phi = _case("sphere")
    law = forces.BendingLaw(A=lambda H: H.astype(complex) ** 2, dA=lambda H: 2.0 * H.astype(complex))
    geo = forces.MembraneGeometry(phi, grid)
    assert forces._eq27_kernel(geo, law, force=True) is None
    f = forces.bending_density(None, grid, law=law, geometry=geo)
    assert np.iscomplexobj(f)


# =====================================================================================
# the stencils, on random fields (every wall row of every axis)
# =====================================================================================
SMALL = [Grid((8, 11, 9), lower=(0.0, -1.0, 0.5), upper=(1.0, 2.0, 1.0)), Grid(8)]


@pytest.mark.parametrize("grid", SMALL, ids=["anisotropic", "cubic8"])
def test_geometry_kernels_equal_the_stencils_on_random_fields(grid, rng):
    phi = rng.standard_normal(grid.shape)
    grad, norm, n = _force_kernels.geometry_first_order(phi, grid.spacing, 1e-12)
    g = _stencils.gradient(phi, grid.spacing)
    assert_roundoff(grad, g)
    assert_roundoff(norm, np.sqrt((g * g).sum(0)))
    H, G = _force_kernels.geometry_curvatures(phi, grad, n, norm, grid.spacing, 1e-12)
    hess = _stencils.hessian(phi, grid.spacing)
    safe = np.maximum(np.sqrt((g * g).sum(0)), 1e-12)
    nn = g / safe
    grad_n = (hess - nn[:, None] * np.einsum("k...,kj...->j...", nn, hess)[None, :]) / safe
    assert_roundoff(H, np.einsum("ii...->...", grad_n))
    assert_roundoff(G, 0.5 * (np.einsum("ii...->...", grad_n) ** 2 - np.einsum("ij...,ji...->...", grad_n, grad_n)))


@pytest.mark.parametrize("grid", SMALL, ids=["anisotropic", "cubic8"])
def test_eq27_kernel_equals_numpy_on_random_fields(grid, rng, monkeypatch):
    # f = −(A H − Δ_Γ A' − A'(H² − 2G)) with Δ_Γ of MembraneGeometry.laplace_beltrami, at every cell
    phi = rng.standard_normal(grid.shape)
    monkeypatch.setattr(forces, "_KERNELS", False)
    geo = forces.MembraneGeometry(phi, grid)
    a, da = rng.standard_normal(grid.shape), rng.standard_normal(grid.shape)
    ref = -(a * geo.H - geo.laplace_beltrami(da) - da * (geo.H * geo.H - 2.0 * geo.G))
    f = _force_kernels.bending_eq27(a, da, geo.H, geo.G, geo.n, grid.spacing)
    assert_roundoff(f, ref)
    dlt = np.where(rng.random(grid.shape) < 0.5, 0.0, rng.random(grid.shape))
    assert_roundoff(_force_kernels.bending_eq27(a, da, geo.H, geo.G, geo.n, grid.spacing, dlt), (ref * dlt) * geo.n)


@pytest.mark.parametrize("grid", SMALL, ids=["anisotropic", "cubic8"])
def test_transposed_gradient_kernel_equals_gradient_transpose(grid, rng):
    # (w + Dᵀv) g with w = 0, g = 1 is Dᵀv: forces.gradient_transpose, wall rows included
    v = rng.standard_normal((3,) + grid.shape)
    w = rng.standard_normal(grid.shape)
    g = rng.standard_normal((3,) + grid.shape)
    shape = grid.shape
    out = np.empty((3,) + shape)
    none = np.ones(1)
    _force_kernels.elastic_variational_force(w.reshape(-1), v.reshape(3, -1), g.reshape(3, -1), none, none, False,
                                             shape, _force_kernels.axes(shape, grid.spacing), out.reshape(3, -1))
    assert_roundoff(out, (w + forces.gradient_transpose(v, grid)) * g)
    # with a transported r0: plus w_ref D r0, the wall rows of D included
    w_ref = rng.standard_normal(shape)
    r0 = rng.standard_normal(shape)
    _force_kernels.elastic_variational_force(w.reshape(-1), v.reshape(3, -1), g.reshape(3, -1), w_ref.reshape(-1),
                                             r0.reshape(-1), True, shape, _force_kernels.axes(shape, grid.spacing),
                                             out.reshape(3, -1))
    assert_roundoff(out, (w + forces.gradient_transpose(v, grid)) * g + w_ref * _stencils.gradient(r0, grid.spacing))


def test_exact_reciprocals_only_for_powers_of_two():
    # x·(1/d) replaces x/d only where it is the same number (d a power of two)
    assert _force_kernels._exact_reciprocal(2.0 / 64) == 32.0
    assert _force_kernels._exact_reciprocal((1.0 / 64) ** 2) == 4096.0
    assert _force_kernels._exact_reciprocal(2.0 / 48) == 0.0
    (ax, ay, az) = _force_kernels.axes((8, 11, 9), (0.125, 0.3, 0.25))
    assert ax[:2] == (8, 99) and ay[:2] == (11, 9) and az[:2] == (9, 1)
    assert ax[3] == 4.0 and ay[3] == 0.0 and az[5] == 16.0


def test_kernels_refuse_fields_too_small_for_the_stencils():
    with pytest.raises(ValueError, match="at least 4 cells"):
        _force_kernels.geometry_first_order(np.zeros((3, 8, 8)), (0.1, 0.1, 0.1), 1e-12)


def test_kernels_are_on_by_default():
    assert forces._KERNELS is True


def test_a_non_finite_kernel_result_raises_like_numpy(monkeypatch):
    # the kernels cannot raise FloatingPointError; the wrappers do, under np.seterr(all="raise")
    # (tests/conftest.py), as the numpy path would (vesiflow.runs.simulate detects blow-ups by it)
    grid, phi = _case("sphere")
    law = forces.BendingLaw(A=lambda H: np.full_like(H, np.inf), dA=lambda H: 2.0 * H)
    with pytest.raises(FloatingPointError):
        forces.bending_force(phi, grid, law=law)
    with np.errstate(all="ignore"):
        assert not np.isfinite(forces.bending_force(phi, grid, law=law)).all()
