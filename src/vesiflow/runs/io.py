"""netCDF input/output: CF-style attributes, provenance, atomic writes.

Every dataset vesiflow writes carries ``long_name`` and ``units`` on each variable and
coordinate, and global attributes ``vesiflow_version``, ``git_commit``, ``created`` and
``config`` (the full resolved parameters as JSON). Files are written to a temporary name in the
same directory and renamed when complete, so a file at the final name is always whole; the file
gets the mode a plain ``open(path, "w")`` would give it (0666 less the umask), not the private
0600 of the temporary file, so a group sharing a results directory can read it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import logging
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import xarray as xr

from vesiflow.grid import Grid

__all__ = ["atomic_path", "logged", "provenance", "write_netcdf", "grid_dataset", "level_set_variable", "grid_from_dataset",
           "InputFileError", "FILE_KINDS", "check_input_file"]


def _git_commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                   capture_output=True, text=True, timeout=5).stdout.strip()
            return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def _jsonable(value: Any):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if hasattr(value, "__dataclass_fields__"):
        return {k: _jsonable(getattr(value, k)) for k in value.__dataclass_fields__}
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def provenance(config: Mapping | None = None) -> dict:
    """Global attributes: package version, git commit, creation time and the resolved config (JSON)."""
    from vesiflow import __version__

    return {
        "Conventions": "CF-1.10",
        "vesiflow_version": __version__,
        "git_commit": _git_commit(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "config": json.dumps(_jsonable(config or {}), sort_keys=True),
        "references": "T. Milcent, Shape derivative of the Willmore functional and applications to "
                      "equilibrium shapes of vesicles, INRIA RR-7539 (2011)",
    }


def grid_dataset(grid: Grid) -> xr.Dataset:
    """An empty dataset with the grid's cell-centre coordinates and its description in attributes."""
    ds = xr.Dataset(coords=grid.coords)
    ds.attrs.update(grid.to_attrs())
    return ds


def grid_from_dataset(ds: xr.Dataset) -> Grid:
    return Grid.from_attrs(ds.attrs)


class InputFileError(ValueError):
    """An input file that is missing, not netCDF, or not the kind of vesiflow file expected."""


_GRID_ATTRS = ("grid_n", "grid_lower", "grid_upper")
#: the kinds of vesiflow file a command reads: who writes them, the variables a reader needs
#: (name -> its dimensions, or None for any) and the global attributes (what
#: :func:`check_input_file` asks of a file of that kind)
FILE_KINDS = {
    "initial shape": ("`vesiflow init` or the workflow (results/cases/<case>/init.nc)",
                      {"phi": ("x", "y", "z")}, _GRID_ATTRS),
    "run": ("`vesiflow run` or the workflow (results/cases/<case>/run.nc)",
            {"time": None, "phi": ("snapshot_time", "x", "y", "z"), "pressure": None}, _GRID_ATTRS),
    "case summary": ("`vesiflow reduce case` or the workflow (results/cases/<case>/summary.nc)",
                     {"time": None, "phi_final": None}, ("case", "family", "tau_target")),
    "sweep": ("`vesiflow reduce sweep` or the workflow (results/sweep.nc)",
              {"family": ("case",), "tau_final": ("case",), "phi_final": None}, ()),
}


def check_input_file(path: str | os.PathLike, kind: str) -> None:
    """Raise :class:`InputFileError` naming ``path`` unless it is a netCDF file of ``kind`` (a key of
    :data:`FILE_KINDS`): a missing file, a file that is not netCDF (xarray's backend error is
    replaced by what was expected) and a netCDF lacking the variables (with their dimensions) or
    the attributes of that kind."""
    made_by, variables, attrs = FILE_KINDS[kind]
    described = ", ".join(name + (f"({', '.join(dims)})" if dims else "") for name, dims in variables.items())
    expected = (f"a vesiflow {kind} file written by {made_by}: netCDF with variable(s) {described}"
                + (f" and attribute(s) {', '.join(attrs)}" if attrs else ""))
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{kind} file {path} does not exist; expected {expected}")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            missing = [repr(v) for v in variables if v not in ds.variables] + [repr(a) for a in attrs
                                                                                 if a not in ds.attrs]
            missing += [f"{v}({', '.join(dims)}) (it has {v}({', '.join(ds[v].dims)}))"
                        for v, dims in variables.items() if dims and v in ds.variables and ds[v].dims != dims]
    except (OSError, ValueError) as exc:  # netCDF4 raises OSError "NetCDF: Unknown file format"
        raise InputFileError(f"{path} is not a netCDF file ({type(exc).__name__}: {exc}); expected {expected}") from exc
    if missing:
        raise InputFileError(f"{path} is a netCDF file but not a vesiflow {kind} file: it lacks "
                             f"{', '.join(missing)}; expected {expected}")


def level_set_variable(phi: np.ndarray, dtype=np.float64) -> xr.Variable:
    return xr.Variable(("x", "y", "z"), np.asarray(phi, dtype=dtype),
                       {"long_name": "level set function (signed distance at t = 0), negative inside the vesicle",
                        "units": "1"})


def _umask() -> int:
    """The process's file-creation mask: from /proc where Linux shows it, else by setting it and
    setting it back (process-wide for an instant)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; when the block succeeds the file is synced to disk
    and renamed to ``path``, otherwise it is removed and ``path`` is left as it was. The file
    ends with mode 0666 & ~umask, as if created by ``open`` (``mkstemp`` makes it 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike, compress: bool = True) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file in the same directory, then rename).

    Floating 3D fields are zlib-compressed when ``compress``. Raises ``OSError`` with the path on
    failure; a previous file at ``path`` is left untouched.
    """
    encoding = {}
    if compress:
        for name, var in ds.data_vars.items():
            if var.ndim >= 3 and np.issubdtype(var.dtype, np.floating):
                encoding[name] = {"zlib": True, "complevel": 4}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    return Path(path)


@contextlib.contextmanager
def logged(path: str | os.PathLike, level: int = logging.INFO):
    """Send vesiflow's log records and warnings to ``path`` for the duration of the block.

    An exception raised inside the block is logged with its traceback, then re-raised, so a
    failed Snakemake job leaves the reason in its log file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, mode="w")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger("vesiflow")
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(level)
    warnings_logger = logging.getLogger("py.warnings")
    warnings_logger.addHandler(handler)
    logging.captureWarnings(True)
    try:
        yield root
    except BaseException:
        root.exception("failed")
        raise
    finally:
        logging.captureWarnings(False)
        warnings_logger.removeHandler(handler)
        root.removeHandler(handler)
        root.setLevel(old_level)
        handler.close()
