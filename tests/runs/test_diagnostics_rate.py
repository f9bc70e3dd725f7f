"""Which diagnostics rows carry the thickness and the gap (issue 19: the medial-ball searches are
half the cost of a row, so the recorder takes them on the first, every THICKNESS_EVERY-th and the
last row, and on every row near a pinch)."""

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


def test_thickness_on_the_first_every_fifth_and_the_last_row(tmp_path):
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
