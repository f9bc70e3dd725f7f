"""Numerical verification of the membrane forces: a convergence table and a plot.

Six checks, each measured at several N (cells per axis on [0, 1]³), every error dimensionless:

1. **sphere** — the bending force vanishes in the limit (H² = 4G, Δ_Γ H = 0);
2. **torus** — the Clifford torus (R/r = √2) is a critical point of the Willmore functional:
   its density 2Δ_Γ H + H(H² − 4G) vanishes on Γ; for R/r = 2 it equals the closed form
   ``R(R² − 2a²)/(a³ρ³)`` (a the tube radius of the level set, ρ the distance to the axis);
3. **virtual work** — ``d/dt E(φ)`` under ``φ_t = −u·Dφ`` (centred finite difference in t)
   against ``−∫F·u dx`` for rigid, divergence-free and compressive u, bending and elastic;
4. **eq 2 vs eq 27** — the volumic and intrinsic bending densities against each other, on the
   paper's ellipsoid and dumbbell (and a mild ellipsoid);
5. **extension** — replacing φ by φ·g (g = 1 + 0.3 sin 2πx > 0) leaves the shape derivative
   unchanged while |∇φ| off Γ changes;
6. **Stokes** — the Stokes formula for surfaces (eq 13) and the symmetry of Δ_Γ (eq 14).

Norms: ``‖f‖_δ = (Σ f² δ_ε / Σ δ_ε)^{1/2}`` is the surface RMS of a cell field f; force scales
are ``‖H³‖_δ`` (RMS of the discrete H³, = 8/R³ on a sphere) and ``∫|H|³ ds ≈ Σ |H|³ δ_ε Δx³``.
A virtual-work error is ``|dE/dt + ∫F·u| / Σ |F||u| Δx³`` (the denominator bounds |∫F·u|).

Test fields are the exact signed distances of :mod:`vesiflow.model.shapes`, centred at
``(0.5, 0.5, 0.5) + CENTER_OFFSET`` (off the grid's symmetry planes); shapes needs 2ε between a
shape and the walls, so the tori and the paper's shapes need N ≥ 32.

Command line::

    python -m vesiflow.analysis.verify --out DIR [--ns 32 64 128]

writes ``DIR/force_verification.nc`` (variables ``error(case, N)``, ``rate(case)``, ``timing``)
and ``DIR/force_verification.png`` (log–log errors against N).
"""

from __future__ import annotations

import argparse
import logging
import time
import warnings
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.numerics import _stencils, forces, levelset, regularization

__all__ = [
    "CENTER_OFFSET",
    "DEFAULT_NS",
    "EPS_FIXED",
    "CASES",
    "sphere_phi",
    "torus_phi",
    "torus_exact",
    "ellipsoid_phi",
    "ellipsoid_quadric_phi",
    "dumbbell_phi",
    "dumbbell_crease_distance",
    "velocity_fields",
    "energy_rate",
    "check_sphere",
    "check_torus",
    "check_virtual_work",
    "check_eq2_vs_eq27",
    "check_extension",
    "check_stokes",
    "timing",
    "run",
    "plot",
    "main",
]

log = logging.getLogger(__name__)

#: Offset of the test shapes from the box centre, off the grid's symmetry planes.
CENTER_OFFSET = (0.0123, -0.0071, 0.0042)
DEFAULT_NS = (32, 64, 128)
#: The fixed delta half-width of the "fixed ε" virtual-work cases: 1.5 Δx at N = 32.
EPS_FIXED = 1.5 / 32

SPHERE_R = 0.25
#: Tube radii of the tori: R/r = 2 (r = 0.13) and the Clifford torus R/r = √2 (r = 0.16), both
#: as large as [0, 1]³ allows with 2ε to the walls at N = 32 (the Clifford hole, R − r = 0.066,
#: spans only 2 cells at N = 32).
TORUS_r = 0.13
CLIFFORD_r = 0.16
ELLIPSOID_MILD = (0.3, 0.25, 0.2)
PAPER_ELLIPSOID = (0.35, 0.35, 0.1)
PAPER_DUMBBELL = (0.22, 0.13, 0.18)          # alpha, w, r
#: Cells closer than this to a crease circle of the dumbbell are left out of the masked norm.
DUMBBELL_CREASE_MARGIN = 0.06


# =====================================================================================
# test fields
# =====================================================================================
def _center(grid: Grid) -> np.ndarray:
    return grid.center + np.asarray(CENTER_OFFSET)


def _rel(grid: Grid, center=None) -> np.ndarray:
    c = _center(grid) if center is None else np.asarray(center, dtype=float)
    X, Y, Z = grid.mesh()
    return np.stack([X - c[0], Y - c[1], Z - c[2]])


