"""Per-rule functions on tiny prepared inputs: run_case, case_summary, sweep_dataset, figures."""

import numpy as np
import pytest
import xarray as xr

from vesiflow.analysis import plotting
from vesiflow.analysis.energy_law import energy_law
from vesiflow.analysis.sweep import TAU_ESTIMATES_TOL, case_summary, sweep_dataset, write_case_summary
from vesiflow.runs.cases import CaseSpec, run_case, write_initial_shape
from vesiflow.runs.io import write_netcdf

PARAMS = {"t_end": 1e-4, "dt": 5e-6, "diagnostics_every": 5, "output_interval": 5e-5}


@pytest.fixture(scope="module")
def summaries(tmp_path_factory):
    root = tmp_path_factory.mktemp("cases")
    out = []
    for family in ("prolate", "oblate"):
        spec = CaseSpec(family, 0.9, 16, 0.18)
        init, run, summ = (root / spec.id / f for f in ("init.nc", "run.nc", "summary.nc"))
        with pytest.warns(UserWarning, match="thinnest part"):
            write_initial_shape(spec, init)
        run_case(init, PARAMS, run, threads=1)
        write_case_summary(run, summ)
        out.append(summ)
    return out


def test_run_dataset(summaries):
    run = xr.load_dataset(summaries[0].parent / "run.nc")
    assert run.attrs["case"] == "prolate-tau0.900-n16" and run.attrs["stop_reason"] == "t_end"
    np.testing.assert_allclose(run.time[-1], 1e-4, rtol=1e-12)
    np.testing.assert_allclose(run.snapshot_time, [0, 5e-5, 1e-4], rtol=1e-9)
    assert run.phi.dtype == np.float32 and run.phi.dims == ("snapshot_time", "x", "y", "z")
    assert float(run.area_drift[0]) == 0.0 and float(run.volume_drift[0]) == 0.0
    assert np.all(run.max_divergence < 1e-8)  # MAC projection: round-off
    for name, var in run.variables.items():
        assert var.attrs.get("long_name") and "units" in var.attrs, name


def test_case_summary_matches_run(summaries):
    run = xr.load_dataset(summaries[0].parent / "run.nc")
    summ = case_summary(run)
    assert float(summ.tau_final) == float(run.reduced_volume[-1])
    assert float(summ.energy_initial) == float(run.energy[0])
    np.testing.assert_array_equal(summ.phi_final, run.phi.isel(snapshot_time=-1))
    assert summ.phi_midplane.dims == ("x", "z") and summ.pressure_midplane.dims == ("x", "z")
    assert str(summ.stop_reason.values) == run.attrs["stop_reason"] == "t_end"
    assert float(summ.thickness_cells_final) == float(run.min_thickness_cells[-1]) > 2.0
    assert float(summ.tau_mesh_final) == float(run.reduced_volume_mesh[-1]) > 0
    assert summ.reduced_volume_mesh.attrs["long_name"]
    law = energy_law(run)   # the energy law after the transient, as its own module computes it
    assert int(summ.energy_law_records) == law.checked and int(summ.energy_rise_records) == law.rises
    np.testing.assert_array_equal(summ.energy_rise_max, law.max_rise)


def test_sweep_dataset_orders_and_aligns_cases(summaries):
    sweep = sweep_dataset(summaries, n_times=11)
    assert list(sweep.case.values) == ["oblate-tau0.900-n16", "prolate-tau0.900-n16"]
    assert sweep.energy.dims == ("case", "time") and sweep.sizes["time"] == 11
    prolate = xr.load_dataset(summaries[0])
    # the common time axis hits the recorded times of this run, so interpolation is exact there
    np.testing.assert_allclose(sweep.energy.sel(case="prolate-tau0.900-n16").values[[0, -1]],
                               prolate.energy.values[[0, -1]], rtol=1e-12)
    np.testing.assert_array_equal(sweep.phi_final.sel(case="prolate-tau0.900-n16"), prolate.phi_final)
    assert list(sweep.stop_reason.values) == ["t_end", "t_end"]
    np.testing.assert_array_equal(sweep.hit_time_cap, [1, 1])
    # classified from the final phi (the 16^3 oblate tau = 0.9 stays oblate by t = 1e-4)
    assert list(sweep.shape_class.values) == ["oblate", "prolate"]
    assert sweep.shape_axis.dims == ("case", "component")
    np.testing.assert_array_equal(sweep.energy_rise_max.sel(case="prolate-tau0.900-n16"), prolate.energy_rise_max)
    assert sweep.energy_rise_max.dims == ("case",) and "0.0001" in sweep.energy_rise_max.attrs["long_name"]


