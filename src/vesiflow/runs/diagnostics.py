"""Run diagnostics (recorded every ``diagnostics_every`` steps) with their CF metadata.

``measure(stepper, state)`` returns one row: reduced bending energy, regularised bending and
elastic energies, kinetic energy, area, volume, reduced volume, drifts from t = 0, max |u|,
max |div u|, dt, the stretch range |∇φ|/r0 on the band, and the resolution and topology of
the membrane (:mod:`vesiflow.numerics.topology`: cells across the thinnest part and the narrowest gap,
the Euler characteristic), and area, volume and τ a second time from the marching-cubes
surface of φ = 0 (:mod:`vesiflow.numerics.mesh`): the regularised integrals average over the level
sets of the band, which the flow distorts (no redistancing, §3.1); where the two estimates
part, the band no longer measures the membrane. The model's energy law (§3.1, no
driving) is that ``total_energy = E_c/Wc + E_e/We (+ the area-constraint energy) + (Re/2)∫|u|²``
never increases. The geometry is evaluated on the band box of :mod:`vesiflow.model.stepping`
(identical to the full grid to round-off) and shared with the next step.

The measured floor of the energy law (at rest, near equilibrium) is in docs/validation.md,
"Short runs and the floor at rest".
"""

from __future__ import annotations

import numpy as np

from vesiflow.numerics import fluid, integrals, mesh, topology
from vesiflow.runs.variables import VARIABLES

__all__ = ["DRIFT_REFERENCE", "THICKNESS_EVERY", "THICKNESS_WATCH", "VARIABLES", "measure", "thickness_and_gap", "travel_cells"]

#: the recorder measures the thickness and the gap (two medial-ball searches, a third of the
#: cost of a row at 64³) at the first row, every THICKNESS_EVERY-th row and the last one, and at
#: every row where they could be within THICKNESS_WATCH cells of pinch_cells: where the last
#: measured value, less twice the distance the membrane can have moved since (``travel_cells``),
#: is below pinch_cells + THICKNESS_WATCH
THICKNESS_EVERY = 50
THICKNESS_WATCH = 4.0
#: the t = 0 values the drifts are taken against (kept by the recorder and its checkpoints)
DRIFT_REFERENCE = ("area", "volume", "area_mesh", "volume_mesh")


def thickness_and_gap(stepper, state) -> dict:
    """``min_thickness_cells`` and ``min_gap_cells`` of ``state`` (the two medial-ball searches
    of :mod:`vesiflow.numerics.topology`), from membrane samples of the stepper's band-box
    geometry (its ∇φ is the full grid's there)."""
    grid, bg = stepper.grid, stepper.geometry(state)
    samples = topology.surface_samples(bg.geometry.phi, bg.box_grid, bg.geometry.grad)
    return {"min_thickness_cells": topology.min_thickness(state.phi, grid, samples) / grid.dx,
            "min_gap_cells": topology.min_gap(state.phi, grid, samples) / grid.dx}


def travel_cells(times, speeds, dx: float) -> float:
    """An upper bound, in cells, on how far any point of the membrane has moved between the first
    and the last of ``times`` (shape ``(m,)``, m ≥ 1), from ``speeds`` (shape ``(m,)``): row i's
    ``max_velocity_steps``, the largest face velocity over the steps that ended in
    (t_{i−1}, t_i]. The membrane moves with the velocity interpolated from the faces, whose
    magnitude is at most √3 times the largest face component; the steps of an interval are
    transported by their own velocity or the one before, so each interval takes the larger of
    its row's and the previous row's speed."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(speeds, dtype=np.float64)
    if t.size < 2:
        return 0.0
    return float(np.sqrt(3.0) * np.sum(np.maximum(v[1:], v[:-1]) * np.diff(t)) / dx)


def measure(stepper, state, dt: float, reference: dict | None = None, thickness: bool = True) -> dict:
    """One diagnostics row for ``state`` (see :data:`VARIABLES`); ``reference`` holds the t = 0
    values of :data:`DRIFT_REFERENCE` for the drifts (taken from this row where missing).

    The geometry is the stepper's (:meth:`~vesiflow.model.stepping.Stepper.geometry`, on the band
    box and shared with the next step). ``thickness=False`` leaves out the two medial-ball
    searches (``min_thickness_cells`` and ``min_gap_cells`` are then NaN), the costliest part
    of a row; the recorder takes them every :data:`THICKNESS_EVERY` rows. The Euler
    characteristic is taken on the band box when no cell outside it is inside the vesicle
    (the same set of cells, so the same number)."""
    grid, params = stepper.grid, stepper.params
    bg = stepper.geometry(state)
    geo = bg.geometry
    en = bg.energies()
    s, v = bg.measured_area_volume()
    s_mesh, v_mesh = mesh.area_volume(geo.phi, bg.box_grid)
    ref = {"area": s, "volume": v, "area_mesh": s_mesh, "volume_mesh": v_mesh}
    ref.update(reference or {})
    squares, max_velocity, max_divergence = fluid.velocity_summary(state.u, grid)
    ke = 0.5 * params.Re * squares * grid.cell_volume
    e_area = 0.0
    if params.area_constraint > 0 and stepper.reference_area:
        s0 = stepper.reference_area
        held = stepper.held_area(stepper.area_bias(state, bg), bg.area_estimate())
        e_area = 0.5 * params.area_constraint * s0 * (held / s0 - 1.0) ** 2
    band = geo.delta_field > 0
    stretch = geo.norm / (bg.r0 if bg.r0 is not None else 1.0)
    inside_outside_box = int(np.count_nonzero(state.phi < 0)) - int(np.count_nonzero(geo.phi < 0))
    return {
        "energy": en["willmore"] / (16 * np.pi),
        "bending_energy": en["bending"],
        "elastic_energy": en["elastic"],
        "kinetic_energy": ke,
        "area_constraint_energy": e_area,
        "total_energy": en["bending"] / params.Wc + (en["elastic"] / params.We if params.lam > 0 else 0.0)
        + e_area + ke,
        "area": s,
        "volume": v,
        "reduced_volume": integrals.tau_from_area_volume(s, v),
        "area_drift": s / ref["area"] - 1.0,
        "volume_drift": v / ref["volume"] - 1.0,
        "area_mesh": s_mesh,
        "volume_mesh": v_mesh,
        "reduced_volume_mesh": integrals.tau_from_area_volume(s_mesh, v_mesh) if s_mesh > 0 else np.nan,
        "area_drift_mesh": s_mesh / ref["area_mesh"] - 1.0 if ref["area_mesh"] > 0 else np.nan,
        "volume_drift_mesh": v_mesh / ref["volume_mesh"] - 1.0 if ref["volume_mesh"] > 0 else np.nan,
        "max_velocity": max_velocity,
        "max_velocity_steps": max_velocity,
        "max_divergence": max_divergence,
        "min_stretch": float(stretch[band].min()) if band.any() else np.nan,
        "max_stretch": float(stretch[band].max()) if band.any() else np.nan,
        **(thickness_and_gap(stepper, state) if thickness else {"min_thickness_cells": np.nan, "min_gap_cells": np.nan}),
        "euler_characteristic": topology.euler_characteristic(state.phi if inside_outside_box else geo.phi),
        "redistance_count": int(state.extras.get("redistance_count", 0)),
        "redistance_shift": float(state.extras.get("redistance_shift", 0.0)),
        "dt": float(dt),
        "step": int(state.step),
    }
