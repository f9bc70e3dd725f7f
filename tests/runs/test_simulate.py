"""The run loop: dataset layout, stopping rules, refusal of a too-large dt, blow-up reports
(tiny grids; the long runs are marked slow)."""


import numpy as np
import pytest

import vesiflow.model.stepping as stepping
from vesiflow.analysis import energy_law
from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params
from vesiflow.runs import diagnostics
from vesiflow.runs.simulate import SimulationError, simulate


def _prolate(n, tau=0.9, R0=0.2):
    return shapes.prolate(Grid(n), tau, R0=R0)


def test_dataset_layout_and_max_steps():
    grid = Grid(16)
    dt = stepping.Stepper(grid, Params()).dt_bound()
    ds = simulate(_prolate(16), grid, {"t_end": 1.0, "max_steps": 12, "diagnostics_every": 5,
                                       "output_interval": 4.5 * dt}, threads=1)
    assert ds.attrs["stop_reason"] == "max_steps"
    for name in diagnostics.VARIABLES:
        assert ds[name].dims == ("time",) and ds[name].attrs["long_name"]
    # recorded at step 0, every 5 steps and at the end
    np.testing.assert_array_equal(ds.step.values, [0, 5, 10, 12])
    np.testing.assert_allclose(ds.time.values, ds.step.values * dt, rtol=1e-12)
    assert ds.phi.dims == ("snapshot_time", "x", "y", "z") and ds.pressure.dims == ds.phi.dims
    # snapshots at t = 0, at the first step past each multiple of the interval, and at the end
    np.testing.assert_allclose(ds.snapshot_time.values, np.array([0, 5, 9, 12]) * dt, rtol=1e-12)
    assert ds.phi.dtype == np.float32
    np.testing.assert_allclose(ds.phi.values[0], _prolate(16).astype(np.float32))


def test_max_velocity_steps_is_the_largest_flow_since_the_previous_record():
    """``max_velocity_steps`` of a row is the largest max |u| over the steps since the previous
    row: the same run recorded every step gives the window maxima of its ``max_velocity``
    exactly (the records do not change the trajectory). Redistanced every 3 steps, recorded at
    every 3rd step, the records fall right after each redistancing, and the kicks of the steps
    after it appear only in ``max_velocity_steps``."""
    grid = Grid(16)
    run = {"time_stepping": "stabilised", "area_constraint": 1e6, "redistance_every": 3, "t_end": 1.0,
           "max_steps": 12}
    coarse = simulate(_prolate(16), grid, {**run, "diagnostics_every": 3}, threads=1)
    fine = simulate(_prolate(16), grid, {**run, "diagnostics_every": 1}, threads=1)
    np.testing.assert_array_equal(coarse.step.values, [0, 3, 6, 9, 12])
    u = fine.max_velocity.values
    np.testing.assert_allclose(coarse.max_velocity.values, u[::3], rtol=1e-12, atol=0)
    windows = [u[0]] + [u[k - 2:k + 1].max() for k in (3, 6, 9, 12)]
    np.testing.assert_allclose(coarse.max_velocity_steps.values, windows, rtol=1e-12, atol=0)
    assert np.all(coarse.max_velocity_steps.values >= coarse.max_velocity.values)
    assert np.any(coarse.max_velocity_steps.values[1:] > coarse.max_velocity.values[1:])
    np.testing.assert_array_equal(fine.max_velocity_steps.values, fine.max_velocity.values)


