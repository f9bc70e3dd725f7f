"""Run diagnostics (recorded every ``diagnostics_every`` steps) with their CF metadata.

``measure(stepper, state)`` returns one row: reduced bending energy, regularised bending and
elastic energies, kinetic energy, area, volume, reduced volume, drifts from t = 0, max |u|,
max |div u|, dt and the thinnest resolved part. The model's energy law (§3.1, no driving) is
that ``total_energy = E_c/Wc + E_e/We + (Re/2)∫|u|²`` never increases.
"""

from __future__ import annotations

import numpy as np

from vesiflow import forces, fluid, integrals

__all__ = ["VARIABLES", "measure"]

#: name → (long_name, units); every diagnostic the run records.
VARIABLES = {
    "energy": ("reduced bending energy e = integral of H^2 dS / 16 pi", "1"),
    "bending_energy": ("regularised bending energy E_c = integral of A(H) delta dx (section 3.1)", "1"),
    "elastic_energy": ("regularised stretching energy E_e (section 3.1)", "1"),
    "kinetic_energy": ("kinetic energy (Re/2) integral of |u|^2 dx", "1"),
    "total_energy": ("E_c/Wc + E_e/We + kinetic energy (never increases without driving)", "1"),
    "area": ("membrane area (bias-corrected regularised integral)", "1"),
    "volume": ("enclosed volume (bias-corrected regularised integral)", "1"),
    "reduced_volume": ("reduced volume tau = V / (4 pi/3 (S/4 pi)^1.5) (eq 28)", "1"),
    "area_drift": ("relative area change since t = 0", "1"),
    "volume_drift": ("relative volume change since t = 0", "1"),
    "max_velocity": ("maximum face velocity magnitude", "1"),
    "max_divergence": ("maximum |div u| of the MAC velocity", "1"),
    "min_stretch": ("minimum |grad phi| / r0 on the membrane band", "1"),
    "max_stretch": ("maximum |grad phi| / r0 on the membrane band", "1"),
    "dt": ("time step", "1"),
    "step": ("step number", "1"),
}


def _kinetic_energy(u, grid, Re: float) -> float:
    return float(0.5 * Re * sum(np.sum(c * c) for c in u) * grid.cell_volume)


def measure(stepper, state, dt: float, reference: dict | None = None) -> dict:
    """One diagnostics row for ``state`` (see :data:`VARIABLES`); ``reference`` holds the t = 0
    area and volume for the drifts (taken from this row when None)."""
    grid, params = stepper.grid, stepper.params
    geo = forces.MembraneGeometry(state.phi, grid, eps=params.eps_cells * grid.dx, delta=params.delta_form)
    e_bend = forces.bending_energy(None, grid, params.alpha, params.c0, geometry=geo)
    e_el = forces.elastic_energy(None, grid, params.lam, r0=state.r0, geometry=geo) if params.lam > 0 else 0.0
    s, v = integrals.area_and_volume(state.phi, grid, eps=geo.eps, form=params.delta_form)
    ref = reference or {"area": s, "volume": v}
    ke = _kinetic_energy(state.u, grid, params.Re)
    band = geo.delta_field > 0
    stretch = geo.norm / (state.r0 if state.r0 is not None else 1.0)
    return {
        "energy": float(np.sum(geo.H ** 2 * geo.delta_field) * grid.cell_volume / (16 * np.pi)),
        "bending_energy": e_bend,
        "elastic_energy": e_el,
        "kinetic_energy": ke,
        "total_energy": e_bend / params.Wc + (e_el / params.We if params.lam > 0 else 0.0) + ke,
        "area": s,
        "volume": v,
        "reduced_volume": integrals.tau_from_area_volume(s, v),
        "area_drift": s / ref["area"] - 1.0,
        "volume_drift": v / ref["volume"] - 1.0,
        "max_velocity": float(max(np.abs(c).max() for c in state.u)),
        "max_divergence": float(np.abs(fluid.divergence(state.u, grid)).max()),
        "min_stretch": float(stretch[band].min()) if band.any() else np.nan,
        "max_stretch": float(stretch[band].max()) if band.any() else np.nan,
        "dt": float(dt),
        "step": int(state.step),
    }
