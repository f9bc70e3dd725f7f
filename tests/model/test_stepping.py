"""The explicit coupled step: band-box force evaluation, dt limits, energy law, area
constraint, a sphere at rest (tiny grids; the long runs are marked slow)."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes, stepping
from vesiflow.model.params import Params
from vesiflow.numerics import redistance, regularization
from vesiflow.runs import diagnostics
from vesiflow.runs.simulate import simulate


def _prolate(n, tau=0.9, R0=0.2, **kw):
    return shapes.prolate(Grid(n), tau, R0=R0, **kw)


# --------------------------------------------------------------------- band box
@pytest.mark.parametrize("case", ["prolate_walls", "oblate_offcentre", "eq21", "paper_elastic", "constraint_r0",
                                  "constraint_variational"])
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
    if case == "constraint_variational":
        params = Params(area_constraint=1e3, area_gradient="variational")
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


def _box_of_full_mask(phi, grid, eps, margin=stepping.BOX_MARGIN, delta_form="renormalised"):
    """The band box from the full-grid numpy band mask (what band_box computed before its
    Numba kernel)."""
    mask = stepping.band_mask(phi, grid, eps, delta_form)
    lo, hi = [], []
    for a in range(3):
        idx = np.flatnonzero(mask.any(axis=tuple(b for b in range(3) if b != a)))
        i0, i1 = max(int(idx[0]) - margin, 0), min(int(idx[-1]) + 1 + margin, grid.shape[a])
        while i1 - i0 < 8 and (i0 > 0 or i1 < grid.shape[a]):
            i0, i1 = max(i0 - 1, 0), min(i1 + 1, grid.shape[a])
        lo.append(i0)
        hi.append(i1)
    return tuple(lo), tuple(hi)


@pytest.mark.parametrize("delta_form", ["renormalised", "eq21"])
@pytest.mark.parametrize("shape", ["paper_ellipsoid", "dumbbell_walls", "small_ball", "sheared", "corner"])
def test_band_box_equals_the_box_of_the_full_band_mask(shape, delta_form):
    """The kernel's box equals the box of the numpy mask, and the near-sign-change mask it
    returns equals :func:`regularization.near_interface` cell for cell (walls included)."""
    grid = Grid(32)
    x, y, z = grid.mesh()
    phi = {"paper_ellipsoid": lambda: shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID),
           "dumbbell_walls": lambda: shapes.dumbbell(grid, 0.22, 0.13, 0.18),
           "small_ball": lambda: np.sqrt((x - 0.3) ** 2 + (y - 0.6) ** 2 + (z - 0.5) ** 2) - 0.06,
           # a non-distance φ with |∇φ| from 0.4 to 1.6 across the box
           "sheared": lambda: (np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.45) ** 2) - 0.2) * (1 + 0.6 * np.sin(6 * x)),
           # a ball cut by three walls: the band and the dilation reach the corner
           "corner": lambda: np.sqrt(x ** 2 + y ** 2 + (z - 1.0) ** 2) - 0.3}[shape]()
    eps = 1.5 * grid.dx
    box, near = stepping._band_box_and_near(phi, grid, eps, delta_form)
    assert box == stepping.band_box(phi, grid, eps, delta_form)
    assert box == _box_of_full_mask(phi, grid, eps, delta_form=delta_form)
    reach = regularization.interface_reach(grid, eps)
    np.testing.assert_array_equal(near, regularization.near_interface(phi, reach))


def test_band_box_of_a_level_set_without_a_sign_change_is_none():
    grid = Grid(16)
    x, y, z = grid.mesh()
    phi = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) + 0.01   # φ > 0 everywhere
    box, near = stepping._band_box_and_near(phi, grid, 1.5 * grid.dx)
    assert box is None and not near.any()


def test_membrane_force_has_no_resultant_unless_kept():
    """An irregular φ (|∇φ| from 0.4 to 1.6): the discrete bending force has a resultant of
    several per cent of Σ|F|; with net_force = "removed" (default) the sum is round-off, and the
    removed part is δ-weighted (zero off the band)."""
    grid = Grid(24)
    x, y, z = grid.mesh()
    phi = (np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.45) ** 2) - 0.25) * (1 + 0.6 * np.sin(6 * x))
    kept, bg = stepping.membrane_force(phi, grid, Params(net_force="kept"))
    removed, _ = stepping.membrane_force(phi, grid, Params())
    size = np.abs(kept).reshape(3, -1).sum(axis=1)
    assert np.max(np.abs(kept.reshape(3, -1).sum(axis=1)) / size) > 1e-3
    np.testing.assert_allclose(removed.reshape(3, -1).sum(axis=1), 0.0, atol=1e-12 * size.max())
    delta = bg.scatter(bg.geometry.delta_field)
    net = kept.reshape(3, -1).sum(axis=1) / delta.sum()
    np.testing.assert_allclose(kept - removed, net[:, None, None, None] * delta, rtol=0,
                               atol=1e-12 * np.abs(kept).max())


def test_weno_weights_reach_the_transport(monkeypatch):
    """``Params.weno_weights`` is passed to the transport of both fields (φ and r0, one pass on
    the transport box); the two rules give different, finite steps."""
    grid = Grid(16)
    phi = shapes.prolate(grid, 0.9, R0=0.2)
    seen = []
    advect_box = stepping.transport.advect_box

    def spy(fields, *args, **kwargs):
        seen.append((len(fields), kwargs.get("weights")))
        return advect_box(fields, *args, **kwargs)

    monkeypatch.setattr(stepping.transport, "advect_box", spy)
    out = {}
    for w in ("js", "z"):
        st = stepping.Stepper(grid, Params(weno_weights=w, time_stepping="stabilised"))
        s0 = st.initial_state(phi)
        s1 = st.step(st.step(s0, st.stable_dt(s0)), st.stable_dt(s0))
        out[w] = s1.phi
        assert np.all(np.isfinite(s1.phi))
    assert seen == [(2, "js")] * 2 + [(2, "z")] * 2
    assert np.abs(out["js"] - out["z"]).max() > 0
    with pytest.raises(ValueError, match="weno_weights"):
        Params(weno_weights="jiang")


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


# --------------------------------------------------------------------- stabilised scheme
def _thin_prolate(n):
    """The τ = 0.9, R0 = 0.2 prolate of bench/dt_limits.py (below 6 cells across at n < 32:
    the thinness warning is expected and silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return _prolate(n)


def _run_fixed(params, n=16, dt=None, steps=80):
    """``steps`` steps of a fixed dt from the relaxing prolate; returns (blew_up, energies, stepper)."""
    grid = Grid(n)
    phi = _thin_prolate(n)
    st = stepping.Stepper(grid, params, threads=1)
    s = st.initial_state(phi)
    energies = [diagnostics.measure(st, s, dt)["total_energy"]]
    with np.errstate(all="ignore"):
        for k in range(steps):
            try:
                s = st.step(s, dt, adaptive=False)
            except ValueError:                       # a non-finite r0 refused
                return True, energies, st
            speed = max(float(np.abs(c).max()) for c in s.u)
            if not math.isfinite(speed) or speed > 1e4:
                return True, energies, st
            if k % 5 == 4:
                energies.append(diagnostics.measure(st, s, dt)["total_energy"])
    return False, np.array(energies), st


def test_stabilised_is_stable_where_explicit_blows_up():
    """At 20x the explicit bound (dt = 2.2e-4 at 16³, measured explicit limit 0.61 Δx³Wc/α ≈
    4.4e-5) the explicit scheme blows up, the stabilised one relaxes with the energy falling
    at every record (measured: largest relative change between records −2e-4; tolerance 1e-6)."""
    dt = 20 * stepping.Stepper(Grid(16), Params()).dt_bound()
    blew_up, _, _ = _run_fixed(Params(), dt=dt, steps=80)
    assert blew_up
    blew_up, e, _ = _run_fixed(Params(time_stepping="stabilised"), dt=dt, steps=80)
    assert not blew_up
    assert np.all(np.diff(e) <= 1e-6 * e[:-1]), (np.diff(e) / e[:-1]).max()
    assert e[-1] < 0.9 * e[0]


def test_stabilised_limits_and_dt_check():
    grid = Grid(32)
    p = Params(time_stepping="stabilised", dt_gain=250.0)
    lim = stepping.time_step_limits(grid, p)
    assert set(lim) == {"stabilised", "cfl"}
    assert lim["stabilised"] == pytest.approx(250.0 * stepping.C_BENDING * grid.dx ** 3 * p.Wc / p.alpha)
    st = stepping.Stepper(grid, p, threads=1)
    assert st.dt_bound() == pytest.approx(p.dt_safety * lim["stabilised"])
    assert st.fluid.stabiliser == pytest.approx((0.3 / 0.3, 0.1 / 1e-4))
    st.check_dt(st.dt_bound())
    with pytest.raises(ValueError, match=r"stabilised stability limit .*stabilised"):
        st.check_dt(1.01 * st.dt_bound())
    assert stepping.Stepper(grid, Params(), threads=1).fluid.stabiliser == (0.0, 0.0)


def test_cfl_rejection_bounds_the_step_by_the_new_velocity():
    """From rest the old velocity sets no CFL limit; the first adaptive step is redone until
    dt · max|uⁿ⁺¹| ≤ cfl Δx."""
    grid = Grid(16)
    # without stabiliser coefficients the velocity from rest does not depend on dt (Stokes)
    p = Params(time_stepping="stabilised", dt_gain=1e4, stabiliser_bending=0.0, stabiliser_stretching=0.0)
    phi = _thin_prolate(16)
    st = stepping.Stepper(grid, p, threads=1)
    s = st.initial_state(phi)
    dt0 = st.stable_dt(s)
    new = st.step(s, dt0)
    speed = max(float(np.abs(c).max()) for c in new.u)
    assert st.rejections >= 1
    assert new.t - s.t == st.last_dt < dt0
    assert st.last_dt * speed <= p.cfl * grid.dx * (1 + 1e-9)


def test_stabilised_implicit_area_constraint_holds_the_area():
    """κ = 1e6 taken implicitly at 100x the explicit dt (adaptive): stable, area held.
    Measured (N = 20, to t = 0.01, 11 steps of 9.4e-4): area drift −4.6e-4 (largest −6.4e-4),
    max|u| 3.09 → 0.55 over the steps of full length, total energy 192.68 → 190.47 (minimum) →
    190.66 (the slow rise after the minimum, see bench/stabilised.py)."""
    grid = Grid(20)
    phi = _thin_prolate(20)
    ds = simulate(phi, grid, dict(t_end=0.01, time_stepping="stabilised", area_constraint=1e6,
                                  diagnostics_every=1, checkpoint_every_seconds=None))
    assert float(ds.dt.median()) > 50 * stepping.Stepper(grid, Params()).dt_bound()
    assert float(np.abs(ds.area_drift).max()) < 1.5e-3
    assert float(ds.max_velocity[-2]) < 0.25 * float(ds.max_velocity.max())
    assert float(ds.total_energy[-1]) < 0.995 * float(ds.total_energy[0])


@pytest.mark.parametrize("n, shape", [(32, "prolate"), (48, "paper_ellipsoid")])
def test_measured_area_on_the_box_is_the_full_grid_area(n, shape):
    """BandGeometry.measured_area (the constraint's area, on the band box) equals
    integrals.area of the whole grid: δ_ε vanishes outside the band, and the band lies farther
    than the fourth-order |∇φ| and the curvatures reach from the box's interior edges. Bound
    1e-13: the two sums add the same non-zero terms in another order (observed: equal)."""
    from vesiflow.numerics import integrals
    grid = Grid(n)
    phi = (shapes.prolate(grid, 0.8, R0=0.2) if shape == "prolate" else
           shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID))
    bg = stepping.BandGeometry(phi, grid, Params(area_constraint=1e6))
    assert bg.slices != (slice(None),) * 3
    np.testing.assert_allclose(bg.measured_area(), integrals.area(phi, grid), rtol=1e-13)
    st = stepping.Stepper(grid, Params(area_constraint=1e6, time_stepping="stabilised", constraint_area="corrected"))
    st.initial_state(phi)
    np.testing.assert_allclose(st.reference_area, integrals.area(phi, grid), rtol=1e-13)


