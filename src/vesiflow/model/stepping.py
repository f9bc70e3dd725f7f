"""Coupled time stepping of the fluid–membrane model (paper §3.1) and its time-step control.

One explicit step from (φⁿ, uⁿ, pⁿ) — the paper's scheme:

1. membrane geometry and forces at φⁿ: ``F = F_c/Wc + F_e/We`` (+ the optional global area
   constraint, less the resultant when ``Params.net_force == "removed"``), cell-centred
   (:mod:`vesiflow.numerics.forces`, renormalised delta of §3.1);
2. fluid: ``uⁿ⁺¹, pⁿ⁺¹`` from the projection step of :class:`vesiflow.numerics.fluid.FluidSolver`
   (implicit diffusion, FFT pressure);
3. transport: ``φⁿ⁺¹ = φⁿ − dt uⁿ⁺¹·∇φⁿ`` by WENO5 with explicit Euler (§3.1; SSP-RK3 as an
   option), with uⁿ⁺¹ averaged from the faces to the cell centres. The reference stretch r0
   (variational elastic force) is advected alike, in the same pass; both only on the band box
   grown by ``TRANSPORT_MARGIN`` cells (explicit Euler; the far field keeps its values); then the
   optional low-pass filter of φ and r0 (:mod:`vesiflow.numerics.filtering`, strength
   ``min(1, dt/filter_time)``). No redistancing (the paper's scheme) unless
   ``Params.redistance_every`` > 0: then every that many steps φ becomes the signed distance of
   its zero set and r0 takes over the stretch (:meth:`Stepper.redistance`).

Stabilised scheme (``time_stepping="stabilised"``)
-------------------------------------------------
The explicit membrane forces limit dt to ``∝ Δx³`` (bending) and ``∝ Δx`` (stretching), see
below. The stabilised scheme keeps the forces of step 1 explicit, as in the paper, and adds to
the left of the momentum equation the implicit linear term

    dt · (s5 (−Δ_h)^{5/2} + s3 (−Δ_h)^{3/2}) uⁿ⁺¹,   s5 = stabiliser_bending · α/Wc,
                                                      s3 = stabiliser_stretching · λ/We,

the fractional powers taken mode by mode in the DST bases in which the Helmholtz solve is
already diagonal (:class:`~vesiflow.numerics.fluid.FluidSolver`, no extra transform). Why these powers:
linearised about a flat membrane, a normal mode of wavenumber q feels the bending force
``(α/Wc) q⁴ X`` and the Stokes flow answers a surface force f with the velocity ``f/(4q)``; the
explicit step is stable only while ``dt (α/Wc) q³/4 < 2``, hence ``dt ∝ Δx³``. A volume operator
with the symbol ``dt s |k|^{2m}`` adds to the surface resistance ``4q`` a term ``∝ dt s q^{2m−1}``:
m = 5/2 matches the bending stiffness ``q⁴`` at every q (the step is then stable at every dt once
s5 exceeds ``(2/15π) α/Wc ≈ 0.042 α/Wc`` in this model), m = 3/2 the stretching stiffness
``q²``. It is the linearised backward-Euler correction ``F(φⁿ⁺¹) ≈ F(φⁿ) − dt K uⁿ⁺¹`` with the
membrane stiffness K replaced by an isotropic volume operator of the same scaling: it vanishes
with the velocity, so the steady states (u = 0, ``F = ∇p``) are the explicit scheme's, and it is
a consistent O(dt) perturbation of the transient, which it slows (every velocity mode of wave
number k by the factor 1 + dt (s5 k³ + s3 k)). The damping form ``uⁿ⁺¹`` rather than
``uⁿ⁺¹ − uⁿ`` makes every linear mode decay monotonically (no oscillating velocity memory).

The global area constraint (a rank-one stiffness ``κ/S0 · g gᵀ`` with g the area gradient,
``H δ n`` or the exact gradient of the discrete area, ``Params.area_gradient``) is taken
implicitly instead: ``S^{n+1} ≈ Sⁿ + dt ⟨g, uⁿ⁺¹⟩`` gives ``uⁿ⁺¹ = u₀ − (κ dt/S0) X w`` with ``u₀``
the step with the explicit constraint force, ``w`` the fluid response to g and
``X = ⟨g, u₀⟩ / (1 + (κ dt/S0) ⟨g, w⟩)`` (Sherman–Morrison). The step makes one fluid solve,
with the force less the last step's multiplier times g, and reuses w while g and dt stay
within ``Params.constraint_response_tol`` (:meth:`Stepper._fluid_step`); left explicit, a stiff
constraint is unstable at the stabilised step. The area it holds (``Params.constraint_area``,
:meth:`Stepper.held_area`) is the regularised ∫ δ_ε whose gradient g is, or the measured area:
that one less its smoothing bias, re-measured every :data:`AREA_BIAS_EVERY` steps and ramped in
over the next ones (measured every step, the fourth-order |∇φ| of the measured area is not what
g moves, and that feedback blew up a 16³ near-sphere). Time step: ``dt = dt_safety · min(dt_gain ·
dt_bending, cfl Δx / max|uⁿ|)``, and a step whose new velocity violates the CFL condition is
redone with ``dt_safety · cfl Δx / max|uⁿ⁺¹|`` (a fluid step only: the forces depend on φⁿ).
Defaults ``stabiliser_bending = 0.3``, ``stabiliser_stretching = 0.1``, ``dt_gain = 100``: the
stretching term is what lets every gain be stable, not only the bending limit be lifted.

Band box
--------
The geometry and forces of step 1 are evaluated on the bounding box of the membrane band
|φ| ≤ ε|∇φ| grown by ``BOX_MARGIN`` = 4 cells (the reach of the eq-27 stencils) and scattered
into the full array (:class:`BandGeometry`): the result is the full-grid one to round-off
(bit-identical in the tests), at a cost proportional to the box. The box is found by one Numba
kernel (:mod:`vesiflow.model._band_kernels`). The diagnostics reuse the geometry of the state
they measure, which the next step then finds in :meth:`Stepper.geometry`'s cache.

Time accuracy of the stabilised scheme (issue 18)
-------------------------------------------------
The isotropic symbol damps every velocity mode, the shape scale's included. With
``stabiliser_symbol="selective"`` the term is ``dt (s5 λ (λ^{3/2} − k_b³)₊ + s3 λ (λ^{1/2} − k_s)₊)``:
zero below the wavenumbers k_b, k_s up to which the explicit step of that dt is stable with the
margin θ = ``stabiliser_margin`` (linearised: the bending rate grows as q³, stretching as q, and
the measured limits bind at q_h = 2/Δx, so ``k_b³ = θ q_h³ dt_bending/dt``, ``k_s = θ q_h
dt_stretching/dt``, :func:`stabiliser_cut`), the isotropic symbol less a constant above. A
membrane mode's velocity field is not at one wavenumber, though: the force spread over the δ_ε
band drives volume modes up to the grid scale, and damping those still slows the shape
(``bench/relaxation_rate.py``; docs/validation.md). ``time_accuracy`` bounds the step by
``dt · shape_rate ≤ time_accuracy`` (:func:`shape_rate`, the quasi-sphere's l = 2 rate) and the
selective symbol's measured slowdown of the shape (:func:`selective_slowdown`: at fixed dt a
larger shape is slowed more, and more on grids finer than 64³) by ``1 + time_accuracy`` (:func:`selective_step`; it binds for R ≳
0.22 at 64³), except on shapes thinner than :data:`RESOLVED_THICKNESS_EPS` ε, which are unstable at
such steps; every run records :func:`time_scale_attrs`, whose ``time_axis`` follows that slowdown.

``semi_implicit`` (stabilised only): instead of the s5 volume term, the bending force is
evaluated on the prediction φ̃ = G φⁿ of :mod:`vesiflow.numerics.semi_implicit` (after Cottet &
Maitre 2016; the φ₁ filter of the flat sheet's Stokes rate, the enclosed volume restored), with
the stretch carried into r̃0 (and, with ``semi_implicit_stretching`` > 0, predicted too); the
area constraint measures φⁿ (:meth:`Stepper._predicted_force`). It acts on the membrane's own
wavenumber, not on the fluid's. Experimental: it follows the near-sphere's explicit relaxation
at gain 100 where the volume symbols do not, but raises the energy of the default sweep's cases
(docs/validation.md#time-accuracy-summary and "The semi-implicit bending force").

Time-step limits (explicit membrane forces)
-------------------------------------------
``dt = dt_safety · min(dt_bending, dt_stretching, dt_cfl)`` with

* bending:     ``dt_bending    = C_BENDING · Δx³ · Wc / α``,     ``C_BENDING = 0.5``
* stretching:  ``dt_stretching = C_STRETCHING · Δx · We / λ``,   ``C_STRETCHING = 30``
* advection:   ``dt_cfl = cfl · Δx / max|u|`` (WENO5 + Euler).

The constants are measured stability limits of this scheme (``bench/dt_limits.py``: bisection
for the largest fixed dt at which 200 steps of a relaxing prolate stay finite, bounded and
energy-decreasing), rounded down; the paper's parameters are bending-limited. The viscosity is
1; a configured ``dt`` above ``dt_safety·min(dt_bending, dt_stretching)`` is refused with a
message that gives the limit.

Measurements (stability limits, stable gains, long runs, cost per step): docs/validation.md,
"Time stepping", "Energy law" and "Cost".
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from vesiflow.grid import MIN_CELLS, Grid
from vesiflow.model import _band_kernels
from vesiflow.model.params import Params
from vesiflow.numerics import (
    _force_kernels,
    _stencils,
    filtering,
    fluid,
    forces,
    integrals,
    redistance,
    regularization,
    semi_implicit,
    transport,
)

__all__ = ["C_BENDING", "C_STRETCHING", "BOX_MARGIN", "BandGeometry", "State", "Stepper", "band_box",
           "remove_resultant",
           "membrane_force", "shape_rate", "stabiliser_coefficients", "stabiliser_cut", "stabiliser_slowdown",
           "shape_cut", "shape_mobility", "resolved_for_time", "selective_step", "time_scale_attrs", "time_step_limits"]

#: Measured explicit stability constants (see the module docstring and bench/dt_limits.py).
C_BENDING = 0.5
C_STRETCHING = 30.0

#: Cells between the band's bounding box and the edge of the box on which the forces are
#: evaluated (see :func:`band_box`): the eq-27 bending force at a band cell reads φ up to 4
#: cells away (Hessian of A'(H), H from the Hessian of φ).
BOX_MARGIN = 4
#: Cells next to an interior box edge whose values differ from the full-grid evaluation (the
#: one-sided edge stencils reach this far into the variational elastic force); they are not
#: scattered back. BOX_MARGIN − EDGE_CELLS = 1 cell around the band is scattered, the support of
#: the variational elastic force (Dᵀ spreads the band by one cell).
EDGE_CELLS = 3
#: Cells by which the box on which φ and r0 are transported (:attr:`BandGeometry.transport_slices`)
#: exceeds the band box: the band moves by less than a cell per step (CFL), so the next
#: step's band box, BOX_MARGIN cells around the band, lies inside it.
TRANSPORT_MARGIN = 2

#: ``transport_scheme="ab2"`` corrects the Euler step only while ``dt · shape_rate`` (the shape
#: scale's rate, :func:`shape_rate`) is at most this: AB2 is stable on a decaying mode only for
#: ``dt r < 1`` (Euler: < 2), and at the equilibrium-only steps (dt · rate of 2–10) its
#: correction raised the energy of a 32³ oblate (docs/validation.md, "Second order in time")
AB2_MAX_DT_RATE = 0.5
#: At most this many CFL retries of one adaptive step (each divides dt by ≥ 1/dt_safety).
MAX_REJECTIONS = 8
#: steps between two measurements of the bias of the constraint's area (:meth:`Stepper.area_bias`)
AREA_BIAS_EVERY = 25


@dataclass
class State:
    """The full state of a run. ``u``: three face arrays (see :mod:`vesiflow.numerics.fluid`);
    ``phi``, ``p``, ``r0``: ``grid.shape``; ``r0`` is None unless the elastic force uses an
    advected reference stretch."""

    phi: np.ndarray
    u: tuple
    p: np.ndarray
    t: float = 0.0
    step: int = 0
    r0: np.ndarray | None = None
    extras: dict = field(default_factory=dict)


#: The l = 2 relaxation rate of a quasi-spherical vesicle of radius R with equal viscosities
#: inside and out and no tension, in units of (α/Wc)/R³: (l+2)(l−1) l(l+1) / Z_l with
#: Z_l = (2l+1)(2l²+2l−1)/(l(l+1)) (Milner & Safran 1987, Seifert 1999), 24/(55/6).
SHAPE_RATE_L2 = 24.0 / (55.0 / 6.0)


def shape_rate(params: Params, area: float) -> float:
    """Estimated relaxation rate of the shape scale, ``SHAPE_RATE_L2 · (α/Wc) / R³`` with
    ``R = √(area/4π)`` (the l = 2 mode of the quasi-sphere of that area, the slowest and
    largest-scale membrane mode; ``bench/relaxation_rate.py`` measures it on the explicit
    scheme)."""
    radius = math.sqrt(area / (4.0 * math.pi))
    return SHAPE_RATE_L2 * params.alpha / (params.Wc * radius ** 3)


#: ``time_axis`` of :func:`time_scale_attrs` reads "physical" when ``dt · shape_rate`` is below
#: :data:`PHYSICAL_DT_RATE` and the shape's rate is within :data:`PHYSICAL_MOBILITY` of the
#: explicit scheme's (issue 18's 5 %): by the fitted :func:`selective_slowdown` for the
#: selective symbol, by the sheet model :func:`shape_mobility` for the isotropic one
PHYSICAL_MOBILITY = 0.95
PHYSICAL_DT_RATE = 0.1
#: The selective symbol's slowdown of the shape, fitted to measurements: the near-sphere of radius R relaxes
#: at 1/(1 + SELECTIVE_SLOWDOWN · dt² · R³) of the rate of the redistanced explicit scheme
#: (:func:`selective_slowdown`). Fitted at 64³ with the paper's Wc = 0.3 to the near-sphere rates
#: that ``bench/relaxation_rate.py`` measures for R = 0.2 and 0.35 at 160–500× the explicit step
#: (docs/validation.md#time-accuracy-summary; the fit: "The larger shapes were not in physical
#: time"): valid within ±12 % of the slowdown 1/rate − 1 from 0.03 to 0.6, conservative outside
#: (about twice the measured slowdown at 100× and 860× for R = 0.35). At fixed dt the larger
#: shape is slowed more: the k_b cut of the symbol (:func:`shape_cut`) alone does not decide it
#: (k_b R is the same for both R at their steps of ``time_accuracy: 0.05``). The rates are those
#: of the Euler transport, whose own error (+dt·r/2) hides part of the symbol's slowdown. The grid
#: dependence: :data:`SELECTIVE_SLOWDOWN_EPS`.
SELECTIVE_SLOWDOWN = 2.0e9

#: The band width ε = ``eps_cells`` Δx at which :data:`SELECTIVE_SLOWDOWN` was fitted (1.5/64).
#: On a finer grid the same step slows the shape more: the cut k_b does not depend on the grid,
#: while the force's band narrows and the velocity at the membrane holds more content above
#: k_b. On the near-sphere R = 0.2 at two fixed steps the slowdown grows by about as much as
#: 1/ε from 64³ to 96³ and lies below the 64³ fit at 48³ and 32³ (docs/validation.md, "The
#: selective symbol's slowdown of the shape grows with N at a fixed step"). So
#: :func:`selective_slowdown` scales the fit by ε_fit/ε where ε < ε_fit and keeps it as fitted
#: (conservative) elsewhere.
SELECTIVE_SLOWDOWN_EPS = 1.5 / 64


def shape_mobility(params: Params, grid: Grid, dt: float, radius: float) -> float:
    """Estimated factor on the velocity of the shape mode from the stabiliser (1: none).

    Model: a flat membrane mode of wavenumber q = 2/R (the l = 2 mode of the quasi-sphere of
    radius R) driven by a force spread over the δ_ε band (the cosine kernel of half-width
    ε = ``eps_cells`` Δx) excites the volume modes (q, k_z), k_z = πj (j = 1 … N−1, the walled
    box's sine modes), with the weight |δ̂(k_z)|² / λ (λ the eigenvalue of −Δ_h); each is slowed
    by :func:`stabiliser_slowdown` at √λ. Returns ``Σ w / slowdown / Σ w``. Compared with the
    rates that ``bench/relaxation_rate.py`` measures in docs/validation.md (close for the
    isotropic symbol; it leaves out the modes oblique to the grid)."""
    if dt <= 0 or params.time_stepping != "stabilised":
        return 1.0
    n, h = grid.shape[2], grid.spacing[2]
    kz = math.pi * np.arange(1, n) / (n * h)
    lam = (2.0 / h * math.sin(2.0 / radius * h / 2)) ** 2 + (2.0 / h * np.sin(kz * h / 2)) ** 2
    x = kz * params.eps_cells * h / math.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        ft = np.where(np.abs(np.abs(x) - 1.0) < 1e-9, 0.5, np.sinc(x) / (1.0 - x * x))
    w = ft * ft / lam
    return float(np.sum(w / stabiliser_slowdown(params, dt, np.sqrt(lam))) / np.sum(w))


def shape_cut(params: Params, dt: float, radius: float) -> float:
    """``k_b · R``: the selective symbol's bending cut (:func:`stabiliser_cut`, ``k_b³ = Cb/dt``)
    in units of the shape scale 1/R; the stabiliser leaves the wavenumbers below it alone. ``inf``
    for the explicit scheme or ``dt = 0``, 0 for the isotropic symbol (it damps every wavenumber)."""
    if params.time_stepping != "stabilised" or dt <= 0:
        return math.inf
    cb, _ = stabiliser_cut(params)
    return (cb / dt) ** (1.0 / 3.0) * radius


def _slowdown_grid_factor(params: Params, dx: float | None) -> float:
    """``max(1, SELECTIVE_SLOWDOWN_EPS / ε)``, ε = ``eps_cells`` · ``dx`` (1 without ``dx``):
    :data:`SELECTIVE_SLOWDOWN_EPS`."""
    if dx is None:
        return 1.0
    return max(1.0, SELECTIVE_SLOWDOWN_EPS / (params.eps_cells * dx))


def selective_slowdown(params: Params, dt: float, radius: float, dx: float | None = None) -> float:
    """The measured slowdown of the shape mode of radius ``radius`` by the selective symbol at
    the step ``dt`` on a grid of spacing ``dx``: ``1 + SELECTIVE_SLOWDOWN · dt² · R³ · f`` with
    f = max(1, ε_fit/ε) (:data:`SELECTIVE_SLOWDOWN`, :data:`SELECTIVE_SLOWDOWN_EPS`; f = 1
    without ``dx``, and at 64³ and coarser); 1 for the explicit scheme, ``nan`` for the
    isotropic symbol (not measured in this form: see :func:`shape_mobility`)."""
    if params.time_stepping != "stabilised" or dt <= 0:
        return 1.0
    if params.stabiliser_symbol != "selective":
        return math.nan
    return 1.0 + SELECTIVE_SLOWDOWN * _slowdown_grid_factor(params, dx) * dt * dt * radius ** 3


#: a shape counts as resolved for time-accurate steps (:func:`time_step_limits`' ``"slowdown"``
#: limit) when its thinnest part spans at least this many times ``eps_cells`` cells: the delta
#: bands of its two sides (2ε each) then do not overlap (``vesiflow.model.shapes.WARN_THIN_CELLS``,
#: the warning of ``vesiflow init``). Thinner shapes, such as the 64³ discocyte τ = 0.58, are
#: unstable at the steps that keep their time physical: the dimple thins and the energy rises
#: to a blow-up, with either symbol and with or without redistancing; the large step's
#: stabiliser damps that mode (docs/validation.md#time-accuracy-summary and "The discocytes in
#: physical time").
RESOLVED_THICKNESS_EPS = 4.0


def resolved_for_time(params: Params, thin_cells: float | None) -> bool:
    """Whether a shape whose thinnest part spans ``thin_cells`` cells gets the selective symbol's
    slowdown limit (:func:`time_step_limits`): at least :data:`RESOLVED_THICKNESS_EPS` ·
    ``eps_cells``, or not measured (None, NaN)."""
    if thin_cells is None or not math.isfinite(thin_cells):
        return True
    return thin_cells >= RESOLVED_THICKNESS_EPS * params.eps_cells


def _limits_the_slowdown(params: Params) -> bool:
    """Whether ``time_accuracy`` also bounds the selective symbol's slowdown (:func:`time_step_limits`'
    ``"slowdown"``, for shapes that :func:`resolved_for_time` admits): stabilised steps, the
    selective symbol, a ``time_accuracy``."""
    return (params.time_accuracy is not None and params.time_stepping == "stabilised"
            and params.stabiliser_symbol == "selective")


def selective_step(params: Params, area: float, dx: float | None = None) -> float:
    """The step at which the selective symbol's fitted slowdown of the shape of membrane ``area``
    (:func:`selective_slowdown`, R = √(area/4π), grid spacing ``dx``) is ``1 + time_accuracy``:
    ``√(time_accuracy / (SELECTIVE_SLOWDOWN f R³))`` (64³, Wc = 0.3: 84× the explicit bending
    step for R = 0.35, 53× for R = 0.48; 5.7e-5, above the accuracy step, for R = 0.2; at 96³
    f = 1.5: 4.6e-5 for R = 0.2)."""
    radius = math.sqrt(area / (4.0 * math.pi))
    factor = _slowdown_grid_factor(params, dx)
    return math.sqrt(params.time_accuracy / (SELECTIVE_SLOWDOWN * factor * radius ** 3))


def _transport_words(params: Params, dt_rate: float) -> str:
    """``time_transport`` of :func:`time_scale_attrs`: the transport's time integrator and
    what it does to the shape's rate at ``dt · rate`` = ``dt_rate``."""
    if params.transport_scheme == "ab2" and dt_rate <= AB2_MAX_DT_RATE:
        return (f"ab2: second-order Adams-Bashforth (rate error of the transport about "
                f"-(5/12)(dt*rate)^2 = {-(5.0 / 12.0) * dt_rate ** 2:.2g})")
    first = f"rate error of the transport about +dt*rate/2 = {dt_rate / 2:.2g}"
    if params.transport_scheme == "ab2":
        return f"euler: ab2 off at dt*rate {dt_rate:.3g} > {AB2_MAX_DT_RATE:g} ({first})"
    return f"{params.transport_scheme}: first order ({first})"