def test_mesh_diagnostics_and_drifts():
    """The marching-cubes area, volume and τ are recorded beside the regularised ones: they agree
    on the initial (distance-function) shape to the chord bias of :mod:`vesiflow.numerics.mesh`, and the
    drifts start at 0."""
    grid = Grid(24)
    ds = simulate(_prolate(24), grid, {"t_end": 1.0, "max_steps": 4, "diagnostics_every": 2}, threads=1)
    assert float(ds.area_drift_mesh[0]) == 0.0 and float(ds.volume_drift_mesh[0]) == 0.0
    # chord bias of the prolate τ = 0.9, R0 = 0.2 against the regularised integrals, measured
    # at 24³ / 32³ / 48³: area −1.6e-2 / −9.6e-3 / −3.6e-3, volume −3.1e-2 / −1.7e-2 / −7.6e-3,
    # τ −5.6e-3 / −2.2e-3 / −2.0e-3
    assert -0.025 < float(ds.area_mesh[0] / ds.area[0] - 1) < 0
    assert -0.045 < float(ds.volume_mesh[0] / ds.volume[0] - 1) < 0
    assert abs(float(ds.reduced_volume_mesh[0] - ds.reduced_volume[0])) < 8e-3
    assert np.all(np.abs(ds.volume_drift_mesh.values) < 1e-3)


def _paper_ellipsoid_run(t_end, every, **extra):
    grid = Grid(32)
    phi = shapes.ellipsoid(grid, 0.35, 0.35, 0.1)
    return simulate(phi, grid, {"time_stepping": "stabilised", "dt_gain": 1000, "t_end": t_end,
                                "diagnostics_every": every, **extra}, threads=1)


def test_energy_law_along_the_relaxing_paper_ellipsoid_n32():
    """The issue's energy law on the paper's ellipsoid (a = b = 0.35, c = 0.1) with its
    parameters, stabilised (gain 1000), 32³, recorded every 5 steps to t = 2.5 (1090 steps): the
    total energy E_c/Wc + E_e/We + (Re/2)∫|u|² never increases, with no tolerance (measured:
    377.3 → 267, every change < 0) with the filter (``filter_order``
    16); without it the same run breaks the energy law (the slow test below)."""
    ds = _paper_ellipsoid_run(2.5, 5, filter_order=16)
    energy = ds.total_energy.values
    assert ds.attrs["stop_reason"] == "t_end" and len(energy) > 200
    assert np.all(np.diff(energy) < 0), np.max(np.diff(energy) / energy[:-1])
    assert energy[-1] < 0.72 * energy[0]


@pytest.mark.slow
def test_energy_law_to_the_end_of_the_paper_run_n32_and_its_failure_without_the_filter():
    """To the paper's t = 4.5 (1970 steps, every 10th recorded) the filtered run keeps the energy
    law of issue 17 (no record rises by more than ``energy_law.RISE_TOL`` = 1e-4 relative); the
    unfiltered one (``filter_order`` 0, the paper's scheme exactly) to t = 2.5 breaks it: the
    filter is what makes the law hold.

    These are long trajectories without redistancing, which round-off changes (docs/validation.md,
    "How to read the figures"), so the test asserts the law's bound, not one trajectory's figures.
    Measured: the filtered run's largest rise per record +2.8e-5 at e8de86b, none (every record
    falls) after the DST-I change of session 9; the unfiltered run rose by 4.4 % (272.9 → 285.0)
    in session 8; after the DST-I change three of its records rise by more than 1e-4 (t = 1.49,
    2.43, 2.45), by up to +6.3e-4, after its least energy 266.49 at t = 2.38."""
    ds = _paper_ellipsoid_run(4.5, 10, filter_order=16)
    energy = ds.total_energy.values
    assert ds.attrs["stop_reason"] == "t_end"
    assert np.max(np.diff(energy) / energy[:-1]) <= energy_law.RISE_TOL
    raw = _paper_ellipsoid_run(2.5, 10, filter_order=0).total_energy.values
    assert np.max(np.diff(raw) / raw[:-1]) > energy_law.RISE_TOL


def test_params_object_and_dict_give_the_same_run():
    grid = Grid(16)
    phi = _prolate(16)
    a = simulate(phi, grid, {"t_end": 1.0, "max_steps": 4})
    b = simulate(phi, grid, Params(t_end=1.0, max_steps=4))
    np.testing.assert_array_equal(a.total_energy.values, b.total_energy.values)