@pytest.mark.filterwarnings("ignore:the smallest curvature radius")
def test_the_constraint_holds_the_measured_area():
    """The paper's ellipsoid at 48³ (rim radius 1.37 cells), stabilised at gain 1000 with
    κ = 1e6: the rim rounds off in the first steps, and the smoothing bias of the regularised
    area (∫ δ_ε with the forces' second-order |∇φ|, an error of order (Δx κ)²) falls with it.
    Holding that area (``constraint_area: regularised``, the default) lost 0.59 % of the
    measured area (0.55 % of the marching-cubes area) by step 100, and kept it lost; holding the
    measured area (``corrected``: its bias re-measured every 25 steps and ramped in) the
    area dips to −0.68 % at step 20 and is back within 2e-4 by steps 50–60 (measured: +1.5e-4,
    −1.9e-4; mesh +1.3e-4, −1.3e-4). Bound 1.5e-3 from step 50: ~8× what was measured, 4× less
    than the regularised measure's loss."""
    grid = Grid(48)
    phi = shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)
    ds = simulate(phi, grid, dict(time_stepping="stabilised", dt_gain=1000, area_constraint=1e6, t_end=1.0,
                                  constraint_area="corrected", max_steps=60, diagnostics_every=10,
                                  checkpoint_every_seconds=None), threads=1)
    late = ds.step >= 50
    assert int(late.sum()) == 2
    assert float(np.abs(ds.area_drift[late]).max()) < 1.5e-3
    assert float(np.abs(ds.area_drift_mesh[late]).max()) < 1.5e-3
    assert float(ds.area_drift.min()) < -4e-3          # the dip of the first steps, before the bias ramp


