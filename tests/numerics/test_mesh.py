"""The marching-cubes area and volume of the zero level set (vesiflow.numerics.mesh)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import integrals, mesh

R = 0.3
S_SPHERE, V_SPHERE = 4 * np.pi * R ** 2, 4 / 3 * np.pi * R ** 3


def rate(ns, errors):
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


def oblate_area(a, c):
    e = np.sqrt(1 - (c / a) ** 2)
    return 2 * np.pi * a * a * (1 + (1 - e * e) / e * np.arctanh(e))


def test_sphere_converges_at_second_order():
    # chords of the surface: both biased low, ratio 4 per doubling (measured area −1.34e-2,
    # −3.42e-3, −8.5e-4 and volume −2.5e-2, −6.5e-3, −1.6e-3 at N = 16, 32, 64)
    ns = (16, 32, 64)
    es, ev = [], []
    for n in ns:
        grid = Grid(n)
        s, v = mesh.area_volume(shapes.sphere(grid, R), grid)
        es.append(s / S_SPHERE - 1)
        ev.append(v / V_SPHERE - 1)
    assert all(e < 0 for e in es + ev)
    assert 1.9 < rate(ns, np.abs(es)) < 2.1 and 1.9 < rate(ns, np.abs(ev)) < 2.1, (es, ev)
    assert abs(es[-1]) < 1e-3 and abs(ev[-1]) < 2e-3


def test_oblate_spheroid_against_its_closed_form_area():
    a, c = 0.3, 0.12
    errs = []
    for n in (32, 64):
        grid = Grid(n)
        s, v = mesh.area_volume(shapes.ellipsoid(grid, a, a, c), grid)
        errs.append((abs(s / oblate_area(a, c) - 1), abs(v / (4 / 3 * np.pi * a * a * c) - 1)))
    # measured (8.1e-3, 1.36e-2) and (2.0e-3, 3.3e-3)
    assert errs[1][0] < 3e-3 and errs[1][1] < 5e-3
    assert errs[0][0] / errs[1][0] > 3.5 and errs[0][1] / errs[1][1] > 3.5, errs


def test_refined_marching_cubes_converges_at_second_order_in_the_factor():
    # the zero set of the quintic spline sampled 2x, 3x finer: the chords' bias falls as 1/factor²
    # (measured on this sphere at 32³: area −4.20e-3, −1.05e-3, −4.66e-4; the spline's own error
    # is O(h⁶)); on the oblate spheroid τ moves towards its closed form by the same factors
    grid = Grid(32)
    phi = shapes.sphere(grid, R)
    errs = [[s / S_SPHERE - 1, v / V_SPHERE - 1] for s, v in
            [mesh.area_volume(phi, grid)] + [mesh.refined_area_volume(phi, grid, f) for f in (2, 3)]]
    errs = np.abs(np.array(errs))
    assert 1.9 < rate((1, 2, 3), errs[:, 0]) < 2.1 and 1.9 < rate((1, 2, 3), errs[:, 1]) < 2.1, errs
    assert mesh.refined_area_volume(phi, grid, 1) == pytest.approx(mesh.area_volume(phi, grid), rel=1e-12)
    a, c = 0.3, 0.12
    oblate = shapes.ellipsoid(grid, a, a, c)
    tau = integrals.tau_from_area_volume(oblate_area(a, c), 4 / 3 * np.pi * a * a * c)
    gaps = [abs(integrals.tau_from_area_volume(*mesh.refined_area_volume(oblate, grid, f)) - tau) for f in (1, 3)]
    assert gaps[1] < gaps[0] / 6, gaps
    with pytest.raises(ValueError, match="factor"):
        mesh.refined_area_volume(phi, grid, 1.5)


def test_faces_point_outwards_and_the_volume_is_positive():
    grid = Grid(24)
    verts, faces = mesh.zero_level_mesh(shapes.sphere(grid, R), grid)
    a, b, c = (verts[faces[:, k]] for k in range(3))
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), (a + b + c) / 3 - 0.5)
    assert np.all(outward > 0)
    # vertices in physical coordinates, on the sphere to the interpolation error O(Δx²)
    assert np.abs(np.linalg.norm(verts - 0.5, axis=1) - R).max() < 0.1 * grid.dx
    assert mesh.area_volume(shapes.sphere(grid, R), grid)[1] > 0


def test_x_y_z_agree():
    # the marching-cubes case table is not exactly symmetric under axis permutations:
    # measured spread 3e-7 (area), 5e-5 (volume) for a prolate along x, y, z at 32³
    grid = Grid(32)
    out = []
    for axis in range(3):
        semi = [0.15, 0.15, 0.15]
        semi[axis] = 0.3
        out.append(mesh.area_volume(shapes.ellipsoid(grid, *semi), grid))
    out = np.array(out)
    spread = (out.max(0) - out.min(0)) / out.mean(0)
    assert spread[0] < 1e-6 and spread[1] < 1e-4, spread


def test_a_distorted_level_set_keeps_its_area_and_volume():
    # φ = d·(1 + 0.5 sin 6πx sin 4πy): the same zero set, |∇φ| between 0.5 and 1.5 along it, as
    # the flow leaves φ during a run. Measured τ error: marching cubes −2.0e-3 (32³), −5.1e-4
    # (64³), about the sphere's own chord bias; the regularised integrals −4.3e-2 and −9.2e-3.
    for n, bound in ((32, 3e-3), (64, 8e-4)):
        grid = Grid(n)
        d = shapes.sphere(grid, R)
        X, Y, _ = grid.mesh()
        phi = d * (1 + 0.5 * np.sin(6 * np.pi * X) * np.sin(4 * np.pi * Y))
        tau_mesh = integrals.tau_from_area_volume(*mesh.area_volume(phi, grid))
        tau_band = integrals.tau_from_area_volume(integrals.area(phi, grid), integrals.volume(phi, grid))
        assert abs(tau_mesh - 1) < bound
        assert abs(tau_band - 1) > 5 * abs(tau_mesh - 1)


def test_sub_box_and_empty_field():
    grid = Grid(32)
    phi = shapes.sphere(grid, 0.2)
    lo, hi = 6, 27
    box = Grid(hi - lo, lower=grid.lower[0] + lo * grid.dx, upper=grid.lower[0] + hi * grid.dx)
    full = mesh.area_volume(phi, grid)
    sub = mesh.area_volume(np.ascontiguousarray(phi[lo:hi, lo:hi, lo:hi]), box)
    # the vertices are recomputed in float64 (skimage's are float32): equal to round-off
    np.testing.assert_allclose(sub, full, rtol=1e-12)
    verts, _ = mesh.zero_level_mesh(phi, grid)
    sub_verts, _ = mesh.zero_level_mesh(np.ascontiguousarray(phi[lo:hi, lo:hi, lo:hi]), box)
    np.testing.assert_allclose(np.sort(sub_verts, axis=0), np.sort(verts, axis=0), atol=1e-12)
    assert mesh.area_volume(np.ones(grid.shape), grid) == (0.0, 0.0)
    with pytest.raises(ValueError):
        mesh.area_volume(np.ones((4, 4, 4)), grid)


def test_a_shape_cut_by_the_box_edge_is_closed():
    # a ball centred on the wall x = 0: the padding closes it there; the volume is about the
    # half ball inside the grid (to the chord bias and the half cell of closure)
    grid = Grid(32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        X, Y, Z = grid.mesh()
    phi = np.sqrt(X ** 2 + (Y - 0.5) ** 2 + (Z - 0.5) ** 2) - R
    _, v = mesh.area_volume(phi, grid)
    assert abs(v / (V_SPHERE / 2) - 1) < 0.1
