"""Reduce per-case files to one dataset over a ``case`` dimension (analysis layer: reads files only)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from vesiflow.analysis import energy_law, shape
from vesiflow.grid import Grid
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
    _energy_law(ds, out)
    for name in SERIES:
        if name in ds:
            out[name] = ds[name]
        else:
            long_name, units = VARIABLES[name]
            out[name] = ("time", np.full(ds.sizes["time"], np.nan), {"long_name": long_name, "units": units})
    out["stop_reason"] = ((), str(ds.attrs.get("stop_reason", "")), {
        "long_name": "why the run stopped (stationary, t_end: the time cap, max_steps, equilibrium, or a message "
                     "'pinch at step ...' or 'topology change at step ...')",
        "units": "1"})
    final = ds.isel(snapshot_time=-1).drop_vars("snapshot_time")
    out["tau_refined_final"] = ((), _refined_tau(final.phi.values, grid_of(ds)), {
        "long_name": f"reduced volume of the final shape: marching cubes on its quintic-spline interpolant "
                     f"{REFINE_FACTOR}x finer (vesiflow.numerics.mesh.refined_area_volume; the plain "
                     f"marching-cubes bias / {REFINE_FACTOR ** 2})", "units": "1"})
    out["phi_final"] = final.phi.astype(np.float32).assign_attrs(
        long_name="level set at the end of the run (membrane at phi = 0)", units="1")
    out["phi_midplane"] = _midplane(final.phi).assign_attrs(
        long_name="final level set on the mid-plane y = 0.5", units="1")
    out["pressure_midplane"] = _midplane(final.pressure).assign_attrs(
        long_name="final pressure on the mid-plane y = 0.5", units="1")
    out.attrs = dict(ds.attrs)
    out.attrs["title"] = f"vesiflow case summary {ds.attrs.get('case', '')}"
    return out


#: refinement of the final shape's marching cubes for the τ at which it is compared (tau_compared)
REFINE_FACTOR = 3


def _refined_tau(phi: np.ndarray, grid: Grid) -> float:
    from vesiflow.numerics import integrals, mesh

    s, v = mesh.refined_area_volume(np.asarray(phi, dtype=np.float64), grid, REFINE_FACTOR)
    return integrals.tau_from_area_volume(s, v) if s > 0 else float("nan")


def _energy_law(ds: xr.Dataset, out: xr.Dataset) -> None:
    """The energy law of the run after its transient (:mod:`vesiflow.analysis.energy_law`) as
    three scalars of ``out`` (NaN where the run file lacks a variable it reads)."""
    if all(name in ds for name in ("total_energy", "max_velocity")):
        law = energy_law.energy_law(ds)
        values = (law.checked, law.rises, law.max_rise)
    else:
        values = (np.nan, np.nan, np.nan)
    after = "after the transient (from the first peak of max abs(u); vesiflow.analysis.energy_law)"
    for name, value, long_name in zip(
            ("energy_law_records", "energy_rise_records", "energy_rise_max"), values,
            (f"records checked for the energy law {after}",
             f"records whose total energy rose {after}",
             f"largest rise of the total energy from one record to the next, relative, {after}; "
             f"issue 17 asks for at most {energy_law.RISE_TOL:g} (negative: it fell at every record; "
             "NaN: no record checked)")):
        out[name] = ((), float(value), {"long_name": long_name, "units": "1"})


def write_case_summary(run_path, path) -> None:
    write_netcdf(case_summary(run_path), path)


#: Largest difference between the regularised and the marching-cubes τ of a case that still
#: counts as resolved: 5× the marching-cubes chord bias at 32³ (≈ 2e-3, :mod:`vesiflow.numerics.mesh`);
#: the thin oblates of the default sweep exceed it (τ 0.65 at 32³: 0.689 against 0.653 at
#: t = 0, 2.3 cells across the rim, where the two delta bands overlap).
TAU_ESTIMATES_TOL = 0.01

#: the axisymmetric branch each family starts on (the prolate branch continues to dumbbells;
#: the paper's ellipsoid a = b > c is oblate); the comparison uses the relaxed shape's own class
REFERENCE_BRANCH = {"oblate": "oblate", "prolate": "prolate", "dumbbell": "prolate", "ellipsoid": "oblate",
                    "discocyte": "oblate", "stomatocyte": "stomatocyte"}
#: reference profile points per case stored in sweep.nc (for the meridian figure)
_PROFILE_POINTS = 257


def grid_of(ds: xr.Dataset) -> Grid:
    """The cell-centred grid of a dataset with coordinates x, y, z (first centre at lower + h/2)."""
    spacing = tuple(float(ds[c][1] - ds[c][0]) for c in "xyz")
    return Grid(tuple(ds.sizes[c] for c in "xyz"),
                lower=tuple(float(ds[a][0]) - 0.5 * h for a, h in zip("xyz", spacing)),
                upper=tuple(float(ds[a][-1]) + 0.5 * h for a, h in zip("xyz", spacing)))


def _case_shape(d: xr.Dataset, table) -> dict:
    """Class of the final shape, its reference energy and distance to the reference shape."""
    from vesiflow.model import reference

    grid = grid_of(d)
    phi = d.phi_final.values.astype(np.float64)
    cls = shape.classify(phi, grid)
    tau = np.nan
    for name in ("tau_refined_final", "tau_mesh_final", "tau_final"):    # the most accurate one the file has
        if name in d and np.isfinite(float(d[name])):
            tau = float(d[name])
            break
    out = {"shape_class": cls["shape_class"], "moment_parameter": cls["moment_parameter"],
           "axis": cls["axis"], "center": cls["center"], "tau": tau, "energy_reference": np.nan,
           "max_cells": np.nan, "rms_cells": np.nan, "shift": np.nan, "flip": False,
           "rho_ref": np.full(_PROFILE_POINTS, np.nan), "z_ref": np.full(_PROFILE_POINTS, np.nan)}
    branch = cls["shape_class"]
    if table is None or branch not in reference.BRANCHES or not np.isfinite(tau):
        return out
    try:
        out["energy_reference"] = float(reference.branch_energy(branch, tau, table=table))
        ref = reference.equilibrium_shape(branch, tau, table=table)
    except ValueError:          # outside the branch (beyond its end or fold)
        return out
    p = ref.profile(_PROFILE_POINTS)
    dist = shape.shape_distance(phi, grid, p["rho"], p["z"], cls["center"], cls["axis"])
    out.update(max_cells=dist["max_cells"], rms_cells=dist["rms_cells"], shift=dist["shift"], flip=dist["flip"],
               rho_ref=p["rho"] * dist["R0"], z_ref=p["z"] * dist["R0"])
    return out


def _crossing(tau_a, e_a, tau_b, e_b) -> float:
    """τ where the piecewise-linear e(τ) of two sets of cases meet in their common range (NaN: none)."""
    if len(tau_a) < 2 or len(tau_b) < 2:
        return np.nan
    ia, ib = np.argsort(tau_a), np.argsort(tau_b)
    lo, hi = max(tau_a[ia][0], tau_b[ib][0]), min(tau_a[ia][-1], tau_b[ib][-1])
    if not lo < hi:
        return np.nan
    t = np.linspace(lo, hi, 2001)
    diff = np.interp(t, tau_a[ia], e_a[ia]) - np.interp(t, tau_b[ib], e_b[ib])
    k = np.flatnonzero(np.sign(diff[:-1]) * np.sign(diff[1:]) < 0)
    if k.size == 0:
        return np.nan
    i = k[-1]
    return float(t[i] - diff[i] * (t[i + 1] - t[i]) / (diff[i + 1] - diff[i]))


def _with_time_axis(out: xr.Dataset, items: Sequence[xr.Dataset]) -> xr.Dataset:
    """Carry each run's account of its time axis (the ``time_*`` attributes of
    :func:`vesiflow.model.stepping.time_scale_attrs`) into per-case variables, and say on the
    common ``time`` coordinate whether it is physical time for every case."""
    axes = np.array([str(d.attrs.get("time_axis", "unknown: the run file has no time_axis attribute"))
                     for d in items], dtype=object)
    out["time_axis"] = ("case", axes, {
        "long_name": "whether the run's time is physical time: 'physical' (the shape mode relaxes within 5 % of "
                     "the explicit scheme's rate, by the slowdown of its stabiliser fitted to measured rates), or why not (vesiflow.model.stepping.time_scale_attrs)", "units": "1"})
    number = lambda key: np.array([float(d.attrs.get(key, np.nan)) for d in items])  # noqa: E731
    out["time_shape_mobility"] = ("case", number("time_shape_mobility"), {
        "long_name": "estimated factor on the shape mode's relaxation rate from the stabilised steps "
                     "(1: the explicit scheme's; vesiflow.model.stepping.shape_mobility)", "units": "1"})
    out["time_selective_slowdown"] = ("case", number("time_selective_slowdown"), {
        "long_name": "slowdown of the shape mode by the selective stabiliser (fitted to measured rates) at the run's median step "
                     "(1: none; NaN: another scheme; vesiflow.model.stepping.selective_slowdown)", "units": "1"})
    out["time_dt_shape_rate"] = ("case", number("time_dt_shape_rate"), {
        "long_name": "median step times the estimated shape-scale relaxation rate (a first-order step's error "
                     "on that rate is about half of it; see time_transport)", "units": "1"})
    words = np.array([str(d.attrs.get("time_transport", "unknown: the run file has no time_transport attribute"))
                      for d in items], dtype=object)
    out["time_transport"] = ("case", words, {
        "long_name": "time integrator of the transport of phi and r0 at the run's median step, and its error on "
                     "the shape's rate (vesiflow.model.stepping.time_scale_attrs)", "units": "1"})
    off = int(np.sum(axes != "physical"))
    comment = ("physical time for every case" if off == 0 else
               f"NOT physical time for {off} of {len(axes)} cases (see time_axis): their steps slow the "
               "transients, so times and rates read off this axis are not the model's; their end states are")
    out["time"].attrs["comment"] = comment
    return out


def sweep_dataset(summaries: Sequence[str | Path], n_times: int = 101, reference=None) -> xr.Dataset:
    """All cases on a ``case`` dimension (sorted by family, then target τ): coordinates
    ``family``, ``tau_target``; the scalars of :func:`case_summary`; the diagnostics of
    :data:`SERIES` interpolated onto a common ``time`` axis from 0 to the shortest run's end;
    the final φ of every case (float32) and the mid-plane slices; ``tau_estimates_gap`` and
    ``band_resolved`` (:data:`TAU_ESTIMATES_TOL`). All cases share one grid.

    ``shape_class`` (prolate, oblate, stomatocyte, other) is computed from each final φ
    (:func:`vesiflow.analysis.shape.classify`), not from the family. With ``reference`` (the table of
    :func:`vesiflow.model.reference.tabulate_branches`, or its path) it adds ``energy_reference``,
    the energy of the axisymmetric branch of that class at each case's final marching-cubes τ
    (the regularised τ where the run has no mesh estimate; NaN outside the branch or for
    ``other``), ``energy_excess`` = e_final / e_ref − 1, the distance of the zero set to the
    reference shape (``shape_distance_max``, ``shape_distance_rms``, in cells, after alignment:
    :func:`vesiflow.analysis.shape.shape_distance`) with the aligned reference meridian for the
    figures, and the τ where the simulated classes' energies cross beside the reference's."""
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
    # (concatenating the scalar strings keeps the first case's width: take them from the cases)
    reasons = np.array([str(d.stop_reason.values) for d in items], dtype=object)
    out["stop_reason"] = ("case", reasons, items[0].stop_reason.attrs)
    out["hit_time_cap"] = ("case", np.isin(reasons, ("t_end", "max_steps")).astype(np.int8), {
        "long_name": "the run ended at its time or step cap, not stationary (stop_reason t_end or max_steps)",
        "units": "1", "flag_values": np.array([0, 1], np.int8), "flag_meanings": "stopped_otherwise hit_cap"})
    out = _with_time_axis(out, items)
    gap = np.maximum(np.abs(out.tau_initial.values - out.tau_mesh_initial.values),
                     np.abs(out.tau_final.values - out.tau_mesh_final.values))
    out["tau_estimates_gap"] = ("case", gap, {
        "long_name": "largest difference, at t = 0 and at the end, between the regularised and the "
                     "marching-cubes reduced volume (NaN: no mesh estimate in the run files)", "units": "1"})
    out["band_resolved"] = ("case", ~(gap > TAU_ESTIMATES_TOL), {
        "long_name": f"the two reduced-volume estimates agree within {TAU_ESTIMATES_TOL:g} (else the "
                     "delta band overlaps itself at a thin part or the level set is distorted, and the "
                     "case's e and tau are not reliable)", "units": "1"})
    table = None
    if reference is not None:
        table = reference if isinstance(reference, xr.Dataset) else xr.load_dataset(reference)
    cols = [_case_shape(d, table) for d in items]
    col = lambda k: np.array([c[k] for c in cols])  # noqa: E731
    out["shape_class"] = ("case", np.array([c["shape_class"] for c in cols], dtype=object), {
        "long_name": "class of the final shape from its level set (moments of inertia and the concavity at the "
                     "poles of its axis; vesiflow.analysis.shape.classify): " + ", ".join(shape.CLASSES),
        "units": "1"})
    out["moment_parameter"] = ("case", col("moment_parameter"), {
        "long_name": "(l2 - l1)/(l3 - l1) of the eigenvalues l1 <= l2 <= l3 of the covariance of the enclosed "
                     "region (0: elongated along its axis, 1: flattened)", "units": "1"})
    out["shape_axis"] = (("case", "component"), np.stack(col("axis")), {
        "long_name": "symmetry axis of the final shape (unit vector; the eigenvector whose eigenvalue stands apart)",
        "units": "1"})
    out["shape_center"] = (("case", "component"), np.stack(col("center")), {
        "long_name": "centroid of the region enclosed by the final shape", "units": "1"})
    out = out.assign_coords(component=("component", ["x", "y", "z"], {"long_name": "vector component",
                                                                        "units": "1"}))
    out["tau_compared"] = ("case", col("tau"), {
        "long_name": "reduced volume at which the case is compared with the reference (tau_refined_final, else "
                     "the final marching-cubes tau, else the regularised one)", "units": "1"})
    if table is not None:
        e_ref = col("energy_reference")
        out["energy_reference"] = ("case", e_ref, {
            "long_name": "reduced bending energy of the axisymmetric minimiser (SBL 1991) on the branch of the "
                         "final shape's class at tau_compared", "units": "1"})
        out["energy_excess"] = ("case", out.energy_final.values / e_ref - 1.0, {
            "long_name": "relative excess of the relaxed energy over the axisymmetric branch of its class", "units": "1"})
        out["shape_distance_max"] = ("case", col("max_cells"), {
            "long_name": "largest distance of the final zero set (marching-cubes vertices) to the axisymmetric "
                         "reference shape of its class at tau_compared, after alignment (centroid, axis, shift)",
            "units": "grid cells"})
        out["shape_distance_rms"] = ("case", col("rms_cells"), {
            "long_name": "root-mean-square distance of the final zero set to the aligned axisymmetric reference shape",
            "units": "grid cells"})
        out["shape_shift"] = ("case", col("shift"), {
            "long_name": "shift along the (possibly reversed) axis of the best alignment", "units": "1"})
        out["shape_flip"] = ("case", col("flip").astype(np.int8), {
            "long_name": "the axis is reversed in the best alignment", "units": "1",
            "flag_values": np.array([0, 1], np.int8), "flag_meanings": "kept reversed"})
        out["reference_rho"] = (("case", "profile_point"), np.stack(col("rho_ref")), {
            "long_name": "aligned reference meridian: distance from the axis (box units)", "units": "1"})
        out["reference_z"] = (("case", "profile_point"), np.stack(col("z_ref")), {
            "long_name": "aligned reference meridian: coordinate along the axis (box units)", "units": "1"})
        resolved = out.band_resolved.values.astype(bool)
        cls = out.shape_class.values
        pairs = (("prolate", "oblate"), ("oblate", "stomatocyte"))
        from vesiflow.model.reference import crossing

        sim, ref = [], []
        for a, b in pairs:
            ia, ib = resolved & (cls == a), resolved & (cls == b)
            sim.append(_crossing(col("tau")[ia], out.energy_final.values[ia], col("tau")[ib],
                                 out.energy_final.values[ib]))
            in_table = {a, b} <= {str(v) for v in table.branch.values}
            try:
                ref.append(crossing(a, b, table, refine=False) if in_table else np.nan)
            except ValueError:      # the branches do not cross within the table
                ref.append(np.nan)
        out = out.assign_coords(crossing=("crossing", [f"{a}/{b}" for a, b in pairs],
                                          {"long_name": "pair of branches", "units": "1"}))
        out["tau_crossing"] = ("crossing", np.array(sim), {
            "long_name": "reduced volume where the relaxed energies of two classes cross (piecewise-linear in tau "
                         "over the resolved cases; NaN: their tau ranges do not overlap or they do not cross)",
            "units": "1"})
        out["tau_crossing_reference"] = ("crossing", np.array(ref), {
            "long_name": "reduced volume where the axisymmetric branches cross", "units": "1"})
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
