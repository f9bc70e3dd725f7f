"""``transport_scheme="ab2"``: the coupled step with the second-order Adams–Bashforth transport
(vesiflow.numerics.transport.adams_bashforth2, Stepper._adams_bashforth): its order in time, its
history in the state (checkpoint, redistancing) and where it is switched off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import shapes, stepping
from vesiflow.model.params import Params

np.seterr(all="raise")


def _near_sphere(grid, radius=0.25, stretch=1.1):
    return shapes.ellipsoid(grid, radius / math.sqrt(stretch), radius / math.sqrt(stretch), stretch * radius)


def _run(grid, params, phi0, dt, steps):
    st = stepping.Stepper(grid, params, threads=1)
    state = st.initial_state(phi0)
    for _ in range(steps):
        state = st.step(state, dt)
    return state


def _self_convergence(boundary, scheme, n=16, re=1e-6, base_steps=40):
    """max |φ(dt) − φ(dt/2)| over the grid at t = base_steps · dt0, for dt = dt0, dt0/2, dt0/4
    and dt0/8 (dt0 half the explicit limit; explicit scheme, fixed steps, no area constraint):
    the time error alone, the grid being fixed."""
    grid = Grid(n)
    model = dict(Re=re, boundary=boundary, transport_scheme=scheme, area_constraint=0.0,
                 checkpoint_every_seconds=None)
    limits = stepping.time_step_limits(grid, Params(**model))
    dt0 = 0.5 * min(limits["bending"], limits["stretching"])
    phi0 = _near_sphere(grid)
    phis = [_run(grid, Params(dt=dt0 / m, **model), phi0, dt0 / m, base_steps * m).phi for m in (1, 2, 4, 8)]
    return np.array([np.max(np.abs(phis[i] - phis[i + 1])) for i in range(3)])


def _rates(errors):
    return np.log2(errors[:-1] / errors[1:])


def test_ab2_makes_the_coupled_step_second_order_in_the_stokes_regime():
    """The near-sphere (R = 0.25, 10 % stretched) at 16³, periodic box, Re = 1e-6 (the velocity
    is the Stokes velocity of the step's forces), 40 … 320 steps. Measured differences between
    successive halvings: Euler 1.66e-5, 8.28e-6, 4.13e-6 (rates 1.01, 1.00); ab2 1.40e-7,
    3.49e-8, 8.73e-9 (rates 2.00, 2.00). Bounds: ab2's rates 2 ± 0.15, Euler's 1 ± 0.15."""
    euler = _self_convergence("periodic", "euler")
    ab2 = _self_convergence("periodic", "ab2")
    assert np.all(np.abs(_rates(euler) - 1.0) < 0.15), euler
    assert np.all(np.abs(_rates(ab2) - 2.0) < 0.15), ab2
    assert np.all(ab2 < 0.02 * euler)


def test_with_walls_the_coupled_step_stays_first_order_with_a_smaller_error():
    """The same with the walls: the projection's splitting error (the incremental pressure of
    the step before at the walls) is first order, so ab2 only lowers the constant. Measured:
    Euler 3.73e-5, 1.84e-5, 9.15e-6; ab2 1.66e-5, 8.19e-6, 4.06e-6 (rates 1.02, 1.01 for both;
    ab2 / Euler 0.445 at each dt). Bounds: rates 1 ± 0.15, ab2 below 0.55 of Euler."""
    euler = _self_convergence("wall", "euler")
    ab2 = _self_convergence("wall", "ab2")
    assert np.all(np.abs(_rates(euler) - 1.0) < 0.15), euler
    assert np.all(np.abs(_rates(ab2) - 1.0) < 0.15), ab2
    assert np.all(ab2 < 0.55 * euler), (ab2, euler)


def _stabilised(**kw):
    return Params(time_stepping="stabilised", stabiliser_symbol="selective", area_constraint=1e6,
                  transport_scheme="ab2", checkpoint_every_seconds=None, **kw)


def test_the_history_is_in_the_state_on_the_transport_box():
    """The tendencies of the step before travel in State.extras, on that step's transport box
    (the checkpoint keeps them: tests/runs/test_checkpoint.py)."""
    grid = Grid(20)
    st = stepping.Stepper(grid, _stabilised(dt_gain=20.0), threads=1)
    state = st.initial_state(shapes.family("prolate", grid, 0.9, R0=0.2))
    assert not any(k.startswith("ab2_") for k in state.extras)
    for _ in range(2):
        state = st.step(state, st.stable_dt(state))
    assert {"ab2_dt", "ab2_box", "ab2_phi", "ab2_r0"} <= set(state.extras)
    box = state.extras["ab2_box"]
    assert box.shape == (3, 2) and state.extras["ab2_phi"].shape == tuple(box[:, 1] - box[:, 0])
    assert state.extras["ab2_r0"].shape == state.extras["ab2_phi"].shape
    assert state.extras["ab2_dt"] == st.last_dt          # the step that wrote it


def test_a_redistancing_at_once_drops_the_history_and_a_spread_one_keeps_it():
    grid = Grid(20)
    phi0 = shapes.family("prolate", grid, 0.9, R0=0.2)
    for spread in (False, True):
        params = _stabilised(dt_gain=20.0, redistance_every=3, redistance_spread=spread)
        st = stepping.Stepper(grid, params, threads=1)
        state = st.initial_state(phi0)
        for _ in range(3):                          # the third step redistances
            state = st.step(state, st.stable_dt(state))
        assert state.extras["redistance_count"] == 1
        assert ("ab2_phi" in state.extras) == spread
        state = st.step(state, st.stable_dt(state))
        assert "ab2_phi" in state.extras            # recorded again by the next step


def test_ab2_is_off_at_equilibrium_only_steps():
    """At dt · shape_rate > AB2_MAX_DT_RATE (here the 20³ prolate at gain 1000, dt · rate ≈ 5)
    the ab2 run is the Euler run bit for bit; at gain 20 (dt · rate ≈ 0.1) it is not."""
    grid = Grid(20)
    phi0 = shapes.family("prolate", grid, 0.9, R0=0.2)
    for gain, same in ((1000.0, True), (20.0, False)):
        out = []
        for scheme in ("euler", "ab2"):
            params = Params(time_stepping="stabilised", stabiliser_symbol="selective", area_constraint=1e6,
                            transport_scheme=scheme, dt_gain=gain, checkpoint_every_seconds=None)
            st = stepping.Stepper(grid, params, threads=1)
            state = st.initial_state(phi0)
            dt = st.stable_dt(state)
            rate = dt * stepping.shape_rate(params, st.reference_area)
            assert (rate > stepping.AB2_MAX_DT_RATE) == same, rate
            assert st.ab2_active(dt) == (scheme == "ab2" and not same)
            for _ in range(4):
                state = st.step(state, st.stable_dt(state))
            out.append(state.phi)
        assert np.array_equal(out[0], out[1]) == same


def test_run_attributes_name_the_transport(tmp_path):
    from vesiflow.runs.simulate import simulate

    grid = Grid(16)
    phi = _near_sphere(grid)
    base = dict(max_steps=3, checkpoint_every_seconds=None, diagnostics_every=1, time_stepping="stabilised",
                stabiliser_symbol="selective")
    ab2 = simulate(phi, grid, Params(transport_scheme="ab2", time_accuracy=0.05, **base), threads=1)
    assert ab2.attrs["time_transport"].startswith("ab2: second-order")
    off = simulate(phi, grid, Params(transport_scheme="ab2", dt_gain=1000.0, **base), threads=1)
    assert off.attrs["time_transport"].startswith("euler: ab2 off at dt*rate")
    euler = simulate(phi, grid, Params(time_accuracy=0.05, **base), threads=1)
    assert euler.attrs["time_transport"].startswith("euler: first order")