def _quiet(fn, *args, **kwargs):
    """Call a :mod:`vesiflow.model.shapes` constructor at the test centre, silencing its thinness
    warning (the Clifford torus hole spans 4 cells at N = 32: that under-resolution is part of
    what the table measures)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="the thinnest part", category=UserWarning)
        return fn(*args, center=tuple(_center(args[0])), **kwargs)


def sphere_phi(grid: Grid, radius: float = SPHERE_R) -> np.ndarray:
    """Signed distance to a sphere (φ < 0 inside), shape ``grid.shape`` (:func:`shapes.sphere`)."""
    return _quiet(shapes.sphere, grid, radius=radius)


def torus_phi(grid: Grid, R: float, r: float) -> np.ndarray:
    """Signed distance to the torus ``(ρ − R)² + z² = r²`` about the z axis (:func:`shapes.torus`)."""
    return _quiet(shapes.torus, grid, R=R, r=r)


def torus_exact(grid: Grid, R: float, r: float, alpha: float = 1.0) -> dict:
    """Torus about the z axis: signed distance and closed forms on the level sets of φ.

    The level set through a point is the torus of tube radius ``a = φ + r`` (same R); on it
    ``H = 1/a + cos θ/ρ``, ``G = cos θ/(a ρ)`` with ``cos θ = (ρ − R)/a``, and

        2Δ_Γ H + H(H² − 4G) = R (R² − 2a²) / (a³ ρ³),

    which vanishes for every θ iff R = √2 a (the Clifford torus). The total normal force
    ``∫_Γ (2Δ_Γ H + H(H² − 4G)) ds = 4π² R² (R² − 2a²) / (a² (R² − a²)^{3/2})``.
    """
    x = _rel(grid)
    rho = np.hypot(x[0], x[1])
    phi = torus_phi(grid, R, r)
    a = np.maximum(phi + r, 1e-300)
    rho_s = np.maximum(rho, 1e-300)
    density = alpha * R * (R * R - 2 * a * a) / (a ** 3 * rho_s ** 3)
    mean = 1.0 / a + (rho - R) / (a * rho_s)
    total = alpha * 4 * np.pi ** 2 * R ** 2 * (R ** 2 - 2 * r ** 2) / (r ** 2 * (R ** 2 - r ** 2) ** 1.5)
    return {"phi": phi, "density": density, "H": mean, "total": float(total), "rho": rho}


def ellipsoid_phi(grid: Grid, a: float, b: float, c: float) -> np.ndarray:
    """Exact signed distance to the ellipsoid with semi-axes (a, b, c) (:func:`shapes.ellipsoid`)."""
    return _quiet(shapes.ellipsoid, grid, a=a, b=b, c=c)


def ellipsoid_quadric_phi(grid: Grid, a: float, b: float, c: float) -> np.ndarray:
    """``c (√(Σ (x_i/a_i)²) − 1)``: same zero level set, smooth (not a distance) extension."""
    x = _rel(grid)
    ax2 = np.array([a, b, c], dtype=float)[:, None, None, None] ** 2
    return c * (np.sqrt(np.einsum("i...,i...->...", x * x, 1.0 / ax2)) - 1.0)


def dumbbell_phi(grid: Grid, alpha: float, w: float, r: float) -> np.ndarray:
    """Exact signed distance to the paper's dumbbell (:func:`shapes.dumbbell`), axis z."""
    return _quiet(shapes.dumbbell, grid, alpha=alpha, w=w, r=r)


def dumbbell_crease_distance(grid: Grid, alpha: float, w: float, r: float) -> np.ndarray:
    """Distance of each cell centre to the nearer crease circle (ρ = w, |z| = α − √(r² − w²))."""
    x = _rel(grid)
    return np.hypot(np.hypot(x[0], x[1]) - w, np.abs(x[2]) - (alpha - np.sqrt(r * r - w * w)))


def velocity_fields(grid: Grid) -> dict:
    """Smooth test velocities, each ``(3, *grid.shape)``, about the shapes' centre.

    ``translation`` and ``rotation`` (rigid), ``solenoidal`` (pure strain (x, y, −2z) plus a
    divergence-free sine field) and ``compressive`` (div u ≠ 0, it changes R/r of a torus).
    """
    x = _rel(grid)
    X, Y, Z = grid.mesh()
    tw = 2.0 * np.pi
    one = np.ones(grid.shape)
    rho2 = x[0] ** 2 + x[1] ** 2
    return {
        "translation": np.stack([0.8 * one, -0.5 * one, 0.3 * one]),
        "rotation": np.cross(np.array([0.3, -0.5, 0.8])[:, None, None, None], x, axis=0),
        "solenoidal": np.stack([x[0] + 0.1 * np.sin(tw * Y + 0.3),
                                x[1] + 0.1 * np.sin(tw * Z + 0.7),
                                -2.0 * x[2] + 0.1 * np.sin(tw * X + 1.1)]),
        "compressive": np.stack([10.0 * x[0] * rho2, 10.0 * x[1] * rho2, 0.3 * x[2]]),
    }


