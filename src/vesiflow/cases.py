"""Sweep cases: a family, a target reduced volume τ and a grid, with a stable readable id.

``cases_from_config(config)`` expands the workflow configuration (validated against
``workflow/schemas/config.schema.yaml``) into :class:`CaseSpec` objects; ``initial_shape_dataset``
builds the initial level set of a case as a self-describing xarray Dataset (``init.nc``).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Mapping

import xarray as xr

from vesiflow import integrals, shapes
from vesiflow.grid import Grid
from vesiflow.io import grid_dataset, grid_from_dataset, level_set_variable, provenance, write_netcdf

__all__ = ["CaseSpec", "cases_from_config", "initial_shape_dataset", "write_initial_shape", "run_case"]

log = logging.getLogger(__name__)

#: Shape families a sweep can use (see :func:`vesiflow.shapes.family`).
FAMILIES = ("oblate", "prolate", "dumbbell")


@dataclass(frozen=True)
class CaseSpec:
    """One case of the sweep: shape ``family`` at target reduced volume ``tau`` on an ``n``³ grid."""

    family: str
    tau: float
    n: int
    equivalent_radius: float = shapes.DEFAULT_R0

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"family must be one of {FAMILIES}, got {self.family!r}")
        object.__setattr__(self, "tau", float(self.tau))
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "equivalent_radius", float(self.equivalent_radius))

    @property
    def id(self) -> str:
        """Stable, readable case id, e.g. ``oblate-tau0.650-n32``."""
        return f"{self.family}-tau{self.tau:.3f}-n{self.n}"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> "CaseSpec":
        return cls(**{k: d[k] for k in ("family", "tau", "n", "equivalent_radius") if k in d})

    def grid(self) -> Grid:
        return Grid(self.n)


def cases_from_config(config: Mapping) -> list[CaseSpec]:
    """The sweep's cases: each family with each of its target τ values, on the configured grid."""
    n = config["grid"]["n"]
    radius = config.get("shape", {}).get("equivalent_radius", shapes.DEFAULT_R0)
    cases = [CaseSpec(f, t, n, radius) for f, taus in config["sweep"].items() for t in taus]
    ids = [c.id for c in cases]
    if len(set(ids)) != len(ids):
        raise ValueError(f"sweep.tau values collide at 3 decimals: {sorted(ids)}")
    return cases


def initial_shape_dataset(spec: CaseSpec) -> xr.Dataset:
    """The initial level set of ``spec`` with its exact and discrete geometry.

    Variables: ``phi`` (x, y, z); scalars ``tau_exact``, ``area_exact``, ``volume_exact`` (closed
    forms), ``tau_discrete``, ``area_discrete``, ``volume_discrete``, ``energy`` (reduced bending
    energy e = ∫H² dS/16π, discrete) and ``thinnest_cells``. Attributes: the case, the shape's
    parameters, the grid and provenance.
    """
    grid = spec.grid()
    phi, info = shapes.family(spec.family, grid, spec.tau, R0=spec.equivalent_radius, info=True)
    ds = grid_dataset(grid)
    ds["phi"] = level_set_variable(phi)
    scalars = {
        "tau_exact": (info.tau, "reduced volume of the exact shape (eq 28, closed form)", "1"),
        "area_exact": (info.area, "membrane area of the exact shape (closed form)", "1"),
        "volume_exact": (info.volume, "enclosed volume of the exact shape (closed form)", "1"),
        "tau_discrete": (integrals.reduced_volume(phi, grid), "reduced volume from the discrete integrals", "1"),
        "area_discrete": (integrals.area(phi, grid), "membrane area from the regularised delta (eq 21)", "1"),
        "volume_discrete": (integrals.volume(phi, grid), "enclosed volume from the regularised Heaviside", "1"),
        "energy": (integrals.reduced_bending_energy(phi, grid),
                   "reduced bending energy e = integral of H^2 dS / 16 pi (discrete)", "1"),
        "thinnest_cells": (info.thinnest_cells, "grid cells across the thinnest part of the shape", "1"),
    }
    for name, (value, long_name, units) in scalars.items():
        ds[name] = xr.Variable((), float(value), {"long_name": long_name, "units": units})
    ds.attrs.update(provenance({"case": spec.to_dict(), "shape": info.params}))
    ds.attrs.update({"case": spec.id, "family": spec.family, "tau_target": spec.tau,
                     "title": f"vesiflow initial shape {spec.id}"})
    ds.attrs.update(info.to_attrs())
    log.info("%s: tau exact %.6f discrete %.6f, e %.5f, %.1f cells across the thinnest part",
             spec.id, info.tau, float(ds.tau_discrete), float(ds.energy), info.thinnest_cells)
    return ds


def write_initial_shape(spec: CaseSpec, path) -> None:
    """Build the initial shape of ``spec`` and write it atomically to ``path`` (netCDF)."""
    write_netcdf(initial_shape_dataset(spec), path)


def run_case(init_path, params: Mapping | None, out_path, threads: int | None = None) -> None:
    """Relax the initial shape in ``init_path`` with ``params`` (fields of
    :class:`~vesiflow.params.Params`) and write the run dataset atomically to ``out_path``."""
    from vesiflow.params import Params
    from vesiflow.simulate import simulate

    params = Params.from_dict(params)
    with xr.open_dataset(init_path) as init:
        grid = grid_from_dataset(init)
        phi0 = init.phi.values.astype("float64")
        case_attrs = {k: init.attrs[k] for k in ("case", "family", "tau_target") if k in init.attrs}
    log.info("%s: running %s to t = %g", case_attrs.get("case", init_path), grid, params.t_end)
    ds = simulate(phi0, grid, params, threads=threads, extra_attrs={"case": case_attrs})
    ds.attrs.update(case_attrs)
    write_netcdf(ds, out_path)
