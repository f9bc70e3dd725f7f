"""Figures from datasets only (analysis layer: never imports the solver)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from vesiflow.analysis.sweep import grid_of
from vesiflow.numerics import mesh

__all__ = ["initial_shapes_figure", "phase_diagram", "shape_gallery", "time_series", "cross_sections", "meridians",
           "PAPER_TIMES", "case_snapshots"]

_MARKERS = {"oblate": "o", "prolate": "s", "dumbbell": "^", "discocyte": "D", "stomatocyte": "v"}
_CLASS_COLORS = {"prolate": "tab:blue", "oblate": "tab:orange", "stomatocyte": "tab:green", "other": "0.4"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def initial_shapes_figure(table: str | Path | xr.Dataset, path: str | Path) -> Path:
    """Reduced bending energy against reduced volume of the initial shapes, and their x–z
    cross-sections (zero level set), from the dataset of :func:`vesiflow.analysis.sweep.shapes_table`."""
    plt = _pyplot()
    ds = table if isinstance(table, xr.Dataset) else xr.load_dataset(table)
    families = list(dict.fromkeys(ds.family.values.tolist()))
    ncols = max(int((ds.family == f).sum()) for f in families)
    fig = plt.figure(figsize=(3 + 1.6 * ncols, 2.2 + 1.6 * len(families)), constrained_layout=True)
    grid = fig.add_gridspec(len(families), ncols + 2)
    ax = fig.add_subplot(grid[:, :2])
    for fam in families:
        sel = ds.where(ds.family == fam, drop=True)
        ax.plot(sel.tau_discrete, sel.energy, _MARKERS.get(fam, "x"), label=fam)
    ax.set_xlabel(r"reduced volume $\tau$ (eq 28)")
    ax.set_ylabel(r"reduced bending energy $e=\int H^2\,dS/16\pi$")
    ax.legend()
    ax.set_title("initial shapes")
    for row, fam in enumerate(families):
        sel = ds.where(ds.family == fam, drop=True)
        for col in range(sel.sizes["case"]):
            c = sel.isel(case=col)
            a = fig.add_subplot(grid[row, 2 + col])
            a.contour(ds.x, ds.z, c.phi_midplane.T, levels=[0.0], colors="k")
            a.contourf(ds.x, ds.z, c.phi_midplane.T, levels=np.linspace(-0.3, 0.0, 7), cmap="Blues_r")
            a.set_aspect("equal")
            a.set_xticks([])
            a.set_yticks([])
            curv = float(c.curvature_cells) if "curvature_cells" in c else float("nan")
            a.set_title(f"{fam} τ={float(c.tau_discrete):.3f}\n{float(c.thinnest_cells):.1f} cells thick, "
                        f"radius {curv:.1f}", fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _load(ds) -> xr.Dataset:
    return ds if isinstance(ds, xr.Dataset) else xr.load_dataset(ds)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _by_tau(ds) -> tuple[np.ndarray, int, int]:
    """Case order by final τ and a grid of panels (at most 5 columns) for them."""
    order = np.argsort(ds.tau_final.values)
    ncols = min(len(order), 5)
    return order, int(np.ceil(len(order) / ncols)), ncols


def phase_diagram(sweep, path) -> Path:
    """Final reduced bending energy against final reduced volume (``tau_compared`` where the
    sweep has it), one marker per family coloured by the final shape's class (``shape_class``);
    the initial states as small open markers; the axisymmetric reference branches
    (``branch_energy``) as lines, coloured alike; runs that hit their time cap (``hit_time_cap``,
    when some run of the sweep stopped otherwise) ringed in red; the simulated crossings
    (``tau_crossing``, dashed) beside the reference ones (``tau_crossing_reference``, dotted);
    cases whose ``band_resolved`` is false as grey crosses (their e and τ are not reliable)."""
    plt = _pyplot()
    ds = _load(sweep)
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    if "branch_energy" in ds:
        for br in ds.branch.values:
            ax.plot(ds.tau_reference, ds.branch_energy.sel(branch=br), "-", lw=1,
                    color=_CLASS_COLORS.get(str(br)), label=f"{br} (axisymmetric)")
    resolved = ds.band_resolved.values.astype(bool) if "band_resolved" in ds else np.ones(ds.sizes["case"], bool)
    classes = ds.shape_class.values.astype(str) if "shape_class" in ds else np.full(ds.sizes["case"], "other")
    tau = ds.tau_compared if "tau_compared" in ds else ds.tau_final
    for fam in dict.fromkeys(ds.family.values.tolist()):
        for cls in dict.fromkeys(classes.tolist()):
            idx = np.flatnonzero((ds.family.values == fam) & resolved & (classes == cls))
            if idx.size == 0:
                continue
            m, col = _MARKERS.get(fam, "x"), _CLASS_COLORS.get(cls, "k")
            ax.plot(tau.values[idx], ds.energy_final.values[idx], m, color=col, label=f"{fam} → {cls}")
            ax.plot(ds.tau_initial.values[idx], ds.energy_initial.values[idx], m, mfc="none", ms=4,
                    color=col, alpha=0.5)
    if "hit_time_cap" in ds and not ds.hit_time_cap.values.all():
        cap = np.flatnonzero(ds.hit_time_cap.values.astype(bool) & resolved)
        if cap.size:
            ax.plot(tau.values[cap], ds.energy_final.values[cap], "o", ms=12, mfc="none", mec="red",
                    label="hit the time cap (not stationary)")
    if "tau_crossing" in ds:
        for k, pair in enumerate(ds.crossing.values):
            lines = [(float(ds[var].values[k]), style, what) for var, style, what in
                     (("tau_crossing_reference", ":", "reference"), ("tau_crossing", "--", "simulated"))]
            lines = sorted((line for line in lines if np.isfinite(line[0])), key=lambda line: line[0])
            for j, (t, style, what) in enumerate(lines):
                ax.axvline(t, ls=style, color="0.3", lw=1)
                # the two labels of a pair lie on either side of their lines (the lines are often
                # a few thousandths apart): the smaller τ's to the left, the larger's to the right
                ax.annotate(f"{pair} {what} {t:.3f}", (t, 0.98), xycoords=("data", "axes fraction"),
                            rotation=90, va="top", ha="right" if j == 0 and len(lines) > 1 else "left",
                            fontsize=6)
    if not resolved.all():
        bad = ds.isel(case=np.flatnonzero(~resolved))
        ax.plot(bad.tau_final, bad.energy_final, "x", color="0.5",
                label="under-resolved (regularised and mesh τ differ by > 0.01)")
    ax.set_xlabel(r"reduced volume $\tau$ (eq 28; refined marching cubes)")
    ax.set_ylabel(r"reduced bending energy $e=\int H^2\,dS/16\pi$")
    ax.legend(fontsize=7)
    ax.set_title("phase diagram (open: initial shapes)")
    return _save(fig, path)


def shape_gallery(sweep, path) -> Path:
    """3D iso-surfaces φ = 0 of the final shapes (marching cubes), ordered by final τ."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = _pyplot()
    ds = _load(sweep)
    order, nrows, ncols = _by_tau(ds)
    fig = plt.figure(figsize=(2.6 * ncols, 2.8 * nrows), constrained_layout=True)
    grid = grid_of(ds)
    for k, i in enumerate(order):
        c = ds.isel(case=int(i))
        ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
        phi = c.phi_final.values.astype(np.float64)
        if phi.min() < 0 < phi.max():
            verts, faces = mesh.zero_level_mesh(phi, grid)
            ax.add_collection3d(Poly3DCollection(verts[faces], facecolors="tab:red", linewidths=0, alpha=0.9,
                                                 shade=True))
        ax.set_xlim(grid.lower[0], grid.upper[0]), ax.set_ylim(grid.lower[1], grid.upper[1])
        ax.set_zlim(grid.lower[2], grid.upper[2])
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
        ax.set_title(f"{c.family.item()} τ={float(c.tau_final):.3f}\ne={float(c.energy_final):.3f}", fontsize=8)
    return _save(fig, path)