def test_variational_area_gradient_in_the_stabilised_step():
    """The same run with ``area_gradient: variational``: the implicit constraint takes the exact
    gradient of the discrete area it holds. Measured (N = 20, to t = 0.01, 11 steps): the total
    energy falls at every step, 192.68 → 189.17 (with H δ n it rises in 5 of 11 steps after its
    minimum 190.47), but the area drifts more: −1.06e-3 regularised and −6.7e-3 by marching
    cubes, against −4.6e-4 and −7.9e-4 with H δ n (the discrete area held is aliased)."""
    grid = Grid(20)
    phi = _thin_prolate(20)
    common = dict(t_end=0.01, time_stepping="stabilised", area_constraint=1e6, diagnostics_every=1,
                  checkpoint_every_seconds=None)
    ds = simulate(phi, grid, dict(common, area_gradient="variational"))
    assert float(np.abs(ds.area_drift).max()) < 1.5e-3 and abs(float(ds.area_drift_mesh[-1])) < 1e-2
    assert np.all(np.diff(ds.total_energy.values) < 0)
    assert float(ds.total_energy[-1]) < 0.985 * float(ds.total_energy[0])
    shape = simulate(phi, grid, dict(common, max_steps=3))
    assert not np.array_equal(ds.total_energy.values[:4], shape.total_energy.values)
    with pytest.raises(ValueError, match="area_gradient"):
        Params(area_gradient="exact")