@pytest.fixture(scope="module")
def table():
    from vesiflow.model.reference import tabulate_branches

    return tabulate_branches(np.round(np.linspace(0.85, 1.0, 16), 12), ("prolate", "oblate"))


def test_figures_from_the_sweep(summaries, table, tmp_path):
    sweep = sweep_dataset(summaries, reference=table)
    for name, draw in plotting.FIGURES.items():
        path = draw(sweep, tmp_path / f"{name}.png")
        assert path.stat().st_size > 10_000, name


def test_sweep_with_reference_branches(summaries, table):
    from vesiflow.model.reference import branch_energy

    sweep = sweep_dataset(summaries, reference=table)
    row = sweep.sel(case="prolate-tau0.900-n16")
    # compared at the final shape's refined marching-cubes tau, on the branch of the final shape's own class
    tau = float(row.tau_compared)
    assert tau == float(row.tau_refined_final) > float(row.tau_mesh_final)   # the plain chords' bias is low
    assert 0.85 <= tau <= 1.0  # inside the table
    assert str(row.shape_class.values) == "prolate"
    assert float(row.energy_reference) == pytest.approx(float(branch_energy("prolate", tau, table=table)), rel=1e-12)
    assert float(row.energy_excess) == pytest.approx(float(row.energy_final) / float(row.energy_reference) - 1)
    assert sweep.branch_energy.dims == ("branch", "tau_reference")
    # the zero set is within a cell of the reference shape at 16^3, the aligned meridian is stored
    assert 0 < float(row.shape_distance_rms) <= float(row.shape_distance_max) < 1.0
    assert sweep.shape_distance_max.attrs["units"] == "grid cells" and sweep.reference_rho.dims == ("case", "profile_point")
    assert np.isfinite(row.reference_rho).all() and float(row.reference_rho.max()) > 0.1
    # no stomatocyte and no crossing in a table that spans tau >= 0.85 only
    assert list(sweep.crossing.values) == ["prolate/oblate", "oblate/stomatocyte"]
    assert np.isnan(sweep.tau_crossing_reference).all()


def test_band_resolved_flags_disagreeing_tau_estimates(summaries, tmp_path):
    sweep = sweep_dataset(summaries)
    gap = np.maximum(np.abs(sweep.tau_initial - sweep.tau_mesh_initial), np.abs(sweep.tau_final - sweep.tau_mesh_final))
    np.testing.assert_allclose(sweep.tau_estimates_gap, gap, rtol=0, atol=0)
    np.testing.assert_array_equal(sweep.band_resolved, gap <= TAU_ESTIMATES_TOL)
    assert sweep.band_resolved.attrs["long_name"] and sweep.tau_estimates_gap.attrs["units"] == "1"
    # a case made to disagree (its final mesh τ moved by 0.05) is flagged and drawn as
    # under-resolved, and the flag survives netCDF
    prolate = xr.load_dataset(summaries[0])
    moved = _with(summaries[0], "tau_mesh_final", float(prolate.tau_mesh_final) + 0.05, tmp_path)
    flagged = sweep_dataset([moved, summaries[1]])
    assert not bool(flagged.band_resolved.sel(case="prolate-tau0.900-n16"))
    assert bool(flagged.band_resolved.sel(case="oblate-tau0.900-n16")) == bool(
        sweep.band_resolved.sel(case="oblate-tau0.900-n16"))
    path = tmp_path / "sweep.nc"
    write_netcdf(flagged, path)
    xr.testing.assert_identical(xr.load_dataset(path).band_resolved, flagged.band_resolved)
    assert plotting.phase_diagram(flagged, tmp_path / "phase.png").stat().st_size > 10_000