def time_series(sweep, path) -> Path:
    """Reduced bending energy, area drift and volume drift against time for every case. Where
    the sweep's ``time_axis`` says a case's time is not physical (stabilised steps slow its
    transients), the axis label and the title say so."""
    plt = _pyplot()
    ds = _load(sweep)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    off = int(np.sum(ds.time_axis.values.astype(str) != "physical")) if "time_axis" in ds else 0
    xlabel = "time" if off == 0 else "time (not physical: stabilised steps)"
    for name, ax in zip(("energy", "area_drift", "volume_drift"), axes):
        for i in range(ds.sizes["case"]):
            c = ds.isel(case=i)
            ax.plot(ds.time, c[name], lw=1, label=c.case.item())
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ds[name].attrs.get("long_name", name), fontsize=8)
    axes[0].legend(fontsize=6, ncol=2)
    if off:
        fig.suptitle(f"time is not physical for {off} of {ds.sizes['case']} cases: the stabilised steps slow "
                     "their transients (time_axis in sweep.nc); end states are the model's", fontsize=9)
    return _save(fig, path)


def cross_sections(sweep, path) -> Path:
    """Mid-plane (y = 0.5) slices of the final pressure with the membrane (φ = 0) on top, as in
    the paper's figures."""
    plt = _pyplot()
    ds = _load(sweep)
    order, nrows, ncols = _by_tau(ds)
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.6 * ncols, 2.6 * nrows), squeeze=False,
                             constrained_layout=True)
    for ax in axes.flat:
        ax.set_axis_off()
    for k, i in enumerate(order):
        c = ds.isel(case=int(i))
        ax = axes.flat[k]
        p = c.pressure_midplane.values
        vmax = float(np.abs(p).max()) or 1.0
        ax.pcolormesh(ds.x, ds.z, p.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="auto")
        ax.contour(ds.x, ds.z, c.phi_midplane.values.T, levels=[0.0], colors="k", linewidths=1)
        ax.set_aspect("equal")
        ax.set_title(f"{c.family.item()} τ={float(c.tau_final):.3f}", fontsize=8)
    return _save(fig, path)


