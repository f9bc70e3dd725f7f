"""vesiflow: Eulerian level-set relaxation of lipid vesicles (Milcent, INRIA RR-7539, 2011).

The curated public API; the layer subpackages hold the rest (``vesiflow.numerics``,
``vesiflow.model``, ``vesiflow.runs``, ``vesiflow.analysis``; docs/architecture.md).
"""

import os as _os

# Idle OpenMP threads of pyFFTW's and Numba's runtimes must sleep, not spin, or they fight over
# the cores (a 32³ step went from 3 ms to 330 ms). Only effective before pyfftw is imported and
# before the first parallel Numba kernel runs, hence here, first.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"

from vesiflow.grid import Grid
from vesiflow.model import reference, shapes
from vesiflow.model.params import Params
from vesiflow.numerics import fluid, forces, transport
from vesiflow.numerics.fluid import FluidSolver
from vesiflow.numerics.forces import (
    BendingLaw,
    ElasticLaw,
    HelfrichLaw,
    LinearElasticLaw,
    MembraneGeometry,
    bending_energy,
    bending_force,
    elastic_energy,
    elastic_force,
)
from vesiflow.numerics.integrals import area, reduced_bending_energy, reduced_volume, volume, willmore_energy
from vesiflow.numerics.levelset import (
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
from vesiflow.numerics.regularization import delta, heaviside
from vesiflow.runs.simulate import SimulationError, simulate

__all__ = [
    "__version__",
    "Grid",
    "shapes",
    "reference",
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
    "forces",
    "bending_force",
    "bending_energy",
    "elastic_force",
    "elastic_energy",
    "MembraneGeometry",
    "BendingLaw",
    "HelfrichLaw",
    "ElasticLaw",
    "LinearElasticLaw",
    "fluid",
    "transport",
    "FluidSolver",
    "Params",
    "simulate",
    "SimulationError",
]
