"""Semi-implicit bending force: the force evaluated on a predicted (filtered) level set (issue 18).

Idea (Cottet & Maitre, "A semi-implicit level set method for multiphase flows and
fluid–structure interaction problems", J. Comput. Phys. 314 (2016) 80–92; Cottet, Maitre &
Milcent, "Level Set Methods for Fluid–Structure Interaction", Springer 2022): the explicit
membrane force F(φⁿ) limits the step because the force of a short membrane mode responds to
the displacement it causes within one step. Evaluating the force on a prediction
φ̃ ≈ φⁿ⁺¹ instead — a linearised implicit step of φ under the force's own velocity — lifts the
limit, and that linearised step, worked out on a model problem, is a *filter of φ* applied
before the force is computed (their paper: "a simple filter operating as a pre-processing on
the level set function", derived from a linear stability analysis of a one-dimensional model;
only the abstract could be consulted here, so the derivation below is this module's own, for
the Stokes/bending regime of vesiflow rather than their inertial/elastic one).

Derivation (model problem). A flat membrane z = X e^{i q·x} in Stokes flow of viscosity 1 on
both sides, bending force ``−(α/Wc) q⁴ X δ n``: the membrane moves with the velocity
``f/(4q)`` of a surface force f, so ``dX/dt = −γ(q) X``, ``γ(q) = (α/Wc) q³/4``. The explicit
step ``Xⁿ⁺¹ = (1 − dt γ) Xⁿ`` is stable only while ``dt γ < 2`` (dt ∝ Δx³). Evaluate the force
on ``X̃ = G Xⁿ`` instead: ``Xⁿ⁺¹ = (1 − dt γ G) Xⁿ``. The choice

    G(x) = (1 − e^{−x}) / x,      x = dt γ(q)           (the φ₁ function of exponential integrators)

makes ``Xⁿ⁺¹ = e^{−dt γ} Xⁿ``: every linear mode decays exactly as the continuous one, at any
dt (0 < amplification < 1). Since φ (a distance-like function) carries the membrane's
displacement as a field that is locally constant along the normal, a displacement of surface
wavenumber q is, near the membrane, a volume mode of wavenumber |k| = q (on a sphere of radius
R the l-th harmonic extended along the rays is an eigenfunction of −Δ with eigenvalue
l(l+1)/R²). So the prediction is the volume filter

    φ̃ = G(dt γ_h(λ)) φⁿ,     γ_h(λ) = c (α/Wc) λ^{3/2} (1 + λ/q_h²) / 4,   q_h = 2/Δx,

mode by mode in the basis that diagonalises the 7-point Laplacian (eigenvalue λ): the DCT-II
for walls (cell-centred, even reflection), the real DFT for periodic boxes. The factor
``1 + λ/q_h²`` interpolates between the continuum sheet (resolved scales) and twice it at the
grid scale, where the measured explicit limit ``dt_bending = C_BENDING Δx³ Wc/α`` (C = 0.5,
:mod:`vesiflow.model.stepping`) means the rate ``2/dt_bending = (α/Wc) q_h³/2`` at q_h; the
amplification ``1 − (γ_true/γ_h)(1 − e^{−x})`` stays in (−1, 1) while the model rate is at least
half the true one. ``c`` = ``Params.semi_implicit_bending`` (default 1).

Status: experimental. The filter acts on the whole level set, not on its deviation from a
force-free state: it blunts static geometry (a rim of a few cells is content the step's G
removes) and, for the stretch, filters the windowed shell whose spectrum is broad even for a
uniform compression; on the default sweep's cases the energy rises and τ moves
(docs/validation.md, "The semi-implicit bending force"). A predictor on the step's increment,
extended along the normals, would keep equilibria exactly; it is not built.

Limits. The model is that of one flat-sheet mode; the near-sphere's measured relaxation
(docs/validation.md, "The semi-implicit bending force") is set as much by its coupling with
the stretch and with under-resolved content, and the coefficients that follow the explicit
curve best are not the model's. The filter acts on all of φ: once dt times the shape's own
rate approaches 1 it filters the shape itself (a sphere at 16³ with dt 200× the explicit limit
is wiped out), so it is meant for dt · shape_rate ≲ 0.3.

Error. On a mode whose true rate r differs from the model's γ_h, the step's rate is
``r (1 + dt (r − γ_h)/2 + O(dt²))``: second order in dt where the model is right, and at most
the explicit scheme's first-order error elsewhere. On the quasi-sphere's l = 2 mode the model
(|k| = √6/R) gives 1.3–1.4× the Milner–Safran rate.

What is filtered and what is not (:class:`vesiflow.model.stepping.Stepper`):

* only the bending force is evaluated on φ̃ (with the variational elastic force, the stretch
  ``|∇φ|/r0`` is carried over pointwise into r̃0 = r0 |∇φ̃|/|∇φ|, as redistancing does,
  :func:`vesiflow.numerics.redistance.stretch_factor`; the stretching stays explicit or is left
  to the volume stabiliser's s3 term);
* with ``Params.semi_implicit_stretching`` c_s > 0 the stretch s = |∇φ|/r0 is predicted too,
  ``s̃ − 1 = G_s (w (s − 1)) + (1 − w)(s − 1)`` with ``G_s = φ₁(dt c_s (λ_el/We) λ^{1/2}/4)``
  (:func:`stretching_rate`, the longitudinal mode of a sheet of compression modulus λ_el/We)
  and a window w around the membrane (:meth:`Predictor.stretch`), and r̃0 = |∇φ̃|/s̃; without
  it the stretching is explicit (stable up to C_STRETCHING, about gain 20 at 32³);
* a filter of a curved φ also moves the base shape: on the sphere's distance function
  ``(1 − G) φ ≈ (dt c (α/Wc)/8)(−Δ)^{3/2} r = −dt c (α/Wc)/(2π r²)``, a uniform shrink. The flow
  is incompressible, so φⁿ⁺¹ encloses the volume of φⁿ: :meth:`Predictor.__call__` adds the
  constant that restores the enclosed volume (Newton steps on ∫(1 − H_ε)), which removes that
  l = 0 part; what is left is O(dt) on non-spherical shapes and vanishes with u (it does not
  vanish at a steady state: there φⁿ is stationary while the force sees G φⁿ, an O(dt · rate)
  shift of the zero set that docs/validation.md measures on the sweep's end states).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from vesiflow.grid import Grid, bounding_box
from vesiflow.numerics import _r2r, integrals

__all__ = ["Predictor", "phi1", "bending_rate", "stretching_rate", "VOLUME_NEWTON_STEPS"]

#: Newton steps on the constant that restores the enclosed volume (the regularised volume of
#: the renormalised δ_ε is not linear in the constant: one step leaves 1.5 % of the raw filter's
#: volume change at the gain-20 step of 32³, 8 % at gain 100; two leave 1.4e-4 and 3.9e-3 of it)
VOLUME_NEWTON_STEPS = 2
#: cells between the inside's bounding box and the box on which the volume and area are taken
#: (the δ_ε band reaches ε = 1.5–4 cells beyond the zero set, the gradient stencil one more)
BOX_CELLS = 6


def phi1(x):
    """``(1 − e^{−x})/x`` (1 at x = 0), elementwise, for x ≥ 0 (scalar or array)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.ones_like(x)
    nz = x > 0
    out[nz] = -np.expm1(-x[nz]) / x[nz]
    return float(out) if out.ndim == 0 else out