def meridians(sweep, path, per_branch: int = 4) -> Path:
    """The relaxed meridian section (marching-cubes vertices of φ = 0 in the aligned frame of
    :func:`vesiflow.analysis.shape.shape_distance`, as (±ρ, z)) over the reference profile of its
    class (``reference_rho``, ``reference_z``), for up to ``per_branch`` cases of each class
    spread over τ; the panel title gives τ and the shape distance in cells."""
    from vesiflow.analysis.shape import meridian_points

    plt = _pyplot()
    ds = _load(sweep)
    picks = []
    if "reference_rho" in ds:
        for cls in ("prolate", "oblate", "stomatocyte"):
            idx = np.flatnonzero((ds.shape_class.values.astype(str) == cls)
                                 & np.isfinite(ds.shape_distance_rms.values))
            idx = idx[np.argsort(ds.tau_compared.values[idx])]
            if idx.size > per_branch:
                idx = idx[np.unique(np.linspace(0, idx.size - 1, per_branch).round().astype(int))]
            picks += [(cls, int(i)) for i in idx]
    ncols = max(1, min(len(picks), 4))
    nrows = max(1, int(np.ceil(len(picks) / ncols)))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3 * ncols, 3 * nrows), squeeze=False, constrained_layout=True)
    for ax in axes.flat:
        ax.set_axis_off()
    if not picks:
        axes.flat[0].text(0.5, 0.5, "no case with a reference shape", ha="center", va="center")
    grid = grid_of(ds) if picks else None
    for ax, (cls, i) in zip(axes.flat, picks):
        c = ds.isel(case=i)
        ax.set_axis_on()
        rho, z = meridian_points(c.phi_final.values, grid, c.shape_center.values, c.shape_axis.values,
                                 float(c.shape_shift), bool(c.shape_flip))
        h = grid.dx
        ax.plot(np.concatenate([rho, -rho]) / h, np.concatenate([z, z]) / h, ".", ms=1, color="0.5",
                label="relaxed (3D zero set)")
        r, zr = c.reference_rho.values, c.reference_z.values
        ax.plot(np.concatenate([r, -r[::-1]]) / h, np.concatenate([zr, zr[::-1]]) / h, "-",
                color=_CLASS_COLORS[cls], lw=1.2, label=f"{cls} reference")
        ax.set_aspect("equal")
        ax.set_xlabel("ρ (cells)", fontsize=7)
        ax.set_ylabel("z (cells)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_title(f"{c.case.item()}\nτ={float(c.tau_compared):.3f} d_max={float(c.shape_distance_max):.2f} "
                     f"rms={float(c.shape_distance_rms):.2f} cells", fontsize=7)
    if picks:
        axes.flat[0].legend(fontsize=6, loc="lower left")
    return _save(fig, path)


