"""netCDF I/O: round trips, CF attributes, provenance, atomic writes."""

import json
import os
import stat

import numpy as np
import pytest
import xarray as xr

from vesiflow.grid import Grid
from vesiflow.runs import io


def _dataset():
    grid = Grid((16, 12, 10))
    ds = io.grid_dataset(grid)
    ds["phi"] = io.level_set_variable(np.random.default_rng(1).standard_normal(grid.shape))
    ds.attrs.update(io.provenance({"grid": {"n": 16}, "tau": np.float64(0.7)}))
    return grid, ds


def test_round_trip_is_identical(tmp_path):
    grid, ds = _dataset()
    path = io.write_netcdf(ds, tmp_path / "sub" / "a.nc")
    back = xr.load_dataset(path)
    xr.testing.assert_identical(back, ds)
    assert io.grid_from_dataset(back) == grid


def test_every_variable_and_coordinate_is_described(tmp_path):
    _, ds = _dataset()
    for name, var in ds.variables.items():
        assert var.attrs.get("long_name") and "units" in var.attrs, name
    assert ds.attrs["vesiflow_version"] and ds.attrs["git_commit"]
    assert json.loads(ds.attrs["config"]) == {"grid": {"n": 16}, "tau": 0.7}


def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path):
    _, ds = _dataset()
    path = tmp_path / "a.nc"
    io.write_netcdf(ds, path)
    before = path.read_bytes()
    bad = ds.copy()
    bad["obj"] = ("x", np.array([object()] * ds.sizes["x"]))  # cannot be encoded
    with pytest.raises(Exception):
        io.write_netcdf(bad, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.nc"]  # no temporary left behind


def test_logged_captures_records_and_failures(tmp_path):
    import logging

    log_path = tmp_path / "logs" / "job.log"
    with pytest.raises(RuntimeError):
        with io.logged(log_path):
            logging.getLogger("vesiflow.test").info("hello from the job")
            raise RuntimeError("boom")
    text = log_path.read_text()
    assert "hello from the job" in text and "RuntimeError: boom" in text


@pytest.fixture
def umask():
    """Set the process umask for one test and restore it afterwards."""
    old = os.umask(0o022)
    yield lambda mask: os.umask(mask)
    os.umask(old)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)],
                         ids=["umask022", "umask002", "umask077"])
def test_written_files_follow_the_umask(tmp_path, umask, mask, mode):
    """netCDF outputs (init.nc, run.nc, summary.nc, sweep.nc all go through write_netcdf) and
    checkpoints get 0666 less the umask, as a plain open() would give them, not the 0600 of the
    temporary file; also when they replace an existing file."""
    from vesiflow.runs import checkpoint
    from vesiflow.model.stepping import State

    umask(mask)
    _, ds = _dataset()
    nc = tmp_path / "out" / "a.nc"
    io.write_netcdf(ds, nc)
    io.write_netcdf(ds, nc)  # replacing an existing file
    phi = ds.phi.values
    state = State(phi=phi, u=(phi, phi, phi), p=phi, t=0.5, step=3, r0=None)
    ckpt = checkpoint.save(tmp_path / "out" / "run.ckpt.npz", state, "0" * 64)
    for path in (nc, ckpt):
        assert stat.S_IMODE(path.stat().st_mode) == mode, (path.name, oct(path.stat().st_mode))
