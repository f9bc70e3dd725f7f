"""Thickness, gap and Euler characteristic of the membrane (vesiflow.numerics.topology) against shapes
whose medial axis is known in closed form."""

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model.params import Params
from vesiflow.numerics import topology
from vesiflow.runs.simulate import DiagnosticsRecorder, simulate


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


def _coords(n):
    g = Grid(n)
    x, y, z = np.meshgrid(g.x, g.y, g.z, indexing="ij")
    return g, x - 0.5, y - 0.5, z - 0.5


def _ball(x, y, z, r, cx=0.0):
    return np.sqrt((x - cx) ** 2 + y ** 2 + z ** 2) - r


# name → (φ builder on centred coordinates, exact thickness, exact gap); none of the φ is redistanced
SHAPES = {
    "sheet h = 0.13 across the box": (lambda x, y, z: np.abs(z) - 0.065 + 0 * x, 0.13, np.inf),
    "cylinder of diameter 0.2": (lambda x, y, z: np.hypot(y, z) - 0.1 + 0 * x, 0.2, np.inf),
    "ball of diameter 0.3": (lambda x, y, z: _ball(x, y, z, 0.15), 0.3, np.inf),
    "torus R = 0.25, r = 0.08": (lambda x, y, z: np.hypot(np.hypot(x, y) - 0.25, z) - 0.08, 0.16, 0.34),
    "two balls r = 0.15, 0.1 apart": (lambda x, y, z: np.minimum(_ball(x, y, z, 0.15, -0.2),
                                                                  _ball(x, y, z, 0.15, 0.2)), 0.3, 0.1),
}


@pytest.mark.parametrize("n", [24, 32, 48])
def test_thickness_of_a_spheroid_rim_is_bracketed(n):
    """Oblate spheroid a = 0.3, c = 0.15. The shrinking only ever stops early (the
    separation-angle rule), so every radius is at least the true maximal one, ≥ c²/a (the
    rim's curvature radius); the points whose normal is ≥ 45° off the equator meet their
    mirror point ≥ 90° apart and converge exactly, the least of them at tan t = c/a with
    diameter 2√2 c²/√(a² + c²)."""
    a, c = 0.3, 0.15
    g, x, y, z = _coords(n)
    got = topology.min_thickness(np.sqrt((x ** 2 + y ** 2) / a ** 2 + (z / c) ** 2) - 1.0, g)
    assert 2 * c * c / a - 0.25 * g.dx < got < 2 * np.sqrt(2) * c * c / np.hypot(a, c) + 0.25 * g.dx


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("n", [32, 48])
def test_thickness_and_gap_of_shapes_with_a_known_medial_axis(name, n):
    build, thick, gap = SHAPES[name]
    g, x, y, z = _coords(n)
    phi = build(x, y, z)
    samples = topology.surface_samples(phi, g)
    # the sample spacing ~Δx bounds the nearest-sample distance error by ~Δx²/(8ρ)
    tol = 0.25 * g.dx
    assert abs(topology.min_thickness(phi, g, samples) - thick) < tol
    got = topology.min_gap(phi, g, samples)
    assert got == gap if np.isinf(gap) else abs(got - gap) < tol


def test_gap_converges_at_first_order_or_better():
    errors = []
    for n in (24, 48, 96):
        g, x, y, z = _coords(n)
        phi = SHAPES["two balls r = 0.15, 0.1 apart"][0](x, y, z)
        errors.append(abs(topology.min_gap(phi, g) - 0.1))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 0.9), (errors, rates)


def test_thickness_is_isotropic():
    """A sheet normal to x, y or z gives the same thickness (to round-off)."""
    g, x, y, z = _coords(32)
    got = [topology.min_thickness(np.abs(c) - 0.1 + 0 * x, g) for c in (x, y, z)]
    np.testing.assert_allclose(got, got[0], rtol=1e-12)
    assert abs(got[0] - 0.2) < 0.05 * g.dx


def test_no_membrane():
    g, x, y, z = _coords(16)
    phi = 1.0 + 0 * x
    assert topology.min_thickness(phi, g) == np.inf and topology.min_gap(phi, g) == np.inf
    assert topology.euler_characteristic(phi) == 0