def energy_rate(energy: Callable[[np.ndarray], float], phi: np.ndarray, phi_t: np.ndarray,
                step: float, order: int = 2) -> float:
    """d/dt E(φ + t φ_t) at t = 0 by a centred difference of step ``step`` (order 2 or 4)."""
    if order == 2:
        return (energy(phi + step * phi_t) - energy(phi - step * phi_t)) / (2.0 * step)
    if order == 4:
        e = [energy(phi + k * step * phi_t) for k in (-2, -1, 1, 2)]
        return (e[0] - 8.0 * e[1] + 8.0 * e[2] - e[3]) / (12.0 * step)
    raise ValueError(f"order must be 2 or 4, got {order}")


# =====================================================================================
# norms
# =====================================================================================
def _rms(f: np.ndarray, delta: np.ndarray) -> float:
    return float(np.sqrt(np.sum(f * f * delta) / np.sum(delta)))


def _vec_abs(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("i...,i...->...", v, v))


def _work_scale(F: np.ndarray, u: np.ndarray, grid: Grid) -> float:
    return float(np.sum(_vec_abs(F) * _vec_abs(u)) * grid.cell_volume)


# =====================================================================================
# the six checks (one N each)
# =====================================================================================
def check_sphere(n: int, delta: str = "renormalised") -> dict:
    """Check 1: ‖f_c‖_δ and max|f_c| in the band over 8/R³ (α = 1, c0 = 0), eq 27 and eq 2."""
    grid = Grid(n)
    geo = forces.MembraneGeometry(sphere_phi(grid), grid, delta=delta)
    band = geo.delta_field > 0
    scale = 8.0 / SPHERE_R ** 3
    out = {}
    for form in forces.BENDING_FORMS:
        f = forces.bending_density(None, grid, form=form, geometry=geo)
        out[f"sphere_{form}_rms"] = _rms(f, geo.delta_field) / scale
        out[f"sphere_{form}_max"] = float(np.abs(f[band]).max()) / scale
    return out


def check_torus(n: int, delta: str = "renormalised") -> dict:
    """Check 2: bending density against the closed form on the level sets, Clifford and R/r = 2.

    ``*_pointwise``: ‖f_c − f_exact‖_δ / ‖H³‖_δ; ``*_total``: |Σ f_c δ Δx³ − Φ| / ∫|H|³ds with
    Φ the closed-form total normal force (0 for Clifford); ``*_rms``: ‖f_c‖_δ / ‖H³‖_δ, which
    → 0 for the Clifford torus (its density is O(φ) off Γ, so the band RMS is O(ε) = O(Δx)) and
    tends to a non-zero limit for R/r = 2.
    """
    grid = Grid(n)
    out = {}
    for name, r, ratio in (("clifford", CLIFFORD_r, np.sqrt(2.0)), ("torus2", TORUS_r, 2.0)):
        ex = torus_exact(grid, ratio * r, r)
        geo = forces.MembraneGeometry(ex["phi"], grid, delta=delta)
        d = geo.delta_field
        f = forces.bending_density(None, grid, geometry=geo)
        h3 = geo.H ** 3
        out[f"{name}_pointwise"] = _rms(f - ex["density"], d) / _rms(h3, d)
        out[f"{name}_total"] = abs(geo.integrate(f * d) - ex["total"]) / geo.integrate(np.abs(h3) * d)
        out[f"{name}_rms"] = _rms(f, d) / _rms(h3, d)
    return out


def _torus_for_work(grid: Grid, stretched: bool) -> np.ndarray:
    phi = torus_phi(grid, 2.0 * TORUS_r, TORUS_r)
    if stretched:  # |∇φ| ≠ 1 and varying along Γ: a non-zero, non-uniform tension
        X, Y, _ = grid.mesh()
        phi = phi * (1.15 + 0.2 * np.sin(2 * np.pi * X + 0.4) * np.cos(2 * np.pi * Y - 0.3))
    return phi