def bending_rate(lam, alpha: float, Wc: float, dx: float, coefficient: float = 1.0):
    """The model relaxation rate ``γ_h(λ) = c (α/Wc) λ^{3/2} (1 + λ Δx²/4) / 4`` of a membrane
    mode whose level-set field has the discrete Laplacian eigenvalue ``lam`` (module docstring)."""
    lam = np.asarray(lam, dtype=np.float64)
    return coefficient * (alpha / Wc) * lam ** 1.5 * (1.0 + lam * dx * dx / 4.0) / 4.0


def stretching_rate(lam, lam_el: float, We: float, coefficient: float = 1.0):
    """The model relaxation rate ``c (λ_el/We) λ^{1/2} / 4`` of a longitudinal stretch mode
    whose field has the Laplacian eigenvalue ``lam`` (the compression modulus K = λ_el/We of the
    linear law: the in-plane force ``−K q² ξ`` of a displacement ξ moves the sheet with
    ``f/(4q)``). Above the measured grid-scale limit (C_STRETCHING: (λ/We) q_h / 30 at q_h), so
    it over-filters there, which keeps the step stable."""
    lam = np.asarray(lam, dtype=np.float64)
    return coefficient * (lam_el / We) * np.sqrt(lam) / 4.0


class Predictor:
    """The filter ``φ ↦ G(dt γ_h(−Δ_h)) φ`` (module docstring) on one grid.

    ``boundary``: ``"wall"`` (DCT-II along every axis: the cell-centred Neumann basis) or
    ``"periodic"`` (real DFT). ``alpha``, ``Wc``: the bending modulus and capillary number of
    the model rate; ``coefficient``: c. ``workers``: threads of :mod:`scipy.fft`.
    """

    def __init__(self, grid: Grid, alpha: float, Wc: float, coefficient: float = 1.0,
                 boundary: str = "wall", eps_cells: float = 1.5, delta_form: str = "renormalised",
                 workers: int | None = None):
        if boundary not in ("wall", "periodic"):
            raise ValueError(f"boundary must be 'wall' or 'periodic', got {boundary!r}")
        if not (math.isfinite(coefficient) and coefficient > 0):
            raise ValueError(f"coefficient must be finite and > 0, got {coefficient!r}")
        if len(set(np.round(np.asarray(grid.spacing) / grid.dx, 12))) != 1:
            raise ValueError("the semi-implicit predictor needs equal spacings")
        self.grid, self.boundary = grid, boundary
        self.periodic = boundary == "periodic"
        self.alpha, self.Wc, self.coefficient = float(alpha), float(Wc), float(coefficient)
        self.eps = eps_cells * grid.dx
        self.delta_form = delta_form
        self.workers = workers
        n, h = grid.shape, grid.spacing
        # the 1-D eigenvalues of −D² that the fluid solver uses (cell-centred Neumann: DCT-II)
        e = [_r2r.eig_periodic(n[a], h[a], half=(a == 2)) if self.periodic else _r2r.eig_dct2(n[a], h[a])
             for a in range(3)]
        #: λ of every retained mode, broadcast shape
        self.lam = e[0][:, None, None] + e[1][None, :, None] + e[2][None, None, :]
        self._rate = bending_rate(self.lam, self.alpha, self.Wc, grid.dx, self.coefficient)
        #: the last correction of the enclosed volume (a constant added to φ̃), for diagnostics
        self.last_shift = 0.0

    def stretch(self, s: np.ndarray, phi: np.ndarray, dt: float, lam_el: float, We: float,
                coefficient: float, cells: float) -> np.ndarray:
        """The predicted stretch ``s̃ = 1 + G_s (w (s − 1)) + (1 − w)(s − 1)`` with the φ₁ symbol
        of :func:`stretching_rate` and the window ``w`` = 1 for |φ| ≤ ``cells`` Δx, tapering
        (cosine) to 0 at 2 ``cells`` Δx (the stretch far from the membrane is not the
        membrane's and is never read by the forces)."""
        h = self.grid.dx
        r = np.clip((np.abs(phi) / (cells * h)) - 1.0, 0.0, 1.0)
        w = 0.5 * (1.0 + np.cos(math.pi * r))
        d = s - 1.0
        g = phi1(dt * stretching_rate(self.lam, lam_el, We, coefficient))
        return 1.0 + self._apply(w * d, g) + (1.0 - w) * d

    def _apply(self, f, g):
        if self.periodic:
            return scipy.fft.irfftn(scipy.fft.rfftn(f, workers=self.workers) * g, s=f.shape, workers=self.workers)
        return scipy.fft.idctn(scipy.fft.dctn(f, type=2, norm="ortho", workers=self.workers) * g,
                               type=2, norm="ortho", workers=self.workers)

    def symbol(self, dt: float) -> np.ndarray:
        """``G(dt γ_h(λ))`` on the transform's modes (broadcast shape)."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        return phi1(dt * self._rate)

    def filter(self, phi: np.ndarray, dt: float) -> np.ndarray:
        """``G φ`` (no volume correction), a new array of ``grid.shape``."""
        phi = np.asarray(phi, dtype=np.float64)
        if phi.shape != self.grid.shape:
            raise ValueError(f"phi must have the grid's shape {self.grid.shape}, got {phi.shape}")
        return self._apply(phi, self.symbol(dt))

    def __call__(self, phi: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
        """``(φ̃, S)``: the predicted level set ``G φ + c``, with the constant c that gives it the
        enclosed volume ``∫(1 − H_ε)`` of ``phi`` (:data:`VOLUME_NEWTON_STEPS` Newton steps, dV/dc = −∫δ_ε), and the
        area ``S = ∫δ_ε`` of ``phi`` itself (uncorrected; the area constraint measures φⁿ, not
        the prediction). The constant is kept in :attr:`last_shift`."""
        out = self.filter(phi, dt)
        box, grid = self._box(phi)
        s0, v0 = integrals.area_and_volume(phi[box], grid, self.eps, self.delta_form, corrected=False)
        total = 0.0
        for _ in range(VOLUME_NEWTON_STEPS):
            s1, v1 = integrals.area_and_volume(out[box] + total, grid, self.eps, self.delta_form, corrected=False)
            total += (v1 - v0) / s1 if s1 > 0 else 0.0
        out += total
        self.last_shift = total
        return out, s0

    def _box(self, phi):
        """The slices and :class:`~vesiflow.grid.Grid` of the bounding box of the inside (φ < 0)
        grown by :data:`BOX_CELLS` cells (clipped): the band of φ and of φ̃ (whose zero set moves
        by a fraction of a cell) and all of the inside lie in it, so the box's ∫δ_ε is the full
        grid's and its ∫(1 − H_ε) differs from the full grid's by the same constant (the inside
        cells beyond it: none for one closed membrane) for φ and φ̃. The whole grid when the
        inside is empty or reaches the box."""
        inside = phi < 0
        if not inside.any():
            return (slice(None),) * 3, self.grid
        lo, hi = bounding_box(inside, BOX_CELLS)
        return tuple(slice(a, b) for a, b in zip(lo, hi)), self.grid.box(lo, hi)
