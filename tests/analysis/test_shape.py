"""Classification of a relaxed shape from its level set, and its distance to a reference shape
(vesiflow.analysis.shape), on shapes whose answer is known."""

import math
import warnings

import numpy as np
import pytest

from vesiflow.analysis import shape
from vesiflow.grid import Grid
from vesiflow.model import shapes


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return fn(*a, **k)


def _rotated_spheroid(grid, a, c, axis, center):
    """Exact distance of the spheroid (a, a, c) whose c-axis is ``axis`` (a permutation of x, y, z)."""
    semi = [a, a, a]
    semi["xyz".index(axis)] = c
    return _quiet(shapes.ellipsoid, grid, *semi, center=center)


@pytest.mark.parametrize("axis", ["x", "z"])
def test_spheroids_both_ways_with_their_axis(axis):
    g = Grid(32)
    ob = shape.classify(_rotated_spheroid(g, 0.3, 0.15, axis, (0.48, 0.52, 0.5)), g)
    pr = shape.classify(_rotated_spheroid(g, 0.15, 0.3, axis, (0.5, 0.47, 0.52)), g)
    e = np.eye(3)["xyz".index(axis)]
    for res, expect in ((ob, "oblate"), (pr, "prolate")):
        assert res["shape_class"] == expect
        assert abs(abs(res["axis"] @ e) - 1) < 1e-6
        assert all(h > 0 for h in res["pole_curvatures"]) and len(res["pole_curvatures"]) == 2
    assert ob["moment_parameter"] > 0.99 and pr["moment_parameter"] < 0.01
    np.testing.assert_allclose(ob["center"], (0.48, 0.52, 0.5), atol=1e-3)


def test_triaxial_sphere_and_empty_are_other():
    g = Grid(32)
    assert shape.classify(_quiet(shapes.ellipsoid, g, 0.3, 0.22, 0.15), g)["shape_class"] == "other"
    assert shape.classify(shapes.sphere(g, 0.3), g)["shape_class"] == "other"   # no axis
    assert shape.classify(np.ones(g.shape), g)["shape_class"] == "other"


def test_dumbbell_is_prolate():
    g = Grid(32)
    res = shape.classify(_quiet(shapes.dumbbell_family, g, 0.7, R0=0.2), g)
    assert res["shape_class"] == "prolate" and abs(res["axis"][2]) == pytest.approx(1, abs=1e-9)


def test_discocyte_is_oblate_and_stomatocyte_is_stomatocyte():
    g = Grid(32)
    disc = shape.classify(shapes.discocyte(g, 0.65, R0=0.3), g)
    assert disc["shape_class"] == "oblate"
    assert all(h < 0 for h in disc["pole_curvatures"])        # the dimples are concave
    sto = shape.classify(_quiet(shapes.stomatocyte, g, 0.62, R0=0.42), g)
    assert sto["shape_class"] == "stomatocyte"
    h = sto["pole_curvatures"]
    assert h[0] * h[-1] < 0                                    # outer bottom convex, invagination concave


def test_upside_down_stomatocyte_is_stomatocyte():
    g = Grid(32)
    phi = _quiet(shapes.stomatocyte, g, 0.62, R0=0.42)
    assert shape.classify(phi[:, :, ::-1].copy(), g)["shape_class"] == "stomatocyte"
    assert shape.classify(np.ascontiguousarray(np.transpose(phi, (2, 1, 0))), g)["shape_class"] == "stomatocyte"


def _ellipse(a, c, n=2001):
    t = np.linspace(-math.pi / 2, math.pi / 2, n)
    return a * np.cos(t), c * np.sin(t)


def test_shape_distance_of_a_spheroid_to_its_own_profile_after_alignment():
    """A prolate spheroid lying along x, off-centre, against its meridian (R0 = 1 units): only the
    marching-cubes chords remain (kappa dx^2 / 8 <= 1 / (8 r_min) = 0.05 cells at r_min = 2.5 cells)."""
    g = Grid(32)
    info = shapes.geometry("prolate", tau=0.9, R0=0.2)
    a, c = info.params["a"], info.params["c"]
    phi = _rotated_spheroid(g, a, c, "x", (0.47, 0.5, 0.53))
    rho, z = _ellipse(a / info.R0, c / info.R0)
    d = shape.shape_distance(phi, g, rho, z)
    rmin_cells = a * a / c / g.dx
    assert d["max_cells"] < 1 / (8 * rmin_cells) + 0.02
    assert d["rms_cells"] < d["max_cells"]
    # R0 of the marching-cubes area: half its chord bias (-9.6e-3 for this prolate at 32^3, test_simulate)
    assert d["R0"] == pytest.approx(0.2, rel=6e-3)
    # a different shape at the same area is measurably farther: tau = 0.8's prolate
    other = shapes.geometry("prolate", tau=0.8, R0=1.0)
    far = shape.shape_distance(phi, g, *_ellipse(other.params["a"], other.params["c"]))
    assert far["rms_cells"] > 5 * d["rms_cells"] and far["max_cells"] > 0.3


@pytest.mark.parametrize("family", ["prolate", "oblate"])
def test_shape_distance_of_a_symmetric_spheroid_is_unflipped_and_unshifted(family):
    """A spheroid centred in the box is symmetric about its equator to the bit, so its flipped and
    unflipped fits tie up to round-off: it is reported unflipped and with no shift on every machine
    (the shift to the search's tolerance, 1e-4 dx). Before the tie rule the 16^3 prolate read
    flip = True, shift = -1.4e-17 on one machine and flip = False on another (the sweep rule's
    fixture)."""
    g = Grid(16)
    info = shapes.geometry(family, tau=0.9, R0=0.2)
    a, c = info.params["a"], info.params["c"]
    phi = _quiet(shapes.ellipsoid, g, a, a, c, center=(0.5, 0.5, 0.5))
    assert np.array_equal(phi, phi[:, :, ::-1])
    d = shape.shape_distance(phi, g, *_ellipse(a / info.R0, c / info.R0))
    assert d["flip"] is False
    assert d["shift"] == 0.0
    # the chords of marching cubes only (r_min = a^2/c or c^2/a, 1.6-2.4 cells here)
    assert d["max_cells"] < 0.1


def test_shape_distance_finds_the_shift_and_the_flip_of_a_stomatocyte():
    from vesiflow.model import _revolved

    g = Grid(32)
    phi = _quiet(shapes.stomatocyte, g, 0.62, R0=0.42)
    p = _revolved.equilibrium("stomatocyte", 0.62).profile(1025)
    up = shape.shape_distance(phi, g, p["rho"], p["z"])
    down = shape.shape_distance(phi[:, :, ::-1].copy(), g, p["rho"], p["z"])
    for d in (up, down):
        assert d["max_cells"] < 0.15 and d["rms_cells"] < 0.05
    assert up["flip"] != down["flip"]
    rho, z = shape.meridian_points(phi, g, up["center"], up["axis"], up["shift"], up["flip"])
    assert rho.min() >= 0 and z.size > 100
