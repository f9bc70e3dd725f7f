"""``Params.force_balance = "faces"`` (the balanced-force normal stresses, issue 17): the flow
left in a relaxed case, the options it refuses. Measurements: docs/validation.md, "Session 18"."""

import warnings

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params
from vesiflow.model.stepping import Stepper


@pytest.fixture(autouse=True)
def _raise():
    with np.errstate(all="raise"):
        yield


def _default_model(**kw):
    """The default sweep's model (config/config.yaml) and its run's step control."""
    return Params(Re=0.01, We=1e-4, Wc=0.3, area_constraint=1e6, time_stepping="stabilised",
                  stabiliser_symbol="selective", redistance_every=25, redistance_spread=True, dt_gain=1000,
                  time_accuracy=0.05, **kw)


def _relax(params, n=32, steps=280):
    grid = Grid(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        phi = shapes.prolate(grid, 0.9, R0=0.2)
    st = Stepper(grid, params, threads=1)
    s = st.initial_state(phi)
    for k in range(steps):
        s = st.step(s, st.stable_dt(s, speed=st.last_speed) if k else st.stable_dt(s))
    speed = max(float(np.abs(c).max()) for c in s.u)
    geo = st.geometry(s)
    return speed, geo.energies()["bending"], geo.area_estimate() / st.reference_area - 1.0


def test_the_balanced_normal_stresses_leave_less_flow_in_a_relaxed_case():
    """The 32³ prolate τ = 0.9 with the default sweep's model, 280 steps (t = 0.0128): the cell
    form leaves a circulation of max|u| 0.144, the balanced form 0.048 (measured; bound half of
    the cell form's). The bending energy and the area agree: E_b within 1e-3 relative (measured
    6.9e-4: the balanced form settles slightly higher), the regularised area held within 1e-3 by
    both (measured −8.2e-4, −8.5e-4)."""
    cells = _relax(_default_model())
    faces = _relax(_default_model(force_balance="faces"))
    assert faces[0] < 0.5 * cells[0], (cells, faces)
    assert abs(faces[1] / cells[1] - 1) < 1e-3, (cells, faces)
    assert abs(cells[2]) < 1e-3 and abs(faces[2]) < 1e-3


def test_force_balance_is_checked():
    with pytest.raises(ValueError, match="force_balance"):
        Params(force_balance="edges")
    with pytest.raises(ValueError, match="force_balance = 'faces' needs a normal bending density"):
        Params(force_balance="faces", bending_form="variational")
    with pytest.raises(ValueError, match="force_balance = 'faces' needs a normal bending density"):
        Params(force_balance="faces", time_stepping="stabilised", semi_implicit=True)
