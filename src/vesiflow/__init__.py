"""vesiflow: Eulerian level-set relaxation of lipid vesicles (Milcent, INRIA RR-7539, 2011)."""

from vesiflow.grid import Grid

__version__ = "0.1.0"

__all__ = ["Grid", "__version__"]
