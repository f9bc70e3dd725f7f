"""Reduce per-case files to one dataset over a ``case`` dimension (analysis layer: reads files only)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from vesiflow.io import provenance, write_netcdf

__all__ = ["shapes_table", "write_shapes_table"]

_SCALARS = ("tau_exact", "tau_discrete", "area_exact", "area_discrete", "volume_exact", "volume_discrete",
            "energy", "thinnest_cells")


def shapes_table(paths: Sequence[str | Path]) -> xr.Dataset:
    """Table of initial shapes: the scalar diagnostics of each ``init.nc`` on a ``case`` dimension,
    with coordinates ``family`` and ``tau_target``, sorted by family then τ, and the mid-plane
    cross-section ``phi_midplane`` (case, x, z). All cases must share one grid."""
    rows = []
    for path in paths:
        with xr.open_dataset(path) as ds:
            ny = ds.sizes["y"]
            mid = ds.phi.isel(y=[(ny - 1) // 2, ny // 2]).mean("y")  # the plane y = box centre
            rows.append((ds.attrs["case"], ds.attrs["family"], float(ds.attrs["tau_target"]),
                         {name: (float(ds[name]), dict(ds[name].attrs)) for name in _SCALARS},
                         mid.astype(np.float32).load(), ds.x.load(), ds.z.load()))
    if not rows:
        raise ValueError("shapes_table needs at least one init.nc file")
    rows.sort(key=lambda r: (r[1], r[2]))
    out = xr.Dataset(coords={
        "case": ("case", [r[0] for r in rows], {"long_name": "sweep case id", "units": "1"}),
        "family": ("case", [r[1] for r in rows], {"long_name": "shape family", "units": "1"}),
        "tau_target": ("case", np.array([r[2] for r in rows]),
                       {"long_name": "target reduced volume of the family member (eq 28)", "units": "1"}),
    })
    for name in _SCALARS:
        out[name] = ("case", np.array([r[3][name][0] for r in rows]), rows[0][3][name][1])
    out["phi_midplane"] = xr.concat([r[4] for r in rows], dim="case").transpose("case", "x", "z")
    out["phi_midplane"].attrs = {"long_name": "level set on the mid-plane y = 0.5 (x-z cross-section)", "units": "1"}
    out = out.assign_coords(x=rows[0][5], z=rows[0][6])
    out.attrs.update(provenance({"inputs": [str(p) for p in paths]}))
    out.attrs["title"] = "vesiflow initial shapes of the sweep"
    return out


def write_shapes_table(paths: Sequence[str | Path], path: str | Path) -> None:
    write_netcdf(shapes_table(paths), path)
