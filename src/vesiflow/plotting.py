"""Figures from datasets only (analysis layer: never imports the solver)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

__all__ = ["initial_shapes_figure"]

_MARKERS = {"oblate": "o", "prolate": "s", "dumbbell": "^"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def initial_shapes_figure(table: str | Path | xr.Dataset, path: str | Path) -> Path:
    """Reduced bending energy against reduced volume of the initial shapes, and their x–z
    cross-sections (zero level set), from the dataset of :func:`vesiflow.sweep.shapes_table`."""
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
            a.set_title(f"{fam} τ={float(c.tau_discrete):.3f}", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