def time_scale_attrs(params: Params, grid: Grid, area: float, dt: float,
                     thin_cells: float | None = None) -> dict:
    """What the time stepping does to the time scales of a run with membrane ``area`` and
    (median) step ``dt``, as run attributes: the estimated shape-scale rate
    (:func:`shape_rate`), ``dt`` times it (a first-order step makes a decay of rate r faster
    by about ``dt r / 2``; ``time_transport`` says which the transport is), the stabiliser's slowdown factor at k = 1/R
    (:func:`stabiliser_slowdown`), the estimated mobility of the shape mode
    (:func:`shape_mobility`), the selective cut in shape units (:func:`shape_cut`), the
    selective symbol's measured slowdown (:func:`selective_slowdown`), the ``time_accuracy`` the
    step was chosen for, and ``time_axis``: "physical" when ``dt · rate`` is within
    :data:`PHYSICAL_DT_RATE` and the shape's rate within :data:`PHYSICAL_MOBILITY` of the
    explicit scheme's (the measured slowdown for the selective symbol, the sheet model
    otherwise), else a sentence saying it is not; ``thin_cells`` (the initial shape's thinnest
    part, cells) adds why a shape too thin for :func:`resolved_for_time` kept the large step."""
    rate = shape_rate(params, area)
    radius = math.sqrt(area / (4.0 * math.pi))
    slow = stabiliser_slowdown(params, dt, 1.0 / radius) if dt > 0 else 1.0
    mob = shape_mobility(params, grid, dt, radius)
    cut = shape_cut(params, dt, radius)
    sel = selective_slowdown(params, dt, radius, grid.dx)
    x = dt * rate
    slowdown = sel if not math.isnan(sel) else 1.0 / mob
    if x <= PHYSICAL_DT_RATE and 1.0 / slowdown >= PHYSICAL_MOBILITY:
        axis = "physical"
    else:
        axis = (f"not physical: the shape relaxes about {slowdown:.3g}x slower than the explicit scheme's "
                f"({'fitted model' if not math.isnan(sel) else 'estimated'}), dt*rate {x:.3g}; equilibria only")
        if _limits_the_slowdown(params) and not resolved_for_time(params, thin_cells):
            axis += (f" (its thinnest part, {thin_cells:.2f} cells, is under {RESOLVED_THICKNESS_EPS:g} eps: "
                     f"the step is not limited by the slowdown, at which such a shape is unstable)")
    return {"time_shape_rate": rate, "time_shape_radius": radius, "time_dt_median": dt,
            "time_dt_shape_rate": x, "time_shape_slowdown": slow, "time_shape_mobility": mob,
            "time_shape_cut": cut, "time_selective_slowdown": sel,
            "time_accuracy": "none" if params.time_accuracy is None else params.time_accuracy,
            "time_bending_force": ("semi-implicit: on the predicted level set (vesiflow.numerics.semi_implicit)"
                                   if params.semi_implicit else "explicit"),
            "time_transport": _transport_words(params, x),
            "time_axis": axis}


