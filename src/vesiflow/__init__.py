"""vesiflow: Eulerian level-set relaxation of lipid vesicles (Milcent, INRIA RR-7539, 2011).

The curated public API; submodules hold the rest (``vesiflow.levelset``, ``vesiflow.shapes``, …).
"""

__version__ = "0.1.0"

from vesiflow.grid import Grid
from vesiflow import shapes
from vesiflow.integrals import area, reduced_bending_energy, reduced_volume, volume, willmore_energy
from vesiflow.levelset import (
    curvatures,
    gaussian_curvature,
    grad_norm,
    laplace_beltrami,
    mean_curvature,
    normal,
    normal_gradient,
    tangential_divergence,
    tangential_gradient,
)
from vesiflow.regularization import delta, heaviside

__all__ = [
    "__version__",
    "Grid",
    "shapes",
    "area",
    "volume",
    "reduced_volume",
    "willmore_energy",
    "reduced_bending_energy",
    "curvatures",
    "mean_curvature",
    "gaussian_curvature",
    "grad_norm",
    "normal",
    "normal_gradient",
    "tangential_gradient",
    "tangential_divergence",
    "laplace_beltrami",
    "delta",
    "heaviside",
]