@pytest.mark.parametrize("name, chi", [("ball of diameter 0.3", 1), ("torus R = 0.25, r = 0.08", 0),
                                       ("two balls r = 0.15, 0.1 apart", 2)])
def test_euler_characteristic(name, chi):
    g, x, y, z = _coords(32)
    assert topology.euler_characteristic(SHAPES[name][0](x, y, z)) == chi


def test_euler_characteristic_of_a_spherical_shell_is_two():
    g, x, y, z = _coords(32)
    r = np.sqrt(x ** 2 + y ** 2 + z ** 2)
    assert topology.euler_characteristic(np.maximum(r - 0.3, 0.15 - r)) == 2


def _recorder(rows):
    rec = DiagnosticsRecorder(every=1)
    for k, row in enumerate(rows):
        rec.times.append(0.1 * k)
        rec.rows.append({"step": k, "min_gap_cells": np.inf, **row})
    return rec


def test_topology_stop_messages():
    ok = {"euler_characteristic": 1, "min_thickness_cells": 5.0}
    assert _recorder([ok, ok]).topology_stop(1.0) == ""
    msg = _recorder([ok, {**ok, "euler_characteristic": 0}]).topology_stop(1.0)
    assert msg.startswith("topology change at step 1, t = 0.1") and "from 1 to 0" in msg
    msg = _recorder([ok, {**ok, "min_thickness_cells": 0.7}]).topology_stop(1.0)
    assert msg.startswith("pinch at step 1") and "0.70 cells" in msg and "pinch_cells = 1" in msg
    assert _recorder([ok, {**ok, "min_thickness_cells": 0.7}]).topology_stop(0.0) == ""


def test_run_stops_when_the_vesicle_is_thinner_than_pinch_cells():
    """A ball of diameter 0.5 at 16³ is 8 cells across: with pinch_cells = 10 the run stops at
    its first record after t = 0, with the thickness in the diagnostics and the message."""
    g, x, y, z = _coords(16)
    phi = _ball(x, y, z, 0.25)
    ds = simulate(phi, g, Params(t_end=1.0, diagnostics_every=2, pinch_cells=10.0,
                                 checkpoint_every_seconds=None))
    assert int(ds.step.values[-1]) == 2
    assert ds.attrs["stop_reason"].startswith("pinch at step 2")
    np.testing.assert_allclose(ds.min_thickness_cells.values, 8.0, atol=0.25)
    assert np.all(ds.euler_characteristic.values == 1) and np.all(np.isinf(ds.min_gap_cells.values))


@pytest.mark.parametrize("along, inward", [(0.25, 0.07), (0.09, 0.19)])
def test_a_noisy_neighbour_sample_is_not_a_second_sheet(along, inward):
    """Two sheets z = 0 and z = h sampled every Δx, plus a duplicate of one sample moved
    ``along`` cells along the sheet and ``inward`` cells inward (the projection noise met in
    runs: the first is seen < 90° apart, the second 121° apart but 0.21 cells from s): the
    ball at that sample must still reach the other sheet, not stop at the small ball through
    the duplicate (what the plain shrinking gives: min_angle = 0, min_separation = 0)."""
    dx, h = 1.0 / 32, 0.2
    u = np.arange(-8, 9) * dx
    X, Y = [a.ravel() for a in np.meshgrid(u, u, indexing="ij")]
    bottom = np.stack([X, Y, 0 * X], axis=1)
    points = np.concatenate([bottom, bottom + [0.0, 0.0, h], [[along * dx, 0.0, inward * dx]]])
    normals = np.concatenate([np.tile([0.0, 0.0, -1.0], (X.size, 1)), np.tile([0.0, 0.0, 1.0], (X.size, 1)),
                              [[0.0, 0.0, -1.0]]])
    centre = int(np.flatnonzero((X == 0) & (Y == 0))[0])
    r = topology.medial_radii(points, normals, -1.0, tol=0.05 * dx, max_radius=1.0, min_separation=0.5 * dx)
    assert abs(r[centre] - h / 2) < 0.1 * dx
    plain = topology.medial_radii(points, normals, -1.0, tol=0.05 * dx, max_radius=1.0, min_angle=0.0)
    assert plain[centre] == pytest.approx((along ** 2 + inward ** 2) / (2 * inward) * dx, rel=1e-9)