def check_virtual_work(n: int, energy: str = "bending", form: str | None = None, delta: str = "eq21",
                       eps: float | None = EPS_FIXED, fields: Iterable[str] | None = None) -> dict:
    """Check 3: ``|dE/dt + ∫F·u| / Σ|F||u|Δx³`` for each test velocity (one N).

    ``energy="bending"`` on the torus R/r = 2 (form "eq27" or "eq2"); ``energy="elastic"`` on
    the same torus with φ multiplied by ``1.15 + 0.2 sin(2πx + 0.4) cos(2πy − 0.3)`` (form
    "paper" or "variational"). ``eps``: :data:`EPS_FIXED` (default: the continuum identity is
    exact at finite ε for the eq-21 delta, so refining at fixed ε isolates the discretisation)
    or None (ε = 1.5 Δx, the production setting). dE/dt is a centred difference in t of
    order 2 with the step ``1e-4 Δx / max|φ_t|`` (bending) or ``1e-5 Δx / max|φ_t|`` (elastic: the
    finite difference of the C¹ energy then stays below ~1e-11, the floor of the variational check).
    For ``form="paper"`` the key ``compressive_pressure`` is the error left after adding the
    continuum correction ``∫ p div u``, ``p = (σ|∇φ| − E)(1/ε)ζ(φ/ε)`` (eq21, r0 = 1).
    Also returns ``<field>_work`` = |∫F·u| / Σ|F||u|Δx³ (how far from zero the virtual work is;
    for rigid u it is the net force / torque, which vanishes in the limit).
    """
    grid = Grid(n)
    form = form or ("eq27" if energy == "bending" else "paper")
    phi = _torus_for_work(grid, stretched=(energy == "elastic"))
    geo = forces.MembraneGeometry(phi, grid, eps=eps, delta=delta)
    if energy == "bending":
        F = forces.bending_force(None, grid, form=form, geometry=geo)
        E = lambda p: forces.bending_energy(p, grid, delta=delta, eps=eps)  # noqa: E731
        rel_step = 1e-4
    elif energy == "elastic":
        F = forces.elastic_force(None, grid, form=form, geometry=geo)
        E = lambda p: forces.elastic_energy(p, grid, delta=delta, eps=eps)  # noqa: E731
        rel_step = 1e-5
    else:
        raise ValueError(f"energy must be 'bending' or 'elastic', got {energy!r}")
    us = velocity_fields(grid)
    names = list(us) if fields is None else list(fields)
    out = {}
    for name in names:
        u = us[name]
        phi_t = -np.einsum("i...,i...->...", u, geo.grad)
        step = rel_step * grid.dx / np.abs(phi_t).max()
        lhs = energy_rate(E, phi, phi_t, step)
        work = geo.integrate(np.einsum("i...,i...->...", F, u))
        scale = _work_scale(F, u, grid)
        out[name] = abs(lhs + work) / scale
        out[f"{name}_work"] = abs(work) / scale
        if name == "compressive" and energy == "elastic" and form == "paper" and delta == "eq21":
            sigma = geo.norm - 1.0
            p = (sigma * geo.norm - 0.5 * sigma ** 2) * regularization.cutoff(phi / geo.eps) / geo.eps
            correction = geo.integrate(p * _stencils.divergence(u, grid.spacing))
            out["compressive_pressure"] = abs(lhs + work + correction) / scale
    return out


def check_eq2_vs_eq27(n: int, delta: str = "renormalised") -> dict:
    """Check 4: ``‖f_eq2 − f_eq27‖_δ / ‖f_eq27‖_δ`` on several shapes (one N).

    ``ellipsoid``: mild triaxial (0.3, 0.25, 0.2); ``paper_ellipsoid``: (0.35, 0.35, 0.1),
    exact distance, and ``paper_ellipsoid_quadric``: the same surface with the smooth
    extension c(√q − 1) (no focal singularity inside the rim); ``paper_dumbbell``: all band
    cells; ``paper_dumbbell_smooth``: cells farther than :data:`DUMBBELL_CREASE_MARGIN` from
    the crease circles (the density is singular on the creases).
    """
    grid = Grid(n)
    cases = {
        "ellipsoid": (ellipsoid_phi(grid, *ELLIPSOID_MILD), None),
        "paper_ellipsoid": (ellipsoid_phi(grid, *PAPER_ELLIPSOID), None),
        "paper_ellipsoid_quadric": (ellipsoid_quadric_phi(grid, *PAPER_ELLIPSOID), None),
    }
    db = dumbbell_phi(grid, *PAPER_DUMBBELL)
    cases["paper_dumbbell"] = (db, None)
    cases["paper_dumbbell_smooth"] = (db, dumbbell_crease_distance(grid, *PAPER_DUMBBELL) > DUMBBELL_CREASE_MARGIN)
    out = {}
    for name, (phi, mask) in cases.items():
        geo = forces.MembraneGeometry(phi, grid, delta=delta)
        f27 = forces.bending_density(None, grid, form="eq27", geometry=geo)
        f2 = forces.bending_density(None, grid, form="eq2", geometry=geo)
        d = geo.delta_field if mask is None else geo.delta_field * mask
        out[name] = _rms(f2 - f27, d) / _rms(f27, d)
    return out