def time_step_limits(grid: Grid, params: Params, max_speed: float = 0.0, area: float | None = None,
                     thin_cells: float | None = None) -> dict:
    """The time-step limits (before ``dt_safety``).

    ``time_stepping="explicit"``: ``{"bending", "stretching", "cfl"}`` of the module docstring;
    ``"stabilised"``: ``{"stabilised", "cfl"}`` with ``stabilised = dt_gain · dt_bending``
    (the stabiliser lifts both membrane limits, see :func:`stabiliser_coefficients`).
    With ``params.time_accuracy`` set and the membrane ``area`` given, also ``"accuracy"``:
    ``time_accuracy / (dt_safety · shape_rate)``, so that the step taken satisfies
    ``dt · shape_rate ≤ time_accuracy`` (:func:`shape_rate`); with the selective symbol also
    ``"slowdown"``: :func:`selective_step` / ``dt_safety``, so that the symbol's fitted slowdown of
    the shape (:func:`selective_slowdown`, which grows with R at fixed dt) is at most
    ``1 + time_accuracy`` — unless the shape is too thin (``thin_cells``, its thinnest part in
    cells, below :func:`resolved_for_time`'s bound), which keeps the accuracy step alone and is
    not in physical time (:func:`time_scale_attrs` says why). For the default sweep at 64³ the
    slowdown limit binds for R ≥ 0.22 (R0 = 0.35 and 0.48), at a fraction of the gain's
    step (:func:`selective_step`; docs/validation.md#time-accuracy-summary).
    """
    extra = {}
    if params.time_accuracy is not None and area is not None:
        extra["accuracy"] = params.time_accuracy / (params.dt_safety * shape_rate(params, area))
        if _limits_the_slowdown(params) and resolved_for_time(params, thin_cells):
            extra["slowdown"] = selective_step(params, area, grid.dx) / params.dt_safety
    h = grid.dx
    bending = C_BENDING * h ** 3 * params.Wc / params.alpha
    cfl = params.cfl * h / max_speed if max_speed > 0 else math.inf
    if params.time_stepping == "stabilised":
        return {"stabilised": params.dt_gain * bending, "cfl": cfl, **extra}
    return {
        "bending": bending,
        "stretching": C_STRETCHING * h * params.We / params.lam if params.lam > 0 else math.inf,
        "cfl": cfl,
        **extra,
    }


def stabiliser_coefficients(params: Params) -> tuple[float, float]:
    """``(s5, s3)`` of the implicit stabilising term of the fluid step
    (:class:`~vesiflow.numerics.fluid.FluidSolver`): ``s5 = stabiliser_bending · α/Wc``,
    ``s3 = stabiliser_stretching · λ/We``; ``(0, 0)`` for the explicit scheme."""
    if params.time_stepping != "stabilised":
        return 0.0, 0.0
    s3 = params.stabiliser_stretching * params.lam / params.We
    if params.semi_implicit:    # the bending force is evaluated on the prediction instead
        return 0.0, s3
    return params.stabiliser_bending * params.alpha / params.Wc, s3


