"""The vesiflow command line: round trip on a tiny grid, clear errors, nothing written on bad input."""

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from vesiflow.cli import main
from vesiflow.grid import Grid
from vesiflow.model import shapes


@pytest.mark.parametrize("command", ["init", "run", "reduce", "plot"])
def test_help(command):
    out = subprocess.run([sys.executable, "-m", "vesiflow.cli", command, "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "usage: vesiflow" in out.stdout


def test_init_run_reduce_round_trip(tmp_path):
    init = tmp_path / "init.nc"
    assert main(["init", "ellipsoid", "-n", "16", "--a", "0.3", "--b", "0.25", "--c", "0.2", "-o", str(init)]) == 0
    ds = xr.load_dataset(init)
    np.testing.assert_array_equal(ds.phi.values, shapes.ellipsoid(Grid(16), 0.3, 0.25, 0.2))
    params = tmp_path / "config.yaml"
    params.write_text("grid: {n: 16}\nmodel:\n  Re: 0.01\nrun:\n  t_end: 5.0e-5\n  dt: 5.0e-6\n")
    run = tmp_path / "run.nc"
    assert main(["run", str(init), "--params", str(params), "--section", "model,run", "-o", str(run)]) == 0
    out = xr.load_dataset(run)
    assert out.step.values[-1] == 10 and out.attrs["stop_reason"] == "t_end"
    summary = tmp_path / "summary.nc"
    assert main(["reduce", "case", str(run), "-o", str(summary)]) == 0
    assert float(xr.load_dataset(summary).t_final) == pytest.approx(5e-5)


def test_family_run_section_takes_the_initial_shape_family(tmp_path):
    """--section model,run,family_run: the entry of the init file's family (here oblate) goes over
    the run section, as the workflow does for a sweep case (workflow/rules/common.smk); without
    family_run, or for a family it has no entry for, the run section alone."""
    init = tmp_path / "init.nc"
    with pytest.warns(UserWarning, match="curvature radius"):
        assert main(["init", "oblate", "-n", "16", "--tau", "0.97", "--R0", "0.25", "-o", str(init)]) == 0
    assert xr.load_dataset(init).attrs["family"] == "oblate"
    params = tmp_path / "config.yaml"
    params.write_text("model:\n  Re: 0.01\nrun:\n  t_end: 5.0e-5\n  dt: 5.0e-6\n"
                      "family_run:\n  oblate: {t_end: 2.0e-5}\n  prolate: {t_end: 1.0e-5}\n")
    steps = {}
    for sections in ("model,run", "model,run,family_run"):
        run = tmp_path / f"{sections.count(',')}.nc"
        assert main(["run", str(init), "--params", str(params), "--section", sections, "-o", str(run)]) == 0
        steps[sections] = int(xr.load_dataset(run).step.values[-1])
    assert steps == {"model,run": 10, "model,run,family_run": 4}


@pytest.mark.parametrize("yaml_text, args, message", [
    ("model:\n  Reynolds: 0.01\n", ["--section", "model"], "unknown parameter(s) ['Reynolds']"),
    ("run:\n  t_end: -1\n", ["--section", "run"], "t_end = -1 is out of range; allowed (0, inf)"),
    ("run:\n  diagnostics_every: 2.5\n", ["--section", "run"], "diagnostics_every must be an integer"),
    ("model:\n  delta_form: gaussian\n", ["--section", "model"], "delta_form = 'gaussian' is not allowed"),
    ("model: {}\n", ["--section", "physics"], "has no section 'physics'"),
    ("- 1\n- 2\n", [], "must hold a mapping"),
])
def test_invalid_parameters_fail_before_any_work(tmp_path, capsys, yaml_text, args, message):
    init = tmp_path / "missing-is-fine-we-fail-first.nc"
    params = tmp_path / "p.yaml"
    params.write_text(yaml_text)
    out = tmp_path / "run.nc"
    assert main(["run", str(init), "--params", str(params), *args, "-o", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_shape_parameters(tmp_path, capsys):
    out = tmp_path / "init.nc"
    assert main(["init", "sphere", "-n", "16", "--radius", "-0.1", "-o", str(out)]) == 2
    assert "radius" in capsys.readouterr().err and not out.exists()
    assert main(["init", "oblate", "-n", "16", "-o", str(out)]) == 2
    assert "--tau is required" in capsys.readouterr().err
    assert main(["init", "dumbbell-family", "-n", "32", "--tau", "0.95", "-o", str(out)]) == 2
    assert "reachable range" in capsys.readouterr().err and not out.exists()


def _not_netcdf(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("not a netCDF file\n")
    return path


def _other_netcdf(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", np.arange(3.0))}).to_netcdf(path)
    return path


def _run_like(tmp_path):
    """A netCDF shaped like a run.nc (phi on snapshot_time), not an initial shape."""
    path = tmp_path / "run-like.nc"
    ds = xr.Dataset({"phi": (("snapshot_time", "x", "y", "z"), np.zeros((2, 8, 8, 8)))})
    ds.attrs.update(Grid(8).to_attrs())
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("make, message", [
    (_not_netcdf, "is not a netCDF file"),
    (_other_netcdf, "is a netCDF file but not a vesiflow initial shape file: it lacks 'phi', 'grid_n'"),
    (_run_like, "it lacks phi(x, y, z) (it has phi(snapshot_time, x, y, z))"),
], ids=["text-file", "foreign-netcdf", "run-file"])
def test_run_on_a_file_that_is_not_an_initial_shape(tmp_path, capsys, make, message):
    """The error names the file, what is wrong with it and what `vesiflow run` expects, instead
    of xarray's backend error or a KeyError on a grid attribute."""
    path = make(tmp_path)
    out = tmp_path / "run.nc"
    assert main(["run", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err
    assert "expected a vesiflow initial shape file written by `vesiflow init`" in err and "phi(x, y, z)" in err
    assert "IO backends" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("argv, kind", [
    (["reduce", "case"], "run"), (["reduce", "sweep"], "case summary"), (["plot", "phase_diagram"], "sweep"),
])
def test_reduce_and_plot_name_the_file_they_expected(tmp_path, capsys, argv, kind):
    for make, message in ((_not_netcdf, "is not a netCDF file"), (_other_netcdf, f"not a vesiflow {kind} file")):
        path = make(tmp_path)
        out = tmp_path / "out"
        assert main([*argv, str(path), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err and str(path) in err and f"expected a vesiflow {kind} file" in err
        assert not out.exists()


def test_sectioned_config_without_section_suggests_it(tmp_path, capsys):
    """The workflow's own config/config.yaml given to --params without --section: the answer names
    its sections and suggests --section model,run instead of "unknown parameter(s) ['grid', ...]";
    with that --section the parameters are accepted (the run then stops at the missing input)."""
    from pathlib import Path

    config = Path(__file__).resolve().parents[1] / "config" / "config.yaml"
    init, out = tmp_path / "init.nc", tmp_path / "run.nc"
    assert main(["run", str(init), "--params", str(config), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is divided into sections" in err and "pass --section model,run" in err
    assert "unknown parameter" not in err
    assert main(["run", str(init), "--params", str(config), "--section", "model,run", "-o", str(out)]) == 2
    assert "initial shape file" in capsys.readouterr().err and not out.exists()


def test_init_revolved_family_with_a_perturbation(tmp_path):
    # the CLI writes what the workflow's initial_shape rule writes for the same case
    from vesiflow.runs.cases import CaseSpec, initial_shape_dataset

    out = tmp_path / "disc.nc"
    assert main(["init", "discocyte", "-n", "48", "--tau", "0.8", "--R0", "0.35", "--perturbation", "0.03",
                 "--mode", "3", "--seed", "4", "-o", str(out)]) == 0
    ds = xr.load_dataset(out)
    ref = initial_shape_dataset(CaseSpec("discocyte", 0.8, 48, 0.35, perturbation=0.03, mode=3, seed=4))
    np.testing.assert_array_equal(ds.phi.values, ref.phi.values)
    plain = initial_shape_dataset(CaseSpec("discocyte", 0.8, 48, 0.35))
    assert np.abs(ds.phi.values - plain.phi.values).max() > 0.5 * 0.03 * 0.35  # it is perturbed


def test_init_perturbation_of_a_shape_that_takes_none_is_refused(tmp_path, capsys):
    out = tmp_path / "x.nc"
    assert main(["init", "oblate", "-n", "16", "--tau", "0.9", "--perturbation", "0.02", "-o", str(out)]) == 2
    assert "only the families" in capsys.readouterr().err and not out.exists()
    assert main(["init", "sphere", "-n", "16", "--radius", "0.3", "--perturbation", "0.02", "-o", str(out)]) == 2
    assert "--perturbation" in capsys.readouterr().err and not out.exists()
