"""The explicit coupled step: band-box force evaluation, dt limits, energy law, area
constraint, a sphere at rest (tiny grids; the long runs are marked slow)."""

import math

import numpy as np
import pytest

from vesiflow import diagnostics, shapes, stepping
from vesiflow.grid import Grid
from vesiflow.params import Params
from vesiflow.simulate import simulate


def _prolate(n, tau=0.9, R0=0.2, **kw):
    return shapes.prolate(Grid(n), tau, R0=R0, **kw)


# --------------------------------------------------------------------- band box
@pytest.mark.parametrize("case", ["prolate_walls", "oblate_offcentre", "eq21", "paper_elastic", "constraint_r0"])
def test_band_box_force_equals_full_grid(case):
    """Forces on the band box, scattered back, equal the full-grid forces to round-off."""
    n = 24
    grid = Grid(n)
    params = Params()
    if case == "prolate_walls":        # the box reaches both z walls (one-sided wall stencils)
        phi = _prolate(n, R0=0.22)
    else:                              # the box has interior edges on every side
        phi = shapes.oblate(grid, 0.9, R0=0.16, center=(0.47, 0.52, 0.55))
    r0 = None
    if case == "eq21":
        params = Params(delta_form="eq21")
    if case == "paper_elastic":
        params = Params(elastic_form="paper")
    if case == "constraint_r0":
        params = Params(area_constraint=1e3)
        x, y, z = grid.mesh()
        r0 = stepping.Stepper(grid, params).initial_state(phi).r0 * (1 + 0.02 * np.sin(9 * x + 5 * z))
    force, bg = stepping.membrane_force(phi, grid, params, r0, reference_area=0.3)
    full, _ = stepping.membrane_force(phi, grid, params, r0, reference_area=0.3, box=False)
    assert bg.box_shape != grid.shape and np.prod(bg.box_shape) < 0.7 * grid.size   # a real box
    scale = np.abs(full).max()
    assert scale > 0
    # round-off only (sums of the same terms; the box grid's spacing is the same float)
    np.testing.assert_allclose(force, full, rtol=0, atol=1e-12 * scale)


def test_band_box_diagnostics_equal_full_grid():
    grid = Grid(24)
    phi = shapes.oblate(grid, 0.9, R0=0.16, center=(0.47, 0.52, 0.55))
    rows = []
    for box in (True, False):
        st = stepping.Stepper(grid, Params(), box=box)
        rows.append(diagnostics.measure(st, st.initial_state(phi), 0.0))
    for name in diagnostics.VARIABLES:
        # the drifts are 0 up to the round-off of S and V; everything else agrees to round-off
        assert rows[0][name] == pytest.approx(rows[1][name], rel=1e-12, abs=1e-14), name


# --------------------------------------------------------------------- dt limits
def test_time_step_limits_scale_as_documented():
    p = Params()
    a, b = (stepping.time_step_limits(Grid(n), p) for n in (16, 32))
    assert a["bending"] / b["bending"] == pytest.approx(8.0)          # Δx³
    assert a["stretching"] / b["stretching"] == pytest.approx(2.0)    # Δx
    assert a["bending"] == pytest.approx(stepping.C_BENDING * p.Wc / p.alpha / 16 ** 3)
    assert a["stretching"] == pytest.approx(stepping.C_STRETCHING * p.We / p.lam / 16)
    assert a["cfl"] == math.inf
    assert stepping.time_step_limits(Grid(16), p, 2.0)["cfl"] == pytest.approx(p.cfl / 16 / 2.0)
    assert stepping.time_step_limits(Grid(16), Params(lam=0.0))["stretching"] == math.inf


def test_stable_dt_takes_the_cfl_limit_when_fast():
    grid = Grid(16)
    st = stepping.Stepper(grid, Params())
    s = st.initial_state(_prolate(16))
    assert st.stable_dt(s) == pytest.approx(st.dt_bound())
    s.u[0][5, 5, 5] = 1e4                      # a fast flow: the advective limit binds
    assert st.stable_dt(s) == pytest.approx(Params().dt_safety * Params().cfl / 16 / 1e4)


def test_check_dt_refuses_above_the_limit_and_names_it():
    st = stepping.Stepper(Grid(16), Params())
    bound = st.dt_bound()
    st.check_dt(bound)                         # at the limit: accepted
    with pytest.raises(ValueError, match=f"{bound:.3e}"):
        st.check_dt(1.01 * bound)