def test_t_end_is_hit_exactly():
    grid = Grid(16)
    t_end = 3.5 * stepping.Stepper(grid, Params()).dt_bound()
    ds = simulate(_prolate(16), grid, {"t_end": t_end})
    assert ds.attrs["stop_reason"] == "t_end"
    assert float(ds.time[-1]) == pytest.approx(t_end, rel=1e-12)
    assert int(ds.step[-1]) == 4


def test_no_sliver_step_before_t_end():
    # 3.01 stable steps: the old loop took 3 full steps and one of 0.01 dt; the last two now share
    # the remaining 1.01 dt equally (simulate._last_steps).
    grid = Grid(16)
    bound = stepping.Stepper(grid, Params()).dt_bound()
    ds = simulate(_prolate(16), grid, {"t_end": 3.01 * bound, "diagnostics_every": 1})
    dts = ds["dt"].values[1:] / bound
    assert float(ds.time[-1]) == pytest.approx(3.01 * bound, rel=1e-12)
    assert int(ds.step[-1]) == 4
    np.testing.assert_allclose(dts, [1.0, 1.0, 0.505, 0.505], rtol=1e-9)


def test_fixed_dt_above_the_limit_is_refused_with_the_limit():
    grid = Grid(16)
    bound = stepping.Stepper(grid, Params()).dt_bound()
    with pytest.raises(ValueError, match=f"stability limit {bound:.3e}"):
        simulate(_prolate(16), grid, {"dt": 1.5 * bound, "t_end": 1.0})
    ds = simulate(_prolate(16), grid, {"dt": bound, "t_end": 1.0, "max_steps": 2})   # at the limit: runs
    assert float(ds.dt[-1]) == bound


def test_nonfinite_phi0_is_refused():
    phi = _prolate(16)
    phi[3, 4, 5] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        simulate(phi, Grid(16), {"t_end": 1.0, "max_steps": 2})


def test_blow_up_raises_simulation_error_naming_step_and_time(monkeypatch):
    """Fault injection: constants 200x too large let the automatic dt go far past the limit."""
    monkeypatch.setattr(stepping, "C_BENDING", 200 * stepping.C_BENDING)
    monkeypatch.setattr(stepping, "C_STRETCHING", 200 * stepping.C_STRETCHING)
    with pytest.raises(SimulationError, match=r"at step \d+, t = [0-9.e+-]+") as err:
        simulate(_prolate(16), Grid(16), {"t_end": 1.0, "max_steps": 200})
    assert "max |u|" in str(err.value)


def test_a_shape_that_degenerates_mid_run_is_a_blow_up_naming_the_step(monkeypatch):
    """Fault injection: from the 4th diagnostics row on, the enclosed volume reads negative (as the
    marching-cubes volume of a torn membrane did in a 96³ run): the run must stop with a
    SimulationError naming the step and the cause, not die in the diagnostics with a ValueError."""
    from vesiflow.numerics import integrals

    real, calls = integrals.tau_from_area_volume, []

    def tau(area_, volume_):
        calls.append(1)
        return real(area_, -abs(volume_) if len(calls) > 6 else volume_)  # two τ per row

    monkeypatch.setattr(diagnostics.integrals, "tau_from_area_volume", tau)
    with pytest.raises(SimulationError, match=r"blow-up at step \d+, t = [0-9.e+-]+: the shape degenerated "
                                              r"\(area and volume must be positive"):
        simulate(_prolate(16), Grid(16), {"t_end": 1.0, "max_steps": 40, "diagnostics_every": 2})


def test_equilibrium_stop():
    """Stops at the first diagnostics interval whose relative energy rate |ΔE|/(E Δt) is below
    the tolerance. Measured on this run (N = 16 prolate, records every 10 steps): the rate
    peaks at 86 and first falls below 1 near t = 4.3e-3."""
    tol = 1.0
    ds = simulate(_prolate(16), Grid(16), {"t_end": 1.0, "diagnostics_every": 10, "equilibrium_tol": tol})
    assert ds.attrs["stop_reason"] == "equilibrium"
    e, t = ds.total_energy.values, ds.time.values
    rate = np.abs(np.diff(e)) / (np.abs(e[1:]) * np.diff(t))
    assert rate[-1] < tol
    assert np.all(rate[:-1] >= tol)            # the first crossing, not a later one
    assert rate.max() > 10 * tol               # it really was relaxing before
    assert 1e-3 < t[-1] < 1e-2


