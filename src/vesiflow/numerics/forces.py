"""Membrane forces and the regularised energies they derive from (paper §2.2–2.3, §3.1).

Conventions
-----------
Every force is a **force density per unit volume** on the cell centres, shape
``(3, *grid.shape)``, that enters the momentum equation of §3.1 as ``+F/W_c`` (bending) and
``+F/W_e`` (elastic). It is defined by the principle of virtual work (§3.1): when φ is
transported by a velocity ``u``, ``φ_t + u·∇φ = 0`` (eq 20),

    d/dt E(φ) = −∫_Q F·u dx.

The surface delta is ``δ_ε = |∇φ| (1/ε) ζ(φ/ε)`` (``delta="eq21"``, the lemma eq 21) or the
renormalised ``(1/ε) ζ(φ/(|∇φ| ε))`` of §3.1 (``delta="renormalised"``, the default, as in
the paper's runs); ε = 1.5 Δx unless ``eps`` is given (:mod:`vesiflow.numerics.regularization`).

Bending (generalised Willmore functional, eq 23)
------------------------------------------------
Energy (§3.1, the volumic approximation of eq 21/§2.3)::

    E_c(φ) = ∫_Q A(H) δ_ε dx.

Shape derivative at finite ε, for any u (§2.3, the line above eq 27)::

    d/dt E_c = ∫_Q S u·n δ_ε dx,     S = A(H) H − Δ_Γ A'(H) − A'(H)(H² − 2G)       (eq 27)

so ``F_c = −S n δ_ε = f_c n δ_ε`` with the **normal density** ``f_c = −S``. For the Helfrich
law ``A(H) = α (H − c0)²`` (:class:`HelfrichLaw`), at c0 = 0, ``f_c = α(2Δ_Γ H + H(H² − 4G))``:
the force of §3.1, and eq 18 reads ``J'(δ) = −∫_Γ f_c δ ds`` for the normal displacement
δ = u·n, the same statement as ε → 0. (Sign check: A = αH² gives
``A H − Δ_Γ A' − A'(H² − 2G) = −α(2Δ_Γ H + H(H² − 4G))``.) The identity is exact at finite ε
with the eq-21 delta; with the renormalised delta it holds as ε → 0 (the variation of
ζ(φ/(|∇φ|ε)) differs at O(ε²)).

Two independent discretisations of S (``form=``):

* ``"eq27"`` (default, §2.3 end, eq 26/27): the intrinsic formula, from H, G (eq 16) and the
  Laplace–Beltrami operator in the compact form Δ_Γ f = Δf − H ∂_n f − nᵀ(∇²f)n;
* ``"eq2"``: the paper's volumic form (eq 2, regularised as in §2.3),
  ``S = div(A(H) n − (1/|∇φ|) P(∇(A'(H)|∇φ|)))``, P = I − n⊗n, by centred differences of a
  centred vector field. It depends on φ off Γ through |∇φ|; the agreement of the two forms
  (they are equal in the continuum) is the paper's central result, checked in
  ``tests/numerics/test_forces.py`` and :mod:`vesiflow.analysis.verify`.

A third force, ``form="variational"`` of :func:`bending_force`, is the exact gradient of the
discrete energy E_h = Σ A(H)δ Δx³ with respect to the cell values of φ
(:func:`bending_variation`, by the transposed stencils; tested against finite differences),
``F = [(∂E_h/∂φ)/Δx³] Dφ``, for which d/dt E_h = −Σ F·u Δx³ exactly under φ_t = −u·Dφ. It is
the eq-27 force in the continuum, but it contains the derivatives of δ_ε, whose scale is ε: at
a fixed ε it converges to the eq-27 force, at the production ε = 1.5Δx it does not, and coupled
to the fluid it lowers the aliased discrete energy by driving grid-scale motions. It is kept as a
diagnostic of how far the eq-27 force is from the energy's gradient (docs/validation.md, "The
exactly variational bending force").

Elastic (area) force (§3.1)
---------------------------
The membrane stretch is ``|∇φ|`` relative to a reference stretch ``r0`` (default 1, the
paper's model; an advected ``r0 = |∇φ0|`` makes the initial tension exactly zero). With the
energy per unit reference area ``W(s)`` of the stretch ``s = |∇φ|/r0`` — for the paper's linear
law ``E'(r) = λ(r − 1)``, ``W(s) = λ/2 (s − 1)²`` (:class:`LinearElasticLaw`) — the energy is

    E_e(φ) = ∫_Q W(|∇φ|/r0) r0 (1/ε) ζ(φ/ε) dx                      (§3.1, = ∫ E(|∇φ|)(1/ε)ζ(φ/ε) at r0 = 1)

(with the renormalised delta, ``(1/ε)ζ(φ/ε)`` becomes ``(1/ε)ζ(φ/(|∇φ|ε)) / |∇φ|``, i.e.
``δ_ε/|∇φ|`` in both cases). Two forces:

* ``form="paper"`` (default): the §3.1 formula ``F_e = (∇_Γ σ − σ H n) δ_ε`` with the tension
  ``σ = W'(|∇φ|/r0)`` (``= E'(|∇φ|)`` at r0 = 1), centred differences. It is the virtual-work
  force **modulo a gradient**: in the continuum, with the eq-21 delta,
  ``d/dt E_e = −∫ (F_e − ∇[(σ|∇φ| − E) (1/ε)ζ(φ/ε)])·u dx`` (r0 = 1), so the identity holds for
  divergence-free u (and rigid motions) — all that an incompressible fluid sees, the gradient
  going into the pressure — but not for a compressive u (checked in ``tests/numerics/test_forces.py``).
* ``form="variational"``: the exact discrete gradient of the discrete energy
  ``E_h = Σ_c w(φ_c, (Dφ)_c) Δx³`` (the midpoint sum of E_e with the centred gradient D of
  :mod:`vesiflow.numerics._stencils`, one-sided at the walls). With ``G = (∂E_h/∂φ)/Δx³ =
  ∂_φ w + Dᵀ(∂_g w)`` (Dᵀ the exact transpose of D, wall rows included) the cell-centred force

      F = G · Dφ

  satisfies ``d/dt E_h = −Σ F·u Δx³`` **exactly** for the semi-discrete transport
  ``φ_t = −u·Dφ`` with the same D (r0 held fixed; an advected r0 adds Σ ∂E_h/∂r0 · r0_t,
  which this force does not contain). It is a normal force, ``G Dφ``; in the continuum it is
  ``(w_φ − div w_g) ∇φ`` and differs from the paper's form by a gradient. It is the default
  (``Params.elastic_form``).

Accuracy of the virtual-work identity
-------------------------------------
At a fixed ε the discrete bending and paper-form elastic identities converge at second order
(the continuum identity being exact at finite ε). At the production ε = 1.5 Δx the midpoint
sum of the energy carries grid aliasing of ζ (its Fourier transform at the lattice frequencies,
ε|k| = 3π√2, … for ε/Δx = 1.5, does not shrink when ε/Δx is fixed), so d/dt E_h and −Σ F·u
agree only to a floor that does not decrease with N. The forces themselves converge (sphere,
tori, eq 2 against eq 27); only the energy is a noisy diagnostic of them. The variational
elastic force has no such floor: it is the exact derivative of the (aliased) discrete energy.
Measured by :mod:`vesiflow.analysis.verify`; the figures are in docs/validation.md, "Membrane
forces and the paper's theorem".

Implementation
--------------
:class:`MembraneGeometry` computes ∇φ, |∇φ|, n, H, G and δ_ε once and is shared by the
forces and energies (``geometry=``); the fluid solver should build one per time step. The
geometry, the delta, the eq-27 bending force and the variational elastic force run through
the fused Numba kernels of :mod:`vesiflow.numerics._force_kernels` (equal to the numpy code to
round-off, which is kept as the readable reference: ``forces._KERNELS = False``;
tests/numerics/test_force_kernels.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np
from scipy import ndimage

from vesiflow.grid import Grid
from vesiflow.numerics import _force_kernels, _stencils, levelset, regularization

__all__ = [
    "BENDING_FORMS",
    "BENDING_FORCE_FORMS",
    "ELASTIC_FORMS",
    "AREA_GRADIENT_FORMS",
    "area_gradient",
    "BendingLaw",
    "HelfrichLaw",
    "ElasticLaw",
    "LinearElasticLaw",
    "MembraneGeometry",
    "bending_density",
    "bending_force",
    "bending_energy",
    "bending_variation",
    "elastic_force",
    "elastic_energy",
    "elastic_variation",
    "gradient_transpose",
    "heaviside_field",
    "hessian_transpose",
    "normal_extension",
]

BENDING_FORMS = ("eq27", "eq2")
#: Forms of :func:`bending_force`: the two densities and the exact discrete variation.
BENDING_FORCE_FORMS = BENDING_FORMS + ("variational",)
#: The delta of §3.1's runs, used when neither ``delta`` nor ``geometry`` is given.
DEFAULT_DELTA = "renormalised"
ELASTIC_FORMS = ("paper", "variational")
#: forms of :func:`area_gradient`
AREA_GRADIENT_FORMS = ("shape", "variational")
#: Evaluate the geometry, the delta, the eq-27 bending force and the variational elastic force
#: by the fused Numba kernels of :mod:`vesiflow.numerics._force_kernels` (same stencils and operation
#: order as the numpy code below, which stays the reference: False selects it, see
#: tests/numerics/test_force_kernels.py).
_KERNELS = True


# =====================================================================================
# constitutive laws
# =====================================================================================
@dataclass(frozen=True)
class BendingLaw:
    """A bending law: the energy per unit area ``A(H)`` and its derivative ``A'(H)`` (eq 23).

    ``A`` and ``dA`` are vectorised callables on arrays of H. Any smooth law goes through the
    single code path of :func:`bending_density` (eq 27) and its eq-2 counterpart.
    """

    A: Callable[[np.ndarray], np.ndarray]
    dA: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"


class HelfrichLaw(BendingLaw):
    """Helfrich law ``A(H) = α (H − c0)²``, ``A'(H) = 2α (H − c0)`` (footnote to eq 23, §3.1)."""

    def __init__(self, alpha: float = 1.0, c0: float = 0.0):
        alpha = float(alpha)
        c0 = float(c0)
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha (bending modulus) must be finite and > 0, got {alpha}")
        if not np.isfinite(c0):
            raise ValueError(f"c0 (spontaneous curvature) must be finite, got {c0}")
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "c0", c0)
        super().__init__(A=lambda H: alpha * (H - c0) ** 2, dA=lambda H: 2.0 * alpha * (H - c0),
                         name=f"helfrich(alpha={alpha:g}, c0={c0:g})")

    def __repr__(self) -> str:
        return f"HelfrichLaw(alpha={self.alpha!r}, c0={self.c0!r})"


