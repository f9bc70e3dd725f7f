"""What a run records: every diagnostic's name with its CF ``long_name`` and ``units``.

Pure metadata (no numerics), so that readers of run files (:mod:`vesiflow.analysis.sweep`)
need not import the solver; :mod:`vesiflow.runs.diagnostics` computes the values.
"""

__all__ = ["VARIABLES"]

#: name → (long_name, units); every diagnostic the run records.
VARIABLES = {
    "energy": ("reduced bending energy e = integral of H^2 dS / 16 pi", "1"),
    "bending_energy": ("regularised bending energy E_c = integral of A(H) delta dx (section 3.1)", "1"),
    "elastic_energy": ("regularised stretching energy E_e (section 3.1)", "1"),
    "kinetic_energy": ("kinetic energy (Re/2) integral of |u|^2 dx", "1"),
    "area_constraint_energy": ("global area-constraint energy (kappa/2) S0 (S/S0 - 1)^2, S = integral of delta", "1"),
    "total_energy": ("E_c/Wc + E_e/We + area-constraint energy + kinetic energy (never increases "
                     "without driving)", "1"),
    "area": ("membrane area (bias-corrected regularised integral)", "1"),
    "volume": ("enclosed volume (bias-corrected regularised integral)", "1"),
    "reduced_volume": ("reduced volume tau = V / (4 pi/3 (S/4 pi)^1.5) (eq 28)", "1"),
    "area_drift": ("relative area change since t = 0", "1"),
    "volume_drift": ("relative volume change since t = 0", "1"),
    "area_mesh": ("membrane area of the marching-cubes surface of phi = 0 (independent of |grad phi| off "
                  "the membrane; biased low at second order)", "1"),
    "volume_mesh": ("volume enclosed by the marching-cubes surface of phi = 0", "1"),
    "reduced_volume_mesh": ("reduced volume tau (eq 28) of the marching-cubes surface", "1"),
    "area_drift_mesh": ("relative change since t = 0 of the marching-cubes area", "1"),
    "volume_drift_mesh": ("relative change since t = 0 of the marching-cubes volume", "1"),
    "max_velocity": ("maximum face velocity magnitude", "1"),
    "max_velocity_steps": ("largest maximum face velocity magnitude over the steps since the previous record, "
                           "this one's included (a step right after a redistancing can carry more flow than the "
                           "records show)", "1"),
    "max_divergence": ("maximum |div u| of the MAC velocity", "1"),
    "min_stretch": ("minimum |grad phi| / r0 on the membrane band", "1"),
    "max_stretch": ("maximum |grad phi| / r0 on the membrane band", "1"),
    "min_thickness_cells": ("thinnest part of the vesicle in grid cells: least diameter of the largest "
                            "inscribed ball through a membrane point, over dx (measured on the first, every 10th and "
                            "the last row and near a pinch, NaN on the others)", "1"),
    "min_gap_cells": ("narrowest gap of outside fluid between two sheets of the membrane in grid cells "
                      "(inf when there is none, e.g. a convex vesicle; measured on the first, every 10th and the "
                      "last row and near a pinch, NaN on the others)", "1"),
    "euler_characteristic": ("Euler characteristic of the enclosed region phi < 0 (1: one vesicle of genus 0)",
                             "1"),
    "redistance_count": ("number of redistancings of phi so far (0: the paper's scheme, never)", "1"),
    "redistance_shift": ("largest shift of the zero set at the last redistancing, in grid cells (0 before the first)",
                         "1"),
    "dt": ("time step", "1"),
    "step": ("step number", "1"),
}
