"""Which diagnostics rows carry the thickness and the gap (issue 19: the medial-ball searches are
a third of the cost of a row, so the recorder takes them on the first, every THICKNESS_EVERY-th
and the last row, and on every row where the membrane can have come near a pinch)."""

import math
import warnings

import numpy as np
import pandas as pd

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params
from vesiflow.model.stepping import Stepper
from vesiflow.runs import diagnostics
from vesiflow.runs.simulate import simulate


def _measured(ds):
    return ~np.isnan(ds.min_thickness_cells.values)


def test_thickness_on_the_first_and_the_last_row_far_from_a_pinch(tmp_path):
    """A 24³ prolate (5 cells across its tips, beyond pinch_cells + THICKNESS_WATCH = 4 with
    pinch_cells 0); the last row, first recorded without the thickness, gets it at the end
    (in the dataset and the live file)."""
    grid = Grid(24)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        phi = shapes.prolate(grid, 0.9, R0=0.2)
    live = tmp_path / "live.tsv"
    ds = simulate(phi, grid, Params(t_end=1.0, max_steps=13, diagnostics_every=1, pinch_cells=0.0,
                                    checkpoint_every_seconds=None), live_diagnostics=live)
    rows = ds.sizes["time"]                      # t = 0 and steps 1..13
    assert rows == 14
    expected = np.array([k % diagnostics.THICKNESS_EVERY == 0 or k == rows - 1 for k in range(rows)])
    assert expected.sum() == 2              # 14 rows < THICKNESS_EVERY: the first and the last
    moved = 2 * diagnostics.travel_cells(ds.time.values, ds.max_velocity_steps.values, grid.dx)
    assert ds.min_thickness_cells.values[0] - moved > diagnostics.THICKNESS_WATCH   # never near a pinch
    np.testing.assert_array_equal(_measured(ds), expected)
    np.testing.assert_array_equal(np.isnan(ds.min_gap_cells.values), ~expected)
    assert np.all(ds.min_thickness_cells.values[expected] > diagnostics.THICKNESS_WATCH)
    table = pd.read_csv(live, sep="\t")
    assert len(table) == rows
    np.testing.assert_array_equal(table.min_thickness_cells.values, ds.min_thickness_cells.values)
    assert np.all(ds.euler_characteristic.values == 1)


def test_every_row_near_a_pinch():
    """pinch_cells within THICKNESS_WATCH of the thickness (a ball of 8 cells, pinch_cells 5):
    every row measures it."""
    grid = Grid(16)
    x, y, z = grid.mesh()
    phi = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) - 0.25
    ds = simulate(phi, grid, Params(t_end=1.0, max_steps=7, diagnostics_every=1, pinch_cells=5.0,
                                    checkpoint_every_seconds=None))
    assert 8.0 - 5.0 < diagnostics.THICKNESS_WATCH
    assert _measured(ds).all()


def test_travel_bounds_how_far_the_zero_set_moves():
    """A 24³ prolate τ = 0.8 relaxing fast from its start (30 steps at gain 100): the zero set
    moves by 0.56 cells at most (measured by ``redistance.zero_set_shift`` against the start);
    ``travel_cells`` of the steps' speeds bounds it (measured 1.12: the √3 of a face velocity's
    magnitude and the larger of two intervals' speeds), and is not vacuous (below 4× the shift)."""
    from vesiflow.numerics import redistance

    np.seterr(all="raise")
    grid = Grid(24)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        phi = shapes.prolate(grid, 0.8, R0=0.2)
    st = Stepper(grid, Params(dt_gain=100), threads=1)
    state = st.initial_state(phi)
    times, speeds = [0.0], [0.0]
    for _ in range(30):
        state = st.step(state, st.stable_dt(state))
        times.append(state.t)
        speeds.append(st.last_speed)
    bound = diagnostics.travel_cells(times, speeds, grid.dx)
    shift, _ = redistance.zero_set_shift(phi, redistance.signed_distance(state.phi, grid)[0], grid)
    assert shift > 0.3
    assert shift <= bound < 4 * shift
    # a constant speed v over a time T: √3 v T / Δx
    assert np.isclose(diagnostics.travel_cells([0.0, 0.5, 2.0], [3.0, 3.0, 3.0], 0.1), np.sqrt(3) * 3.0 * 2.0 / 0.1)
    # each interval takes the larger of its and the previous row's speed
    assert np.isclose(diagnostics.travel_cells([0.0, 1.0, 2.0], [4.0, 1.0, 2.0], 1.0), np.sqrt(3) * (4.0 + 2.0))
    assert diagnostics.travel_cells([0.0], [5.0], 1.0) == 0.0