def test_stop_reasons_of_different_lengths_survive_the_sweep(summaries, tmp_path):
    long = "pinch at step 9, t = 1e-05: the thinnest part of the vesicle is 0.96 cells"
    ds = xr.load_dataset(summaries[1])
    ds["stop_reason"] = ((), long, ds.stop_reason.attrs)
    moved = tmp_path / "long-reason.nc"
    write_netcdf(ds, moved)
    sweep = sweep_dataset([summaries[0], moved])
    assert list(sweep.stop_reason.values) == [long, "t_end"]
    np.testing.assert_array_equal(sweep.hit_time_cap, [0, 1])


def _with(summary_path, name, value, folder):
    """A copy (in ``folder``) of a case summary file with one scalar replaced."""
    ds = xr.load_dataset(summary_path)
    ds[name] = ((), value, ds[name].attrs)
    out = folder / f"moved-{name}.nc"
    write_netcdf(ds, out)
    return out


def test_case_snapshots_figure_picks_the_nearest_snapshots(summaries, tmp_path):
    run = xr.load_dataset(summaries[0].parent / "run.nc")
    assert set(plotting.PAPER_TIMES) == {"paper-ellipsoid", "paper-dumbbell"}
    assert plotting.PAPER_TIMES["paper-ellipsoid"] == (0.0, 0.5, 1.0, 1.5, 2.0, 4.5)
    for times in (None, (0.0, 4e-5, 1.0)):
        path = plotting.case_snapshots(run, tmp_path / f"case-{times is None}.png", times=times)
        assert path.stat().st_size > 10_000


def _with_attr(summary_path, key, value, folder):
    """A copy (in ``folder``) of a case summary file with one global attribute replaced."""
    ds = xr.load_dataset(summary_path)
    ds.attrs[key] = value
    out = folder / f"attr-{key}.nc"
    write_netcdf(ds, out)
    return out


def test_sweep_says_whether_its_time_axis_is_physical(summaries, tmp_path, monkeypatch):
    # the fixtures' runs take explicit steps of 5e-6 (dt * shape rate ~ 1e-2): physical time
    sweep = sweep_dataset(summaries)
    runs = [xr.load_dataset(p.parent / "run.nc") for p in summaries[::-1]]   # the sweep's order
    assert list(sweep.time_axis.values) == [r.attrs["time_axis"] for r in runs] == ["physical", "physical"]
    np.testing.assert_array_equal(sweep.time_shape_mobility, [r.attrs["time_shape_mobility"] for r in runs])
    np.testing.assert_array_equal(sweep.time_dt_shape_rate, [r.attrs["time_dt_shape_rate"] for r in runs])
    np.testing.assert_array_equal(sweep.time_selective_slowdown, [r.attrs["time_selective_slowdown"] for r in runs])
    assert sweep.time_selective_slowdown.values.tolist() == [1.0, 1.0]            # explicit steps
    assert sweep.time.attrs["comment"] == "physical time for every case"
    # one case whose run says its time is not physical (as a stabilised run's does)
    slow = "not physical: the shape relaxes about 4.3x slower than the explicit scheme's (estimated)"
    mixed = sweep_dataset([_with_attr(summaries[0], "time_axis", slow, tmp_path), summaries[1]])
    assert mixed.time_axis.sel(case="prolate-tau0.900-n16").item() == slow
    assert mixed.time.attrs["comment"].startswith("NOT physical time for 1 of 2 cases")
    path = tmp_path / "sweep.nc"
    write_netcdf(mixed, path)
    assert xr.load_dataset(path).time_axis.values.tolist() == mixed.time_axis.values.tolist()
    # the time-series figure labels its axis accordingly
    labels = []

    def record(fig, p):
        labels.append((fig.axes[0].get_xlabel(), fig.get_suptitle()))
        plotting._pyplot().close(fig)
        return p

    monkeypatch.setattr(plotting, "_save", record)
    plotting.time_series(sweep, tmp_path / "a.png")
    plotting.time_series(mixed, tmp_path / "b.png")
    assert labels[0] == ("time", "")
    assert labels[1][0] == "time (not physical: stabilised steps)" and "1 of 2 cases" in labels[1][1]