@pytest.mark.slow
def test_stabilised_and_explicit_equilibria_agree():
    """Same physics (bench/stabilised.py --quick): prolate τ = 0.9 at 24³ with κ = 1e6 to
    t = 0.006; the equilibrium of each run is its record of least total energy. Measured:
    dt ratio 100, e 1.163418 (explicit) vs 1.158093 (rel. 4.6e-3), τ 0.901984 vs 0.902394
    (4.5e-4). Targets of issue 7: e within 0.5 %, τ within 0.2 %."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    import stabilised as bench

    grid = Grid(24)
    phi = _thin_prolate(24)
    common = dict(t_end=0.006, area_constraint=1e6)
    ex = bench.run(grid, phi, **common)
    st = bench.run(grid, phi, time_stepping="stabilised", **common)
    assert st["dt"] / ex["dt"] > 50
    assert abs(st["e_min"] / ex["e_min"] - 1) < 5e-3
    assert abs(st["tau_min"] / ex["tau_min"] - 1) < 2e-3


# --------------------------------------------------------------------- redistancing (issue 17)
def test_redistancing_is_off_by_default_and_needs_the_advected_r0():
    assert Params().redistance_every == 0          # the paper's scheme: never
    with pytest.raises(ValueError, match="redistance_every = 5 needs elastic_form = 'variational'"):
        Params(redistance_every=5, elastic_form="paper")
    with pytest.raises(ValueError, match="redistance_every must be an integer"):
        Params(redistance_every=2.5)
    with pytest.raises(ValueError, match="redistance_every = -1 is out of range"):
        Params(redistance_every=-1)
    assert Params().redistance_spread is False and Params().redistance_tolerance is None
    with pytest.raises(ValueError, match="redistance_spread must be true or false"):
        Params(redistance_spread=1)


def test_redistancing_in_the_step_keeps_the_energies_and_counts():
    """A relaxing 24³ prolate (τ = 0.9), stabilised, redistanced every 4 steps: the steps
    that redistance are counted in the state's extras (with the zero set's shift, cells), and
    the stretching energy of the state across one redistancing changes by less than 2e-3
    relative (measured 4.0e-4: the stretch is carried into r0), the bending energy by less than
    1e-2 (measured −1.4e-4; it depends on φ off the zero set, which is what redistancing
    changes), the area ∫δ by less than 1e-3 (measured 1.9e-4); the zero set moves by 0.005
    cells (bound 0.05)."""
    grid = Grid(24)
    params = Params(time_stepping="stabilised", area_constraint=1e6, redistance_every=4)
    stepper = stepping.Stepper(grid, params, threads=1)
    state = stepper.initial_state(_prolate(24))
    for _ in range(10):
        state = stepper.step(state, stepper.stable_dt(state))
    assert state.extras["redistance_count"] == 2
    assert 0 < state.extras["redistance_shift"] < 0.05
    before = stepper.geometry(state)
    e_before, a_before = before.energies(), before.area_estimate()
    phi, r0, extras = stepper.redistance(state.phi, state.r0, state.extras)
    assert extras["redistance_count"] == 3 and state.extras["redistance_count"] == 2   # a new dict
    after = stepping.BandGeometry(phi, grid, params, r0)
    e_after = after.energies()
    assert abs(e_after["elastic"] / e_before["elastic"] - 1) < 2e-3
    assert abs(e_after["bending"] / e_before["bending"] - 1) < 1e-2
    assert abs(after.area_estimate() / a_before - 1) < 1e-3


def test_redistance_tolerance_redistances_only_a_distorted_band():
    """``redistance_tolerance``: the first check redistances and records the band's distortion
    of φ̃ as the floor; a later check redistances only when the distortion has grown past the
    floor by more than the tolerance. A relaxing 24³ prolate checked every 2 steps for 10 steps:
    without a tolerance 5 redistancings; with a tolerance of 1 (no 10-step relaxation distorts
    |∇φ| by 100 %) only the first; with the same tolerance, φ stretched by 3 about its zero set
    after the first (|∇φ| 3 on the band; r0 too, so the stretch is kept) is redistanced at
    the next check."""
    grid = Grid(24)

    def run(tol, stretch_after=None):
        params = Params(time_stepping="stabilised", area_constraint=1e6, redistance_every=2,
                        redistance_tolerance=tol)
        stepper = stepping.Stepper(grid, params, threads=1)
        state = stepper.initial_state(_prolate(24))
        counts = []
        for k in range(10):
            state = stepper.step(state, stepper.stable_dt(state))
            if k == 1:     # the first redistancing: its floor is the band distortion of φ̃
                first = (state.extras.get("redistance_floor"), redistance.band_distortion(state.phi, grid))
            if k == stretch_after:
                state = dataclasses.replace(state, phi=3.0 * state.phi, r0=3.0 * state.r0)
            counts.append(int(state.extras.get("redistance_count", 0)))
        return counts, state, first

    always, state, first = run(None)
    assert always == [0, 1, 1, 2, 2, 3, 3, 4, 4, 5] and "redistance_floor" not in state.extras
    assert first[0] is None
    once, state, first = run(1.0)
    assert once == [0, 1] + [1] * 8
    assert state.extras["redistance_floor"] == first[0] == first[1]
    stretched, _, _ = run(1.0, stretch_after=2)
    assert stretched == [0, 1, 1, 2] + [2] * 6
    with pytest.raises(ValueError, match="redistance_tolerance = -0.1 is out of range"):
        Params(redistance_every=2, redistance_tolerance=-0.1)


def test_spread_redistancing_adds_up_to_the_redistancing():
    """``redistance_spread``: the K increments of a spread redistancing, applied to an unmoving
    φ, add up to the redistancing itself (φ to round-off; r0 as the product of the increments'
    stretch factors, which telescopes to |∇φ̃|/|∇φ| wherever no cell crosses the 6-cell edge of
    the factor's band: checked within 5 cells)."""
    grid = Grid(24)
    params = Params(time_stepping="stabilised", area_constraint=1e6, redistance_every=4, redistance_spread=True)
    stepper = stepping.Stepper(grid, params, threads=1)
    state = stepper.initial_state(_prolate(24))
    for _ in range(2):
        state = stepper.step(state, stepper.stable_dt(state))
    full_phi, full_r0, _ = stepper.redistance(state.phi, state.r0, state.extras)
    extras = stepper.spread_redistancing(state.phi, state.extras)
    assert extras["redistance_left"] == 4 and extras["redistance_count"] == 1
    phi, r0 = state.phi.copy(), state.r0.copy()
    for k in range(4):
        phi, r0, extras = stepper.apply_spread(phi, r0, extras)
        assert extras["redistance_left"] == 3 - k
    assert "redistance_dphi" not in extras
    np.testing.assert_allclose(phi, full_phi, rtol=0, atol=1e-14)
    near = np.abs(full_phi) < 5 * grid.dx
    np.testing.assert_allclose(r0[near], full_r0[near], rtol=1e-12)


def test_spread_redistancing_removes_most_of_the_kick_near_rest():
    """Near rest the step after a redistancing carries a kick (the band's level sets move back
    to where their own forces balance; docs/validation.md, "Redistancing"). A 24³ prolate
    τ = 0.95 relaxing to t = 1 (~190 steps at gain 1000, κ = 1e6), redistanced every 10 steps and
    recorded every 10, right after each redistancing: over the 5 records before the last,
    ``max_velocity_steps`` (every step's flow) exceeds ``max_velocity`` (the record's, 0.04–0.07)
    by 0.020–0.021 with the correction applied at once and by 0.0044–0.0083 with it spread over
    the 10 steps (required: at most half)."""
    grid = Grid(24)
    phi = shapes.prolate(grid, 0.95, R0=0.25)

    def excess(spread):
        ds = simulate(phi, grid, {"time_stepping": "stabilised", "area_constraint": 1e6, "dt_gain": 1000,
                                  "redistance_every": 10, "redistance_spread": spread, "t_end": 1.0,
                                  "diagnostics_every": 10}, threads=1)
        return float(np.max((ds.max_velocity_steps - ds.max_velocity).values[-6:-1]))

    at_once, spread = excess(False), excess(True)
    assert at_once > 0.005
    assert spread < 0.5 * at_once


def test_elastic_r0_transport_adds_the_r0_term_to_the_run_force():
    """``Params.elastic_r0_transport``: the stepper's elastic force is
    ``forces.elastic_force(..., advected_r0=True)`` (the r0 term η(W − sW′) D r0 added) on a
    state whose r0 varies; off (the default) it is the fixed-r0 gradient."""
    from vesiflow.numerics import forces

    grid = Grid(24)
    phi = shapes.sphere(grid, 0.3)
    x, y, z = grid.mesh()
    r0 = 1.0 + 0.1 * np.sin(7 * x) * np.cos(5 * y)
    out = {}
    for flag in (False, True):
        bg = stepping.BandGeometry(phi, grid, Params(elastic_r0_transport=flag), r0)
        _, elastic = bg.membrane_forces()
        ref = forces.elastic_force(None, bg.box_grid, form="variational", r0=bg.r0, geometry=bg.geometry,
                                   advected_r0=flag) / Params().We
        np.testing.assert_allclose(elastic, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        out[flag] = elastic
    assert np.abs(out[True] - out[False]).max() > 1e-3 * np.abs(out[False]).max()
