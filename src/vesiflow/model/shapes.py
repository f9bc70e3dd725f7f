"""Initial vesicle shapes: signed distances, exact geometry, families at a target τ.

Every shape function returns the level set φ (float64, ``grid.shape``), a signed distance
with **φ < 0 inside**, centred in the box unless ``center=`` is given::

    phi = shapes.ellipsoid(grid, a=0.35, b=0.35, c=0.1)        # the paper's first shape (§3.2)
    phi = shapes.dumbbell(grid, alpha=0.22, w=0.13, r=0.18)    # the paper's second shape
    phi = shapes.sphere(grid, radius=0.3)
    phi = shapes.torus(grid, R=0.3, r=0.1)                     # axis along z
    phi = shapes.oblate(grid, tau=0.7)                         # families: target τ, area 4πR0²
    phi = shapes.prolate(grid, tau=0.8)                        # long axis along z
    phi = shapes.dumbbell_family(grid, tau=0.75)               # = shapes.family("dumbbell", grid, 0.75)
    phi = shapes.discocyte(grid, tau=0.6)                      # the oblate branch's own equilibrium
    phi = shapes.stomatocyte(grid, tau=0.58)                   # the stomatocyte branch's equilibrium
    phi, info = shapes.oblate(grid, tau=0.7, info=True)        # info: ShapeInfo

Distances
---------
The paper builds an implicit function and "performs initially a redistancing". Curvatures
(second derivatives of φ) are computed from the initial φ, and a fast-marching distance carries
O(h²) errors that are not smooth from cell to cell, so by default (``method="exact"``) the
distance is exact to round-off:

* sphere, torus: closed form (torus: ``sqrt((ρ − R)² + z²) − r``);
* ellipsoid (triaxial): closest-point root per grid point, Eberly's robust bisection
  (:mod:`vesiflow.model._distance`);
* dumbbell: the 2-D distance, in the meridian half-plane, to the generating profile
  (arc – neck segment – arc), sign from the union test;
* discocyte, stomatocyte: the 2-D distance to a polyline through the spectral equilibrium
  profile (spacing ≤ Δx/16, :meth:`vesiflow.model.reference.AxisymmetricShape.level_set`).

``method="fmm"`` reproduces the paper's procedure: the raw implicit function (for the
ellipsoid ``((x−x0)/a)² + ((y−y0)/b)² + ((z−z0)/c)² − 1``, for the dumbbell
``min(φ1, φ2, φ3)``) redistanced by :func:`redistance` (scikit-fmm, second order). Its error
near the interface is a fixed fraction of Δx that does *not* shrink relative to Δx under
refinement: the fast-marching initialisation next to the interface uses only the axes along
which φ changes sign, which is first-order accurate where the interface is oblique to the grid
(measured in ``tests/model/test_shapes.py``; docs/validation.md, "Initial signed distances").

Geometry
--------
Area, volume and the reduced volume τ (eq 28) are closed forms of the parameters
(:func:`geometry` gives them without a grid): spheroids by their elementary formulas, the
triaxial ellipsoid by Carlson's symmetric integral ``S = 4π abc R_G(a⁻², b⁻², c⁻²)`` (DLMF
19.33.1), the dumbbell and the torus by elementary formulas (see :func:`dumbbell_geometry`).
The paper's two shapes have τ = 0.643527 (ellipsoid, quoted "0.6") and τ = 0.765277
(dumbbell, quoted "0.77").

Families
--------
``oblate`` (a = b > c), ``prolate`` (a = b < c, long axis along z) and the dumbbell family
(the paper's ratio w/r = 0.13/0.18, α/r free) at a target τ, scaled to the membrane area
``4π R0²``. :data:`DEFAULT_R0` = 0.118 is the largest "round" radius for which every member
with τ ∈ [0.55, 0.98] (in the family's reachable range) fits in [0, 1]³ with a margin of at
least 2ε + 2 cells at N = 32 (the binding member is the prolate at τ = 0.55, half-length
2.8888 R0 = 0.3409 ≤ 0.34375; R0 ≤ 0.11900 is required). Reachable τ: oblate and prolate
(0, 1] (τ = 1 is the sphere), dumbbell family (0, 0.850838) — the upper end is two balls
whose union has closed the neck (α = sqrt(r² − w²)). See :func:`family_range`.

``discocyte`` and ``stomatocyte`` start from the axisymmetric equilibrium itself
(:mod:`vesiflow.model.reference`, Seifert–Berndl–Lipowsky): the oblate branch's profile (an oblate
ellipsoid-like shape above τ ≈ 0.65, a biconcave discocyte below, to its pole contact near
τ ≈ 0.503) or the stomatocyte branch's (below its fold near τ ≈ 0.661), scaled to area 4π R0²
and revolved about z; optionally displaced along the normal by a small off-axisymmetric mode
``perturbation · R0 · (ρ/ρ_max)^m cos(mθ + θ0)`` (a harmonic polynomial in x, y: smooth, zero on
the axis; at most ``perturbation · R0`` on the membrane) with a phase θ0 drawn from
``default_rng(seed)``. Where the spheroid
of the same τ has a rim far sharper than the equilibrium's (τ = 0.60: curvature radius c²/a =
0.088 R0 against the discocyte's 0.306 R0), these start where the grid can represent the shape
(but the discocyte's dimpled centre is thin: 0.25 R0 across at τ = 0.60, 0.12 R0 at 0.55).
Their area, volume and τ come from the profile's quadrature; with a perturbation, ``info`` adds
their second-order changes (exact to O(A⁴), :func:`vesiflow.model._revolved.perturbed_geometry`)
and gives the extent, the thinnest part and the smallest curvature radius as first-order bounds
(each chord shortened by the displacement at both ends; each principal curvature raised by the
mode's Hessian and the displacement's own terms), so that the checks below refuse a
perturbation the grid cannot carry. Computing the profile takes ~10–20 s (continuation from the
sphere or the stomatocyte seed), cached per process.

Checks
------
Each shape must fit inside the box with at least 2ε (ε = 1.5 Δx, the delta's half-width)
between its bounding box and the walls, else ``ValueError("shape does not fit in the box
…")``. Its thinnest part (:attr:`ShapeInfo.thickness`) must span at least 3 cells (below
that the delta bands of both sides, 2ε = 3 cells each, overlap completely): ``ValueError``;
a ``UserWarning`` below 6 cells (the bands overlap partly).

Its smallest principal curvature radius (:attr:`ShapeInfo.min_curvature_radius`, in cells
:attr:`ShapeInfo.curvature_cells`) must span at least :data:`MIN_CURVATURE_CELLS` = 1 cell for
the families at a target τ (``ValueError``: choose a finer grid or the discocyte family), and
:data:`WARN_CURVATURE_CELLS` = 3 cells for every shape (``UserWarning``); an explicit primitive
below 1 cell is only warned about (the paper's ellipsoid is 0.91 cells at 32³). The thresholds
come from the error of the discrete energy e_h of exact spheroids against the exact e, which
depends on the smallest curvature radius in cells, not on N: about 1 % at 3 cells and more than
13 % below 1 cell at the oblate rim (c²/a), less at the prolate poles (a²/c)
(``python bench/curvature_cells.py``; docs/validation.md#phase-diagram-sweep, "How many cells a
curvature radius needs"). Creases (the dumbbell's neck junctions, radius 0) are not checked:
the dumbbell's profile is only C⁰ there at every resolution.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.optimize import brentq
from scipy.special import elliprg

from vesiflow._checks import finite, positive_finite
from vesiflow.grid import Grid
from vesiflow.model import _distance, _revolved

__all__ = [
    "ShapeInfo",
    "REVOLVED",
    "DEFAULT_R0",
    "PAPER_ELLIPSOID",
    "PAPER_DUMBBELL",
    "PAPER_W_OVER_R",
    "EPS_CELLS",
    "MIN_THIN_CELLS",
    "WARN_THIN_CELLS",
    "MIN_CURVATURE_CELLS",
    "WARN_CURVATURE_CELLS",
    "sphere",
    "ellipsoid",
    "torus",
    "dumbbell",
    "oblate",
    "prolate",
    "dumbbell_family",
    "discocyte",
    "stomatocyte",
    "family",
    "family_range",
    "geometry",
    "level_set",
    "redistance",
    "check_fit",
    "reduced_volume",
    "ellipsoid_area",
    "dumbbell_geometry",
]

#: Equivalent-sphere radius of the families (membrane area 4π R0²), see the module docstring.
DEFAULT_R0 = 0.118

#: The paper's shapes (§3.2), domain [0, 1]³, centred at (0.5, 0.5, 0.5).
PAPER_ELLIPSOID = {"a": 0.35, "b": 0.35, "c": 0.1}
PAPER_DUMBBELL = {"alpha": 0.22, "w": 0.13, "r": 0.18}
#: Neck-to-ball radius ratio kept fixed along the dumbbell family.
PAPER_W_OVER_R = 0.13 / 0.18

#: ε / Δx of the regularised delta (paper §3.1).
EPS_CELLS = 1.5
#: Thinnest part below this many cells: ValueError (2ε: the two delta bands coincide).
MIN_THIN_CELLS = 2.0 * EPS_CELLS
#: Thinnest part below this many cells: UserWarning (4ε: the two delta bands overlap).
WARN_THIN_CELLS = 4.0 * EPS_CELLS
#: Smallest curvature radius below this many cells: ValueError for the families at a target τ
#: (the discrete energy of a spheroid is 13–19 % low there; module docstring, docs/validation.md#phase-diagram-sweep).
MIN_CURVATURE_CELLS = 1.0
#: Smallest curvature radius below this many cells: UserWarning (energy error above ~1 %).
WARN_CURVATURE_CELLS = 3.0

_METHODS = ("exact", "fmm")
_FAMILIES = ("oblate", "prolate", "dumbbell", "discocyte", "stomatocyte")
#: the families that revolve a reference branch's equilibrium profile (and may start perturbed)
REVOLVED = tuple(_revolved.BRANCH)


# =====================================================================================
# metadata
# =====================================================================================
@dataclass(frozen=True)
class ShapeInfo:
    """Exact geometry and provenance of an initial shape.

    Attributes
    ----------
    family : the constructor: "sphere", "ellipsoid", "torus", "dumbbell", "oblate",
        "prolate", "dumbbell_family", "discocyte" or "stomatocyte".
    kind : the geometric primitive: "sphere", "ellipsoid", "torus", "dumbbell" or "revolved"
        (an equilibrium profile of :mod:`vesiflow.model.reference`).
    params : the actual parameters of ``kind`` after solving and scaling —
        ``radius`` / ``a, b, c`` / ``R, r`` / ``alpha, w, r`` / ``tau, R0, perturbation, mode,
        phase``.
    center : the centre (x, y, z); None from :func:`geometry` unless given.
    area, volume : closed forms.
    tau : reduced volume (eq 28), ``V / ((4π/3)(S/4π)^{3/2})``.
    R0 : equivalent-sphere radius ``sqrt(S / 4π)``.
    extent : half-widths of the axis-aligned bounding box about the centre.
    thickness : the thinnest part (see ``thinnest_feature``): the distance across which the
        delta bands of two sheets of the membrane meet.
    thinnest_feature : what ``thickness`` measures, e.g. "neck diameter 2w".
    min_curvature_radius : smallest principal radius of curvature (0 at a crease, as at the
        dumbbell's neck junctions where ``min(φ1, φ2, φ3)`` is only continuous).
    thinnest_cells : ``thickness / grid.dx`` (None without a grid).
    curvature_cells : ``min_curvature_radius / grid.dx`` (None without a grid).
    method : "exact" or "fmm" (None without a grid).
    redistancing : how φ was made a distance (None without a grid).
    target_tau : the τ asked of a family (None for the primitives).
    """

    family: str
    kind: str
    params: dict
    center: tuple | None
    area: float
    volume: float
    tau: float
    R0: float
    extent: tuple
    thickness: float
    thinnest_feature: str
    min_curvature_radius: float
    thinnest_cells: float | None = None
    method: str | None = None
    redistancing: str | None = None
    target_tau: float | None = None
    curvature_cells: float | None = None

    def level_set(self, grid: Grid, *, center=None, method: str = "exact", info: bool = False):
        """φ of this geometry on ``grid`` (centre: ``center``, else ``self.center``, else the
        box centre)."""
        if center is None:
            center = self.center
        phi, inf = _build(self.kind, self.family, dict(self.params), self.target_tau,
                          grid, center, method, stacklevel=3)
        return (phi, inf) if info else phi

    def to_attrs(self, prefix: str = "shape_") -> dict:
        """Flat netCDF-safe attributes (numbers, strings, float arrays); None fields omitted."""
        out: dict[str, Any] = {}
        for name in ("family", "kind", "area", "volume", "tau", "R0", "thickness",
                     "thinnest_feature", "min_curvature_radius", "thinnest_cells", "curvature_cells",
                     "method", "redistancing", "target_tau"):
            value = getattr(self, name)
            if value is not None:
                out[prefix + name] = value
        for key, value in self.params.items():
            out[f"{prefix}param_{key}"] = float(value)
        if self.center is not None:
            out[prefix + "center"] = np.asarray(self.center, dtype=np.float64)
        out[prefix + "extent"] = np.asarray(self.extent, dtype=np.float64)
        return out


# =====================================================================================
# validation
# =====================================================================================
def _check_method(method: str) -> str:
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    return method


def _center(grid: Grid, center) -> tuple:
    if center is None:
        return tuple(float(v) for v in grid.center)
    c = tuple(np.ravel(np.asarray(center, dtype=object)))
    if len(c) != 3:
        raise ValueError(f"center must be 3 finite numbers (x, y, z), got {center!r}")
    return tuple(finite(f"center[{i}]", v) for i, v in enumerate(c))


# =====================================================================================
# closed-form geometry
# =====================================================================================
def reduced_volume(area: float, volume: float) -> float:
    """τ = V / ((4π/3)(S/4π)^{3/2}) (paper eq 28); 1 for a sphere, < 1 otherwise."""
    return float(volume / ((4.0 * math.pi / 3.0) * (area / (4.0 * math.pi)) ** 1.5))


def _spheroid_area(a: float, c: float) -> float:
    """Area of the spheroid with equatorial semi-axis ``a`` (= b) and polar semi-axis ``c``.

    oblate (c < a): S = 2πa² (1 + (1 − e²)/e · atanh e), e² = 1 − c²/a²;
    prolate (c > a): S = 2πa² (1 + c/(a e) · asin e),   e² = 1 − a²/c².
    Written to keep full precision as e → 0 (atanh e / e, asin e / e) and as e → 1
    (atanh e = log((1 + e)/(c/a)), since 1 − e² = (c/a)²).
    """
    if c == a:
        return 4.0 * math.pi * a * a
    if c < a:
        q = c / a
        e = math.sqrt((1.0 - q) * (1.0 + q))
        at = math.atanh(e) if e < 0.5 else math.log((1.0 + e) / q)
        return 2.0 * math.pi * a * a * (1.0 + q * q * at / e)
    p = a / c
    e = math.sqrt((1.0 - p) * (1.0 + p))
    return 2.0 * math.pi * a * a * (1.0 + math.asin(e) / (p * e))


def _triaxial_area_carlson(a: float, b: float, c: float) -> float:
    """S = 4π abc R_G(a⁻², b⁻², c⁻²) (DLMF 19.33.1), any a, b, c > 0."""
    return float(4.0 * math.pi * a * b * c * elliprg(a ** -2, b ** -2, c ** -2))


def _triaxial_area_legendre(a: float, b: float, c: float) -> float:
    """Legendre form: with a ≥ b ≥ c, a > c, cos φ = c/a, m = k² = a²(b² − c²)/(b²(a² − c²)),
    S = 2πc² + 2πab/sin φ · (E(φ, m) sin²φ + F(φ, m) cos²φ). (Cross-check of the Carlson form.)"""
    from scipy.special import ellipeinc, ellipkinc

    a, b, c = sorted((a, b, c), reverse=True)
    if not a > c:
        raise ValueError("the Legendre form needs a > c (not a sphere)")
    phi = math.acos(c / a)
    m = a * a * (b * b - c * c) / (b * b * (a * a - c * c))
    s, co = math.sin(phi), math.cos(phi)
    return float(2.0 * math.pi * c * c
                 + 2.0 * math.pi * a * b / s * (ellipeinc(phi, m) * s * s + ellipkinc(phi, m) * co * co))


def ellipsoid_area(a: float, b: float, c: float) -> float:
    """Closed-form area of the ellipsoid with semi-axes a, b, c (spheroid formulas when two
    semi-axes are equal, Carlson's R_G form otherwise)."""
    a, b, c = (positive_finite(n, v) for n, v in (("a", a), ("b", b), ("c", c)))
    if a == b:
        return _spheroid_area(a, c)
    if b == c:
        return _spheroid_area(b, a)
    if a == c:
        return _spheroid_area(a, b)
    return _triaxial_area_carlson(a, b, c)


def dumbbell_geometry(alpha: float, w: float, r: float) -> tuple[float, float]:
    """``(area, volume)`` of the dumbbell: balls of radius r at z = ±α joined by the cylinder
    ρ ≤ w, |z| ≤ α, with 0 < w ≤ r and α > s = sqrt(r² − w²).

    The union's profile for z ≥ 0 is ρ = w on [0, h], h = α − s, then the ball's arc from the
    junction (w, h) to the pole (0, α + r). Hence, with the spherical zone of height r + s,

        S = 2 (2πw·h + 2πr (r + s)) = 4πr(r + s) + 4πw(α − s),
        V = 2 (πw² h + π ∫_{−s}^{r} (r² − u²) du) = (4/3)πr³ + 2παw² + (4/3)πs³,

    which equals the inclusion–exclusion form 2·(4/3)πr³ + 2παw² − 2·(2π/3)(r³ − s³).
    Valid also when the balls overlap (α < r): their lens lies inside the neck cylinder.
    """
    s = math.sqrt(max(r * r - w * w, 0.0))
    area = 4.0 * math.pi * r * (r + s) + 4.0 * math.pi * w * (alpha - s)
    volume = 4.0 / 3.0 * math.pi * r ** 3 + 2.0 * math.pi * alpha * w * w + 4.0 / 3.0 * math.pi * s ** 3
    return area, volume


def _validate(kind: str, params: Mapping) -> dict:
    """Checked float parameters of a primitive; ValueError names the parameter and its range."""
    if kind == "sphere":
        return {"radius": positive_finite("radius", params["radius"])}
    if kind == "ellipsoid":
        return {k: positive_finite(k, params[k]) for k in ("a", "b", "c")}
    if kind == "torus":
        R = positive_finite("R", params["R"])
        r = positive_finite("r", params["r"])
        if not r < R:
            raise ValueError(f"torus needs 0 < r < R (a ring torus with a hole), got R={R!r}, r={r!r}")
        return {"R": R, "r": r}
    if kind == "dumbbell":
        alpha = positive_finite("alpha", params["alpha"])
        w = positive_finite("w", params["w"])
        r = positive_finite("r", params["r"])
        if not w <= r:
            raise ValueError(f"dumbbell neck radius w must satisfy 0 < w <= r = {r!r}, got w={w!r}")
        s = math.sqrt(r * r - w * w)
        if not alpha > s:
            raise ValueError(
                f"dumbbell alpha must satisfy alpha > sqrt(r**2 - w**2) = {s!r} (else the neck "
                f"is swallowed by the two balls), got alpha={alpha!r}")
        return {"alpha": alpha, "w": w, "r": r}
    if kind == "revolved":
        mode = params.get("mode", 2)
        if isinstance(mode, bool) or not float(mode).is_integer() or not 1 <= mode <= 16:
            raise ValueError(f"mode (of the perturbation) must be an integer in [1, 16], got {mode!r}")
        amp = finite("perturbation", params.get("perturbation", 0.0))
        if not 0.0 <= amp < 0.2:
            raise ValueError(f"perturbation must satisfy 0 <= perturbation < 0.2 (a fraction of R0), got {amp!r}")
        return {"tau": finite("tau", params["tau"]), "R0": positive_finite("R0", params["R0"]),
                "perturbation": amp, "mode": float(int(mode)),
                "phase": finite("phase", params.get("phase", 0.0))}
    raise ValueError(f"unknown shape {kind!r}")


def _primitive_geometry(kind: str, p: Mapping, family: str | None = None) -> dict:
    """area, volume, extent, thickness, thinnest_feature, min_curvature_radius."""
    if kind == "revolved":
        # with a perturbation: area and volume to O(A^4), extent, thickness, curvature radius as
        # first-order bounds (vesiflow.model._revolved.perturbed_geometry)
        g = _revolved.perturbed_geometry(family, p["tau"], p["perturbation"], int(p["mode"]))
        R0 = p["R0"]
        return dict(area=g["area"] * R0 ** 2, volume=g["volume"] * R0 ** 3,
                    extent=tuple(R0 * v for v in g["extent"]),
                    thickness=g["thickness"] * R0, thinnest_feature=g["thinnest_feature"],
                    min_curvature_radius=g["min_curvature_radius"] * R0)
    if kind == "sphere":
        R = p["radius"]
        return dict(area=4.0 * math.pi * R * R, volume=4.0 / 3.0 * math.pi * R ** 3, extent=(R, R, R),
                    thickness=2.0 * R, thinnest_feature="diameter 2*radius", min_curvature_radius=R)
    if kind == "ellipsoid":
        a, b, c = p["a"], p["b"], p["c"]
        lo, hi = min(a, b, c), max(a, b, c)
        return dict(area=ellipsoid_area(a, b, c), volume=4.0 / 3.0 * math.pi * a * b * c,
                    extent=(a, b, c), thickness=2.0 * lo,
                    thinnest_feature="shortest axis 2*min(a, b, c)",
                    min_curvature_radius=lo * lo / hi)
    if kind == "torus":
        R, r = p["R"], p["r"]
        tube, hole = 2.0 * r, 2.0 * (R - r)
        return dict(area=4.0 * math.pi ** 2 * R * r, volume=2.0 * math.pi ** 2 * R * r * r,
                    extent=(R + r, R + r, r), thickness=min(tube, hole),
                    thinnest_feature="tube diameter 2r" if tube <= hole else "hole diameter 2(R - r)",
                    min_curvature_radius=min(r, R - r))
    if kind == "dumbbell":
        alpha, w, r = p["alpha"], p["w"], p["r"]
        area, volume = dumbbell_geometry(alpha, w, r)
        s = math.sqrt(r * r - w * w)
        if w < r:
            neck, gap = 2.0 * w, 2.0 * (alpha - s)
            thickness = min(neck, gap)
            feature = "neck diameter 2w" if neck <= gap else "gap between the lobes 2(alpha - sqrt(r^2 - w^2))"
            rmin = 0.0  # crease at the junctions
        else:  # w == r: a spherocylinder (capsule), C1
            thickness, feature, rmin = 2.0 * r, "diameter 2r (capsule)", r
        return dict(area=area, volume=volume, extent=(r, r, alpha + r), thickness=thickness,
                    thinnest_feature=feature, min_curvature_radius=rmin)
    raise ValueError(f"unknown shape {kind!r}")


def _make_info(kind, family, params, center, target_tau, grid=None, method=None) -> ShapeInfo:
    g = _primitive_geometry(kind, params, family)
    area, volume = g["area"], g["volume"]
    cells = None if grid is None else g["thickness"] / grid.dx
    curv = None if grid is None else g["min_curvature_radius"] / grid.dx
    return ShapeInfo(
        family=family, kind=kind, params=dict(params),
        center=None if center is None else tuple(float(v) for v in center),
        area=float(area), volume=float(volume), tau=reduced_volume(area, volume),
        R0=math.sqrt(area / (4.0 * math.pi)), extent=tuple(float(v) for v in g["extent"]),
        thickness=float(g["thickness"]), thinnest_feature=g["thinnest_feature"],
        min_curvature_radius=float(g["min_curvature_radius"]), thinnest_cells=cells,
        method=method, redistancing=None if method is None else _REDISTANCING[kind][method],
        target_tau=target_tau, curvature_cells=curv,
    )


# =====================================================================================
# families at a target τ
# =====================================================================================
def _tau_oblate(q: float) -> float:      # a = b = 1, c = q ∈ (0, 1]
    return reduced_volume(_spheroid_area(1.0, q), 4.0 / 3.0 * math.pi * q)


def _tau_prolate(p: float) -> float:     # a = b = p ∈ (0, 1], c = 1
    return reduced_volume(_spheroid_area(p, 1.0), 4.0 / 3.0 * math.pi * p * p)


def _tau_dumbbell(alpha: float, k: float) -> float:   # r = 1, w = k
    return reduced_volume(*dumbbell_geometry(alpha, k, 1.0))


#: Smallest aspect ratio searched by the spheroid families: τ(1e-12) ≈ 3e-12 (oblate).
_Q_MIN = 1e-12
_BRENT = dict(xtol=1e-15, rtol=8.9e-16, maxiter=200)


def _check_w_over_r(k) -> float:
    k = positive_finite("w_over_r", k)
    if not k <= 1.0:
        raise ValueError(f"w_over_r must satisfy 0 < w_over_r <= 1, got {k!r}")
    return k


def family_range(name: str, *, w_over_r: float = PAPER_W_OVER_R) -> tuple[float, float]:
    """Reachable reduced volumes ``(lo, hi)`` of a family (a property of the closed forms,
    not of any grid). oblate, prolate: ``(0, 1]``, τ = 1 is the sphere. dumbbell: the open
    interval ``(0, τ(α = sqrt(r² − w²)))`` — 0.850838… for the paper's w/r; τ decreases
    strictly with α/r (long necks) and tends to 0."""
    if name in ("oblate", "prolate"):
        return (0.0, 1.0)
    if name in ("dumbbell", "dumbbell_family"):
        k = _check_w_over_r(w_over_r)
        return (0.0, _tau_dumbbell(math.sqrt((1.0 - k) * (1.0 + k)), k))
    if name in REVOLVED:
        return _REVOLVED_RANGE[name]
    raise ValueError(f"unknown family {name!r}: expected one of {_FAMILIES}")


#: Where the reference branches exist (``python -m vesiflow.model.reference``: the oblate branch
#: ends by pole contact at τ ≈ 0.503, the stomatocyte's at its fold at τ ≈ 0.661; the
#: stomatocyte table starts at 0.5). :func:`vesiflow.model.reference.equilibrium_shape` decides
#: near the ends.
_REVOLVED_RANGE = {"discocyte": (0.503, 1.0), "stomatocyte": (0.5, 0.661)}


def _check_tau(name: str, tau, lo: float, hi: float, hi_closed: bool) -> float:
    t = finite("tau", tau)
    ok = lo < t and (t <= hi if hi_closed else t < hi)
    if not ok:
        rng = f"0 < tau {'<=' if hi_closed else '<'} {hi:.6f}"
        raise ValueError(f"tau = {t!r} is outside the reachable range of the {name} family: {rng}")
    return t


def _family_params(name: str, tau, R0, w_over_r=PAPER_W_OVER_R) -> tuple[str, dict, float]:
    """(kind, params, tau) of the family member at ``tau`` with area 4π R0²."""
    R0 = positive_finite("R0", R0)
    if name == "oblate":
        t = _check_tau(name, tau, 0.0, 1.0, True)
        if t == 1.0:
            q = 1.0
        else:
            if _tau_oblate(_Q_MIN) >= t:
                raise ValueError(f"tau = {t!r} is too small for the oblate family (needs c/a < {_Q_MIN})")
            q = brentq(lambda x: _tau_oblate(x) - t, _Q_MIN, 1.0, **_BRENT)
        lam = R0 * math.sqrt(4.0 * math.pi / _spheroid_area(1.0, q))
        return "ellipsoid", {"a": lam, "b": lam, "c": lam * q}, t
    if name == "prolate":
        t = _check_tau(name, tau, 0.0, 1.0, True)
        if t == 1.0:
            p = 1.0
        else:
            if _tau_prolate(_Q_MIN) >= t:
                raise ValueError(f"tau = {t!r} is too small for the prolate family (needs a/c < {_Q_MIN})")
            p = brentq(lambda x: _tau_prolate(x) - t, _Q_MIN, 1.0, **_BRENT)
        lam = R0 * math.sqrt(4.0 * math.pi / _spheroid_area(p, 1.0))
        return "ellipsoid", {"a": lam * p, "b": lam * p, "c": lam}, t
    if name in ("dumbbell", "dumbbell_family"):
        k = _check_w_over_r(w_over_r)
        s = math.sqrt((1.0 - k) * (1.0 + k))
        lo, hi = family_range("dumbbell", w_over_r=k)
        t = _check_tau("dumbbell", tau, lo, hi, False)
        a_hi = 2.0 * (s + 1.0)
        while _tau_dumbbell(a_hi, k) > t:
            a_hi *= 2.0
            if a_hi > 1e30:
                raise ValueError(f"tau = {t!r} is too small for the dumbbell family")
        al = brentq(lambda x: _tau_dumbbell(x, k) - t, s, a_hi, **_BRENT)
        lam = R0 * math.sqrt(4.0 * math.pi / dumbbell_geometry(al, k, 1.0)[0])
        return "dumbbell", {"alpha": lam * al, "w": lam * k, "r": lam}, t
    if name in REVOLVED:
        lo, hi = _REVOLVED_RANGE[name]
        t = finite("tau", tau)
        if not lo <= t <= hi:
            raise ValueError(f"tau = {t!r} is outside the range of the {name} family (its reference "
                             f"branch exists for {lo} <= tau <= {hi})")
        return "revolved", {"tau": t, "R0": R0, "perturbation": 0.0, "mode": 2.0, "phase": 0.0}, t
    raise ValueError(f"unknown family {name!r}: expected one of {_FAMILIES}")


# =====================================================================================
# level sets
# =====================================================================================
_REDISTANCING = {
    "sphere": {"exact": "exact: closed form |x - c| - radius",
               "fmm": "fmm: scikit-fmm order 2 on (|x - c|/radius)^2 - 1"},
    "ellipsoid": {"exact": "exact: closest-point root per point (Eberly bisection)",
                  "fmm": "fmm: scikit-fmm order 2 on sum(((x_i - c_i)/a_i)^2) - 1 (paper)"},
    "torus": {"exact": "exact: closed form sqrt((rho - R)^2 + z^2) - r",
              "fmm": "fmm: scikit-fmm order 2 on ((rho - R)^2 + z^2)/r^2 - 1"},
    "dumbbell": {"exact": "exact: 2-D distance to the meridian profile",
                 "fmm": "fmm: scikit-fmm order 2 on min(phi1, phi2, phi3) (paper)"},
    "revolved": {"exact": "exact: 2-D distance to a polyline through the spectral equilibrium profile "
                          "(spacing <= dx/16), plus the normal displacement of the perturbation"},
}


def _local(grid: Grid, center: tuple):
    X, Y, Z = grid.mesh()
    return X - center[0], Y - center[1], Z - center[2]


def _exact(kind: str, p: Mapping, x, y, z) -> np.ndarray:
    if kind == "sphere":
        return np.sqrt(x * x + y * y + z * z) - p["radius"]
    if kind == "ellipsoid":
        return _distance.ellipsoid_distance(x, y, z, p["a"], p["b"], p["c"])
    if kind == "torus":
        return np.hypot(np.hypot(x, y) - p["R"], z) - p["r"]
    if kind == "dumbbell":
        return _distance.dumbbell_distance(np.hypot(x, y), z, p["alpha"], p["w"], p["r"])
    raise ValueError(f"unknown shape {kind!r}")


def _raw(kind: str, p: Mapping, x, y, z) -> np.ndarray:
    """The implicit function before redistancing (negative inside)."""
    if kind == "sphere":
        return (x * x + y * y + z * z) / p["radius"] ** 2 - 1.0
    if kind == "ellipsoid":
        return (x / p["a"]) ** 2 + (y / p["b"]) ** 2 + (z / p["c"]) ** 2 - 1.0
    if kind == "torus":
        return ((np.hypot(x, y) - p["R"]) ** 2 + z * z) / p["r"] ** 2 - 1.0
    if kind == "dumbbell":
        al, w, r = p["alpha"], p["w"], p["r"]
        rho = np.hypot(x, y)
        phi1 = np.sqrt(rho * rho + (z + al) ** 2) - r
        phi2 = np.sqrt(rho * rho + (z - al) ** 2) - r
        phi3 = np.maximum(np.abs(z) - al, rho - w)
        return np.minimum(np.minimum(phi1, phi2), phi3)
    raise ValueError(f"unknown shape {kind!r}")


def check_fit(grid: Grid, center, extent, margin: float | None = None) -> None:
    """ValueError unless the box ``center ± extent`` keeps ``margin`` (default 2ε = 3 cells) from
    every wall of ``grid``; the message gives the span, the box and the margin."""
    margin = 2.0 * EPS_CELLS * grid.dx if margin is None else float(margin)
    for i, axis in enumerate("xyz"):
        lo = center[i] - extent[i] - grid.lower[i]
        hi = grid.upper[i] - (center[i] + extent[i])
        if min(lo, hi) < margin:
            raise ValueError(
                f"shape does not fit in the box along {axis}: it spans "
                f"[{center[i] - extent[i]:.6g}, {center[i] + extent[i]:.6g}] in "
                f"[{grid.lower[i]:.6g}, {grid.upper[i]:.6g}], leaving {min(lo, hi):.6g} to the "
                f"nearer wall; at least {margin:.6g} ({margin / grid.dx:g} cells) is needed")


def _check_thin(info: ShapeInfo, stacklevel: int) -> None:
    cells = info.thinnest_cells
    msg = (f"the thinnest part of the {info.family} ({info.thinnest_feature} = "
           f"{info.thickness:.6g}) spans {cells:.3f} cells")
    if cells < MIN_THIN_CELLS:
        raise ValueError(
            f"{msg} < {MIN_THIN_CELLS:g}: the delta bands (2*eps = {2 * EPS_CELLS:g} cells) of its "
            f"two sides overlap completely; refine the grid or thicken the shape")
    if cells < WARN_THIN_CELLS:
        warnings.warn(f"{msg} < {WARN_THIN_CELLS:g}: the delta bands of its two sides overlap",
                      UserWarning, stacklevel=stacklevel + 1)


def _check_curvature(info: ShapeInfo, stacklevel: int) -> None:
    """ValueError (families at a target τ) below MIN_CURVATURE_CELLS, UserWarning below
    WARN_CURVATURE_CELLS; creases (radius 0) are not checked."""
    cells = info.curvature_cells
    if info.min_curvature_radius <= 0.0:
        return
    msg = (f"the smallest curvature radius of the {info.family} ({info.min_curvature_radius:.6g}) spans "
           f"{cells:.3f} cells")
    if cells < MIN_CURVATURE_CELLS and info.target_tau is not None:
        raise ValueError(
            f"{msg} < {MIN_CURVATURE_CELLS:g}: the grid cannot represent its curvature (the discrete bending "
            f"energy of such a spheroid is 13-19 % low); refine the grid, enlarge R0, or start from the "
            f"discocyte family")
    if cells < WARN_CURVATURE_CELLS:
        warnings.warn(f"{msg} < {WARN_CURVATURE_CELLS:g}: its discrete bending energy is off by more than "
                      f"~1 %", UserWarning, stacklevel=stacklevel + 1)


def _build(kind, family, params, target_tau, grid, center, method, stacklevel):
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a vesiflow.grid.Grid, got {type(grid).__name__}")
    method = _check_method(method)
    if kind == "revolved" and method != "exact":
        raise ValueError(f"method must be 'exact' for the {family} family (it has no implicit form to "
                         f"redistance), got {method!r}")
    p = _validate(kind, params)
    c = _center(grid, center)
    inf = _make_info(kind, family, p, c, target_tau, grid, method)
    check_fit(grid, c, inf.extent)
    _check_thin(inf, stacklevel)
    _check_curvature(inf, stacklevel)
    if kind == "revolved":
        phi = _revolved.level_set(family, p["tau"], p["R0"], grid, c, p["perturbation"], int(p["mode"]),
                                  p["phase"])
        return np.ascontiguousarray(phi, dtype=np.float64), inf
    x, y, z = _local(grid, c)
    if method == "exact":
        phi = _exact(kind, p, x, y, z)
    else:
        phi = redistance(_raw(kind, p, x, y, z), grid)
    return np.ascontiguousarray(phi, dtype=np.float64), inf


def _out(phi, inf, info):
    return (phi, inf) if info else phi


def sphere(grid: Grid, radius: float, *, center=None, method: str = "exact", info: bool = False):
    """Sphere of ``radius``: φ = |x − c| − radius."""
    return _out(*_build("sphere", "sphere", {"radius": radius}, None, grid, center, method, 3), info)


def ellipsoid(grid: Grid, a: float, b: float, c: float, *, center=None, method: str = "exact",
              info: bool = False):
    """Ellipsoid with semi-axes ``a, b, c`` along x, y, z (the paper's first shape:
    a = b = 0.35, c = 0.1, τ = 0.643527). Exact distance by the closest-point root."""
    return _out(*_build("ellipsoid", "ellipsoid", {"a": a, "b": b, "c": c}, None, grid, center,
                        method, 3), info)


def torus(grid: Grid, R: float, r: float, *, center=None, method: str = "exact", info: bool = False):
    """Ring torus (0 < r < R), axis along z: φ = sqrt((ρ − R)² + z²) − r."""
    return _out(*_build("torus", "torus", {"R": R, "r": r}, None, grid, center, method, 3), info)


def dumbbell(grid: Grid, alpha: float, w: float, r: float, *, center=None, method: str = "exact",
             info: bool = False):
    """The paper's dumbbell, axis along z: φ = min(φ1, φ2, φ3), balls of radius ``r`` at
    z = ±``alpha`` and the neck cylinder ρ ≤ ``w``, |z| ≤ ``alpha``; requires 0 < w ≤ r and
    alpha > sqrt(r² − w²) (the neck shows between the balls). The paper's α = 0.22,
    w = 0.13, r = 0.18 has τ = 0.765277. Exact distance to the meridian profile."""
    return _out(*_build("dumbbell", "dumbbell", {"alpha": alpha, "w": w, "r": r}, None, grid,
                        center, method, 3), info)


def oblate(grid: Grid, tau: float, *, R0: float = DEFAULT_R0, center=None, method: str = "exact",
           info: bool = False):
    """Oblate spheroid a = b > c (short axis along z) at reduced volume ``tau`` ∈ (0, 1],
    area 4π R0²."""
    kind, p, t = _family_params("oblate", tau, R0)
    return _out(*_build(kind, "oblate", p, t, grid, center, method, 3), info)


def prolate(grid: Grid, tau: float, *, R0: float = DEFAULT_R0, center=None, method: str = "exact",
            info: bool = False):
    """Prolate spheroid a = b < c (long axis along z) at reduced volume ``tau`` ∈ (0, 1],
    area 4π R0²."""
    kind, p, t = _family_params("prolate", tau, R0)
    return _out(*_build(kind, "prolate", p, t, grid, center, method, 3), info)


def dumbbell_family(grid: Grid, tau: float, *, R0: float = DEFAULT_R0,
                    w_over_r: float = PAPER_W_OVER_R, center=None, method: str = "exact",
                    info: bool = False):
    """Dumbbell with the paper's w/r = 0.13/0.18 and α/r solved for ``tau``, area 4π R0².
    Reachable τ: (0, 0.850838) for the paper's w/r (see :func:`family_range`)."""
    kind, p, t = _family_params("dumbbell", tau, R0, w_over_r)
    return _out(*_build(kind, "dumbbell_family", p, t, grid, center, method, 3), info)


def _revolved_family(name, grid, tau, R0, perturbation, mode, seed, center, info):
    kind, p, t = _family_params(name, tau, R0)
    p.update(perturbation=perturbation, mode=mode,
             phase=_revolved.perturbation_phase(seed) if perturbation else 0.0)
    return _out(*_build(kind, name, p, t, grid, center, "exact", 4), info)


def discocyte(grid: Grid, tau: float, *, R0: float = DEFAULT_R0, perturbation: float = 0.0,
              mode: int = 2, seed: int | None = 0, center=None, info: bool = False):
    """The oblate branch's axisymmetric equilibrium at ``tau`` (a biconcave discocyte below
    τ ≈ 0.65; ~[0.503, 1]), area 4π R0², axis along z, revolved from its spectral profile;
    ``perturbation`` (a fraction of R0, default 0) displaces it along the normal by the
    off-axisymmetric mode ``mode`` with a phase drawn from ``default_rng(seed)``."""
    return _revolved_family("discocyte", grid, tau, R0, perturbation, mode, seed, center, info)


def stomatocyte(grid: Grid, tau: float, *, R0: float = DEFAULT_R0, perturbation: float = 0.0,
                mode: int = 2, seed: int | None = 0, center=None, info: bool = False):
    """The stomatocyte branch's axisymmetric equilibrium at ``tau`` (a cup with an
    invagination, below the fold at τ ≈ 0.661), area 4π R0², axis along z (the mouth at +z or
    −z as the profile runs); ``perturbation``, ``mode``, ``seed`` as for :func:`discocyte`."""
    return _revolved_family("stomatocyte", grid, tau, R0, perturbation, mode, seed, center, info)


def family(name: str, grid: Grid, tau: float, **kwargs):
    """``family("oblate" | "prolate" | "dumbbell" | "discocyte" | "stomatocyte", grid, tau,
    **kwargs)``: the family member at ``tau``; keyword arguments as for :func:`oblate`,
    :func:`prolate`, :func:`dumbbell_family`, :func:`discocyte`, :func:`stomatocyte`."""
    funcs = {"oblate": oblate, "prolate": prolate, "dumbbell": dumbbell_family,
             "dumbbell_family": dumbbell_family, "discocyte": discocyte, "stomatocyte": stomatocyte}
    if name not in funcs:
        raise ValueError(f"unknown family {name!r}: expected one of {_FAMILIES}")
    return funcs[name](grid, tau, **kwargs)


def geometry(name: str, *, center=None, **params) -> ShapeInfo:
    """Exact geometry without a grid.

    ``geometry("ellipsoid", a=0.35, b=0.35, c=0.1).tau``; names: "sphere" (radius),
    "ellipsoid" (a, b, c), "torus" (R, r), "dumbbell" (alpha, w, r), "oblate" / "prolate"
    (tau, R0=DEFAULT_R0), "dumbbell_family" (tau, R0=DEFAULT_R0, w_over_r). The result's
    :meth:`ShapeInfo.level_set` puts it on a grid.
    """
    c = None if center is None else _center(None, center)
    if name in REVOLVED:
        extra = set(params) - {"tau", "R0", "perturbation", "mode"}
        if "tau" not in params or extra:
            raise ValueError(f"geometry({name!r}) needs tau= (and optionally R0=, perturbation=, mode=), "
                             f"got {sorted(params)}")
        kind, p, t = _family_params(name, params["tau"], params.get("R0", DEFAULT_R0))
        p.update(perturbation=params.get("perturbation", 0.0), mode=params.get("mode", 2))
        return _make_info(kind, name, _validate(kind, p), c, t)
    if name in ("oblate", "prolate", "dumbbell_family"):
        if "tau" not in params:
            raise ValueError(f"geometry({name!r}) needs tau=")
        extra = set(params) - {"tau", "R0", "w_over_r"}
        if extra or (name != "dumbbell_family" and "w_over_r" in params):
            raise ValueError(f"unexpected parameters for {name!r}: {sorted(params)}")
        kind, p, t = _family_params(name, params["tau"], params.get("R0", DEFAULT_R0),
                                    params.get("w_over_r", PAPER_W_OVER_R))
        return _make_info(kind, name, p, c, t)
    expected = {"sphere": {"radius"}, "ellipsoid": {"a", "b", "c"}, "torus": {"R", "r"},
                "dumbbell": {"alpha", "w", "r"}}
    if name not in expected:
        raise ValueError(f"unknown shape {name!r}: expected one of "
                         f"{sorted(expected) + ['oblate', 'prolate', 'dumbbell_family']}")
    if set(params) != expected[name]:
        raise ValueError(f"{name} needs exactly the parameters {sorted(expected[name])}, "
                         f"got {sorted(params)}")
    p = _validate(name, params)
    return _make_info(name, name, p, c, None)


def level_set(grid: Grid, info: ShapeInfo, *, center=None, method: str = "exact"):
    """φ of a :class:`ShapeInfo` (e.g. from :func:`geometry`) on ``grid``."""
    return info.level_set(grid, center=center, method=method)


# =====================================================================================
# redistancing
# =====================================================================================
def redistance(phi: np.ndarray, grid: Grid, order: int = 2) -> np.ndarray:
    """Signed distance with the zero level set and the sign of ``phi``, by fast marching
    (scikit-fmm, ``skfmm.distance(phi, dx=grid.spacing, order=order)``): the paper's initial
    redistancing. Near the interface the result is off by up to about 0.35 Δx (measured in the
    tests against the exact distances of the built-in shapes, N = 32–128; the maximum stays a
    fixed fraction of Δx under refinement) and the error is not smooth from cell to cell, which
    shows in second derivatives (curvature); prefer the exact distances of the shape functions
    where one exists."""
    import skfmm

    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a vesiflow.grid.Grid, got {type(grid).__name__}")
    phi = np.asarray(phi, dtype=np.float64)
    if phi.shape != grid.shape:
        raise ValueError(f"phi must have the grid's shape {grid.shape}, got {phi.shape}")
    if not np.all(np.isfinite(phi)):
        raise ValueError("phi must be finite everywhere")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    if not (np.any(phi < 0) and np.any(phi > 0)):
        raise ValueError("phi has no zero level set on the grid (it does not change sign)")
    d = skfmm.distance(phi, dx=grid.spacing, order=order)
    return np.ascontiguousarray(np.asarray(d), dtype=np.float64)