#: The times of the paper's Figs 1-2 (section 3.2) for its two cases, by case-name prefix.
PAPER_TIMES = {"paper-ellipsoid": (0.0, 0.5, 1.0, 1.5, 2.0, 4.5), "paper-dumbbell": (0.0, 0.05, 0.1, 0.15, 0.2, 2.0)}


def case_snapshots(run, path, times=None) -> Path:
    """One case as in the paper's Figs 1-2: the mid-plane (y = 0.5) pressure with the zero level
    set on top, at the snapshots nearest to ``times`` (default: :data:`PAPER_TIMES` for the paper's
    cases by name, else up to six snapshots spread over the run); each panel names the snapshot's
    own time, so a time the run did not record shows as the nearest one it did."""
    plt = _pyplot()
    ds = _load(run)
    snap = ds.snapshot_time.values
    if times is None:
        name = str(ds.attrs.get("case", ""))
        times = next((v for k, v in PAPER_TIMES.items() if name.startswith(k)), None)
    if times is None:
        idx = np.unique(np.linspace(0, snap.size - 1, min(6, snap.size)).round().astype(int))
    else:
        idx = [int(np.argmin(np.abs(snap - t))) for t in times]
    fig, axes = plt.subplots(1, len(idx), figsize=(2.6 * len(idx), 2.9), squeeze=False, constrained_layout=True)
    ny = ds.sizes["y"]
    for ax, (k, i) in zip(axes.flat, enumerate(idx)):
        sl = ds.isel(snapshot_time=i, y=[(ny - 1) // 2, ny // 2]).mean("y")
        p = sl.pressure.values
        vmax = float(np.abs(p).max()) or 1.0
        ax.pcolormesh(ds.x, ds.z, p.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="auto")
        ax.contour(ds.x, ds.z, sl.phi.values.T, levels=[0.0], colors="k", linewidths=1)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        want = "" if times is None else f" (asked {times[k]:g})"
        ax.set_title(f"t = {float(snap[i]):.3g}{want}\n|p| ≤ {vmax:.3g}", fontsize=7)
    fig.suptitle(f"{ds.attrs.get('case', '')}: mid-plane pressure and the membrane", fontsize=8)
    return _save(fig, path)


#: The sweep's figures by name (``results/figures/<name>.png``), each drawn from ``sweep.nc`` alone.
FIGURES = {
    "phase_diagram": phase_diagram,
    "shape_gallery": shape_gallery,
    "time_series": time_series,
    "cross_sections": cross_sections,
    "meridians": meridians,
}