def stabiliser_cut(params: Params) -> tuple[float, float]:
    """``(Cb, Cs)`` of the scale-selective symbol (``stabiliser_symbol="selective"``;
    :class:`~vesiflow.numerics.fluid.FluidSolver` ``stabiliser_cut``): the stabilising term
    damps a mode of wavenumber k only above the cuts ``k_b³ = Cb/dt`` (bending) and
    ``k_s = Cs/dt`` (stretching), the wavenumbers up to which the explicit step of size dt is
    stable with the margin θ = ``stabiliser_margin``.

    Linearised, the explicit bending rate of a mode grows as q³ and stretching as q, and the
    measured limits ``dt_bending``, ``dt_stretching`` (:func:`time_step_limits`) are those of
    the grid's largest one-dimensional wavenumber ``q_h = 2/Δx``; a step dt > dt_bending is then
    stable up to ``k_b³ = θ q_h³ dt_bending / dt``, i.e. ``Cb = 8 θ C_BENDING Wc/α``, and
    ``Cs = 2 θ C_STRETCHING We/λ`` — both independent of the grid. ``(0, 0)`` for the
    isotropic symbol and the explicit scheme."""
    if params.time_stepping != "stabilised" or params.stabiliser_symbol != "selective":
        return 0.0, 0.0
    theta = params.stabiliser_margin
    cs = 2.0 * theta * C_STRETCHING * params.We / params.lam if params.lam > 0 else 0.0
    return 8.0 * theta * C_BENDING * params.Wc / params.alpha, cs


def stabiliser_slowdown(params: Params, dt: float, k) -> np.ndarray | float:
    """The factor by which the stabilising term multiplies the viscous resistance k² of a
    velocity mode of wavenumber ``k`` (scalar or array) at the step ``dt``:
    ``1 + dt s5 (k³ − k_b³)₊ + dt s3 (k − k_s)₊`` (:func:`stabiliser_coefficients`,
    :func:`stabiliser_cut`; the cuts are 0 for the isotropic symbol, 1 for the explicit scheme).
    At ``k = 1/R`` it is the slowdown of the shape scale that the run attributes record."""
    s5, s3 = stabiliser_coefficients(params)
    cb, cs = stabiliser_cut(params)
    k = np.asarray(k, dtype=float)
    out = 1.0 + dt * (s5 * np.maximum(k ** 3 - cb / dt, 0.0) + s3 * np.maximum(k - cs / dt, 0.0))
    return float(out) if out.ndim == 0 else out


# =====================================================================================
# the band box
# =====================================================================================
def band_mask(phi: np.ndarray, grid: Grid, eps: float, delta_form: str = "renormalised") -> np.ndarray:
    """Cells where δ_ε can be non-zero: near a sign change of φ
    (:func:`vesiflow.numerics.regularization.near_interface`) and |φ| ≤ ε|∇φ| (renormalised, |∇φ| by
    the same centred stencil as the forces) or |φ| ≤ ε (eq21)."""
    near = regularization.near_interface(phi, regularization.interface_reach(grid, eps))
    if delta_form == "eq21":
        return near & (np.abs(phi) <= eps)
    g = _stencils.gradient(phi, grid.spacing)
    norm = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
    return near & (np.abs(phi) <= eps * np.maximum(norm, 1e-12))


def band_box(phi: np.ndarray, grid: Grid, eps: float, delta_form: str = "renormalised",
             margin: int = BOX_MARGIN) -> tuple | None:
    """``(lo, hi)`` index bounds (per axis, hi exclusive) of the band's bounding box grown by
    ``margin`` cells, clipped to the grid and at least :data:`vesiflow.grid.MIN_CELLS` wide;
    None when the band is empty.

    The band is :func:`band_mask`, found cell for cell by one Numba kernel
    (:func:`vesiflow.model._band_kernels.band_bounds`: the sign changes, their dilation by the
    :func:`~vesiflow.numerics.regularization.interface_reach` cube on the box of the sign changes only,
    and the test |φ| ≤ ε|∇φ| on the dilated cells), which also hands the box geometry its near
    mask; its cost against the numpy masks: docs/validation.md#cost."""
    return _band_box_and_near(phi, grid, eps, delta_form, margin)[0]


def _band_box_and_near(phi, grid, eps, delta_form="renormalised", margin=BOX_MARGIN):
    """:func:`band_box` and the full-grid :func:`~vesiflow.numerics.regularization.near_interface` mask
    (boolean, ``grid.shape``) that it computed on the way."""
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    near = np.empty(grid.shape, dtype=np.uint8)
    reach = regularization.interface_reach(grid, eps)
    axes = _force_kernels.axes(grid.shape, grid.spacing)
    lo_b, hi_b = _band_kernels.band_bounds(phi, axes, float(eps), reach, delta_form != "eq21", near)
    near = near.view(bool)
    if hi_b[0] == 0:
        return None, near
    lo, hi = [], []
    for a in range(3):
        n = grid.shape[a]
        i0, i1 = max(int(lo_b[a]) - margin, 0), min(int(hi_b[a]) + margin, n)
        while i1 - i0 < MIN_CELLS and (i0 > 0 or i1 < n):
            i0, i1 = max(i0 - 1, 0), min(i1 + 1, n)
        lo.append(i0)
        hi.append(i1)
    return (tuple(lo), tuple(hi)), near