# --------------------------------------------------------------------- long runs (slow)
@pytest.mark.slow
@pytest.mark.parametrize("case", ["perturbed_sphere", "prolate", "paper_ellipsoid"])
def test_long_run_paper_parameters_n32(case):
    """The paper's parameters at N = 32 (the smallest N that resolves the paper's ellipsoid,
    c = 0.1 = 3.2 cells) to t = 0.02 — not t = 1: with dt = 2.3e-6 from the limits that would
    be 4.4e5 steps (≈ 70 min at 9 ms/step). Measured to t = 0.02 (8739 steps):

    * perturbed sphere (a = b = 0.25, c = 0.265): E 167.15 → 166.97, τ 0.9991 → 1.0008, area
      drift −1.2e-3, increases between records (50 steps) ≤ 1.3e-5 relative;
    * prolate τ = 0.9: E 200.4 → 176.4, τ 0.899 → 1.03 (area −9 %: We = 1e-4 does not hold
      the area, τ > 1 is a shape the area no longer describes), and a bending-energy burst at
      t ≈ 0.013–0.017 (+25 %) after the near-sphere was reached;
    * paper ellipsoid: E 377.3 → 301.5, τ 0.650 → 0.819, area −15 %; the energy rises in 81 of
      175 records (up to 3.1 %). With κ = 1e6 the area holds (−0.4 %, τ → 0.657) but the energy
      still rises after t ≈ 1.4e-3 (up to 4.4 % per record). At N = 48 (to t = 0.006): area
      −9.7 %, τ 0.644 → 0.748, E 401 → 286 by t = 8e-4 then up to 330. These rises do not shrink
      with dt (halving it on the prolate leaves them) — an open defect, not asserted away.
    Asserted: no blow-up, the net energy decreases, and the perturbed sphere's floor.
    """
    grid = Grid(32)
    phi = {"perturbed_sphere": lambda: shapes.ellipsoid(grid, 0.25, 0.25, 0.265),
           "prolate": lambda: _prolate(32),
           "paper_ellipsoid": lambda: shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID)}[case]()
    ds = simulate(phi, grid, {"t_end": 0.02, "diagnostics_every": 50})
    e = ds.total_energy.values
    assert ds.attrs["stop_reason"] == "t_end"
    assert e[-1] < e[0]
    if case == "perturbed_sphere":
        assert np.all(np.diff(e) <= 5e-5 * e[:-1])
        assert abs(float(ds.area_drift[-1])) < 3e-3


@pytest.mark.slow
@pytest.mark.parametrize("case", ["perturbed_sphere", "prolate"])
def test_stabilised_long_run_to_t1_n32(case):
    """The paper's parameters at N = 32 to the issue's t = 1 with stabilised steps (dt_gain
    100, dt = 2.3e-4, 4370 steps, ≈ 1.5 min each). Measured:

    * perturbed sphere: E 167.146 → 166.968 (least 166.870 at t = 0.046, then a slow rise of
      6e-4 relative by t = 1, each record ≤ 1.1e-5 up), τ 0.9991 → 1.0005, area drift −9.1e-4,
      volume drift +4.6e-6, max|u| 8e-3 → 5e-4;
    * prolate τ = 0.9: E 200.4 → 168.1 at t = 0.66 (area −6 %, τ → 1.01: a near-sphere whose
      membrane is in compression), then up again to 187.0 at t = 1 with max|u| growing to 0.6
      — an open defect. It is not the time step: with dt_gain 30 the rise starts earlier
      (least E at t = 0.21) and the thinnest part falls to 0.7 cells by t = 0.70; a stronger
      stretching stabiliser (1.0) only slows every mode down (E still falling at t = 1).
    Asserted: no blow-up, no pinch, the net energy falls, the sphere's energy floor and drifts."""
    grid = Grid(32)
    phi = {"perturbed_sphere": lambda: shapes.ellipsoid(grid, 0.25, 0.25, 0.265),
           "prolate": lambda: _prolate(32)}[case]()
    ds = simulate(phi, grid, {"t_end": 1.0, "diagnostics_every": 50, "time_stepping": "stabilised",
                              "checkpoint_every_seconds": None})
    e = ds.total_energy.values
    assert ds.attrs["stop_reason"] == "t_end"
    assert e[-1] < e[0]
    if case == "perturbed_sphere":
        assert np.all(np.diff(e) <= 2e-5 * e[:-1])
        assert abs(float(ds.area_drift[-1])) < 2e-3 and abs(float(ds.volume_drift[-1])) < 1e-4
        assert abs(float(ds.reduced_volume[-1]) - 1.0) < 2e-3
    else:
        assert 0.95 < float(ds.reduced_volume[-1]) < 1.02


