"""Reduce per-case files to one dataset over a ``case`` dimension (analysis layer: reads files only)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from vesiflow.runs.variables import VARIABLES
from vesiflow.runs.io import provenance, write_netcdf

__all__ = ["shapes_table", "write_shapes_table", "case_summary", "write_case_summary", "sweep_dataset", "write_sweep"]

_SCALARS = ("tau_exact", "tau_discrete", "area_exact", "area_discrete", "volume_exact", "volume_discrete",
            "energy", "thinnest_cells", "curvature_cells")


def shapes_table(paths: Sequence[str | Path]) -> xr.Dataset:
    """Table of initial shapes: the scalar diagnostics of each ``init.nc`` on a ``case`` dimension,
    with coordinates ``family`` and ``tau_target``, sorted by family then τ, and the mid-plane
    cross-section ``phi_midplane`` (case, x, z). All cases must share one grid."""
    rows = []
    for path in paths:
        with xr.open_dataset(path) as ds:
            ny = ds.sizes["y"]
            mid = ds.phi.isel(y=[(ny - 1) // 2, ny // 2]).mean("y")  # the plane y = box centre
            # (an init.nc of an older version lacks curvature_cells: NaN)
            rows.append((ds.attrs["case"], ds.attrs["family"], float(ds.attrs["tau_target"]),
                         {name: (float(ds[name]), dict(ds[name].attrs)) if name in ds else
                          (np.nan, {"long_name": name.replace("_", " "), "units": "1"}) for name in _SCALARS},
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


# ----------------------------------------------------------------------------- runs
_FINAL = {
    "tau_initial": ("reduced_volume", 0, "reduced volume at t = 0 (eq 28)"),
    "tau_final": ("reduced_volume", -1, "reduced volume at the end of the run (eq 28)"),
    "energy_initial": ("energy", 0, "reduced bending energy e at t = 0"),
    "energy_final": ("energy", -1, "reduced bending energy e at the end of the run"),
    "area_drift_final": ("area_drift", -1, "relative area change over the run"),
    "volume_drift_final": ("volume_drift", -1, "relative volume change over the run"),
    "tau_mesh_initial": ("reduced_volume_mesh", 0, "reduced volume of the marching-cubes surface at t = 0"),
    "tau_mesh_final": ("reduced_volume_mesh", -1, "reduced volume of the marching-cubes surface at the end"),
    "area_drift_mesh_final": ("area_drift_mesh", -1, "relative change of the marching-cubes area over the run"),
    "volume_drift_mesh_final": ("volume_drift_mesh", -1,
                                "relative change of the marching-cubes volume over the run"),
    "t_final": ("time", -1, "time reached"),
    "thickness_cells_initial": ("min_thickness_cells", 0, "cells across the thinnest part of the vesicle at t = 0"),
    "thickness_cells_final": ("min_thickness_cells", -1, "cells across the thinnest part of the vesicle at the end"),
}
#: diagnostics carried to the sweep on a common time axis
SERIES = ("energy", "reduced_volume", "area_drift", "volume_drift", "kinetic_energy", "total_energy",
          "min_thickness_cells", "reduced_volume_mesh")


def _midplane(da: xr.DataArray) -> xr.DataArray:
    ny = da.sizes["y"]
    return da.isel(y=[(ny - 1) // 2, ny // 2]).mean("y")


def case_summary(run: str | Path | xr.Dataset) -> xr.Dataset:
    """One case reduced: final/initial scalars, the diagnostics on ``time``, the final φ
    (float32) and the mid-plane (y = 0.5) slices of the final φ and pressure."""
    ds = run if isinstance(run, xr.Dataset) else xr.load_dataset(run)
    out = xr.Dataset(coords={"x": ds.x, "y": ds.y, "z": ds.z, "time": ds.time})
    # (a diagnostic that a run file of an older version lacks is NaN)
    for name, (src, idx, long_name) in _FINAL.items():
        value = ds.time.values[idx] if src == "time" else ds[src].values[idx] if src in ds else np.nan
        out[name] = ((), float(value), {"long_name": long_name, "units": "1"})
    for name in SERIES:
        if name in ds:
            out[name] = ds[name]
        else:
            long_name, units = VARIABLES[name]
            out[name] = ("time", np.full(ds.sizes["time"], np.nan), {"long_name": long_name, "units": units})
    out["stop_reason"] = ((), str(ds.attrs.get("stop_reason", "")), {
        "long_name": "why the run stopped (t_end, max_steps, equilibrium, or a message 'pinch at step ...' or 'topology change at step ...')",
        "units": "1"})
    final = ds.isel(snapshot_time=-1).drop_vars("snapshot_time")
    out["phi_final"] = final.phi.astype(np.float32).assign_attrs(
        long_name="level set at the end of the run (membrane at phi = 0)", units="1")
    out["phi_midplane"] = _midplane(final.phi).assign_attrs(
        long_name="final level set on the mid-plane y = 0.5", units="1")
    out["pressure_midplane"] = _midplane(final.pressure).assign_attrs(
        long_name="final pressure on the mid-plane y = 0.5", units="1")
    out.attrs = dict(ds.attrs)
    out.attrs["title"] = f"vesiflow case summary {ds.attrs.get('case', '')}"
    return out


def write_case_summary(run_path, path) -> None:
    write_netcdf(case_summary(run_path), path)


#: Largest difference between the regularised and the marching-cubes τ of a case that still
#: counts as resolved: 5× the marching-cubes chord bias at 32³ (≈ 2e-3, :mod:`vesiflow.numerics.mesh`);
#: the thin oblates of the default sweep exceed it (τ 0.65 at 32³: 0.689 against 0.653 at
#: t = 0, 2.3 cells across the rim, where the two delta bands overlap).
TAU_ESTIMATES_TOL = 0.01

#: the axisymmetric branch each family is compared with (the prolate branch continues to dumbbells)
#: (explicit shapes: the paper's ellipsoid a = b > c is oblate)
REFERENCE_BRANCH = {"oblate": "oblate", "prolate": "prolate", "dumbbell": "prolate", "ellipsoid": "oblate"}


def sweep_dataset(summaries: Sequence[str | Path], n_times: int = 101, reference=None) -> xr.Dataset:
    """All cases on a ``case`` dimension (sorted by family, then target τ): coordinates
    ``family``, ``tau_target``; the scalars of :func:`case_summary`; the diagnostics of
    :data:`SERIES` interpolated onto a common ``time`` axis from 0 to the shortest run's end;
    the final φ of every case (float32) and the mid-plane slices; ``tau_estimates_gap`` and
    ``band_resolved`` (:data:`TAU_ESTIMATES_TOL`). All cases share one grid.

    With ``reference`` (the table of :func:`vesiflow.model.reference.tabulate_branches`, or its path)
    it adds ``energy_reference``, the axisymmetric branch energy (:data:`REFERENCE_BRANCH`) at
    each case's final τ (NaN outside the branch), and ``energy_excess`` = e_final / e_ref − 1."""
    items = []
    for path in summaries:
        with xr.open_dataset(path) as ds:
            items.append(ds.load())
    if not items:
        raise ValueError("sweep_dataset needs at least one case summary")
    items.sort(key=lambda d: (d.attrs.get("family", ""), float(d.attrs.get("tau_target", 0.0))))
    t_common = np.linspace(0.0, min(float(d.time.values[-1]) for d in items), n_times)
    rows = []
    for d in items:
        row = d.drop_dims("time")
        for name in SERIES:
            row[name] = ("time", np.interp(t_common, d.time.values, d[name].values), d[name].attrs)
        rows.append(row.expand_dims(case=[d.attrs["case"]]))
    out = xr.concat(rows, dim="case", combine_attrs="override")
    out.attrs = {}
    out = out.assign_coords(
        time=("time", t_common, {"long_name": "dimensionless time (common axis of the sweep)", "units": "1"}),
        case=("case", out.case.values, {"long_name": "sweep case id", "units": "1"}),
        family=("case", [d.attrs["family"] for d in items], {"long_name": "shape family", "units": "1"}),
        tau_target=("case", np.array([float(d.attrs["tau_target"]) for d in items]),
                    {"long_name": "target reduced volume of the initial shape (eq 28)", "units": "1"}),
    )
    gap = np.maximum(np.abs(out.tau_initial.values - out.tau_mesh_initial.values),
                     np.abs(out.tau_final.values - out.tau_mesh_final.values))
    out["tau_estimates_gap"] = ("case", gap, {
        "long_name": "largest difference, at t = 0 and at the end, between the regularised and the "
                     "marching-cubes reduced volume (NaN: no mesh estimate in the run files)", "units": "1"})
    out["band_resolved"] = ("case", ~(gap > TAU_ESTIMATES_TOL), {
        "long_name": f"the two reduced-volume estimates agree within {TAU_ESTIMATES_TOL:g} (else the "
                     "delta band overlaps itself at a thin part or the level set is distorted, and the "
                     "case's e and tau are not reliable)", "units": "1"})
    if reference is not None:
        from vesiflow.model.reference import branch_energy

        table = reference if isinstance(reference, xr.Dataset) else xr.load_dataset(reference)
        e_ref = np.array([float(branch_energy(REFERENCE_BRANCH[f], t, table=table))
                          if table.tau.min() <= t <= table.tau.max() else np.nan
                          for f, t in zip(out.family.values, out.tau_final.values)])
        out["energy_reference"] = ("case", e_ref, {
            "long_name": "reduced bending energy of the axisymmetric minimiser (SBL 1991 branch of the family) "
                         "at the final reduced volume", "units": "1"})
        out["energy_excess"] = ("case", out.energy_final.values / e_ref - 1.0, {
            "long_name": "relative excess of the relaxed energy over the axisymmetric branch", "units": "1"})
        out["branch_energy"] = (("branch", "tau_reference"), table.energy.values, {
            "long_name": "reduced bending energy of the axisymmetric branches (Seifert, Berndl & Lipowsky 1991)",
            "units": "1"})
        out = out.assign_coords(
            branch=("branch", [str(b) for b in table.branch.values], {"long_name": "axisymmetric branch", "units": "1"}),
            tau_reference=("tau_reference", table.tau.values, {"long_name": "reduced volume of the branch table",
                                                               "units": "1"}))
    out.attrs.update(provenance({"cases": [str(p) for p in summaries],
                                 "params": items[0].attrs.get("config", "")}))
    out.attrs["title"] = "vesiflow sweep"
    return out


def write_sweep(summaries: Sequence[str | Path], path, reference=None) -> None:
    write_netcdf(sweep_dataset(summaries, reference=reference), path)
