"""The verification report (vesiflow.analysis.verify): netCDF table with CF attributes, log–log plot, CLI."""

import numpy as np
import pytest
import xarray as xr

from vesiflow.analysis import verify
from vesiflow.grid import Grid

# one case of each check, small grids: this tests the report, not the numerics (test_forces)
CASES = ["sphere_eq27_rms", "clifford_total", "vw_elastic_variational_compressive",
         "vw_bending_eq27_fixed_eps_solenoidal", "eq2_vs_eq27_ellipsoid", "extension_weak", "surface_stokes"]
NS = (32, 40)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify")
    rc = verify.main(["--out", str(out), "--ns", *map(str, NS), "--cases", *CASES, "--timing-n", "32"])
    assert rc == 0
    return out


def test_netcdf_table_has_cf_attributes_and_provenance(report):
    with xr.open_dataset(report / "force_verification.nc") as ds:
        assert list(ds["case"].values) == CASES
        assert list(ds["N"].values) == list(NS)
        assert ds["error"].dims == ("case", "N")
        for name in list(ds.data_vars) + list(ds.coords):
            assert ds[name].attrs.get("long_name"), name
            assert "units" in ds[name].attrs, name
        assert ds["timing"].attrs["units"] == "s"
        for key in ("vesiflow_version", "git_commit", "created", "config", "Conventions"):
            assert ds.attrs.get(key), key
        assert set(ds["check"].values) == {1, 2, 3, 4, 5, 6}
        err = ds["error"].values
        assert np.all(np.isfinite(err)) and np.all(err >= 0)
        assert np.all(ds["timing"].values > 0)
        # the table holds the numbers of the check functions themselves
        assert ds["error"].sel(case="sphere_eq27_rms", N=40) == pytest.approx(
            verify.check_sphere(40)["sphere_eq27_rms"], rel=1e-12)
        assert ds["error"].sel(case="surface_stokes", N=32) == pytest.approx(verify.check_stokes(32)["stokes"], rel=1e-12)
        # the variational elastic identity is exact at any N
        assert float(ds["error"].sel(case="vw_elastic_variational_compressive").max()) < 1e-9
        # rate is the least-squares slope of log error against log(1/N)
        e = ds["error"].sel(case="sphere_eq27_rms").values
        assert float(ds["rate"].sel(case="sphere_eq27_rms")) == pytest.approx(np.log(e[0] / e[1]) / np.log(40 / 32))


def test_plot_is_a_png(report):
    data = (report / "force_verification.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_every_case_is_described():
    table = verify._case_table()
    assert tuple(table) == verify.CASES
    for name, (check, fn, description, expected) in table.items():
        assert check in range(1, 7) and callable(fn) and description and expected, name


def test_unknown_case_is_rejected():
    with pytest.raises(ValueError, match="unknown cases"):
        verify.run(ns=(32,), cases=["no_such_case"], timing_n=None)


def test_test_fields_are_the_shapes_at_the_offset_centre():
    grid = Grid(32)
    c = grid.center + np.asarray(verify.CENTER_OFFSET)
    X, Y, Z = grid.mesh()
    r = np.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2)
    np.testing.assert_allclose(verify.sphere_phi(grid), r - verify.SPHERE_R, rtol=0, atol=1e-15)
    ex = verify.torus_exact(grid, 0.26, 0.13)
    rho = np.hypot(X - c[0], Y - c[1])
    np.testing.assert_allclose(ex["phi"], np.hypot(rho - 0.26, Z - c[2]) - 0.13, rtol=0, atol=1e-15)
    # the crease circles of the dumbbell are where its distance has a kink: on them φ = 0
    alpha, w, rr = verify.PAPER_DUMBBELL
    phi = verify.dumbbell_phi(grid, alpha, w, rr)
    near = verify.dumbbell_crease_distance(grid, alpha, w, rr) < 0.5 * grid.dx
    assert near.any() and np.abs(phi[near]).max() < 0.5 * grid.dx