@dataclass(frozen=True)
class ElasticLaw:
    """A stretching law: energy per unit reference area ``W(s)`` of the stretch s and ``W'(s)``.

    The tension is ``σ = W'(s)``; with r0 = 1, ``E(r) = W(r)`` is the paper's E of §3.1.
    """

    W: Callable[[np.ndarray], np.ndarray]
    dW: Callable[[np.ndarray], np.ndarray]
    name: str = "custom"


class LinearElasticLaw(ElasticLaw):
    """The paper's linear law ``E'(r) = λ (r − 1)`` (§3.1): ``W(s) = λ/2 (s − 1)²``."""

    def __init__(self, lam: float = 1.0):
        lam = float(lam)
        if not (np.isfinite(lam) and lam > 0):
            raise ValueError(f"lam (elastic modulus) must be finite and > 0, got {lam}")
        object.__setattr__(self, "lam", lam)
        super().__init__(W=lambda s: 0.5 * lam * (s - 1.0) ** 2, dW=lambda s: lam * (s - 1.0),
                         name=f"linear(lam={lam:g})")

    def __repr__(self) -> str:
        return f"LinearElasticLaw(lam={self.lam!r})"


# =====================================================================================
# geometry cache
# =====================================================================================
def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("i...,i...->...", a, b)


