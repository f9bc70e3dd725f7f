"""The Cartesian grid: sizes, spacing, coordinates and the cell/face layout.

Layout
------
vesiflow uses a **cell-centred** (MAC, staggered) layout on the box
``[lower, upper]`` along each axis:

* scalars (the level set φ, the pressure p, curvatures, force densities) live at the
  cell centres ``x_i = lower + (i + 1/2) h``, ``i = 0 … N-1``; no unknown sits on a wall;
* the velocity component ``u_a`` lives on the faces normal to axis ``a``,
  ``x_i = lower + i h``, ``i = 0 … N``; the two wall faces ``i = 0`` and ``i = N`` carry the
  zero-velocity condition, so the unknowns are the ``N - 1`` interior faces.

This is the layout the FFT fluid solver wants: the 7-point Laplacian of a cell-centred
scalar with homogeneous Neumann walls is diagonalised by the DCT-II (FFTW ``REDFT10``,
size ``N``), a face-normal velocity with Dirichlet walls by the DST-I (``RODFT00``, size
``N - 1``) and a wall-tangential one (ghost value ``-u``) by the DST-II (``RODFT10``, size
``N``). The MAC divergence of a projected velocity is zero to round-off.

Arrays are indexed ``[i, j, k]`` for ``(x, y, z)`` (``indexing="ij"``), shape
``grid.shape == (nx, ny, nz)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = ["Grid", "MIN_CELLS", "bounding_box"]

#: Smallest number of cells per axis: the WENO5 and curvature stencils reach three
#: cells on each side, and the regularised delta spans 2 ε = 3 cells.
MIN_CELLS = 8


def bounding_box(mask: np.ndarray, margin: int = 0) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """``(lo, hi)``: the index bounds of the box around the True cells of ``mask``, ``margin``
    cells beyond them per side and clipped to the array, so that ``mask[lo0:hi0, lo1:hi1, ...]``
    holds every True cell (:meth:`Grid.box` gives its grid). ``mask`` must have a True cell."""
    where = np.nonzero(mask)
    if where[0].size == 0:
        raise ValueError("bounding_box: the mask has no True cell")
    lo = tuple(max(int(i.min()) - margin, 0) for i in where)
    hi = tuple(min(int(i.max()) + 1 + margin, n) for i, n in zip(where, np.shape(mask)))
    return lo, hi


def _as_triple(value, name: str) -> tuple:
    if np.ndim(value) == 0:
        return (value, value, value)
    value = tuple(value)
    if len(value) != 3:
        raise ValueError(f"{name} must be a scalar or a sequence of 3 values, got {value!r}")
    return value


@dataclass(frozen=True)
class Grid:
    """Uniform cell-centred grid on a box.

    Parameters
    ----------
    n : int or (int, int, int)
        Cells per axis: ``Grid(64)`` is 64³, ``Grid((64, 64, 32))`` is 64×64×32.
        Each must be at least :data:`MIN_CELLS`.
    lower, upper : float or (float, float, float)
        Box corners, default ``[0, 1]³``.

    Attributes
    ----------
    shape : (nx, ny, nz)
    spacing : (dx, dy, dz), cell sizes ``(upper - lower) / n``
    """

    n: int | Sequence[int] = 64
    lower: float | Sequence[float] = 0.0
    upper: float | Sequence[float] = 1.0
    shape: tuple = field(init=False)
    spacing: tuple = field(init=False)

    def __post_init__(self):
        n = _as_triple(self.n, "n")
        for axis, na in zip("xyz", n):
            if isinstance(na, bool) or not float(na).is_integer():
                raise ValueError(f"Grid.n along {axis} must be an integer, got {na!r}")
            if int(na) < MIN_CELLS:
                raise ValueError(
                    f"Grid.n along {axis} = {na} is too small: the stencils need at least "
                    f"{MIN_CELLS} cells per axis"
                )
        lo = tuple(float(v) for v in _as_triple(self.lower, "lower"))
        hi = tuple(float(v) for v in _as_triple(self.upper, "upper"))
        for axis, a, b in zip("xyz", lo, hi):
            if not (np.isfinite(a) and np.isfinite(b) and b > a):
                raise ValueError(f"Grid box along {axis} must satisfy lower < upper, got [{a}, {b}]")
        shape = tuple(int(v) for v in n)
        object.__setattr__(self, "n", shape)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "spacing", tuple((b - a) / m for a, b, m in zip(lo, hi, shape)))

    # ------------------------------------------------------------------ sizes
    @property
    def dx(self) -> float:
        """The largest cell size ``max(dx, dy, dz)``: the Δx of ε = 1.5 Δx and of time-step limits."""
        return max(self.spacing)

    @property
    def cell_volume(self) -> float:
        """Volume of one cell, ``dx·dy·dz``: the weight of the midpoint quadrature."""
        return float(np.prod(self.spacing))

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def lengths(self) -> tuple:
        return tuple(b - a for a, b in zip(self.lower, self.upper))

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.lower) + np.asarray(self.upper))

    @property
    def is_uniform(self) -> bool:
        """True when the cells are cubes (dx = dy = dz)."""
        return bool(np.allclose(self.spacing, self.spacing[0], rtol=1e-12, atol=0.0))

    def box(self, lo: Sequence[int], hi: Sequence[int]) -> "Grid":
        """The grid of the cells ``lo[k] <= i < hi[k]`` of this one (``a[lo0:hi0, lo1:hi1, lo2:hi2]``
        of an array on this grid lives on it): its corners are ``lower + lo·h`` and ``lower + hi·h``,
        so its cell centres are this grid's to round-off."""
        lo, hi = tuple(int(v) for v in _as_triple(lo, "lo")), tuple(int(v) for v in _as_triple(hi, "hi"))
        for axis, a, b, n in zip("xyz", lo, hi, self.shape):
            if not 0 <= a < b <= n:
                raise ValueError(f"Grid.box along {axis}: need 0 <= lo < hi <= {n}, got lo = {a}, hi = {b}")
        h = self.spacing
        return Grid(tuple(b - a for a, b in zip(lo, hi)),
                    lower=tuple(self.lower[k] + lo[k] * h[k] for k in range(3)),
                    upper=tuple(self.lower[k] + hi[k] * h[k] for k in range(3)))

    # ------------------------------------------------------------ coordinates
    def centers(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates along ``axis``, shape ``(n[axis],)``."""
        h = self.spacing[axis]
        return self.lower[axis] + (np.arange(self.shape[axis]) + 0.5) * h

    def faces(self, axis: int) -> np.ndarray:
        """Face coordinates along ``axis`` including both walls, shape ``(n[axis] + 1,)``."""
        h = self.spacing[axis]
        return self.lower[axis] + np.arange(self.shape[axis] + 1) * h

    @property
    def x(self) -> np.ndarray:
        return self.centers(0)

    @property
    def y(self) -> np.ndarray:
        return self.centers(1)

    @property
    def z(self) -> np.ndarray:
        return self.centers(2)

    def mesh(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell-centre coordinate arrays ``(X, Y, Z)``, each of shape ``grid.shape``."""
        return tuple(np.meshgrid(self.x, self.y, self.z, indexing="ij"))

    @property
    def coords(self) -> dict:
        """xarray-ready coordinates: ``{"x": (("x",), x, attrs), ...}`` with CF attributes."""
        return {
            name: ((name,), self.centers(a), {"long_name": f"{name} coordinate of cell centres",
                                              "units": "1", "axis": name.upper()})
            for a, name in enumerate("xyz")
        }

    def to_attrs(self) -> dict:
        """The grid as flat netCDF-safe attributes (see :meth:`from_attrs`)."""
        return {
            "grid_n": np.asarray(self.shape, dtype=np.int64),
            "grid_lower": np.asarray(self.lower, dtype=np.float64),
            "grid_upper": np.asarray(self.upper, dtype=np.float64),
            "grid_layout": "cell-centred (MAC)",
        }

    @classmethod
    def from_attrs(cls, attrs) -> "Grid":
        return cls(tuple(int(v) for v in np.atleast_1d(attrs["grid_n"])),
                   tuple(float(v) for v in np.atleast_1d(attrs["grid_lower"])),
                   tuple(float(v) for v in np.atleast_1d(attrs["grid_upper"])))

    def __repr__(self) -> str:
        n = "x".join(str(v) for v in self.shape)
        box = " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(self.lower, self.upper))
        return f"Grid({n} cells on {box})"