def check_extension(n: int, delta: str = "renormalised") -> dict:
    """Check 5: φ → φ·g, g = 1 + 0.3 sin 2πx, on the torus R/r = 2 (eq-27 bending force).

    ``weak``: max over the test velocities of ``|∫(F[φg] − F[φ])·u| / Σ|F[φ]||u|Δx³``;
    ``total``: difference of Σ f δ Δx³ over ∫|H|³ds; ``pointwise``: ‖f[φg] − f[φ]‖_δ/‖f[φ]‖_δ
    (O(Δx): the level sets differ off Γ); ``stretch``: max over the band of ||∇(φg)| − |∇φ||
    (O(1): the extension does change); ``eq2_flux``: ‖T[φg] − T[φ]‖_δ/‖T[φ]‖_δ for the
    tangential flux T = P∇(A'(H)|∇φ|)/|∇φ| of eq 2 (O(1): eq 2's integrand depends on the
    extension, only its divergence combination does not).
    """
    grid = Grid(n)
    phi = torus_phi(grid, 2.0 * TORUS_r, TORUS_r)
    X = grid.mesh()[0]
    geos = [forces.MembraneGeometry(p, grid, delta=delta) for p in (phi, phi * (1.0 + 0.3 * np.sin(2 * np.pi * X)))]
    Fs = [forces.bending_force(None, grid, geometry=g) for g in geos]
    fs = [forces.bending_density(None, grid, geometry=g) for g in geos]
    d0 = geos[0].delta_field
    weak = 0.0
    for u in velocity_fields(grid).values():
        diff = geos[0].integrate(np.einsum("i...,i...->...", Fs[1] - Fs[0], u))
        weak = max(weak, abs(diff) / _work_scale(Fs[0], u, grid))
    scale = geos[0].integrate(np.abs(geos[0].H) ** 3 * d0)
    band = (geos[0].delta_field > 0) | (geos[1].delta_field > 0)

    def flux(g):
        p = g.gradient(2.0 * g.H * g.norm)
        return (p - np.einsum("i...,i...->...", p, g.n) * g.n) / g.safe_norm
    t0, t1 = flux(geos[0]), flux(geos[1])
    return {
        "weak": weak,
        "total": abs(geos[1].integrate(fs[1] * geos[1].delta_field) - geos[0].integrate(fs[0] * d0)) / scale,
        "pointwise": _rms(fs[1] - fs[0], d0) / _rms(fs[0], d0),
        "stretch": float(np.abs(geos[1].norm - geos[0].norm)[band].max()),
        "eq2_flux": _rms(_vec_abs(t1 - t0), d0) / _rms(_vec_abs(t0), d0),
    }


def check_stokes(n: int) -> dict:
    """Check 6: eq 13 and eq 14 on the mild ellipsoid with smooth f, g, v (one N).

    ``stokes``: |Σ (f div_Γ v + v·∇_Γ f − H f v·n) δ| / Σ (|f div_Γ v| + |H f v·n|) δ;
    ``symmetry``: |Σ (f Δ_Γ g − g Δ_Γ f) δ| / Σ |f Δ_Γ g| δ; both with the eq-21 delta at the
    fixed ε = :data:`EPS_FIXED` (Appendix 1: the volumic identities are then exact at finite ε,
    only the discretisation is measured), and with the suffix ``_production`` for the
    renormalised delta at ε = 1.5 Δx (adds the grid aliasing of ζ, ~1e-4).
    """
    grid = Grid(n)
    phi = ellipsoid_phi(grid, *ELLIPSOID_MILD)
    X, Y, Z = grid.mesh()
    tw = 2 * np.pi
    f = np.cos(tw * X) * np.sin(tw * Y + 0.5) + Z
    g = Y * Y + np.sin(3 * X)
    v = np.stack([np.sin(tw * Y), np.cos(tw * Z) * X, np.sin(tw * X + Y)])
    div_v = levelset.tangential_divergence(v, phi, grid)
    out = {}
    for suffix, delta, eps in (("", "eq21", EPS_FIXED), ("_production", "renormalised", None)):
        geo = forces.MembraneGeometry(phi, grid, eps=eps, delta=delta)
        d = geo.delta_field
        vn = np.einsum("i...,i...->...", v, geo.n)
        grad_f = np.einsum("i...,i...->...", v, geo.tangential_gradient(f))
        stokes = np.sum((f * div_v + grad_f - geo.H * f * vn) * d)
        stokes_scale = np.sum((np.abs(f * div_v) + np.abs(geo.H * f * vn)) * d)
        lb_f, lb_g = geo.laplace_beltrami(f), geo.laplace_beltrami(g)
        out["stokes" + suffix] = float(abs(stokes) / stokes_scale)
        out["symmetry" + suffix] = float(abs(np.sum((f * lb_g - g * lb_f) * d)) / np.sum(np.abs(f * lb_g) * d))
    return out