@pytest.mark.slow
@pytest.mark.parametrize("case", ["perturbed_sphere", "prolate"])
def test_filtered_long_run_to_t1_n32_keeps_the_energy_law(case):
    """The same two runs with ``filter_order`` 16 (σ = dt/τ_f = 0.11), every 87th step
    recorded (50 records). Measured:

    * prolate τ = 0.9: E 200.4 → 173.8 at t = 1, least at the end; the unfiltered run's rise
      (168.2 → 187, above) is gone: 23 of 50 records rise, by at most 2.8e-4 relative
      (a near-sphere in compression, max|u| 0.07);
    * perturbed sphere: E 167.146 → 166.863 at t = 0.1, then a creep to 167.035 at t = 1 (35
      rises of at most 1.3e-4 each, 1.0e-3 in all; 6e-4 without the filter): the eq-27
      inconsistency near rest, which the filter does not touch.
    Asserted, as the issue's energy law with a stated tolerance: no record rises by more than
    5e-4 relative, and the total rise above the least energy is below 2e-3."""
    grid = Grid(32)
    phi = {"perturbed_sphere": lambda: shapes.ellipsoid(grid, 0.25, 0.25, 0.265),
           "prolate": lambda: _prolate(32)}[case]()
    ds = simulate(phi, grid, {"t_end": 1.0, "diagnostics_every": 87, "time_stepping": "stabilised",
                              "filter_order": 16, "checkpoint_every_seconds": None}, threads=1)
    e = ds.total_energy.values
    assert ds.attrs["stop_reason"] == "t_end" and len(e) > 45
    assert np.all(np.diff(e) <= 5e-4 * e[:-1]), np.max(np.diff(e) / e[:-1])
    assert e[-1] - e.min() < 2e-3 * e.min()
    assert e[-1] < (0.9 if case == "prolate" else 1.0) * e[0]


def _stationary_params(t_end):
    return {"time_stepping": "stabilised", "dt_gain": 100, "t_end": t_end, "diagnostics_every": 2,
            "area_constraint": 1e6, "stationary_window": 0.02, "stationary_velocity": 0.2,
            "stationary_rate": 0.02}


def _criterion(ds, k, window=0.02, velocity=0.2, rate=0.02):
    """The stationarity criterion at record k, recomputed from the run's own diagnostics."""
    t = ds.time.values
    j = np.flatnonzero(t <= t[k] - window)
    if t[k] - t[0] < window or j.size == 0:
        return False
    sel = slice(j[-1], k + 1)
    e, tau, u = ds.energy.values[sel], ds.reduced_volume_mesh.values[sel], ds.max_velocity.values[sel]
    span = t[k] - t[j[-1]]
    return (u.max() < velocity and np.ptp(e) / (abs(e[-1]) * span) < rate and np.ptp(tau) / span < rate
            and e.size >= 3)