def test_rows_near_a_pinch_by_the_travel_since_the_last_measurement():
    """pinch_cells 0.2 cells short of the watch below the start's thickness: the first rows skip
    the searches, and every row from the one where twice the travel since the last measured row
    could have closed those 0.2 cells measures them (the recorder's rule recomputed from the
    dataset's own columns), so the run measures some rows and skips others."""
    grid = Grid(24)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        phi = shapes.prolate(grid, 0.9, R0=0.2)
    first = diagnostics.thickness_and_gap(*(lambda st: (st, st.initial_state(phi)))(Stepper(grid, Params(), threads=1)))
    pinch = first["min_thickness_cells"] - diagnostics.THICKNESS_WATCH - 0.2
    ds = simulate(phi, grid, Params(t_end=1.0, max_steps=30, diagnostics_every=1, pinch_cells=pinch, dt_gain=100,
                                    checkpoint_every_seconds=None))
    measured = _measured(ds)
    t, v = ds.time.values, ds.max_velocity_steps.values
    expected = np.zeros_like(measured)
    last = 0
    for i in range(ds.sizes["time"]):
        moved = 2 * diagnostics.travel_cells(t[last:i + 1], v[last:i + 1], grid.dx)
        near = ds.min_thickness_cells.values[last] - moved < pinch + diagnostics.THICKNESS_WATCH
        expected[i] = i == 0 or i == ds.sizes["time"] - 1 or i % diagnostics.THICKNESS_EVERY == 0 or near
        if expected[i]:
            last = i
    np.testing.assert_array_equal(measured, expected)
    assert 0 < (~measured).sum() and measured.sum() > 2
    assert np.all(ds.redistance_count.values == 0)   # (the default never redistances in 30 steps)


def test_euler_characteristic_on_the_box_equals_the_full_grid():
    """One ball, and two balls (two inside regions): the band box's Euler characteristic is the
    full grid's, 1 and 2."""
    from vesiflow.numerics import topology

    grid = Grid(24)
    x, y, z = grid.mesh()
    phi = np.sqrt((x - 0.3) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) - 0.15
    two = np.minimum(phi, np.sqrt((x - 0.8) ** 2 + (y - 0.8) ** 2 + (z - 0.8) ** 2) - 0.1)
    for field, chi in ((phi, 1), (two, 2)):
        st = Stepper(grid, Params(), threads=1)
        state = st.initial_state(field)
        assert st.geometry(state).box_shape != grid.shape or field is two
        row = diagnostics.measure(st, state, 0.0, thickness=False)
        assert row["euler_characteristic"] == topology.euler_characteristic(field) == chi
        assert math.isnan(row["min_thickness_cells"]) and math.isnan(row["min_gap_cells"])


def test_area_and_volume_with_the_geometry_curvatures_equal_their_own():
    """BandGeometry.measured_area_volume (the diagnostics' S and V) hands the band geometry's H
    and G to the integrals instead of recomputing them: the same S and V (measured: bit for bit; bound 1e-13 relative)."""
    from vesiflow.numerics import integrals

    grid = Grid(32)
    phi = shapes.oblate(grid, 0.8, R0=0.2)  # tau 0.7 is refused at 32^3 (rim radius 0.88 cells)
    st = Stepper(grid, Params(), threads=1)
    bg = st.geometry(st.initial_state(phi))
    s, v = bg.measured_area_volume()
    s0, v0 = integrals.area_and_volume(bg.geometry.phi, bg.box_grid, eps=1.5 * grid.dx)
    v0 += (np.count_nonzero(phi < 0) - np.count_nonzero(bg.geometry.phi < 0)) * grid.cell_volume
    assert abs(s / s0 - 1) < 1e-13 and abs(v / v0 - 1) < 1e-13