# =====================================================================================
# cost
# =====================================================================================
def timing(n: int = 64, repeat: int = 3) -> dict:
    """Best-of-``repeat`` wall time (s) of the force evaluations at N³ (sphere, renormalised).

    ``geometry``: a :class:`~vesiflow.numerics.forces.MembraneGeometry` with n, ∇n, H, G and δ_ε;
    ``bending_eq27``, ``bending_eq2``, ``elastic_paper``, ``elastic_variational``: each force
    on top of that (shared) geometry; ``bending_and_elastic``: a full time step's membrane
    forces from φ (geometry + eq-27 bending + variational elastic).
    """
    grid = Grid(n)
    phi = sphere_phi(grid)
    ops = {
        "bending_eq27": lambda g: forces.bending_force(None, grid, geometry=g),
        "bending_eq2": lambda g: forces.bending_force(None, grid, form="eq2", geometry=g),
        "elastic_paper": lambda g: forces.elastic_force(None, grid, geometry=g),
        "elastic_variational": lambda g: forces.elastic_force(None, grid, form="variational", geometry=g),
    }
    best = dict.fromkeys(["geometry", *ops, "bending_and_elastic"], np.inf)
    for _ in range(repeat):
        t0 = time.perf_counter()
        geo = forces.MembraneGeometry(phi, grid)
        geo.H, geo.G, geo.delta_field   # noqa: B018 (fill the cache)
        best["geometry"] = min(best["geometry"], time.perf_counter() - t0)
        for name, op in ops.items():
            t0 = time.perf_counter()
            op(geo)
            best[name] = min(best[name], time.perf_counter() - t0)
        t0 = time.perf_counter()
        geo = forces.MembraneGeometry(phi, grid)
        forces.bending_force(None, grid, geometry=geo)
        forces.elastic_force(None, grid, form="variational", geometry=geo)
        best["bending_and_elastic"] = min(best["bending_and_elastic"], time.perf_counter() - t0)
    return best


# =====================================================================================
# the table
# =====================================================================================
#: case name → (check, function of N returning the value, description, expected behaviour).
def _vw(energy, form, delta, eps, field):
    return lambda n: check_virtual_work(n, energy, form, delta, eps, fields=[field])


def _case_table() -> dict:
    cases: dict[str, tuple] = {}
    for key in ("eq27_rms", "eq27_max", "eq2_rms"):
        cases[f"sphere_{key}"] = (1, lambda n, k=key: check_sphere(n)[f"sphere_{k}"],
                                  f"sphere R = {SPHERE_R}: bending density {key.replace('_', ' ')} / (8/R^3)", "-> 0, O(h^2)")
    for key, text, expect in (
            ("clifford_pointwise", "Clifford torus: RMS(f - closed form) / RMS(H^3)", "O(h^2)"),
            ("clifford_total", "Clifford torus: |total normal force| / int|H|^3 (closed form 0)", "O(h^2)"),
            ("clifford_rms", "Clifford torus: RMS f / RMS(H^3) (vanishes in the limit)", "-> 0, O(h)"),
            ("torus2_pointwise", "torus R/r = 2: RMS(f - closed form) / RMS(H^3)", "O(h^2)"),
            ("torus2_total", "torus R/r = 2: |total normal force - closed form| / int|H|^3", "O(h^2)"),
            ("torus2_rms", "torus R/r = 2: RMS f / RMS(H^3) (does not vanish)", "-> const > 0")):
        cases[key] = (2, lambda n, k=key: check_torus(n)[k], text, expect)
    for field in ("translation", "rotation", "solenoidal", "compressive"):
        cases[f"vw_bending_eq27_fixed_eps_{field}"] = (
            3, (lambda n, f=field: _vw("bending", "eq27", "eq21", EPS_FIXED, f)(n)[f]),
            f"virtual work, bending eq 27, eq21 delta, eps = 1.5/32 fixed, u = {field}", "O(h^2)")
        cases[f"vw_bending_eq2_fixed_eps_{field}"] = (
            3, (lambda n, f=field: _vw("bending", "eq2", "eq21", EPS_FIXED, f)(n)[f]),
            f"virtual work, bending eq 2, eq21 delta, eps = 1.5/32 fixed, u = {field}", "O(h^2)")
        cases[f"vw_bending_eq27_production_{field}"] = (
            3, (lambda n, f=field: _vw("bending", "eq27", "renormalised", None, f)(n)[f]),
            f"virtual work, bending eq 27, renormalised delta, eps = 1.5 dx, u = {field}",
            "~1e-2 floor (grid aliasing of zeta at eps/dx = 1.5)")
        cases[f"vw_elastic_variational_{field}"] = (
            3, (lambda n, f=field: _vw("elastic", "variational", "renormalised", None, f)(n)[f]),
            f"virtual work, elastic variational form, renormalised delta, eps = 1.5 dx, u = {field}",
            "round-off (finite-difference floor ~1e-11)")
    for field in ("translation", "rotation"):
        cases[f"rigid_bending_eq27_fixed_eps_{field}_work"] = (
            3, (lambda n, f=field: _vw("bending", "eq27", "eq21", EPS_FIXED, f)(n)[f"{f}_work"]),
            f"|int F.u| / sum|F||u| for the rigid u = {field}, bending eq 27 (net force / torque)", "-> 0, O(h^2)")
    for field in ("translation", "rotation", "solenoidal"):
        cases[f"vw_elastic_paper_fixed_eps_{field}"] = (
            3, (lambda n, f=field: _vw("elastic", "paper", "eq21", EPS_FIXED, f)(n)[f]),
            f"virtual work, elastic paper form, eq21 delta, eps = 1.5/32 fixed, u = {field}", "O(h^2)")
    cases["vw_elastic_paper_fixed_eps_compressive"] = (
        3, (lambda n: _vw("elastic", "paper", "eq21", EPS_FIXED, "compressive")(n)["compressive"]),
        "virtual work, elastic paper form, compressive u (form is exact only modulo a gradient)", "O(1)")
    cases["vw_elastic_paper_fixed_eps_compressive_with_pressure"] = (
        3, (lambda n: _vw("elastic", "paper", "eq21", EPS_FIXED, "compressive")(n)["compressive_pressure"]),
        "same, after adding the continuum gradient term int p div u", "O(h^2)")
    for key, text, expect in (
            ("ellipsoid", "eq 2 vs eq 27, ellipsoid (0.3, 0.25, 0.2)", "O(h^2)"),
            ("paper_ellipsoid", "eq 2 vs eq 27, paper ellipsoid (0.35, 0.35, 0.1), signed distance",
             "O(1) up to N = 128 (rim radius c^2/a = 0.029 unresolved)"),
            ("paper_ellipsoid_quadric", "eq 2 vs eq 27, paper ellipsoid, smooth quadric extension",
             "pre-asymptotic up to N = 128"),
            ("paper_dumbbell", "eq 2 vs eq 27, paper dumbbell, whole band", "O(1) (creases)"),
            ("paper_dumbbell_smooth", f"eq 2 vs eq 27, paper dumbbell, > {DUMBBELL_CREASE_MARGIN} from the creases",
             "O(h^2)")):
        cases[f"eq2_vs_eq27_{key}"] = (4, lambda n, k=key: check_eq2_vs_eq27(n)[k], text, expect)
    for key, text, expect in (
            ("weak", "phi -> phi g: max_u |int (F[phi g] - F[phi]).u| / sum |F||u|", "O(h^2)"),
            ("total", "phi -> phi g: total normal force difference / int|H|^3", "O(h^2)"),
            ("pointwise", "phi -> phi g: RMS f difference in the band (level sets differ off Gamma)", "O(h)"),
            ("stretch", "phi -> phi g: max | |grad(phi g)| - |grad phi| | in the band", "O(1), ~0.3"),
            ("eq2_flux", "phi -> phi g: RMS difference of eq 2's tangential flux", "O(1)")):
        cases[f"extension_{key}"] = (5, lambda n, k=key: check_extension(n)[k], text, expect)
    for key, text, expect in (
            ("stokes", "Stokes formula for surfaces (eq 13), eq21 delta, eps = 1.5/32 fixed", "O(h^2)"),
            ("symmetry", "symmetry of Laplace-Beltrami (eq 14), eq21 delta, eps = 1.5/32 fixed", "O(h^2)"),
            ("stokes_production", "eq 13, renormalised delta, eps = 1.5 dx", "O(h^2) to a ~1e-4 floor"),
            ("symmetry_production", "eq 14, renormalised delta, eps = 1.5 dx", "O(h^2) to a ~1e-4 floor")):
        cases[f"surface_{key}"] = (6, lambda n, k=key: check_stokes(n)[k], text, expect)
    return cases


