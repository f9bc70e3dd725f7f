"""The energy-law check of a run (issue 17, target 4) on manufactured time series."""

import numpy as np
import pytest
import xarray as xr

from vesiflow.analysis.energy_law import RISE_TOL, energy_law, transient_end


def _run(e, u, t=None):
    """A run dataset with the three variables the check reads."""
    t = np.linspace(0.0, 0.05, len(e)) if t is None else t
    return xr.Dataset({"total_energy": ("time", np.asarray(e, float)), "max_velocity": ("time", np.asarray(u, float))},
                      coords={"time": t})


def _energy(r, e0=400.0):
    """The energy series whose record i changes by r[i − 1] relative to record i − 1."""
    return e0 * np.cumprod(np.r_[1.0, 1.0 + np.asarray(r, float)])


def _relaxation(n=30):
    """At rest at t = 0, the velocity peaks at record 2 and decays exponentially; the energy
    falls by 20 % in the first record (the start-up), rises by 5e-3 in the second (still
    accelerating: excused), then falls by 1e-3 … 1e-6 relative per record."""
    k = np.arange(n, dtype=float)
    u = np.where(k == 0, 0.0, 2.0 * np.exp(-0.3 * np.abs(k - 2)))
    u[1] = 1.5
    r = -1e-3 * np.exp(-0.25 * k[: n - 1])
    r[0], r[1] = -0.2, 5e-3
    return r, u


def test_a_falling_relaxation_holds_and_its_startup_is_excused():
    r, u = _relaxation()
    e = _energy(r)
    law = energy_law(_run(e, u))
    assert law.start == 2 and law.checked == len(e) - 3
    assert law.rises == 0 and law.max_rise < 0 and law.holds()


def test_one_rise_above_the_tolerance_after_the_transient_fails_and_is_located():
    r, u = _relaxation()
    r[16] = 2.0 * RISE_TOL   # record 17 rises by 2e-4, the others fall as before
    e = _energy(r)
    t = np.linspace(0.0, 0.05, len(e))
    law = energy_law(_run(e, u, t))
    assert law.rises == 1 and not law.holds()
    assert law.max_rise == pytest.approx(2.0 * RISE_TOL, rel=1e-9)
    assert law.max_rise > RISE_TOL and law.max_rise_time == t[17]
    # within a looser bound it holds: the tolerance is the only thing that failed it
    assert law.holds(tol=3.0 * RISE_TOL)


def test_a_rise_just_below_the_tolerance_holds():
    r, u = _relaxation()
    r[16] = 0.5 * RISE_TOL
    law = energy_law(_run(_energy(r), u))
    assert law.rises == 1 and law.max_rise == pytest.approx(0.5 * RISE_TOL, rel=1e-9) and law.holds()


def test_a_growing_mode_after_the_first_peak_is_checked_not_excused():
    r, u = _relaxation(40)
    u[25:] = u[24] * np.exp(0.5 * np.arange(15))   # the velocity grows again, past the first peak
    r[24:] = 1e-3                                   # and the energy with it
    e = _energy(r)
    law = energy_law(_run(e, u))
    assert law.start == 2 and law.rises == 15 and not law.holds()
    # the half-the-peak definition: the transient ends once the velocity has halved (record 5)
    half = energy_law(_run(e, u), fraction=0.5)
    assert half.start == 5 and half.rises == 15 and not half.holds()


def test_transient_end_definitions():
    u = np.array([0.0, 1.0, 3.0, 2.0, 1.6, 1.4, 1.0, 0.5, 4.0])
    assert transient_end(u) == 2                    # the first peak
    assert transient_end(u, fraction=0.5) == 5      # first at or below half the running peak (3)
    assert transient_end(u, fraction=0.2) == 7
    assert transient_end(u, fraction=0.1) == u.size  # never
    assert transient_end(np.zeros(5)) == 5          # never moves: no transient end
    assert transient_end(np.linspace(0, 1, 6)) == 6  # still accelerating at the end
    with pytest.raises(ValueError, match="fraction"):
        transient_end(u, fraction=1.5)


def test_a_run_without_records_after_the_transient_does_not_hold():
    law = energy_law(_run([10.0, 9.0, 8.5, 8.4], [0.0, 0.1, 0.2, 0.3]))   # accelerating throughout
    assert law.checked == 0 and np.isnan(law.max_rise) and not law.holds()


@pytest.mark.parametrize("drop", ["time", "total_energy", "max_velocity"])
def test_a_missing_variable_is_named(drop):
    r, u = _relaxation()
    e = _energy(r)
    ds = _run(e, u)
    ds = ds.drop_vars(drop) if drop != "time" else {"total_energy": e, "max_velocity": u}
    with pytest.raises(KeyError, match=drop):
        energy_law(ds)


def test_bad_series_are_refused_with_the_field_named():
    r, u = _relaxation()
    e = _energy(r)
    bad = e.copy()
    bad[7] = np.nan
    with pytest.raises(ValueError, match="total_energy.*non-finite"):
        energy_law(_run(bad, u))
    with pytest.raises(ValueError, match="one length"):
        energy_law({"time": np.arange(len(e)), "total_energy": e, "max_velocity": u[:-1]})
    with pytest.raises(ValueError, match="time must increase"):
        energy_law({"time": np.r_[0.0, np.arange(len(e) - 1)], "total_energy": e, "max_velocity": u})