# --------------------------------------------------------------------- energy law
def test_energy_law_relaxing_prolate():
    """No driving: E_c/Wc + E_e/We + (Re/2)∫|u|² never increases along a relaxing prolate.

    Measured (N = 20, τ = 0.9, paper parameters, dt from the limits, every step recorded for
    600 steps): the largest relative change between consecutive steps is −6e-6 (it always
    decreases; the bending energy's 1–5 % aliasing floor of forces.py does not show while
    the shape relaxes). Tolerance: a relative increase of 1e-6 per recorded interval.
    """
    grid = Grid(20)
    ds = simulate(_prolate(20), grid, dict(t_end=1.0, max_steps=300, diagnostics_every=2))
    e = ds.total_energy.values
    assert np.all(np.diff(e) <= 1e-6 * e[:-1]), np.diff(e).max() / e[0]
    assert e[-1] < 0.95 * e[0]                 # it does relax (measured: 0.906)
    assert ds.kinetic_energy.values[1:].min() > 0


# --------------------------------------------------------------------- area constraint
def test_area_constraint_reduces_the_area_drift():
    """Measured (N = 20 prolate τ = 0.9, 300 steps, t = 2.8e-3): area drift −6.4 % without the
    constraint (τ 0.897 → 0.989), −0.80 % with κ = 1e5 (τ → 0.909) and +0.004 % with κ = 1e6
    (τ → 0.898). The constraint holds the uncorrected ∫δ_ε; the drift is of the corrected area."""
    grid = Grid(20)
    phi = _prolate(20)
    drift = {}
    for kappa in (0.0, 1e5, 1e6):
        ds = simulate(phi, grid, dict(t_end=1.0, max_steps=300, diagnostics_every=100, area_constraint=kappa))
        drift[kappa] = abs(float(ds.area_drift[-1]))
    assert drift[0.0] > 0.03                    # the paper's parameters lose area
    assert drift[1e5] < drift[0.0] / 4
    assert drift[1e6] < drift[1e5] / 4


# --------------------------------------------------------------------- sphere at rest
def _sphere_run(n, t_end=2e-3):
    grid = Grid(n)
    return simulate(shapes.sphere(grid, 0.25), grid, dict(t_end=t_end, diagnostics_every=20))


def test_sphere_at_rest_stays_at_rest():
    """A discrete sphere is not an exact equilibrium: a spurious flow starts and decays.
    Measured to t = 2e-3: final max|u| 6.3e-2 (N = 16), 8.3e-3 (24), 3.2e-3 (32); peak
    0.5–1.0 (against ~100 on a relaxing τ = 0.9 prolate); area drift 1.4e-4, −3.7e-5, −1.7e-5;
    volume drift 6e-5, 2e-5, 6e-6; total energy +3.1e-4, +7.2e-5, +5.4e-5 (the energy law's
    floor at rest)."""
    a, b = _sphere_run(16), _sphere_run(24)
    ua, ub = a.max_velocity.values, b.max_velocity.values
    assert ua.max() < 1.5 and ub.max() < 1.5
    assert ua[-1] < 0.1 and ub[-1] < 0.3 * ua[-1]          # small and decreasing with N
    assert abs(float(a.area_drift[-1])) < 3e-4 and abs(float(b.area_drift[-1])) < 1e-4
    assert abs(float(a.volume_drift[-1])) < 1.5e-4 and abs(float(b.volume_drift[-1])) < 5e-5
    # the energy law's floor at rest: the total energy rises by 3.1e-4 (N = 16) and 7.2e-5 (24)
    ea, eb = a.total_energy.values, b.total_energy.values
    assert ea.max() / ea[0] - 1 < 5e-4 and eb.max() / eb[0] - 1 < 1.5e-4


@pytest.mark.slow
def test_sphere_at_rest_long_run_n32():
    """Measured to t = 1e-2 (4370 steps): peak max|u| 0.88, final 1.1e-3; area drift 1e-6,
    volume drift 5e-6, total energy +2.4e-5."""
    ds = _sphere_run(32, t_end=1e-2)
    u = ds.max_velocity.values
    assert u.max() < 1.5 and u[-1] < 5e-3
    assert abs(float(ds.area_drift[-1])) < 1e-4 and abs(float(ds.volume_drift[-1])) < 3e-5