CASES = tuple(_case_table())


def _observed_rate(ns, errors) -> float:
    ns, errors = np.asarray(ns, float), np.asarray(errors, float)
    ok = np.isfinite(errors) & (errors > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(-np.polyfit(np.log(ns[ok]), np.log(errors[ok]), 1)[0])


def run(ns: Iterable[int] = DEFAULT_NS, cases: Iterable[str] | None = None, timing_n: int | None = 64):
    """Measure every case at every N; return an ``xarray.Dataset`` (CF attributes, provenance).

    Variables: ``error(case, N)``, ``rate(case)`` (least-squares slope of log error against
    log 1/N), ``check(case)``, and, unless ``timing_n`` is None, ``timing(force)`` at that N.
    Checks sharing one N are recomputed per case (simple, not fast: N = 128 takes minutes).
    """
    import xarray as xr

    from vesiflow.runs import io

    ns = [int(n) for n in ns]
    table = _case_table()
    names = list(table) if cases is None else list(cases)
    unknown = [c for c in names if c not in table]
    if unknown:
        raise ValueError(f"unknown cases {unknown}; known: {list(table)}")
    cache: dict = {}
    errors = np.full((len(names), len(ns)), np.nan)
    for j, n in enumerate(ns):
        for i, name in enumerate(names):
            t0 = time.perf_counter()
            errors[i, j] = _memo(cache, name, n, table)
            log.info("%s N=%d: %.3e (%.1f s)", name, n, errors[i, j], time.perf_counter() - t0)
    rates = np.array([_observed_rate(ns, e) for e in errors])
    ds = xr.Dataset(
        {
            "error": (("case", "N"), errors, {"long_name": "dimensionless error of the verification case",
                                              "units": "1"}),
            "rate": (("case",), rates, {"long_name": "observed order: least-squares slope of log(error) "
                                                     "against log(1/N)", "units": "1"}),
            "check": (("case",), np.array([table[c][0] for c in names], dtype=np.int32),
                      {"long_name": "verification check number of issue 3 (1-6)", "units": "1"}),
            "description": (("case",), np.array([table[c][2] for c in names], dtype=object),
                            {"long_name": "what the error measures", "units": "1"}),
            "expected": (("case",), np.array([table[c][3] for c in names], dtype=object),
                         {"long_name": "expected behaviour with N", "units": "1"}),
        },
        coords={
            "case": ("case", np.array(names, dtype=object), {"long_name": "verification case", "units": "1"}),
            "N": ("N", np.array(ns, dtype=np.int64), {"long_name": "grid cells per axis on [0, 1]^3",
                                                        "units": "1"}),
        },
    )
    if timing_n is not None:
        t = timing(timing_n)
        ds["timing"] = xr.DataArray(np.array(list(t.values())), dims=("force",),
                                    coords={"force": ("force", np.array(list(t), dtype=object),
                                                      {"long_name": "timed operation", "units": "1"})},
                                    attrs={"long_name": f"best wall time of one evaluation at {timing_n}^3",
                                           "units": "s"})
    ds.attrs.update(io.provenance({"ns": ns, "cases": names, "timing_n": timing_n, "eps_fixed": EPS_FIXED,
                                   "center_offset": CENTER_OFFSET}))
    ds.attrs["title"] = "vesiflow membrane-force verification (issue 3)"
    return ds


def _memo(cache: dict, name: str, n: int, table: Mapping) -> float:
    """Evaluate one case; cases of one check at one N share their underlying computation."""
    check, fn, *_ = table[name]
    key = (check, n) if check in (1, 2, 4, 5, 6) else None
    if key is not None:
        if key not in cache:
            cache[key] = {1: check_sphere, 2: check_torus, 4: check_eq2_vs_eq27,
                          5: check_extension, 6: check_stokes}[check](n)
        lookup = {1: lambda nm: nm, 2: lambda nm: nm, 4: lambda nm: nm[len("eq2_vs_eq27_"):],
                  5: lambda nm: nm[len("extension_"):], 6: lambda nm: nm[len("surface_"):]}
        return float(cache[key][lookup[check](name)])
    return float(fn(n))


def plot(ds, path) -> Path:
    """Log–log plot of ``ds.error`` against N, one panel per check (virtual work split into
    bending and elastic), observed rates in the legends, with an N⁻² guide."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    panels = {"1": "1 sphere", "2": "2 tori", "3a": "3 virtual work: bending", "3b": "3 virtual work: elastic",
              "4": "4 eq 2 vs eq 27", "5": "5 extension of phi", "6": "6 Stokes (eq 13) / symmetry (eq 14)"}

    def panel(case, check):
        if check == 3:
            return "3b" if case.startswith("vw_elastic") else "3a"
        return str(check)

    fig, axes = plt.subplots(2, 4, figsize=(20, 9), constrained_layout=True)
    ns = ds["N"].values.astype(float)
    for key, ax in zip(panels, axes.ravel()):
        sel = [str(c) for c, k in zip(ds["case"].values, ds["check"].values) if panel(str(c), int(k)) == key]
        for c in sel:
            e = ds["error"].sel(case=c).values
            ok = np.isfinite(e) & (e > 0)
            if ok.any():
                ax.loglog(ns[ok], e[ok], "o-", ms=3, lw=1, label=f"{c} ({float(ds['rate'].sel(case=c)):.2f})")
        first = ds["error"].sel(case=sel).values[:, 0] if sel else np.array([np.nan])
        if len(ns) > 1 and np.isfinite(first).any() and np.nanmax(first) > 0:
            ax.loglog(ns, np.nanmax(first) * (ns[0] / ns) ** 2, "k--", lw=0.8, label="N^-2")
        ax.set_title(panels[key])
        ax.set_xlabel("N (cells per axis)")
        ax.set_ylabel("error (dimensionless)")
        if sel:
            ax.legend(fontsize=6)
    axes.ravel()[-1].axis("off")
    fig.suptitle("vesiflow membrane-force verification (observed rates in the legends)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vesiflow.analysis.verify", description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--ns", type=int, nargs="+", default=list(DEFAULT_NS), help="grid sizes N")
    parser.add_argument("--cases", nargs="+", default=None, help="subset of cases (default all)")
    parser.add_argument("--timing-n", type=int, default=64, help="N of the timing (0: skip)")
    args = parser.parse_args(argv)
    from vesiflow.runs import io

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out = Path(args.out)
    ds = run(args.ns, args.cases, args.timing_n or None)
    nc = io.write_netcdf(ds, out / "force_verification.nc")
    png = plot(ds, out / "force_verification.png")
    for c in ds["case"].values:
        row = " ".join(f"{v:9.2e}" for v in ds["error"].sel(case=c).values)
        print(f"{c:58s} {row}  rate {float(ds['rate'].sel(case=c)):5.2f}")
    if "timing" in ds:
        for f, t in zip(ds["force"].values, ds["timing"].values):
            print(f"timing {f:28s} {t * 1e3:8.1f} ms")
    print(f"wrote {nc} and {png}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