def _cutoff_derivative(r: np.ndarray) -> np.ndarray:
    """ζ'(r) = −(π/2) sin(πr) on [−1, 1], 0 elsewhere (ζ of §3.1)."""
    return np.where(np.abs(r) <= 1.0, -0.5 * np.pi * np.sin(np.pi * np.clip(r, -1.0, 1.0)), 0.0)


class MembraneGeometry:
    """The level-set geometry shared by the forces, each field computed once (lazily).

    Parameters
    ----------
    phi : level set, shape ``grid.shape`` (φ < 0 inside).
    grid : :class:`~vesiflow.grid.Grid`.
    eps : delta half-width (default 1.5 Δx, §3.1).
    delta : ``"renormalised"`` (default, §3.1) or ``"eq21"``.
    near : optional boolean array of ``grid.shape``, the
        :func:`~vesiflow.numerics.regularization.near_interface` mask of φ when the caller has it
        already (the band box of :mod:`vesiflow.model.stepping` computes it on the full grid);
        default: computed here from φ.

    Attributes (all cached)
    -----------------------
    grad : ∇φ, ``(3, *shape)``; norm : |∇φ| (unfloored), ``shape``;
    n : n = ∇φ/|∇φ| (eq 3), ``(3, *shape)``; grad_n : [∇n]_ij = ∂_j n_i, ``(3, 3, *shape)``;
    H, G : mean and Gaussian curvature (eq 16), ``shape``;
    delta_field : δ_ε of the chosen form, ``shape``; near : the cells where it may be non-zero.

    The discretisation is that of :mod:`vesiflow.numerics.levelset` (same stencils, same floor on
    |∇φ|); this class only avoids recomputing n and ∇n for every operator.
    """

    def __init__(self, phi: np.ndarray, grid: Grid, eps: float | None = None, delta: str = "renormalised",
                 near: np.ndarray | None = None):
        self.phi = levelset._check_scalar(phi, grid)
        self.grid = grid
        self.eps = regularization.epsilon(grid, eps)
        self.delta_form = regularization._check_form(delta)
        if near is not None:
            near = np.asarray(near)
            if near.shape != self.phi.shape or near.dtype != bool:
                raise ValueError(f"near must be a boolean array of shape {self.phi.shape}, "
                                 f"got {near.dtype} {near.shape}")
            self.__dict__["near"] = near   # the cached_property's slot

    # --------------------------------------------------------------- fields of φ
    @cached_property
    def _first_order(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # (∇φ, |∇φ|, n) in one pass of the kernel
        return _force_kernels.geometry_first_order(self.phi, self.grid.spacing, levelset.GRAD_FLOOR)

    @cached_property
    def grad(self) -> np.ndarray:
        if _KERNELS:
            return self._first_order[0]
        return _stencils.gradient(self.phi, self.grid.spacing)

    @cached_property
    def norm(self) -> np.ndarray:
        if _KERNELS:
            return self._first_order[1]
        return np.sqrt(_dot(self.grad, self.grad))

    @cached_property
    def safe_norm(self) -> np.ndarray:
        return np.maximum(self.norm, levelset.GRAD_FLOOR)

    @cached_property
    def n(self) -> np.ndarray:
        if _KERNELS:
            return self._first_order[2]
        return self.grad / self.safe_norm

    @cached_property
    def hess(self) -> np.ndarray:
        """∇²φ by the stencils of :func:`vesiflow.numerics._stencils.hessian`, ``(3, 3, *shape)``."""
        return _stencils.hessian(self.phi, self.grid.spacing)

    @cached_property
    def grad_n(self) -> np.ndarray:
        # exact derivative of eq 3 from the Hessian of φ, as in levelset._normal_and_gradient
        return levelset.normal_gradient_from(self.n, self.hess, self.safe_norm)

    @cached_property
    def _curvatures(self) -> tuple[np.ndarray, np.ndarray]:
        if _KERNELS:   # ∇n cell by cell from the Hessian, without storing either
            return _force_kernels.geometry_curvatures(self.phi, self.grad, self.n, self.norm, self.grid.spacing,
                                                      levelset.GRAD_FLOOR)
        return levelset._trace_and_cofactor_trace(self.grad_n)

    @property
    def H(self) -> np.ndarray:
        return self._curvatures[0]

    @property
    def G(self) -> np.ndarray:
        return self._curvatures[1]

    @cached_property
    def near(self) -> np.ndarray:
        """Cells near a sign change of φ, where δ_ε may be non-zero (:func:`vesiflow.numerics.regularization.near_interface`)."""
        return regularization.near_interface(self.phi, regularization.interface_reach(self.grid, self.eps))

    @cached_property
    def delta_field(self) -> np.ndarray:
        if _KERNELS:
            return _force_kernels.delta_field(self.phi, self.norm, self.near, self.eps, levelset.GRAD_FLOOR,
                                              self.delta_form == "eq21")
        return regularization.delta(self.phi, self.grid, self.eps, self.delta_form, grad_norm=self.norm,
                                    near=self.near)

    # ----------------------------------------------------- operators (eqs 5–14)
    def gradient(self, f: np.ndarray) -> np.ndarray:
        return _stencils.gradient(f, self.grid.spacing)

    def tangential_gradient(self, f: np.ndarray) -> np.ndarray:
        """∇_Γ f = ∇f − (∇f·n) n (§1.2), ``(3, *shape)``."""
        g = self.gradient(f)
        return g - _dot(g, self.n) * self.n

    def laplace_beltrami(self, f: np.ndarray) -> np.ndarray:
        """Δ_Γ f = Δf − H ∂_n f − nᵀ(∇²f) n (§1.2, as :func:`vesiflow.numerics.levelset.laplace_beltrami`)."""
        n = self.n
        hess = _stencils.hessian(f, self.grid.spacing)
        g = self.gradient(f)
        lap = np.einsum("ii...->...", hess)
        return lap - self.H * _dot(g, n) - np.einsum("i...,ij...,j...->...", n, hess, n)

    # ---------------------------------------------------------------- integrals
    def integrate(self, f: np.ndarray) -> float:
        """∫_Q f dx by the midpoint sum Σ f Δx Δy Δz."""
        return float(np.sum(f) * self.grid.cell_volume)


def _geometry(phi, grid, eps, delta, geometry) -> MembraneGeometry:
    if geometry is None:
        if phi is None:
            raise ValueError("phi is required when no geometry is given")
        return MembraneGeometry(phi, grid, eps, DEFAULT_DELTA if delta is None else delta)
    if not isinstance(geometry, MembraneGeometry):
        raise TypeError(f"geometry must be a MembraneGeometry, got {type(geometry).__name__}")
    if geometry.grid != grid:
        raise ValueError("geometry was built on a different grid")
    if phi is not None and not (phi is geometry.phi or np.array_equal(np.asarray(phi), geometry.phi)):
        raise ValueError("geometry was built from a different phi")
    if eps is not None and regularization.epsilon(grid, eps) != geometry.eps:
        raise ValueError(f"geometry has eps = {geometry.eps}, asked for {eps}")
    if delta is not None and delta != geometry.delta_form:
        raise ValueError(f"geometry has delta = {geometry.delta_form!r}, asked for {delta!r}")
    return geometry


# =====================================================================================
# bending (eqs 2, 23, 26–27, §3.1)
# =====================================================================================
def _bending_law(alpha: float, c0: float, law: BendingLaw | None) -> BendingLaw:
    if law is None:
        return HelfrichLaw(alpha, c0)
    if not isinstance(law, BendingLaw):
        raise TypeError(f"law must be a BendingLaw, got {type(law).__name__}")
    return law


def _law_values(f: Callable, x: np.ndarray) -> np.ndarray | None:
    """``f(x)`` as a C-contiguous float64 array of ``x.shape`` for the kernels (a law may return
    a scalar), or None when it does not return real numbers (then the numpy path is taken)."""
    r = np.asarray(f(x))
    if r.dtype.kind not in "fiu":
        return None
    if r.shape != x.shape:
        r = np.broadcast_to(r, x.shape)
    return np.require(r, np.float64, ("C", "W"))


def _finite(out: np.ndarray, what: str) -> np.ndarray:
    """``out``, after the check that numpy's error state would have made: a kernel does not
    raise FloatingPointError, so a non-finite result raises it here when ``np.seterr`` asks
    for it (the blow-up detection of :mod:`vesiflow.runs.simulate` relies on it)."""
    err = np.geterr()
    if (err["invalid"] == "raise" or err["over"] == "raise") and not np.isfinite(out).all():
        raise FloatingPointError(f"non-finite {what}")
    return out


def _eq27_kernel(geo: MembraneGeometry, law: BendingLaw, force: bool) -> np.ndarray | None:
    """eq 27 by :func:`vesiflow.numerics._force_kernels.bending_eq27`: f (``force`` False) or f δ n; None
    when the kernels are off or the law's values are not real."""
    if not _KERNELS:
        return None
    H = geo.H
    a = _law_values(law.A, H)
    da = None if a is None else _law_values(law.dA, H)
    if da is None:
        return None
    out = _force_kernels.bending_eq27(a, da, H, geo.G, geo.n, geo.grid.spacing, geo.delta_field if force else None)
    return _finite(out, "bending force" if force else "bending density")


def _check_bending_form(form: str) -> str:
    if form not in BENDING_FORMS:
        raise ValueError(f"bending form must be one of {BENDING_FORMS}, got {form!r}")
    return form


def bending_density(phi: np.ndarray | None, grid: Grid, alpha: float = 1.0, c0: float = 0.0, *,
                    law: BendingLaw | None = None, form: str = "eq27", delta: str | None = None,
                    eps: float | None = None, geometry: MembraneGeometry | None = None) -> np.ndarray:
    """Normal bending density ``f_c = −S`` with ``F_c = f_c n δ_ε``, shape ``grid.shape``.

    ``form="eq27"``: ``S = A(H) H − Δ_Γ A'(H) − A'(H)(H² − 2G)`` (eq 27);
    ``form="eq2"``:  ``S = div(A(H) n − P ∇(A'(H)|∇φ|) / |∇φ|)`` (eq 2 / §2.3), P = I − n⊗n.

    For the Helfrich law at c0 = 0 both approximate ``α(2Δ_Γ H + H(H² − 4G))`` (§3.1, eq 18).
    The field is defined on the whole grid; only its values where δ_ε ≠ 0 are a force
    (``delta`` and ``eps`` only matter through ``geometry``, see :func:`bending_force`).
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _bending_law(alpha, c0, law)
    if _check_bending_form(form) == "eq27":
        f = _eq27_kernel(geo, law, force=False)
        if f is not None:
            return f
    H = geo.H
    a = law.A(H)
    da = law.dA(H)
    if _check_bending_form(form) == "eq27":
        s = a * H - geo.laplace_beltrami(da) - da * (H * H - 2.0 * geo.G)
    else:
        p = geo.gradient(da * geo.norm)
        tangential = (p - _dot(p, geo.n) * geo.n) / geo.safe_norm
        s = _stencils.divergence(a * geo.n - tangential, grid.spacing)
    return -s


def bending_force(phi: np.ndarray | None, grid: Grid, alpha: float = 1.0, c0: float = 0.0, *,
                  law: BendingLaw | None = None, form: str = "eq27", delta: str | None = None,
                  eps: float | None = None, geometry: MembraneGeometry | None = None) -> np.ndarray:
    """Bending force density ``F_c = −(A(H)H − Δ_Γ A'(H) − A'(H)(H² − 2G)) n δ_ε`` (eq 27, §3.1).

    Parameters
    ----------
    phi : level set, shape ``grid.shape`` (may be None when ``geometry`` is given).
    grid : the grid.
    alpha, c0 : Helfrich law ``A(H) = α (H − c0)²``; ignored when ``law`` is given.
    law : any :class:`BendingLaw` (A, A').
    form : ``"eq27"`` (intrinsic, default) or ``"eq2"`` (volumic), see :func:`bending_density`;
        ``"variational"``: ``F = [(∂E_h/∂φ)/Δx³] Dφ`` (:func:`bending_variation`), the exact
        discrete variation of :func:`bending_energy`, for which ``d/dt E_h = −Σ F·u Δx³``
        exactly under ``φ_t = −u·Dφ`` (D the centred gradient); in the continuum it equals
        the eq-27 force (exactly with the eq-21 delta).
    delta : ``"renormalised"`` (§3.1, default) or ``"eq21"``.
    eps : delta half-width, default 1.5 Δx.
    geometry : a :class:`MembraneGeometry` of ``phi`` to reuse (its delta/eps must match).

    Returns
    -------
    Force per unit volume, shape ``(3, *grid.shape)``, zero outside the band |φ| < ε|∇φ|
    (renormalised) or |φ| < ε (eq21) (the variational form: outside the band grown by one
    cell, the reach of the transposed stencils). Virtual work: ``d/dt E_c = −∫ F_c·u dx`` with
    ``E_c`` = :func:`bending_energy` (exact at finite ε for the eq-21 delta in the continuum).
    For the Helfrich law at c0 = 0: ``F_c = α(2Δ_Γ H + H(H² − 4G)) n δ_ε``.
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    if form == "variational":
        return bending_variation(None, grid, alpha, c0, law=law, geometry=geo) * geo.grad
    if form == "eq27":
        force = _eq27_kernel(geo, _bending_law(alpha, c0, law), force=True)
        if force is not None:
            return force
    f = bending_density(None, grid, alpha, c0, law=law, form=form, delta=delta, eps=eps, geometry=geo)
    return (f * geo.delta_field) * geo.n


def bending_energy(phi: np.ndarray | None, grid: Grid, alpha: float = 1.0, c0: float = 0.0, *,
                   law: BendingLaw | None = None, delta: str | None = None, eps: float | None = None,
                   geometry: MembraneGeometry | None = None) -> float:
    """Regularised bending energy ``E_c = ∫_Q A(H) δ_ε dx`` (§3.1), midpoint sum.

    With the eq-21 delta this is ``∫ A(H)|∇φ|(1/ε)ζ(φ/ε) dx`` of §3.1 / §2.3, the energy whose
    exact shape derivative is eq 26–27; → ``∫_Γ A(H) ds`` (eq 23) as ε → 0.
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _bending_law(alpha, c0, law)
    return geo.integrate(law.A(geo.H) * geo.delta_field)


def _delta_partials(geo: MembraneGeometry) -> tuple[np.ndarray, np.ndarray]:
    """``(∂δ/∂φ, ∂δ/∂g)`` of the cell-wise delta δ(φ, g = Dφ) of ``geo`` (the ``near`` mask and
    the cut-off's support held fixed), shapes ``shape`` and ``(3, *shape)``.

    renormalised δ = ζ(s)/ε, s = φ/(|g|ε): ∂_φ δ = ζ'(s)/(|g|ε²), ∂_g δ = −ζ'(s) s n/(|g|ε);
    eq 21 δ = |g| ζ(s)/ε, s = φ/ε: ∂_φ δ = |g| ζ'(s)/ε², ∂_g δ = ζ(s) n/ε.
    """
    eps, q = geo.eps, geo.safe_norm
    s, _ = regularization.scaled_distance(geo.phi, geo.grid, eps, geo.delta_form, geo.norm, geo.near)
    dzeta = _cutoff_derivative(s)
    if geo.delta_form == "eq21":
        return q * dzeta / (eps * eps), (regularization.cutoff(s) / eps) * geo.n
    return dzeta / (q * eps * eps), (-dzeta * s / (q * eps)) * geo.n


def bending_variation(phi: np.ndarray | None, grid: Grid, alpha: float = 1.0, c0: float = 0.0, *,
                      law: BendingLaw | None = None, delta: str | None = None, eps: float | None = None,
                      geometry: MembraneGeometry | None = None) -> np.ndarray:
    """``(∂E_h/∂φ_ijk)/Δx³`` of the discrete bending energy, shape ``grid.shape``.

    E_h = Σ_c A(H_c) δ_c Δx³ (:func:`bending_energy`) is a sum of cell terms
    e(φ, g, M) of φ, its centred gradient g = Dφ and its Hessian M = D²φ
    (:func:`vesiflow.numerics._stencils.hessian`), through H = (tr M − nᵀMn)/|g| (eq 16, the trace of
    ∇n) and δ(φ, g). The chain rule with the exact transposed stencils gives

        ∂E_h/∂φ / Δx³ = ∂_φ e + Dᵀ(∂_g e) + (D²)ᵀ(∂_M e),
        ∂_φ e = A ∂_φ δ,   ∂_g e = A' δ ∂_g H + A ∂_g δ,   ∂_M e = A' δ P/|g|,
        ∂_g H = −H n/|g| − 2 P M n/|g|²,   P = I − n⊗n,

    exact to round-off (tested against finite differences of E_h). The ``near`` mask of the
    delta and the floor on |g| are held fixed (both are inactive in the band).
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _bending_law(alpha, c0, law)
    q, n, hess, H = geo.safe_norm, geo.n, geo.hess, geo.H
    delta_phi, delta_g = _delta_partials(geo)
    a = law.A(H)
    da_delta = law.dA(H) * geo.delta_field
    m_n = np.einsum("ij...,j...->i...", hess, n)                       # M n
    pm_n = m_n - _dot(n, m_n) * n                                       # P M n
    e_g = da_delta * (-(H / q) * n - (2.0 / (q * q)) * pm_n) + a * delta_g
    proj = -n[:, None] * n[None, :]
    for i in range(3):
        proj[i, i] += 1.0
    e_m = (da_delta / q) * proj
    return a * delta_phi + gradient_transpose(e_g, grid) + hessian_transpose(e_m, grid)


# =====================================================================================
# elastic (§3.1)
# =====================================================================================
def _elastic_law(lam: float, law: ElasticLaw | None) -> ElasticLaw:
    if law is None:
        return LinearElasticLaw(lam)
    if not isinstance(law, ElasticLaw):
        raise TypeError(f"law must be an ElasticLaw, got {type(law).__name__}")
    return law


def _reference_stretch(r0, grid: Grid) -> np.ndarray | float:
    if r0 is None:
        return 1.0
    if np.ndim(r0) == 0:
        r0 = float(r0)
        if not (np.isfinite(r0) and r0 > 0):
            raise ValueError(f"r0 must be finite and > 0, got {r0}")
        return r0
    r0 = np.asarray(r0, dtype=np.float64)
    if r0.shape != grid.shape:
        raise ValueError(f"r0 must be a scalar or have the grid's shape {grid.shape}, got {r0.shape}")
    if not (np.all(np.isfinite(r0)) and np.all(r0 > 0)):
        raise ValueError("r0 must be finite and > 0 everywhere")
    return r0


def _elastic_weight(geo: MembraneGeometry) -> tuple[np.ndarray, np.ndarray]:
    """``(q, η)`` of the stretching energy density w = W(s) r0 η: the scaled distance q of the
    delta and η = (1/ε) ζ(φ/ε) (eq 21) or (1/ε) ζ(φ/(|∇φ|ε)) / |∇φ| (renormalised)."""
    q, _ = regularization.scaled_distance(geo.phi, geo.grid, geo.eps, geo.delta_form, geo.norm, geo.near)
    if geo.delta_form == "eq21":
        return q, regularization.cutoff(q) / geo.eps
    return q, regularization.cutoff(q) / (geo.eps * geo.safe_norm)


def _elastic_density(geo: MembraneGeometry, law: ElasticLaw, r0, derivatives: bool):
    """Energy density w(φ, Dφ) of E_h and, if asked, (∂w/∂φ, ∂w/∂|g|) at the cells."""
    eps = geo.eps
    norm = geo.safe_norm
    s = norm / r0
    W = law.W(s)
    q, zeta = _elastic_weight(geo)
    if geo.delta_form == "eq21":
        w = W * r0 * zeta
        if not derivatives:
            return w
        dzeta = _cutoff_derivative(q) / (eps * eps)
        w_phi = W * r0 * dzeta
        w_norm = law.dW(s) * zeta
    else:
        w = W * r0 * zeta
        if not derivatives:
            return w
        dzeta = _cutoff_derivative(q) / (eps * norm)
        w_phi = W * r0 * dzeta / (eps * norm)
        w_norm = law.dW(s) * zeta - W * r0 * (zeta + q * dzeta) / norm
    return w, w_phi, w_norm


def _reference_stretch_force(geo: MembraneGeometry, law: ElasticLaw, r0) -> np.ndarray | float:
    """``(∂w/∂r0) D r0 = η (W(s) − s W'(s)) D r0``, shape ``(3, *grid.shape)`` (0 for a scalar
    r0): the part of the variational elastic force that comes from the transport of r0. The
    energy density w = W(|Dφ|/r0) r0 η of :func:`_elastic_density` depends on r0 at its own cell
    only, so under r0_t = −u·D r0 the energy changes by −Σ (∂w/∂r0) (D r0)·u Δx³, as it changes
    by −Σ F_φ·u Δx³ under φ_t = −u·Dφ. D is the centred gradient of ``_stencils``, the one the
    φ part uses."""
    if np.ndim(r0) == 0:
        return 0.0
    s = geo.safe_norm / r0
    _, eta = _elastic_weight(geo)
    coef = eta * (law.W(s) - s * law.dW(s))
    return coef * _stencils.gradient(r0, geo.grid.spacing)


def _elastic_variational_kernel(geo: MembraneGeometry, law: ElasticLaw, r0, advected_r0: bool) -> np.ndarray | None:
    """``elastic_variation(...) * Dφ`` (+ :func:`_reference_stretch_force` with ``advected_r0``
    and a field r0) by :func:`vesiflow.numerics._force_kernels.elastic_variational` (the chain of
    :func:`_elastic_density` and :func:`gradient_transpose`); None when the kernels are off or
    the law's values are not real."""
    if not _KERNELS:
        return None
    s = geo.safe_norm / r0
    w = _law_values(law.W, s)
    dw = None if w is None else _law_values(law.dW, s)
    if dw is None:
        return None
    w_r0 = w * r0
    field = advected_r0 and np.ndim(r0) > 0
    out = _force_kernels.elastic_variational(geo.phi, geo.norm, geo.near, geo.n, geo.grad, w_r0, dw,
                                             geo.grid.spacing, geo.eps, levelset.GRAD_FLOOR,
                                             geo.delta_form == "eq21", r0 if field else None)
    return _finite(out, "elastic force")


def _check_elastic_form(form: str) -> str:
    if form not in ELASTIC_FORMS:
        raise ValueError(f"elastic form must be one of {ELASTIC_FORMS}, got {form!r}")
    return form


def _first_derivative_transpose(v: np.ndarray, axis: int, h: float) -> np.ndarray:
    """Dᵀ v for D = :func:`vesiflow.numerics._stencils.first_derivative` along ``axis`` (walls included)."""
    v = np.moveaxis(v, axis, 0)
    out = np.zeros_like(v)
    c = 1.0 / (2.0 * h)
    inner = v[1:-1] * c
    out[2:] += inner            # row i (interior) has +c at column i + 1
    out[:-2] -= inner           # ... and −c at column i − 1
    out[0] -= 3.0 * c * v[0]    # row 0: (−3, 4, −1) c
    out[1] += 4.0 * c * v[0]
    out[2] -= c * v[0]
    out[-1] += 3.0 * c * v[-1]  # row N−1: (3, −4, 1) c
    out[-2] -= 4.0 * c * v[-1]
    out[-3] += c * v[-1]
    return np.moveaxis(out, 0, axis)


def gradient_transpose(v: np.ndarray, grid: Grid) -> np.ndarray:
    """Dᵀv = Σ_a D_aᵀ v_a, the exact adjoint of the centred gradient D of ``_stencils``.

    ``Σ (Df)·v = Σ f (Dᵀv)`` to round-off for any f of shape ``grid.shape`` and v of shape
    ``(3, *grid.shape)``; in the interior Dᵀ = −div (centred), the wall rows differ.
    """
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (3,) + grid.shape:
        raise ValueError(f"v must have shape {(3,) + grid.shape}, got {v.shape}")
    return sum(_first_derivative_transpose(v[a], a, grid.spacing[a]) for a in range(3))


def _second_derivative_transpose(v: np.ndarray, axis: int, h: float) -> np.ndarray:
    """(D²)ᵀ v for D² = :func:`vesiflow.numerics._stencils.second_derivative` along ``axis`` (walls included)."""
    v = np.moveaxis(v, axis, 0)
    out = np.zeros_like(v)
    c = 1.0 / (h * h)
    inner = v[1:-1] * c
    out[:-2] += inner           # row i (interior): (1, −2, 1) c at columns i − 1, i, i + 1
    out[1:-1] -= 2.0 * inner
    out[2:] += inner
    for row, cols in ((0, (0, 1, 2, 3)), (-1, (-1, -2, -3, -4))):   # rows 0, N−1: (2, −5, 4, −1) c
        for col, w in zip(cols, (2.0, -5.0, 4.0, -1.0)):
            out[col] += w * c * v[row]
    return np.moveaxis(out, 0, axis)


def hessian_transpose(m: np.ndarray, grid: Grid) -> np.ndarray:
    """The exact adjoint of :func:`vesiflow.numerics._stencils.hessian`: for ``m`` of shape
    ``(3, 3, *grid.shape)``, ``Σ_ij Σ (∇²f)_ij m_ij = Σ f (∇²)ᵀm`` to round-off.

    The Hessian's diagonal is D²_a f and its off-diagonal pair (a, b) is D_b(D_a f), so
    (∇²)ᵀm = Σ_a (D²_a)ᵀ m_aa + Σ_{a<b} D_aᵀ D_bᵀ (m_ab + m_ba).
    """
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (3, 3) + grid.shape:
        raise ValueError(f"m must have shape {(3, 3) + grid.shape}, got {m.shape}")
    h = grid.spacing
    out = sum(_second_derivative_transpose(m[a, a], a, h[a]) for a in range(3))
    for a in range(3):
        for b in range(a + 1, 3):
            out += _first_derivative_transpose(_first_derivative_transpose(m[a, b] + m[b, a], b, h[b]), a, h[a])
    return out


def elastic_energy(phi: np.ndarray | None, grid: Grid, lam: float = 1.0, *, law: ElasticLaw | None = None,
                   r0=None, delta: str | None = None, eps: float | None = None,
                   geometry: MembraneGeometry | None = None) -> float:
    """Regularised stretching energy ``E_e = Σ W(|Dφ|/r0) r0 η Δx³`` (§3.1), a float.

    η = (1/ε)ζ(φ/ε) (``delta="eq21"``: at r0 = 1 exactly the §3.1 energy
    ``∫ E(|∇φ|)(1/ε)ζ(φ/ε) dx`` with ``E = W``) or (1/ε)ζ(φ/(|∇φ|ε))/|∇φ| (renormalised).
    ``r0``: reference stretch, None (= 1), a positive scalar or a field of ``grid.shape``.
    Both elastic forces derive from this energy (see the module doc).
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _elastic_law(lam, law)
    return geo.integrate(_elastic_density(geo, law, _reference_stretch(r0, grid), derivatives=False))


def elastic_variation(phi: np.ndarray | None, grid: Grid, lam: float = 1.0, *, law: ElasticLaw | None = None,
                      r0=None, delta: str | None = None, eps: float | None = None,
                      geometry: MembraneGeometry | None = None) -> np.ndarray:
    """``(∂E_h/∂φ_ijk)/Δx³ = ∂_φ w + Dᵀ(∂_g w)``, shape ``grid.shape`` (r0 held fixed).

    The exact gradient of :func:`elastic_energy` with respect to the cell values of φ.
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _elastic_law(lam, law)
    _, w_phi, w_norm = _elastic_density(geo, law, _reference_stretch(r0, grid), derivatives=True)
    return w_phi + gradient_transpose(w_norm * geo.n, grid)


def elastic_force(phi: np.ndarray | None, grid: Grid, lam: float = 1.0, *, law: ElasticLaw | None = None,
                  form: str = "paper", r0=None, delta: str | None = None, eps: float | None = None,
                  geometry: MembraneGeometry | None = None, advected_r0: bool = False) -> np.ndarray:
    """Elastic (area) force density, shape ``(3, *grid.shape)`` (§3.1).

    ``form="paper"``: ``F_e = (∇_Γ σ − σ H n) δ_ε`` with ``σ = W'(|∇φ|/r0)`` (= E'(|∇φ|) =
    λ(|∇φ| − 1) for the linear law at r0 = 1). Virtual work modulo a pressure gradient
    (exact for divergence-free u in the continuum, see the module doc).

    ``form="variational"``: ``F = [(∂E_h/∂φ)/Δx³] Dφ`` (:func:`elastic_variation`), for which
    ``d/dt E_h = −Σ F·u Δx³`` exactly under ``φ_t = −u·Dφ`` with r0 held fixed (D the centred
    gradient of ``_stencils``); a normal force, which differs from the paper's form by a gradient
    in the continuum. ``advected_r0=True`` adds ``(∂w/∂r0) D r0`` (w the energy density,
    ∂w/∂r0 = η (W − sW′)), for which the identity holds with r0 transported too,
    ``r0_t = −u·D r0`` (``Params.elastic_r0_transport``; not the default, see there).

    ``lam``: λ of the linear law (ignored when ``law`` is given); ``r0``: reference stretch
    (None = 1, scalar, or ``grid.shape`` field, e.g. an advected ``|∇φ0|``).
    """
    geo = _geometry(phi, grid, eps, delta, geometry)
    law = _elastic_law(lam, law)
    r0 = _reference_stretch(r0, grid)
    if _check_elastic_form(form) == "variational":
        force = _elastic_variational_kernel(geo, law, r0, advected_r0)
        if force is not None:
            return force
        force = elastic_variation(None, grid, law=law, r0=r0, delta=delta, eps=eps, geometry=geo) * geo.grad
        return force + _reference_stretch_force(geo, law, r0) if advected_r0 else force
    sigma = law.dW(geo.norm / r0)
    return (geo.tangential_gradient(sigma) - (sigma * geo.H) * geo.n) * geo.delta_field


#: ``W(s) = s``: with it the stretching energy E_h is the regularised area S_h = Σ δ_ε Δx³
#: (w = |Dφ| η, whatever r0), so its variational force is the exact gradient of S_h
_AREA_LAW = ElasticLaw(W=lambda s: s, dW=lambda s: np.ones_like(s), name="area")


def area_gradient(phi: np.ndarray | None, grid: Grid, *, form: str = "shape", delta: str | None = None,
                  eps: float | None = None, geometry: MembraneGeometry | None = None) -> np.ndarray:
    """The direction ``g`` of the global area-constraint force, shape ``(3, *grid.shape)``, with
    ``dS/dt = Σ g·u Δx³`` for the area S = ∫ δ_ε dx (uncorrected, the area the constraint holds).

    ``form="shape"`` (default): ``g = H δ_ε n``, the continuum shape gradient of the area
    (dS/dt = ∫ H u·n ds). At ε = 1.5Δx it is not the gradient of the discrete S_h = Σ δ_ε Δx³,
    whose midpoint sum carries the grid aliasing of ζ: for a straining flow its rate misses the
    exact rate of S_h by tens of per cent at 32³–64³, and times the constraint's multiplier
    κ(S/S0 − 1) that error feeds energy into such motions (docs/validation.md, "The two area
    gradients").

    ``form="variational"``: ``g = −(∂S_h/∂φ)/Δx³ · Dφ``, the exact gradient of S_h under the
    centred transport φ_t = −u·Dφ (the variational force of :func:`elastic_force` with the
    law ``W(s) = s``), for which the constraint's part of the energy law is exact.
    """
    if form not in AREA_GRADIENT_FORMS:
        raise ValueError(f"area gradient form must be one of {AREA_GRADIENT_FORMS}, got {form!r}")
    geo = _geometry(phi, grid, eps, delta, geometry)
    if form == "variational":
        return -elastic_force(None, grid, law=_AREA_LAW, form="variational", geometry=geo)
    return (geo.H * geo.delta_field) * geo.n


def normal_extension(q: np.ndarray, geometry: MembraneGeometry) -> np.ndarray:
    """The normal extension of the band field ``q`` from the zero set, shape ``q.shape``:
    q̃(x) = q(x − d n) with the distance d = φ/|∇φ| and n = ∇φ/|∇φ| at x (the first-order closest
    point on the zero set), q interpolated trilinearly (:func:`scipy.ndimage.map_coordinates`,
    order 1, nearest at the edges), on the cells where δ_ε ≠ 0 and their face neighbours; 0
    elsewhere. Each cell of the band otherwise reads the curvatures of its own level set; q̃ is
    constant along the normals to O(d² κ) and equals q on the zero set to the interpolation's
    O(Δx²). (``Params.force_balance = "faces"``.)"""
    q = np.asarray(q, dtype=np.float64)
    geo = geometry
    if q.shape != geo.phi.shape:
        raise ValueError(f"q must have the geometry's shape {geo.phi.shape}, got {q.shape}")
    region = ndimage.binary_dilation(geo.delta_field != 0.0)
    out = np.zeros_like(q)
    if not region.any():
        return out
    idx = np.nonzero(region)
    h = geo.grid.spacing
    d = geo.phi[idx] / np.maximum(geo.norm[idx], levelset.GRAD_FLOOR)
    points = np.stack([idx[a] - d * geo.n[a][idx] / h[a] for a in range(3)])
    out[idx] = ndimage.map_coordinates(q, points, order=1, mode="nearest")
    return out


def heaviside_field(geometry: MembraneGeometry) -> np.ndarray:
    """H_ε of the geometry's delta (0 inside, 1 outside, shape ``phi.shape``): ``cutoff_integral``
    of φ/(|∇φ| ε) (renormalised) or of φ/ε (eq 21), so that its gradient is δ_ε n where φ is a
    distance function. Its MAC face gradient is the balanced-force form of a normal force
    (:func:`vesiflow.numerics.fluid.weighted_gradient_to_faces`)."""
    geo = geometry
    if geo.delta_form == "eq21":
        s = geo.phi / geo.eps
    else:
        s = geo.phi / (np.maximum(geo.norm, levelset.GRAD_FLOOR) * geo.eps)
    # as the delta, only near a sign change of φ (no ghost membrane where far level sets crowd)
    return np.where(geo.near, regularization.cutoff_integral(s), (geo.phi >= 0.0).astype(np.float64))