def test_stationary_stop_and_the_time_cap():
    """A near-sphere at 16^3 becomes stationary (max|u| falls below 0.2 within ~0.03 and e, tau change
    by < 1e-3 per unit time); a tau = 0.9 prolate is still relaxing (max|u| 0.2-0.7 to t = 0.05,
    measured) and runs to the cap with the same criterion."""
    grid = Grid(16)
    ds = simulate(shapes.ellipsoid(grid, 0.25, 0.25, 0.265), grid, _stationary_params(0.2), threads=1)
    assert ds.attrs["stop_reason"] == "stationary"
    assert float(ds.time[-1]) < 0.2
    k = ds.sizes["time"] - 1
    assert _criterion(ds, k) and not any(_criterion(ds, i) for i in range(k))   # the first time it holds
    capped = simulate(_prolate(16), grid, _stationary_params(0.05), threads=1)
    assert capped.attrs["stop_reason"] == "t_end"
    np.testing.assert_allclose(float(capped.time[-1]), 0.05, rtol=1e-12)
    assert not any(_criterion(capped, i) for i in range(capped.sizes["time"]))


def test_fftw_wisdom_kept_between_runs(tmp_path, monkeypatch):
    """A run keeps the FFTW wisdom of its fluid solver in the file it is given (by default
    $VESIFLOW_FFTW_WISDOM or the user cache; speed, issue 19), with the umask's mode; with
    wisdom_file=False it writes none. The run is the same either way (FFTW plans of one size
    compute the same transform)."""
    grid = Grid(16)
    path = tmp_path / "cache" / "wisdom.txt"
    monkeypatch.setenv("VESIFLOW_FFTW_WISDOM", str(path))
    off = simulate(_prolate(16), grid, {"t_end": 1.0, "max_steps": 3}, threads=1, wisdom_file=False)
    assert not path.exists()
    on = simulate(_prolate(16), grid, {"t_end": 1.0, "max_steps": 3}, threads=1)
    assert path.read_bytes().startswith(b"(fftw-3")
    assert np.allclose(on.energy.values, off.energy.values, rtol=1e-12, atol=0.0)


def _default_sweep_params():
    """The default sweep's model and run sections (config/config.yaml), as the workflow merges them."""
    from pathlib import Path

    import yaml

    cfg = yaml.safe_load((Path(__file__).resolve().parents[2] / "config" / "config.yaml").read_text())
    return {**cfg["model"], **cfg["run"]}


@pytest.mark.slow
@pytest.mark.parametrize("tau, physical", [(0.70, True), (0.58, False)])
def test_default_sweep_discocytes_keep_physical_time_where_resolved(tau, physical):
    """The default sweep's discocytes at 64³ (R0 = 0.35; ~40–80 s of CPU each): τ = 0.70 (11.6
    cells thick) is stepped at the selective slowdown's limit (84× the explicit step, ≤ 1.05 by
    the fit; 860× before session 15) and reads physical; τ = 0.58 (5.5 cells by the run's
    measure, under 4ε) keeps the accuracy step (~860×), at which its dimple holds (at 84× it
    collapses: docs/validation.md, "Time accuracy", session 15), and its time_axis says why.
    Both become stationary, keep the energy law after the transient (≤ 1e-4 per record, measured
    ≤ 4.7e-5) and end within 0.5 % of their initial e, the branch's own shape (measured −0.04 %
    and +0.01 %)."""
    grid = Grid(64)
    phi = shapes.discocyte(grid, tau, R0=0.35)
    ds = simulate(phi, grid, _default_sweep_params(), threads=1)
    assert ds.attrs["stop_reason"] == "stationary"
    dt_expl = stepping.Stepper(grid, Params()).dt_bound()
    gain = float(np.median(ds.dt.values[1:])) / dt_expl
    axis = ds.attrs["time_axis"]
    if physical:
        assert gain == pytest.approx(84, rel=0.02) and axis == "physical"
        assert ds.attrs["time_selective_slowdown"] <= 1.05 + 1e-9
    else:
        assert gain == pytest.approx(858, rel=0.02)
        assert axis.startswith("not physical") and "thinnest part" in axis
    law = energy_law.energy_law(ds)
    assert law.checked > 10 and law.max_rise < energy_law.RISE_TOL
    e = ds.energy.values
    assert abs(e[-1] / e[0] - 1) < 5e-3