class BandGeometry:
    """:class:`~vesiflow.numerics.forces.MembraneGeometry` evaluated on the box around the membrane band
    (:func:`band_box`) instead of the whole grid, with the results scattered back.

    Why it is exact: every field the forces and energies use at a cell reads φ at most
    ``BOX_MARGIN`` = 4 cells away (bending: H at distance 2 through the Hessian of φ, then the
    Hessian of A'(H); variational elastic: |∇φ| at distance 1, then Dᵀ). Inside the box and
    at least ``EDGE_CELLS`` = 3 cells from an interior box edge the stencils are the full
    grid's ones (at a box edge that lies on a wall they are the same one-sided wall stencils),
    and the forces vanish outside one cell around the band, which lies in that region. So the
    scattered force equals the full-grid one up to the round-off of the box grid's spacing
    (tests/model/test_stepping.py checks it). ``box=False`` evaluates on the full grid.

    Attributes: ``geometry`` (the MembraneGeometry on the box), ``grid`` (the full grid),
    ``slices`` (the box in the full grid), ``r0`` (the box's reference stretch or None),
    ``transport_slices`` (the box grown by :data:`TRANSPORT_MARGIN`, explicit bounds: where the
    step transports φ and r0).
    """

    def __init__(self, phi: np.ndarray, grid: Grid, params: Params, r0=None, box: bool = True):
        self.grid, self.params = grid, params
        self.phi = phi
        eps = params.eps_cells * grid.dx
        bounds, near = _band_box_and_near(phi, grid, eps, params.delta_form) if box else (None, None)
        if bounds is None or bounds == ((0, 0, 0), grid.shape):
            self.slices = (slice(None),) * 3
            self.inner = (slice(None),) * 3
            self.box_grid = grid
            sub_phi = phi
            self.r0 = r0
            sub_near = near
        else:
            lo, hi = bounds
            self.slices = tuple(slice(a, b) for a, b in zip(lo, hi))
            self.box_grid = grid.box(lo, hi)
            # scatter only what is exact: drop EDGE_CELLS next to every box edge inside the grid
            self.inner = tuple(slice(EDGE_CELLS if lo[k] > 0 else 0,
                                     (hi[k] - lo[k]) - (EDGE_CELLS if hi[k] < grid.shape[k] else 0))
                               for k in range(3))
            sub_phi = np.ascontiguousarray(phi[self.slices])
            self.r0 = None if r0 is None else np.ascontiguousarray(r0[self.slices])
            sub_near = np.ascontiguousarray(near[self.slices])
        self.geometry = forces.MembraneGeometry(sub_phi, self.box_grid, eps=eps, delta=params.delta_form,
                                                near=sub_near)
        self._exact = (self.slices if self.slices == (slice(None),) * 3 else
                       tuple(slice(s.start + i.start, s.start + i.stop) for s, i in zip(self.slices, self.inner)))
        full = tuple(slice(0, n) for n in grid.shape)
        self.transport_slices = full if self.slices == (slice(None),) * 3 else tuple(
            slice(max(s.start - TRANSPORT_MARGIN, 0), min(s.stop + TRANSPORT_MARGIN, n))
            for s, n in zip(self.slices, grid.shape))
        exact = full if self._exact == (slice(None),) * 3 else self._exact
        #: :attr:`exact_slices` relative to :attr:`transport_slices`
        self.exact_in_transport = tuple(slice(e.start - t.start, e.stop - t.start)
                                        for e, t in zip(exact, self.transport_slices))
        self._area_gradient = None
        self._measured = None
        self._membrane = None
        self._stress = None

    @property
    def exact_slices(self) -> tuple:
        """The full-grid slices of the part of the box that :meth:`scatter` writes back
        (``box_field[..., *inner]`` lands there)."""
        return self._exact

    @property
    def box_shape(self) -> tuple:
        return self.box_grid.shape

    def integrate(self, f: np.ndarray) -> float:
        """∫ f dx over the box (f on the box; equal to the full-grid sum when f vanishes outside)."""
        return float(np.sum(f) * self.grid.cell_volume)

    def area_estimate(self) -> float:
        """S = ∫ δ_ε dx with the forces' |∇φ| (uncorrected): the area whose gradient the
        constraint force follows (:meth:`Stepper.held_area` corrects it)."""
        return self.integrate(self.geometry.delta_field)

    def measured_area_volume(self) -> tuple[float, float]:
        """The bias-corrected ``(S, V)`` of :func:`vesiflow.numerics.integrals.area_and_volume`
        (∫ δ_ε dx with the fourth-order |∇φ|, less m₂ε²∫G ds; the diagnostics' ``area`` and
        ``volume``), evaluated on the box with this geometry's H and G: outside the box 1 − H_ε
        is exactly 1 (φ < 0) or 0, so V adds the count of the inside cells there. Equal to the
        full-grid evaluation up to round-off (the stencils reach 2 cells, the box margin is 4).
        Computed once per geometry (~3 ms at 64³): the diagnostics and the constraint's
        :meth:`measured_area` share it."""
        if self._measured is None:
            geo = self.geometry
            s, v = integrals.area_and_volume(geo.phi, self.box_grid, eps=geo.eps, form=self.params.delta_form,
                                             curvatures=(geo.H, geo.G))
            if self.box_grid is not self.grid:
                outside = int(np.count_nonzero(self.phi < 0)) - int(np.count_nonzero(geo.phi < 0))
                v += outside * self.grid.cell_volume
            self._measured = (s, v)
        return self._measured

    def measured_area(self) -> float:
        """S of :meth:`measured_area_volume`: the area that ``constraint_area: corrected`` holds."""
        return self.measured_area_volume()[0]

    def membrane_forces(self) -> tuple[np.ndarray, np.ndarray | float]:
        """``(F_c/Wc, F_e/We)`` on the box, each ``(3, *box_shape)`` (F_e is 0 when λ = 0).
        Computed once per geometry; callers must not write into them."""
        if self._membrane is None:
            p, geo, bg = self.params, self.geometry, self.box_grid
            bending = forces.bending_force(None, bg, p.alpha, p.c0, form=p.bending_form, geometry=geo) / p.Wc
            elastic = 0.0
            if p.lam > 0:
                elastic = forces.elastic_force(None, bg, p.lam, form=p.elastic_form, r0=self.r0, geometry=geo,
                                               advected_r0=p.elastic_r0_transport) / p.We
            self._membrane = (bending, elastic)
        return self._membrane

    def normal_stress(self, reference_area: float | None = None, area: float | None = None) -> tuple:
        """``(q, H̃, H_ε)`` on the box for ``Params.force_balance = "faces"``: the normal stress
        q = f_c/Wc − κ (S/S0 − 1) H of the bending density and the explicit area constraint, and
        the curvature H (the constraint's direction), both extended from the zero set along the
        normals (:func:`vesiflow.numerics.forces.normal_extension`), and the Heaviside H_ε
        (:func:`vesiflow.numerics.forces.heaviside_field`). Computed once per geometry (a CFL
        retry of the step reuses it)."""
        if self._stress is None:
            p, geo = self.params, self.geometry
            q = forces.bending_density(None, self.box_grid, p.alpha, p.c0, form=p.bending_form, geometry=geo) / p.Wc
            if p.area_constraint > 0:
                q = q - self._constraint_tension(reference_area, area) * geo.H
            self._stress = (forces.normal_extension(q, geo), forces.normal_extension(geo.H, geo),
                            forces.heaviside_field(geo))
        return self._stress

    def face_force(self, q: np.ndarray, with_elastic: bool = True) -> tuple:
        """The fluid's force on the faces for ``force_balance = "faces"`` (three full-grid face
        arrays): q̄ G H_ε of the box's normal stress ``q`` (:meth:`normal_stress`; 0 off the box,
        H_ε 0 inside and 1 outside it) plus, with ``with_elastic``, the cell-centred elastic force
        averaged onto the faces as the fluid solver averages a cell-centred force; less the
        resultant (``net_force = "removed"``), spread over the faces with the weight of δ_ε
        averaged onto them."""
        hs = np.where(self.phi < 0.0, 0.0, 1.0)
        hs[self._exact] = self.normal_stress()[2][self.inner]
        qf = np.zeros(self.grid.shape)
        qf[self._exact] = q[self.inner]
        out = list(fluid.weighted_gradient_to_faces(qf, hs, self.grid, self.params.boundary))
        elastic = self.membrane_forces()[1]
        if with_elastic and not np.isscalar(elastic):
            ef = np.zeros((3,) + self.grid.shape)
            ef[(Ellipsis,) + self._exact] = elastic[(Ellipsis,) + self.inner]
            for a, c in enumerate(fluid.centers_to_faces(ef, self.params.boundary)):
                out[a] += c
        if self.params.net_force == "removed":
            dl = np.zeros((3,) + self.grid.shape)
            dl[(Ellipsis,) + self._exact] = self.geometry.delta_field[self.inner]
            weights = fluid.centers_to_faces(dl, self.params.boundary)
            out = [less_resultant(c, w) for c, w in zip(out, weights)]
        return tuple(np.ascontiguousarray(c) for c in out)

    def box_force(self, reference_area: float | None = None, area: float | None = None) -> np.ndarray:
        """``F_c/Wc + F_e/We`` (+ the area constraint, less the resultant when
        ``net_force == "removed"``) on the box, ``(3, *box_shape)``. ``area``: the area S of the
        constraint (default: :meth:`area_estimate` of this geometry; the semi-implicit step
        passes that of φⁿ, not of its prediction)."""
        p = self.params
        bending, elastic = self.membrane_forces()
        total = bending + elastic
        if p.area_constraint > 0:
            total -= self._constraint_tension(reference_area, area) * self.area_gradient()
        if p.net_force == "removed":
            total = remove_resultant(total, self.geometry.delta_field)
        return total

    def _constraint_tension(self, reference_area: float | None, area: float | None) -> float:
        """κ (S/S0 − 1), the explicit area constraint's tension (``area``: S, default
        :meth:`area_estimate`; ``reference_area``: S0, required)."""
        if reference_area is None:
            raise ValueError("area_constraint needs the reference area S0")
        s = self.area_estimate() if area is None else area
        return self.params.area_constraint * (s / reference_area - 1.0)

    def area_gradient(self) -> np.ndarray:
        """The direction of the area-constraint force on the box, ``(3, *box_shape)``:
        :func:`vesiflow.numerics.forces.area_gradient` of the ``area_gradient`` form (``H δ_ε n``,
        or the exact gradient of the discrete area). Computed once per geometry: the explicit
        force and the implicit constraint of the stabilised step (and its CFL retries) share it;
        callers must not write into it."""
        if self._area_gradient is None:
            self._area_gradient = forces.area_gradient(None, self.box_grid, form=self.params.area_gradient,
                                                       geometry=self.geometry)
        return self._area_gradient

    def scatter(self, box_field: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The full-grid field that is ``box_field`` on the exact part of the box and 0 elsewhere."""
        lead = box_field.shape[:-3]
        if out is None:
            out = np.zeros(lead + self.grid.shape)
        else:
            out[...] = 0.0
        if self.slices == (slice(None),) * 3:
            out[...] = box_field
            return out
        out[(Ellipsis,) + self._exact] = box_field[(Ellipsis,) + self.inner]
        return out

    def energies(self) -> dict:
        """Regularised bending and elastic energies and ∫H²δ on the box (the band lies inside)."""
        p, geo, bg = self.params, self.geometry, self.box_grid
        e_b = forces.bending_energy(None, bg, p.alpha, p.c0, geometry=geo)
        e_e = forces.elastic_energy(None, bg, p.lam, r0=self.r0, geometry=geo) if p.lam > 0 else 0.0
        return {"bending": e_b, "elastic": e_e,
                "willmore": self.integrate(geo.H ** 2 * geo.delta_field)}


class _ScatterBuffer:
    """A full-grid ``(3, *shape)`` array, zero outside the slices last written into it and
    reused from step to step: :meth:`put` zeroes the previous slices only (where a fresh
    scattered field, :meth:`BandGeometry.scatter`, zeroes and writes the whole grid each step)."""

    def __init__(self, shape: tuple):
        self.array = np.zeros((3,) + tuple(shape))
        self._slices: tuple | None = None

    def put(self, slices: tuple, values: np.ndarray) -> np.ndarray:
        """:attr:`array`, now ``values`` on the three ``slices`` and 0 elsewhere."""
        if self._slices is not None and self._slices != slices:
            self.array[(Ellipsis,) + self._slices] = 0.0
        self.array[(Ellipsis,) + slices] = values
        self._slices = slices
        return self.array


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``Σ a·b`` over all entries of two ``(3, nx, ny, nz)`` arrays, without BLAS (``np.vdot`` calls OpenBLAS, whose threads spin
    after each call and took a one-thread 32³ step from 22 to 58 ms of CPU time)."""
    return float(np.einsum("ijkl,ijkl->", a, b))


def remove_resultant(force: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``force − δ (Σ force / Σ δ)`` per component: the force less its resultant, spread along
    the membrane with the weight δ_ε (``force`` ``(3, *shape)``, ``delta`` ``shape``); the
    force itself when δ vanishes everywhere. Internal membrane forces have no resultant in the
    continuous model; the discrete bending force of eq 27 has one (``Params.net_force``)."""
    if float(delta.sum()) <= 0:
        return force
    return np.stack([less_resultant(c, delta) for c in force])


def less_resultant(component: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``component − w (Σ component / Σ w)``: one component of a force (cells or one face array)
    less its sum, spread with the weight ``w`` of the same shape; ``component`` itself when w
    sums to zero. :func:`remove_resultant` per component, and the face form of
    ``force_balance: faces`` (:meth:`BandGeometry.face_force`)."""
    total = float(weight.sum())
    if total <= 0:
        return component
    return component - (float(component.sum()) / total) * weight


def membrane_force(phi: np.ndarray, grid: Grid, params: Params, r0=None,
                   reference_area: float | None = None, *, box: bool = True) -> tuple[np.ndarray, BandGeometry]:
    """``F = F_c/Wc + F_e/We`` (+ area constraint), shape ``(3, *grid.shape)``, and the
    :class:`BandGeometry` used (its ``.geometry`` is the MembraneGeometry of the box).

    ``box=True`` (default) evaluates the geometry and forces on the box around the band only
    (identical to the full-grid evaluation up to round-off, :class:`BandGeometry`);
    ``box=False`` on the whole grid.

    Area constraint (``params.area_constraint = κ > 0``, needs ``reference_area`` S0): the
    global energy ``(κ/2) S0 (S/S0 − 1)²`` with S = ∫δ_ε, whose force is ``−κ (S/S0 − 1) g``
    with g the area gradient of ``params.area_gradient``: the uniform tension ``H n δ_ε`` (shape
    derivative of the area, ∫H u·n ds; default) or the exact gradient of the discrete S.
    """
    bg = BandGeometry(phi, grid, params, r0, box=box)
    return bg.scatter(bg.box_force(reference_area)), bg


class Stepper:
    """Advances a :class:`State` by the explicit scheme of the module docstring.

    Holds the :class:`~vesiflow.numerics.fluid.FluidSolver` (FFTW plans made once here, with the
    FFTW wisdom of ``wisdom_file``, see :class:`~vesiflow.numerics.fluid.FluidSolver`). ``box``:
    evaluate the membrane forces on the band box (default, see :class:`BandGeometry`).
    ``timings``: a dict to which :meth:`step` adds the seconds spent in ``"forces"`` (geometry
    + forces), ``"fluid"`` (of which ``"constraint"``: the solves of the implicit constraint's
    response), ``"transport"`` (φ and r0) and ``"filter"`` (the low-pass filter of
    φ and r0, :mod:`vesiflow.numerics.filtering`, when ``params.filter_order`` > 0).
    """

    def __init__(self, grid: Grid, params: Params, threads: int | None = None,
                 reference_area: float | None = None, box: bool = True, timings: dict | None = None,
                 wisdom_file=None):
        self.grid = grid
        self.params = params
        self.fluid = fluid.FluidSolver(grid, params.Re, boundary=params.boundary, threads=threads,
                                       stabiliser=stabiliser_coefficients(params),
                                       stabiliser_cut=stabiliser_cut(params), wisdom_file=wisdom_file)
        self.periodic = params.boundary == "periodic"
        self.reference_area = reference_area
        self.box = box
        self.timings = timings
        self.last_geometry: BandGeometry | None = None
        #: the full-grid force of the last step: one array, rewritten by each step
        self.last_force: np.ndarray | None = None
        self.last_dt: float | None = None
        #: the force (:attr:`last_force`) and the force less the constraint's guess that the
        #: fluid step gets (:meth:`_fluid_step`), each zero outside the exact part of the box
        self._force_buffer = _ScatterBuffer(grid.shape)
        self._shifted_buffer = _ScatterBuffer(grid.shape)
        #: steps shortened by the CFL rejection rule (stabilised, adaptive dt)
        self.rejections = 0
        #: fluid solves for the implicit constraint's response (:meth:`_constraint_response`)
        self.response_solves = 0
        self._response: dict | None = None
        #: the last multiplier x of the implicit constraint (the guess of the next step)
        self._multiplier = 0.0
        self._cache: tuple | None = None
        #: max |u| of the velocity the last :meth:`step` returned (NaN if it holds a NaN), taken
        #: by the constraint's rank-one update or the CFL check (no extra pass): what the run's
        #: blow-up check and the next :meth:`stable_dt` (``speed=``) need
        self.last_speed: float | None = None
        #: ``(u, max |u|)`` of the fluid step in progress (set by :meth:`_fluid_step`)
        self._speed: tuple | None = None
        #: the thinnest part of the initial shape in cells (set by
        #: :func:`vesiflow.runs.simulate.simulate` from its first record; None: not measured),
        #: which decides whether the step is limited by the selective slowdown
        #: (:func:`time_step_limits`, :func:`resolved_for_time`)
        self.thin_cells: float | None = None
        #: the low-pass filter of φ and r0 after each transport step (None: filter_order 0)
        self.lowpass = (filtering.LowPass(grid.shape, params.filter_order, periodic=self.periodic)
                        if params.filter_order else None)
        #: the semi-implicit bending force's prediction φ̃ = G φⁿ (None: params.semi_implicit off)
        self.predictor = (semi_implicit.Predictor(grid, params.alpha, params.Wc, params.semi_implicit_bending,
                                                  boundary=params.boundary, eps_cells=params.eps_cells,
                                                  delta_form=params.delta_form)
                          if params.semi_implicit else None)

    def initial_state(self, phi: np.ndarray) -> State:
        phi = np.ascontiguousarray(phi, dtype=np.float64)
        if not np.all(np.isfinite(phi)):
            raise ValueError("phi0 has non-finite values")
        r0 = None
        if self.params.elastic_form == "variational":
            r0 = forces.MembraneGeometry(phi, self.grid).norm.copy()
        if self.reference_area is None:
            self.reference_area = integrals.area(phi, self.grid,
                                                 corrected=self.params.constraint_area == "corrected")
        return State(phi=phi, u=self.fluid.zeros_velocity(), p=np.zeros(self.grid.shape), r0=r0)

    def _corrects_area(self) -> bool:
        return self.params.area_constraint > 0 and self.params.constraint_area == "corrected"

    def held_area(self, extras: dict, regularised: float) -> float:
        """The area S that the constraint holds at S0 = :attr:`reference_area`, from the
        regularised area of the state (:meth:`BandGeometry.area_estimate`): that area itself
        (``constraint_area: regularised``), or less the bias ``b`` of its smoothing
        (``"corrected"``): ``b ≈ S_reg − S`` with S the measured area
        (:meth:`BandGeometry.measured_area`), measured every :data:`AREA_BIAS_EVERY` steps and
        ramped in over the next ones (:meth:`area_bias`), kept in ``extras["area_bias"]``."""
        if not self._corrects_area():
            return regularised
        return regularised - float(extras["area_bias"][0])

    def _held(self, geo: BandGeometry, extras: dict) -> float | None:
        """:meth:`held_area` of ``geo`` (None when there is no constraint: box_force's default)."""
        if self.params.area_constraint <= 0:
            return None
        return self.held_area(extras, geo.area_estimate())

    def area_bias(self, state: State, geo: BandGeometry) -> dict:
        """The extras of the step from ``state`` with this step's area bias
        ``extras["area_bias"] = [b, rate]`` (:meth:`held_area`): at t = 0 (and wherever it is
        missing) b = S_reg − S of ``geo``; every :data:`AREA_BIAS_EVERY` steps the bias is
        measured and the rate set to reach it in as many steps; in between b += rate. Why not
        measured every step: S's fourth-order |∇φ| does not vary along the force's area
        gradient g = H δ n, and at κ = 1e6 that mismatch fed back step by step makes a 16³
        near-sphere blow up; ramped, the constraint follows the bias smoothly, at the cost of
        one measurement per :data:`AREA_BIAS_EVERY` steps (docs/validation.md#constraint-area)."""
        if not self._corrects_area():
            return state.extras
        extras = dict(state.extras)
        old = extras.get("area_bias")
        if old is None:
            b = geo.area_estimate() - geo.measured_area()
            extras["area_bias"] = np.array([b, 0.0])
        elif state.step % AREA_BIAS_EVERY == 0:
            b0 = float(old[0])
            rate = (geo.area_estimate() - geo.measured_area() - b0) / AREA_BIAS_EVERY
            extras["area_bias"] = np.array([b0 + rate, rate])
        else:
            extras["area_bias"] = np.array([float(old[0]) + float(old[1]), float(old[1])])
        return extras

    def geometry(self, state: State) -> BandGeometry:
        """The :class:`BandGeometry` of ``state.phi`` (cached: the diagnostics and the next step
        share it)."""
        c = self._cache
        if c is not None and c[0] is state.phi and c[1] is state.r0:
            return c[2]
        geo = BandGeometry(state.phi, self.grid, self.params, state.r0, box=self.box)
        self._cache = (state.phi, state.r0, geo)
        return geo

    def _speed_of(self, u) -> float:
        """max |u| of the fluid step's velocity ``u``: the rank-one update's when it made ``u``
        (:meth:`_fluid_step`), else one pass (NaN if any entry is NaN)."""
        hit = self._speed
        if hit is not None and hit[0] is u:
            return hit[1]
        speed = float(max(np.abs(c).max() for c in u))
        self._speed = (u, speed)
        return speed

    def stable_dt(self, state: State, speed: float | None = None) -> float:
        """``dt_safety · min`` of the limits (:func:`time_step_limits`) at the current velocity;
        ``speed``: its max |u| if known (:attr:`last_speed` right after the step that made it),
        else taken from ``state.u``."""
        if speed is None:
            speed = float(max(np.abs(c).max() for c in state.u))
        lim = time_step_limits(self.grid, self.params, speed, area=self.reference_area, thin_cells=self.thin_cells)
        return self.params.dt_safety * min(lim.values())

    def dt_bound(self) -> float:
        """``dt_safety ·`` the membrane limit (explicit: ``min(dt_bending, dt_stretching)``;
        stabilised: ``dt_gain · dt_bending``): the largest fixed dt accepted."""
        lim = time_step_limits(self.grid, self.params)
        lim.pop("cfl")
        return self.params.dt_safety * min(lim.values())

    def check_dt(self, dt: float) -> None:
        """Refuse a fixed ``dt`` above the membrane stability limit, naming the limit."""
        lim = time_step_limits(self.grid, self.params)
        lim.pop("cfl")
        bound = self.dt_bound()
        if dt > bound:
            parts = ", ".join(f"{k} {v:.3e}" for k, v in lim.items())
            raise ValueError(
                f"dt = {dt:.3e} exceeds the {self.params.time_stepping} stability limit {bound:.3e} "
                f"(dt_safety {self.params.dt_safety} x min({parts})) for N = {self.grid.shape}")

    def _lap(self, name: str, t0: float) -> float:
        t1 = _time.perf_counter()
        if self.timings is not None:
            self.timings[name] = self.timings.get(name, 0.0) + (t1 - t0)
        return t1

    def _fluid_step(self, state, geo, force, dt):
        """``(uⁿ⁺¹, pⁿ⁺¹, vⁿ⁺¹)`` of the fluid step, v the cell-centre velocity
        (:func:`~vesiflow.numerics.fluid.faces_to_centers`); stabilised with an area constraint,
        the constraint is taken implicitly (see the module docstring): a rank-one correction
        along the response ``w`` to the area gradient ``g`` (:meth:`BandGeometry.area_gradient`).

        One fluid solve: the step is linear in the force, so the step with the force
        ``f − x̃ g`` is ``u₁ = u₀ − x̃ w`` for a guess x̃ of the multiplier x (the last step's);
        the rest, ``−(x − x̃) w``, is added with the response at hand
        (:meth:`_constraint_response`, solved afresh only when g or dt have moved beyond
        ``params.constraint_response_tol``). With ``a = c ⟨g, w⟩`` the multiplier is
        ``x = (c ⟨g, u₁⟩ + x̃ a) / (1 + a)``, so ``x = c ⟨g, uⁿ⁺¹⟩`` holds exactly whichever
        response is used, and a stale response errs only by ``(x − x̃)(w − w̃)`` (second order
        in the two small changes; exact when the response was solved this step).
        ``⟨g, u⟩`` on the faces (g averaged to them, :func:`~vesiflow.numerics.fluid.centers_to_faces`)
        equals ``Σ g · faces_to_centers(u)`` over the cells (the adjoint of the face average),
        taken on the band box where g lives."""
        kappa = self.params.area_constraint
        tbox = self._transport_box(geo)
        faces = self.params.force_balance == "faces"
        if self.params.time_stepping != "stabilised" or kappa <= 0:
            f = geo.face_force(geo.normal_stress()[0]) if faces else force
            u, p = self.fluid.step(state.u, f, dt, p=state.p)
            return u, p, fluid.faces_to_centers(u, box=tbox)
        g = geo.area_gradient()[(Ellipsis,) + geo.inner]
        cells = (Ellipsis,) + geo.exact_slices
        local = (Ellipsis,) + (geo.exact_in_transport if tbox is not None else geo.exact_slices)
        guess = self._multiplier
        if faces:
            q, h_ext, _ = geo.normal_stress()
            u, p = self.fluid.step(state.u, geo.face_force(q - guess * h_ext), dt, p=state.p)
        elif guess != 0.0:
            shifted = self._shifted_buffer.put(geo.exact_slices, force[cells] - guess * g)
            u, p = self.fluid.step(state.u, shifted, dt, p=state.p)
        else:
            u, p = self.fluid.step(state.u, force, dt, p=state.p)
        v = fluid.faces_to_centers(u, box=tbox)
        w, pw, vw = self._constraint_response(geo, g, dt, tbox)
        c = kappa * dt * self.grid.cell_volume / self.reference_area
        g_u = c * _dot(g, v[local])
        a = c * _dot(g, vw[local])
        x = (g_u + guess * a) / (1.0 + a)         # (κ dt / S0) ⟨g, uⁿ⁺¹⟩
        y = x - guess
        self._speed = (u, fluid.subtract_scaled(u, w, y))   # u −= y w, and max |u|
        v -= y * vw
        fluid.subtract_scaled((p,), (pw,), y)
        self.fluid.pressure = p
        self._multiplier = x
        return u, p, v

    def _constraint_response(self, geo, g, dt, tbox=None):
        """``(w, p_w, v_w)``: the fluid step from rest with the force g (the exact part of the
        box's area gradient) and no pressure, its pressure, and its cell-centre velocity on the
        transport box ``tbox`` (:func:`~vesiflow.numerics.fluid.faces_to_centers`; kept with the
        response while the box stays).

        Solved afresh (one more fluid solve) unless the last solved response is within
        ``params.constraint_response_tol``: ``‖g − g_ref‖ ≤ tol ‖g_ref‖`` (full-grid 2-norms,
        evaluated on the box: g vanishes outside it) and ``|dt/dt_ref − 1| ≤ tol``. The
        response changes by about as much (w is linear in g; each term of the Helmholtz symbol
        is constant in dt, ∝ dt or ∝ 1/dt), and it enters the step only through the small
        remainder ``(x − x̃) w`` (:meth:`_fluid_step`). :attr:`response_solves` counts the solves."""
        tol = self.params.constraint_response_tol
        ref = self._response
        cells = (Ellipsis,) + geo.exact_slices
        if ref is not None and abs(dt / ref["dt"] - 1.0) <= tol:
            g_ref = ref["g"]
            inside = g_ref[cells]
            diff2 = float(np.sum((g - inside) ** 2)) + ref["norm2"] - _dot(inside, inside)
            if diff2 <= tol * tol * ref["norm2"]:
                if ref["box"] != tbox:
                    ref["box"], ref["v"] = tbox, fluid.faces_to_centers(ref["w"], box=tbox)
                return ref["w"], ref["p"], ref["v"]
        t0 = _time.perf_counter()
        g_full = np.zeros((3,) + self.grid.shape)
        g_full[cells] = g
        # the force whose response is w: g itself, or with force_balance = "faces" the constraint's
        # direction on the faces (H̃ of BandGeometry.normal_stress); g stays the measure of its change
        solve = geo.face_force(geo.normal_stress()[1], with_elastic=False) if self.params.force_balance == "faces" else g_full
        pressure, convection = self.fluid.pressure, self.fluid.convection
        self.fluid.convection = False       # from rest: N(0) = 0, no need to evaluate it
        try:
            w, pw = self.fluid.step(self.fluid.zeros_velocity(), solve, dt, p=np.zeros(self.grid.shape))
        finally:
            self.fluid.pressure, self.fluid.convection = pressure, convection
        vw = fluid.faces_to_centers(w, box=tbox)
        self._response = {"dt": dt, "g": g_full, "norm2": _dot(g, g), "w": w, "p": pw, "box": tbox, "v": vw}
        self.response_solves += 1
        self._lap("constraint", t0)
        return w, pw, vw

    def _cfl_rejection(self, state, geo, force, dt, u, p, v):
        """Redo the fluid step with a smaller dt while ``dt · max|uⁿ⁺¹| > cfl · Δx`` (the
        velocity that transports φ, not the old one that chose dt); the forces depend on φⁿ
        only, so a retry costs one fluid step. Returns the accepted ``(dt, u, p, v)``."""
        h = self.grid.dx
        for _ in range(MAX_REJECTIONS):
            speed = self._speed_of(u)
            if not math.isfinite(speed) or dt * speed <= self.params.cfl * h * (1 + 1e-12):
                break
            dt = self.params.dt_safety * self.params.cfl * h / speed
            self.rejections += 1
            u, p, v = self._fluid_step(state, geo, force, dt)
        return dt, u, p, v

    def _transport_box(self, geo):
        """The slices on which φ and r0 are transported (:attr:`BandGeometry.transport_slices`),
        or None for the whole grid: with ``box=False``, periodic walls or the SSP-RK3 scheme
        (whose stages would need the box grown by 3 cells per stage)."""
        if not self.box or self.periodic or self.params.transport_scheme == "ssp-rk3":
            return None
        return geo.transport_slices

    def _transport(self, state, geo, v, dt):
        """``(φⁿ⁺¹, r0ⁿ⁺¹, history)`` (r0 None without a reference stretch) by WENO5 with the
        cell-centre velocity ``v`` (on :meth:`_transport_box`, or the whole grid). On the box
        both fields go through one pass (:func:`vesiflow.numerics.transport.advect_box`, the
        full-grid step there to round-off) and keep their values outside it: the far field
        stays the level set it was (same sign, the membrane never leaves the box), only not
        advected. ``history``: the extras of :meth:`_adams_bashforth` (``transport_scheme="ab2"``),
        else empty."""
        scheme, weights = self.params.transport_scheme, self.params.weno_weights
        fields = [state.phi] if state.r0 is None else [state.phi, state.r0]
        tbox = self._transport_box(geo)
        if tbox is not None:
            new = transport.advect_box(fields, v, self.grid, dt, tbox, weights=weights)
        else:
            new = [transport.advect(f, v, self.grid, dt, "euler" if scheme == "ab2" else scheme,
                                    periodic=self.periodic, weights=weights) for f in fields]
        history = {}
        if scheme == "ab2":
            new, history = self._adams_bashforth(state, fields, new, dt, tbox)
        return new[0], (new[1] if len(new) > 1 else None), history

    def _adams_bashforth(self, state, fields, euler, dt, tbox):
        """``transport_scheme="ab2"``: the Euler steps ``euler`` of ``fields`` (φ and r0) made
        second-order Adams–Bashforth steps (:func:`vesiflow.numerics.transport.adams_bashforth2`)
        with the tendencies of the step before, kept in ``state.extras`` on that step's transport
        box: ``ab2_dt``, ``ab2_box`` (int (3, 2), lo/hi per axis), ``ab2_phi`` and ``ab2_r0``
        (box-shaped). The correction is applied where this step's box and the last one overlap
        (the cells without a tendency of the step before, at the edges of a moving box, take the
        Euler step; they are ≥ ``TRANSPORT_MARGIN`` cells from the band) and nowhere on the
        first step, after a redistancing applied at once, or on a state without the history.
        Nor where ``dt · shape_rate`` exceeds :data:`AB2_MAX_DT_RATE` (the step is then Euler's).
        Returns the new fields (the Euler arrays, corrected in place) and this step's history."""
        box = tbox if tbox is not None else tuple(slice(0, n) for n in self.grid.shape)
        lo = np.array([sl.start for sl in box], dtype=np.int64)
        hi = np.array([sl.stop for sl in box], dtype=np.int64)
        prev = state.extras
        have = ("ab2_dt" in prev and "ab2_phi" in prev and (len(fields) == 1 or "ab2_r0" in prev)
                and self.ab2_active(dt))
        history = {"ab2_dt": float(dt), "ab2_box": np.stack([lo, hi], axis=1)}
        if have:
            pbox = np.asarray(prev["ab2_box"], dtype=np.int64)
            a, b = np.maximum(lo, pbox[:, 0]), np.minimum(hi, pbox[:, 1])
            have = bool(np.all(a < b))
        if have:
            here = tuple(slice(int(x - l), int(y - l)) for x, y, l in zip(a, b, lo))
            there = tuple(slice(int(x - l), int(y - l)) for x, y, l in zip(a, b, pbox[:, 0]))
        for name, field, out in zip(("ab2_phi", "ab2_r0"), fields, euler):
            tendency = (out[box] - field[box]) / dt           # the Euler step's: the next step's history
            history[name] = tendency
            if have:
                out[box][here] += transport.adams_bashforth2_correction(tendency[here], prev[name][there],
                                                                        dt, prev["ab2_dt"])
        return euler, history

    def ab2_active(self, dt: float) -> bool:
        """Whether ``transport_scheme="ab2"`` corrects a step of size ``dt``: ``dt · shape_rate``
        of the reference area within :data:`AB2_MAX_DT_RATE` (always without a reference area)."""
        if self.params.transport_scheme != "ab2":
            return False
        if self.reference_area is None:
            return True
        return dt * shape_rate(self.params, self.reference_area) <= AB2_MAX_DT_RATE

    def step(self, state: State, dt: float, adaptive: bool | None = None) -> State:
        """One step of size at most ``dt``; returns the new state (the old arrays are not
        modified). ``adaptive`` (default: stabilised stepping without a fixed ``params.dt``):
        reject and shorten the step until it satisfies the CFL condition with the new velocity
        (:meth:`_cfl_rejection`). The step taken is ``new.t − state.t`` (also :attr:`last_dt`)."""
        t0 = _time.perf_counter()
        if self.predictor is not None:
            geo, box_force, bias = self._predicted_force(state, dt)
        else:
            geo = self.geometry(state)
            bias = self.area_bias(state, geo)
            held = self._held(geo, bias)
            box_force = geo.box_force(self.reference_area, area=held)
            if self.params.force_balance == "faces":
                geo.normal_stress(self.reference_area, area=held)
        force = self._force_buffer.put(geo.exact_slices, box_force[(Ellipsis,) + geo.inner])
        self.last_geometry, self.last_force = geo, force
        t0 = self._lap("forces", t0)
        u, p, v = self._fluid_step(state, geo, force, dt)
        if adaptive is None:
            adaptive = self.params.time_stepping == "stabilised" and self.params.dt is None
        if adaptive:
            dt, u, p, v = self._cfl_rejection(state, geo, force, dt, u, p, v)
        self.last_dt = dt
        self.last_speed = self._speed_of(u)
        self._speed = None
        t0 = self._lap("fluid", t0)
        phi, r0, history = self._transport(state, geo, v, dt)
        t0 = self._lap("transport", t0)
        if self.lowpass is not None:   # in place: phi and r0 are this step's new arrays
            sigma = min(1.0, dt / self.params.filter_time)
            self.lowpass(phi, out=phi, strength=sigma)
            if r0 is not None:
                self.lowpass(r0, out=r0, strength=sigma)
            t0 = self._lap("filter", t0)
        extras = bias
        every = self.params.redistance_every
        if every and (state.step + 1) % every == 0 and self._distorted(phi, extras):
            if self.params.redistance_spread:
                extras = self.spread_redistancing(phi, extras)
            else:
                phi, r0, extras = self.redistance(phi, r0, extras)
                history = {}    # φ jumped: the tendency of this step is not that of the next
        if extras.get("redistance_left", 0) > 0:
            phi, r0, extras = self.apply_spread(phi, r0, extras)
        if extras is not bias:
            self._lap("redistance", t0)
        if history or "ab2_dt" in extras:
            extras = {k: v for k, v in extras.items() if not k.startswith("ab2_")}
            extras.update(history)
        return State(phi=phi, u=u, p=p, t=state.t + dt, step=state.step + 1, r0=r0, extras=extras)

    def _predicted_force(self, state: State, dt: float):
        """``(geo, box_force, extras)`` of the semi-implicit step (:mod:`vesiflow.numerics.semi_implicit`):
        the geometry of the prediction φ̃ = G φⁿ (+ the volume-restoring constant), with the
        stretch |∇φ|/r0 carried over into r̃0 = r0 |∇φ̃|/|∇φ|, and its force, whose area
        constraint measures the area of φⁿ. A CFL retry of the step keeps this force (that of
        the first, larger dt: a little more filtered)."""
        phi_t, area = self.predictor(state.phi, dt)
        r0_t = None
        p = self.params
        if state.r0 is not None:
            cells = BOX_MARGIN + 2 + p.eps_cells
            r0_t = state.r0 * redistance.stretch_factor(state.phi, phi_t, self.grid, stretch_cells=cells)
            if p.semi_implicit_stretching > 0 and p.lam > 0:
                # the stretch predicted too: r̃0 = |∇φ̃| / s̃ with s̃ the filtered s = |∇φ|/r0
                g = _stencils.gradient(state.phi, self.grid.spacing)
                s = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) / state.r0
                s_t = self.predictor.stretch(s, state.phi, dt, p.lam, p.We, p.semi_implicit_stretching, cells)
                r0_t *= s / s_t
        geo = BandGeometry(phi_t, self.grid, self.params, r0_t, box=self.box)
        bias = self.area_bias(state, self.geometry(state) if self._corrects_area() else geo)
        return geo, geo.box_force(self.reference_area, area=self.held_area(bias, area)), bias

    def spread_redistancing(self, phi: np.ndarray, extras: dict) -> dict:
        """``Params.redistance_spread``: :meth:`redistance` of ``phi``, kept as increments to apply
        over ``redistance_every`` steps (:meth:`apply_spread`): a new extras dict with
        ``redistance_dphi`` = (φ̃ − φ)/K, ``redistance_left`` = K, and the count, shift and floor
        of :meth:`redistance`. No r0 is carried over here: each increment carries the stretch
        into r0 itself."""
        k = self.params.redistance_every
        phi_t, _, extras = self.redistance(phi, None, extras)
        extras["redistance_dphi"] = (phi_t - phi) / k
        extras["redistance_left"] = k
        return extras

    def apply_spread(self, phi: np.ndarray, r0: np.ndarray | None, extras: dict) -> tuple:
        """``(φ + Δφ, r0 · |∇(φ + Δφ)|/|∇φ|, extras)`` with one increment Δφ of
        :meth:`spread_redistancing` (the stretch kept pointwise, as by a redistancing) and
        ``redistance_left`` − 1 (the increment dropped at 0). ``r0`` is this step's new array and
        is updated in place."""
        new = phi + extras["redistance_dphi"]
        if r0 is not None:
            redistance.carry_stretch(phi, new, r0, self.grid)
        phi = new
        left = int(extras["redistance_left"]) - 1
        extras = {**extras, "redistance_left": left}
        if left == 0:
            extras.pop("redistance_dphi")
        return phi, r0, extras

    def _distorted(self, phi: np.ndarray, extras: dict) -> bool:
        """Whether a redistancing check redistances (``Params.redistance_tolerance``): always
        without a tolerance or before the first redistancing, otherwise when the band's
        distortion exceeds ``redistance_floor`` (its value after the last one) by more than it."""
        tol = self.params.redistance_tolerance
        if tol is None or "redistance_floor" not in extras:
            return True
        return redistance.band_distortion(phi, self.grid) > float(extras["redistance_floor"]) + tol

    def redistance(self, phi: np.ndarray, r0: np.ndarray | None, extras: dict) -> tuple:
        """``(φ̃, r̃0, extras)``: :func:`vesiflow.numerics.redistance.redistance` of ``phi`` with the
        stretch carried into ``r0``, and a new extras dict with ``redistance_count`` + 1,
        ``redistance_shift`` (the zero set's largest shift, cells) and, with a
        ``redistance_tolerance``, ``redistance_floor`` (the band distortion of φ̃)."""
        out = redistance.redistance(phi, self.grid, r0)
        extras = {**extras, "redistance_count": int(extras.get("redistance_count", 0)) + 1,
                  "redistance_shift": out.shift_max}
        if self.params.redistance_tolerance is not None:
            extras["redistance_floor"] = redistance.band_distortion(out.phi, self.grid)
        return out.phi, out.r0, extras
