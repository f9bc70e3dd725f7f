"""The optimised paths of the stabilised step against the paths they replace (issue 19).

* the implicit area constraint with one fluid solve per step (the constraint's response reused
  while the area gradient and dt stay within ``Params.constraint_response_tol``,
  ``Stepper._constraint_response``) against a fresh response every step (tolerance 0: the old
  two-solve step, to round-off);
* the transport of φ and r0 confined to the transport box in one pass
  (``transport.advect_box``) against the full-grid transport (``box=False``).

Reference: ``Stepper(box=False)`` with ``constraint_response_tol=0`` (the full-grid forces equal
the box forces to round-off, tests/model/test_stepping.py), 24³ prolate τ = 0.9 (R0 = 0.2), the
default sweep's model (stabilised, κ = 1e6) at gain 1000, 20 steps.
"""

import warnings

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes, stepping
from vesiflow.model.params import Params
from vesiflow.numerics import fluid, transport
from vesiflow.runs import diagnostics


def _prolate(n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return shapes.prolate(Grid(n), 0.9, R0=0.2)


def _run(n, steps, box=True, **kw):
    grid = Grid(n)
    params = Params(time_stepping="stabilised", area_constraint=1e6, dt_gain=1000.0, **kw)
    st = stepping.Stepper(grid, params, threads=1, box=box)
    s = st.initial_state(_prolate(n))
    areas = []
    for _ in range(steps):
        s = st.step(s, st.stable_dt(s))
        areas.append(st.geometry(s).area_estimate() / st.reference_area - 1.0)
    return st, s, np.asarray(areas)


@pytest.fixture(scope="module")
def reference():
    return _run(24, 20, box=False, constraint_response_tol=0.0)


def _max_rel(a, b):
    return max(float(np.abs(x - y).max()) for x, y in zip(a, b)) / max(float(np.abs(y).max()) for y in b)


@pytest.mark.parametrize("tol", [0.0, 0.5])
def test_one_solve_constraint_against_the_two_solve_formula(tol):
    """One step from a moving state (4 steps in, the multiplier guess x̃ ≠ 0). Tolerance 0: the
    step equals the two-solve step u₀ − x w with x = c⟨g_f, u₀⟩/(1 + c⟨g_f, w⟩), g_f the
    gradient averaged to the faces (the former implementation, written out here with a second
    solver) to round-off (measured 2e-15 relative). Any tolerance: the multiplier satisfies
    x = c⟨g_f, uⁿ⁺¹⟩ with the final velocity (the implicit area rate equation), and the
    cell-centre velocity handed to the transport is that of uⁿ⁺¹ on the transport box."""
    grid = Grid(24)
    params = Params(time_stepping="stabilised", area_constraint=1e6, dt_gain=1000.0, constraint_response_tol=tol)
    st = stepping.Stepper(grid, params, threads=1)
    s = st.initial_state(_prolate(24))
    for _ in range(4):
        s = st.step(s, st.stable_dt(s))
    assert st._multiplier != 0.0
    geo = st.geometry(s)
    force = geo.scatter(geo.box_force(st.reference_area))
    dt = st.stable_dt(s)
    u, p, v = st._fluid_step(s, geo, force, dt)
    solver = fluid.FluidSolver(grid, params.Re, threads=1, stabiliser=stepping.stabiliser_coefficients(params))
    g = geo.scatter(geo.area_gradient())
    gf = fluid.centers_to_faces(g)
    c = params.area_constraint * dt * grid.cell_volume / st.reference_area
    assert st._multiplier == pytest.approx(c * sum(float(np.vdot(a, b)) for a, b in zip(gf, u)), rel=1e-10)
    np.testing.assert_allclose(v, fluid.faces_to_centers(u)[(slice(None),) + geo.transport_slices], rtol=0,
                               atol=1e-14 * np.abs(v).max())
    if tol > 0:
        return
    u0, p0 = solver.step(s.u, force, dt, p=s.p)
    w, pw = solver.step(solver.zeros_velocity(), g, dt, p=np.zeros(grid.shape))
    x = c * sum(float(np.vdot(a, b)) for a, b in zip(gf, u0)) / (1.0 + c * sum(float(np.vdot(a, b)) for a, b in zip(gf, w)))
    assert _max_rel(u, [a - x * b for a, b in zip(u0, w)]) < 1e-12
    np.testing.assert_allclose(p, p0 - x * pw, rtol=0, atol=1e-12 * np.abs(p0).max())


def test_default_step_matches_the_reference(reference):
    """The default step (response reused at tolerance 0.1, transport on the box) against the
    reference after 20 steps from rest, the transient in which g changes fastest. Measured: 4
    of 20 responses solved (11 at the former default 0.02); du/max|u| 6.6e-4 (0.02: 1.8e-4;
    0.05: 9.5e-5, which solves depends on the steps); φ at the membrane (|φ| < 2Δx) 1.2e-4 Δx
    (0.02: 3.1e-5), within 6 cells 1.9e-4 Δx (the transport box's edges); the far field
    differs (not advected outside the box, up to 0.3 Δx) but keeps its sign everywhere; the
    largest area drift 9.9062e-4 against 9.9048e-4; the total energy differs by 1.2e-5
    (relative; 0.02: 1.3e-6). Tolerances: about 3x the measured."""
    st_ref, ref, a_ref = reference
    st, s, a = _run(24, 20)
    grid = Grid(24)
    assert st.response_solves < 8
    assert _max_rel(s.u, ref.u) < 2e-3
    d = np.abs(s.phi - ref.phi) / grid.dx
    assert float(d[np.abs(ref.phi) < 2 * grid.dx].max()) < 4e-4
    assert float(d[np.abs(ref.phi) < 6 * grid.dx].max()) < 6e-4
    assert np.array_equal(s.phi < 0, ref.phi < 0)
    assert np.abs(a).max() == pytest.approx(np.abs(a_ref).max(), rel=5e-4)
    e, e_ref = (diagnostics.measure(t, x, 0.0)["total_energy"] for t, x in ((st, s), (st_ref, ref)))
    assert e == pytest.approx(e_ref, rel=4e-5)


def test_transport_box_alone_changes_the_band_by_round_off_over_20_steps(reference):
    """Only the box transport (fresh response every step): measured du/max|u| 6.8e-9, φ at the
    membrane (|φ| < 2Δx) 3.4e-9 Δx, within 6 cells 1.8e-4 Δx (the box edges,
    TRANSPORT_MARGIN = 2 cells beyond the band box); total energy 3e-10."""
    st_ref, ref, _ = reference
    st, s, _ = _run(24, 20, constraint_response_tol=0.0)
    grid = Grid(24)
    assert _max_rel(s.u, ref.u) < 2e-8
    d = np.abs(s.phi - ref.phi) / grid.dx
    assert float(d[np.abs(ref.phi) < 2 * grid.dx].max()) < 1e-8
    assert float(d[np.abs(ref.phi) < 6 * grid.dx].max()) < 6e-4


@pytest.mark.parametrize("weights", ["js", "z"])
def test_advect_box_equals_advect_on_the_box(weights):
    """On its box advect_box is advect (walls, Euler) bit for bit, for each field of the stack
    and boxes inside, touching and spanning the walls; outside the box the fields are kept."""
    rng = np.random.default_rng(7)
    grid = Grid((12, 13, 14))
    fields = [rng.standard_normal(grid.shape) for _ in range(2)]
    vel = rng.standard_normal((3,) + grid.shape)
    dt = 0.2 * transport.cfl_dt(vel, grid)
    full = [transport.advect(f, vel, grid, dt, weights=weights) for f in fields]
    for box in [(slice(0, 12), slice(0, 13), slice(0, 14)), (slice(4, 9), slice(3, 10), slice(5, 9)),
                (slice(0, 5), slice(8, 13), slice(1, 13))]:
        out = transport.advect_box(fields, vel[(slice(None),) + box], grid, dt, box, weights=weights)
        outside = np.ones(grid.shape, bool)
        outside[box] = False
        for o, f, f0 in zip(out, full, fields):
            np.testing.assert_array_equal(o[box], f[box])
            np.testing.assert_array_equal(o[outside], f0[outside])


def test_advect_box_refuses_a_bad_box_or_velocity():
    grid = Grid(8)
    phi = np.zeros(grid.shape)
    with pytest.raises(ValueError, match=r"box\[1\]"):
        transport.advect_box([phi], np.zeros((3, 8, 8, 8)), grid, 0.1, (slice(0, 8), slice(None), slice(0, 8)))
    with pytest.raises(ValueError, match="velocity"):
        transport.advect_box([phi], np.zeros((3, 8, 8, 8)), grid, 0.1, (slice(0, 4), slice(0, 8), slice(0, 8)))


def test_constraint_response_tol_is_validated():
    with pytest.raises(ValueError, match="constraint_response_tol"):
        Params(constraint_response_tol=1.0)
    with pytest.raises(ValueError, match="constraint_response_tol"):
        Params(constraint_response_tol=-0.1)


def test_speed_is_taken_once_per_step():
    """max |u| of a step is the rank-one update's (no second pass over the faces): the CFL check
    and :attr:`Stepper.last_speed` (what the run's blow-up check and the next stable_dt take)
    equal NumPy's max of the new velocity exactly, and stable_dt with it is stable_dt without."""
    grid = Grid(16)
    params = Params(time_stepping="stabilised", area_constraint=1e6, dt_gain=1000.0)
    st = stepping.Stepper(grid, params, threads=1)
    s = st.initial_state(_prolate(16))
    for _ in range(3):
        s = st.step(s, st.stable_dt(s))
        exact = max(float(np.abs(c).max()) for c in s.u)
        assert st.last_speed == exact > 0.0
        assert st.stable_dt(s, speed=st.last_speed) == st.stable_dt(s)


def test_dst1_rfft_steps_are_the_fftw_steps():
    """The default sweep's step with the velocity's DST-I by a real DFT (the solver's default,
    ``dst1="auto"``: all three components at 24³, u_z by the line loops) against FFTW's 3-D r2r plans (``dst1="fftw"``, the path before), 12 steps of 24³ from rest:
    φ, u and the multiplier agree to round-off, and the response is solved on the same steps.
    Observed (relative): φ 8e-16, u 2.4e-13, the multiplier 8e-12 (x = c⟨g, u⟩ is a sum over the
    band of terms of both signs, which loses about three digits); the bounds leave a margin of
    ~12–100 and still catch any wrong transform (an O(1) error after one step)."""
    grid = Grid(24)
    params = Params(time_stepping="stabilised", area_constraint=1e6, dt_gain=1000.0)
    runs = []
    for method in ("rfft", "fftw"):
        st = stepping.Stepper(grid, params, threads=1)
        if method == "fftw":
            st.fluid = fluid.FluidSolver(grid, params.Re, threads=1, stabiliser=st.fluid.stabiliser,
                                         stabiliser_cut=st.fluid.stabiliser_cut, dst1="fftw")
        s = st.initial_state(_prolate(24))
        for _ in range(12):
            s = st.step(s, st.stable_dt(s))
        runs.append((st, s))
    (a, sa), (b, sb) = runs
    assert a.fluid.dst1 == "auto" and b.fluid.dst1 == "fftw"
    assert np.abs(sa.phi - sb.phi).max() <= 1e-13 * np.abs(sb.phi).max()
    assert _max_rel(sa.u, sb.u) <= 1e-11
    assert abs(a._multiplier - b._multiplier) <= 1e-10 * abs(b._multiplier)
    assert a.response_solves == b.response_solves and sa.t == pytest.approx(sb.t, rel=1e-12)


def test_scatter_buffer_zeroes_only_what_it_wrote(rng):
    """``_ScatterBuffer.put`` gives the scattered field of a fresh array (values on the slices,
    0 elsewhere) whatever it held before: boxes that shrink, grow, move and span the grid."""
    shape = (9, 10, 11)
    buf = stepping._ScatterBuffer(shape)
    for box in [(slice(2, 7), slice(1, 9), slice(3, 8)), (slice(3, 6), slice(2, 5), slice(4, 6)),
                (slice(0, 9), slice(0, 10), slice(0, 11)), (slice(5, 9), slice(0, 3), slice(7, 11)),
                (slice(None),) * 3, (slice(5, 9), slice(0, 3), slice(7, 11))]:
        values = rng.standard_normal((3,) + np.zeros(shape)[box].shape)
        ref = np.zeros((3,) + shape)
        ref[(Ellipsis,) + box] = values
        assert buf.put(box, values) is buf.array
        np.testing.assert_array_equal(buf.array, ref)


def _fluid_step_before(self, state, geo, force, dt):
    """``Stepper._fluid_step`` before the force buffers (main at 0e62f17): the force less the
    constraint's guess written into the force's own box around the fluid step, then restored."""
    kappa = self.params.area_constraint
    tbox = self._transport_box(geo)
    g = geo.area_gradient()[(Ellipsis,) + geo.inner]
    cells = (Ellipsis,) + geo.exact_slices
    local = (Ellipsis,) + (geo.exact_in_transport if tbox is not None else geo.exact_slices)
    guess = self._multiplier
    if guess != 0.0:
        saved = force[cells].copy()
        force[cells] -= guess * g
        u, p = self.fluid.step(state.u, force, dt, p=state.p)
        force[cells] = saved
    else:
        u, p = self.fluid.step(state.u, force, dt, p=state.p)
    v = fluid.faces_to_centers(u, box=tbox)
    w, pw, vw = self._constraint_response(geo, g, dt, tbox)
    c = kappa * dt * self.grid.cell_volume / self.reference_area
    g_u = c * stepping._dot(g, v[local])
    a = c * stepping._dot(g, vw[local])
    x = (g_u + guess * a) / (1.0 + a)
    y = x - guess
    self._speed = (u, fluid.subtract_scaled(u, w, y))
    v -= y * vw
    fluid.subtract_scaled((p,), (pw,), y)
    self.fluid.pressure = p
    self._multiplier = x
    return u, p, v


@pytest.mark.parametrize("box", [True, False])
def test_force_buffers_give_the_steps_before(box, monkeypatch):
    """The step with its force in reused buffers (the force, and the force less the
    constraint's guess, each zeroing only its last box) against the step before
    (:func:`_fluid_step_before` with a fresh scattered force each step): 14 steps of 24³ from
    rest at the default response tolerance (reused and fresh responses), on the band box and
    the full grid: φ, r0, u, p, the multiplier, the speeds and the response count identical bit
    for bit; :attr:`Stepper.last_force` is the geometry's scattered force after every step."""
    grid = Grid(24)
    params = Params(time_stepping="stabilised", area_constraint=1e6, dt_gain=1000.0)

    def run():
        st = stepping.Stepper(grid, params, threads=1, box=box)
        s = st.initial_state(_prolate(24))
        speeds = []
        for _ in range(14):
            s0 = s
            s = st.step(s, st.stable_dt(s, speed=st.last_speed))
            speeds.append(st.last_speed)
            geo = st.geometry(s0)
            assert np.array_equal(st.last_force, geo.scatter(geo.box_force(st.reference_area)))
        return st, s, speeds

    st, s, speeds = run()
    with monkeypatch.context() as m:
        def fresh_put(self, slices, values):
            out = np.zeros((3,) + grid.shape)
            out[(Ellipsis,) + slices] = values
            return out
        m.setattr(stepping._ScatterBuffer, "put", fresh_put)
        m.setattr(stepping.Stepper, "_fluid_step", _fluid_step_before)
        ref_st, ref, ref_speeds = run()
    assert 1 < st.response_solves == ref_st.response_solves < 14
    assert st._multiplier != 0.0 and st._multiplier == ref_st._multiplier and speeds == ref_speeds
    assert np.array_equal(s.phi, ref.phi) and np.array_equal(s.p, ref.p) and np.array_equal(s.r0, ref.r0)
    assert all(np.array_equal(a, b) for a, b in zip(s.u, ref.u))
