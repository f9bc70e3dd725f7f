import numpy as np
import pytest

from vesiflow.grid import MIN_CELLS, Grid


def test_cubic_default_box():
    g = Grid(32)
    assert g.shape == (32, 32, 32)
    assert g.spacing == (1 / 32,) * 3 and g.dx == 1 / 32
    np.testing.assert_allclose(g.x, (np.arange(32) + 0.5) / 32, rtol=0, atol=1e-15)
    np.testing.assert_allclose(g.faces(2), np.arange(33) / 32, rtol=0, atol=1e-15)
    assert g.cell_volume == pytest.approx(1 / 32 ** 3, rel=1e-15)
    X, Y, Z = g.mesh()
    assert X.shape == g.shape and X[3, 0, 0] == g.x[3] and Y[0, 5, 0] == g.y[5] and Z[0, 0, 7] == g.z[7]


def test_anisotropic_grid_and_box():
    g = Grid((16, 20, 8), lower=(0, -1, 0), upper=(1, 1, 2))
    assert g.shape == (16, 20, 8)
    assert g.spacing == pytest.approx((1 / 16, 0.1, 0.25))
    assert g.dx == pytest.approx(0.25) and not g.is_uniform
    np.testing.assert_allclose(g.center, [0.5, 0.0, 1.0])


def test_coords_and_attrs_round_trip():
    xr = pytest.importorskip("xarray")
    g = Grid((16, 12, 10))
    da = xr.DataArray(np.zeros(g.shape), dims=("x", "y", "z"), coords=g.coords)
    assert da.x.attrs["long_name"] and da.x.attrs["units"] == "1"
    assert Grid.from_attrs(g.to_attrs()) == g


@pytest.mark.parametrize("kwargs, match", [
    ({"n": MIN_CELLS - 1}, "too small"),
    ({"n": 16.5}, "must be an integer"),
    ({"n": (16, 16)}, "sequence of 3"),
    ({"n": 16, "lower": 1.0, "upper": 0.0}, "lower < upper"),
])
def test_bad_grid(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Grid(**kwargs)


def test_box_is_a_block_of_cells():
    g = Grid((16, 20, 12), lower=(0, -1, 0.5), upper=(1, 1, 2))
    b = g.box((3, 0, 4), (11, 20, 12))
    assert b.shape == (8, 20, 8)
    for k in range(3):
        np.testing.assert_allclose(b.spacing[k], g.spacing[k], rtol=1e-14, atol=0)
        # the box's cell centres are the parent's, sliced (to round-off of the corners)
        lo = (3, 0, 4)[k]
        np.testing.assert_allclose(b.centers(k), g.centers(k)[lo:lo + b.shape[k]], rtol=0, atol=1e-15)
    assert g.box((0, 0, 0), g.shape) == g


@pytest.mark.parametrize("lo, hi", [((0, 0, 0), (17, 20, 12)), ((-1, 0, 0), (8, 8, 8)), ((5, 0, 0), (5, 8, 8))])
def test_box_out_of_the_grid(lo, hi):
    with pytest.raises(ValueError, match="Grid.box along x"):
        Grid((16, 20, 12)).box(lo, hi)


def test_bounding_box_holds_the_true_cells_with_its_margin_clipped():
    """The box of a mask's True cells grown by the margin, clipped at the array's ends; an
    empty mask is refused."""
    from vesiflow.grid import bounding_box

    mask = np.zeros((10, 12, 14), dtype=bool)
    mask[3, 4:6, 13] = True
    assert bounding_box(mask) == ((3, 4, 13), (4, 6, 14))
    assert bounding_box(mask, 2) == ((1, 2, 11), (6, 8, 14))
    lo, hi = bounding_box(mask, 5)
    assert lo == (0, 0, 8) and hi == (9, 11, 14)
    assert mask[tuple(slice(a, b) for a, b in zip(lo, hi))].sum() == mask.sum()
    with pytest.raises(ValueError, match="no True cell"):
        bounding_box(np.zeros((3, 3, 3), dtype=bool))
