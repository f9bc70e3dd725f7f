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


def test_the_face_force_has_no_resultant():
    """``net_force: removed`` on the faces (:meth:`BandGeometry.face_force`, through
    :func:`vesiflow.model.stepping.less_resultant`): each face component of the force on an
    ellipsoid off the grid's symmetry (axes 0.27, 0.22, 0.18, centre off by fractions of a
    cell) at 24³ sums to zero to round-off (1e-12 of the sum of its magnitudes); with
    ``net_force: kept`` it does not (the discrete eq-27 force has a resultant there, more than
    1e-6 of that sum)."""
    grid = Grid(24)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        phi = shapes.ellipsoid(grid, 0.27, 0.22, 0.18, center=(0.513, 0.488, 0.521))
    sums = {}
    for net in ("removed", "kept"):
        st = Stepper(grid, _default_model(force_balance="faces", net_force=net), threads=1)
        s = st.initial_state(phi)
        geo = st.geometry(s)
        q = geo.normal_stress(st.reference_area)[0]
        sums[net] = [(abs(float(c.sum())), float(np.abs(c).sum())) for c in geo.face_force(q)]
    assert all(total <= 1e-12 * size for total, size in sums["removed"])
    assert max(total / size for total, size in sums["kept"]) > 1e-6


def test_less_resultant_removes_the_sum_with_the_weight():
    """``component − w Σc/Σw`` sums to zero (round-off, 1e-12 of Σ|c|) and is ``component``
    itself for a vanishing weight; :func:`remove_resultant` applies it per component."""
    from vesiflow.model.stepping import less_resultant, remove_resultant
    rng = np.random.default_rng(2)
    c = rng.standard_normal((7, 8, 9))
    w = np.abs(rng.standard_normal((7, 8, 9)))
    out = less_resultant(c, w)
    assert abs(float(out.sum())) <= 1e-12 * float(np.abs(c).sum())
    np.testing.assert_allclose(out, c - (c.sum() / w.sum()) * w, rtol=0, atol=1e-15 * float(np.abs(c).max()))
    assert less_resultant(c, np.zeros_like(w)) is c
    force = rng.standard_normal((3, 7, 8, 9))
    np.testing.assert_array_equal(remove_resultant(force, w), np.stack([less_resultant(f, w) for f in force]))
