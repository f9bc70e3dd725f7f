"""Typed model and run parameters with the paper's defaults (§3.1–3.2) and their validation.

Every field is checked on construction; a bad value raises ``ValueError`` naming the field, the
value and the allowed range. ``Params.from_dict`` refuses unknown keys.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping

__all__ = ["Params"]

#: orders of :mod:`vesiflow.numerics.filtering` (kept here so that params imports no numerics)
_FILTER_ORDERS = (0, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24)

_CHOICES = {
    "delta_form": ("renormalised", "eq21"),
    "elastic_form": ("variational", "paper"),
    "bending_form": ("eq27", "eq2", "variational"),
    "transport_scheme": ("euler", "ssp-rk3", "ab2"),
    "weno_weights": ("js", "z"),
    "boundary": ("wall", "periodic"),
    "time_stepping": ("explicit", "stabilised"),
    "net_force": ("removed", "kept"),
    "area_gradient": ("shape", "variational"),
    "constraint_area": ("regularised", "corrected"),
    "force_balance": ("cells", "faces"),
    "filter_order": _FILTER_ORDERS,
    # timeacc (issue 18)
    "stabiliser_symbol": ("isotropic", "selective"),
    "semi_implicit": (False, True),
    "redistance_spread": (False, True),
    "elastic_r0_transport": (False, True),
}

# (lower, upper, lower_inclusive, upper_inclusive) for numeric fields; None = unbounded
_RANGES = {
    "Re": (0.0, None, False, False),
    "We": (0.0, None, False, False),
    "Wc": (0.0, None, False, False),
    "alpha": (0.0, None, False, False),
    "lam": (0.0, None, True, False),
    "c0": (None, None, False, False),
    "eps_cells": (0.5, 4.0, True, True),
    "t_end": (0.0, None, False, False),
    "dt": (0.0, None, False, False),
    "dt_safety": (0.0, 1.0, False, True),
    "filter_time": (0.0, None, False, False),
    "cfl": (0.0, 1.0, False, True),
    "output_interval": (0.0, None, False, False),
    "diagnostics_every": (1, None, True, False),
    "max_steps": (1, None, True, False),
    "equilibrium_tol": (0.0, None, False, False),
    "area_constraint": (0.0, None, True, False),
    "checkpoint_every_steps": (1, None, True, False),
    "checkpoint_every_seconds": (0.0, None, False, False),
    "stabiliser_bending": (0.0, None, True, False),
    "stabiliser_stretching": (0.0, None, True, False),
    "dt_gain": (1.0, None, True, False),
    "pinch_cells": (0.0, None, True, False),
    # speed (issue 19): reuse of the implicit constraint's fluid response
    "constraint_response_tol": (0.0, 1.0, True, False),
    # timeacc (issue 18)
    "stabiliser_margin": (0.0, 1.0, False, True),
    "time_accuracy": (0.0, None, False, False),
    "semi_implicit_bending": (0.0, None, False, False),
    "semi_implicit_stretching": (0.0, None, True, False),
    # redistancing (issue 17)
    "redistance_every": (0, None, True, False),
    "redistance_tolerance": (0.0, None, True, False),
    "stationary_window": (0.0, None, False, False),
    "stationary_velocity": (0.0, None, False, False),
    "stationary_rate": (0.0, None, False, False),
}


#: fields that may be None although their default is not (None switches the feature off)
_OPTIONAL = ("checkpoint_every_seconds",)


def _range_text(lo, hi, lo_inc, hi_inc) -> str:
    left = "(-inf" if lo is None else ("[" if lo_inc else "(") + f"{lo:g}"
    right = "inf)" if hi is None else f"{hi:g}" + ("]" if hi_inc else ")")
    return f"{left}, {right}"


#: ``transport_scheme="ab2"`` with the selective stabiliser needs ``stabiliser_margin`` below this:
#: the modes below the cut are explicit with dt·rate up to 2θ, and AB2 is stable on a decaying
#: mode only for dt·rate < 1 (at θ = 0.8 the 64³ near-sphere blew up; docs/validation.md,
#: "Second order in time")
AB2_MAX_MARGIN = 0.5


@dataclass(frozen=True)
class Params:
    """Parameters of a run. Defaults are the paper's (§3.2): Re = 0.01, We = 1e-4, Wc = 0.3,
    α = λ = 1, c0 = 0, ε = 1.5 Δx, renormalised delta, zero-velocity walls.

    Optional fields (``dt``, ``output_interval``, ``max_steps``, ``equilibrium_tol``) are ``None``
    when unset: ``dt=None`` means the largest stable step (see the stepping module).

    ``time_stepping``: ``"explicit"`` (the paper's scheme, dt ∝ Δx³) or ``"stabilised"``
    (:mod:`vesiflow.model.stepping`): the fluid step carries the implicit term
    ``dt (s5 (−Δ)^{5/2} + s3 (−Δ)^{3/2}) uⁿ⁺¹`` with ``s5 = stabiliser_bending · α/Wc`` and
    ``s3 = stabiliser_stretching · λ/We``, the area constraint is implicit, and
    ``dt = dt_safety · min(dt_gain · dt_bending, CFL)`` with a CFL rejection on uⁿ⁺¹. The
    three stabiliser fields are ignored by the explicit scheme.

    ``pinch_cells``: the run stops (``stop_reason`` "pinch at step …") when the thinnest part of the
    vesicle or the narrowest gap between two of its sheets (:mod:`vesiflow.numerics.topology`) falls
    below this many cells (0: never), and always when the Euler characteristic of the enclosed
    region changes (the membrane punched through, pinched off or fused).

    ``transport_scheme``: the time integrator of the WENO5 transport of φ and r0: ``"euler"``
    (the paper's, default), ``"ssp-rk3"`` (three stages with the velocity frozen: the advection
    third order, the coupled step still first order) or ``"ab2"`` (second-order Adams–Bashforth on
    the transport's tendency, which the fluid's velocity of the step's shape drives: no extra
    solve; the coupled step second order in a periodic box in the Stokes regime, first order with
    the walls (the projection's splitting) at 0.45 of Euler's error; the tendency of the step
    before is kept in the state; :func:`vesiflow.numerics.transport.adams_bashforth2`).

    ``weno_weights``: the nonlinear weights of the WENO5 transport of φ and r0, ``"js"``
    (Jiang & Shu 1996, the paper's scheme, default) or ``"z"`` (Borges et al. 2008, closer to the
    optimal linear weights on smooth φ; :func:`vesiflow.numerics.transport.advect`).

    ``filter_order``: order 2p of the low-pass filter applied to φ and r0 after every transport
    step (:mod:`vesiflow.numerics.filtering`: transfer 1 − sin^{2p}(kΔx/2) per axis, which removes the
    grid-scale wrinkles that the centred force stencils cannot see and that otherwise make the
    energy rise near equilibrium); 0 = none (default: the paper's scheme exactly). 16 restores
    the energy law on the paper's ellipsoid at 32³ but erodes parts thinner than ~3 cells
    (docs/validation.md, "Long runs at 32³ and the filter"), so no configuration sets it. One of
    0, 4, 6, …, 24.
    ``filter_time``: its time scale τ_f (> 0, default 2e-3, the stabilised step at 32³ with
    gain 1000): each step applies it with the strength σ = min(1, dt/τ_f), so that its effect
    per unit time does not depend on the step.

    ``bending_form``: ``"eq27"`` (default, the paper's intrinsic formula), ``"eq2"`` (its volumic
    form) or ``"variational"`` (the exact discrete variation of the discrete bending energy,
    :func:`vesiflow.numerics.forces.bending_variation`: for study only, it drives grid-scale motions
    at ε = 1.5 Δx, see the :mod:`vesiflow.numerics.forces` docstring and :func:`vesiflow.numerics.forces.bending_force`).

    ``net_force``: ``"removed"`` (default) subtracts from the membrane force its resultant,
    spread along the membrane as ``δ_ε ∫F / ∫δ_ε``, so that the internal forces of the
    membrane push the fluid with zero net force as the continuous ones do; ``"kept"`` leaves
    the discrete force as it is (the centred eq-27 bending force has a resultant, with which
    the paper's ellipsoid swims through the box; docs/validation.md, "Net force of the eq-27 bending force").

    ``area_gradient``: the direction of the area-constraint force (with ``area_constraint`` > 0),
    ``"shape"`` (default, H δ_ε n) or ``"variational"`` (the exact gradient of the discrete area
    it holds; :func:`vesiflow.numerics.forces.area_gradient`). On the paper's ellipsoid at 64³
    the first lets an m = 2 mode of the rim grow while the energy rises and the second does not,
    but the second lets the marching-cubes area drift more (the discrete area it holds exactly is
    aliased on the grid) and leaves no case of the default sweep resolved, so no configuration
    sets it (docs/validation.md, "64³ with the area constraint").

    ``constraint_area``: the area S that the constraint holds at its initial value S0.
    ``"regularised"`` (default): ∫ δ_ε dx with the forces' second-order |∇φ|, the area whose
    gradient the constraint force follows. Its smoothing bias, of order (Δx κ)² where a
    curvature radius spans few cells, changes where an under-resolved rim or neck rounds off,
    and the measured area changes with it. ``"corrected"``: the measured area
    :func:`vesiflow.numerics.integrals.area` (the diagnostics' ``area``), held as the
    regularised area less its bias, re-measured every 25 steps and ramped in
    (:meth:`vesiflow.model.stepping.Stepper.held_area`). It keeps the measured area, but while
    the bias drifts the force's own energies are not conserved, so the default sweep does not
    use it (docs/validation.md, "The constraint's area").

    ``constraint_response_tol``: the implicit area constraint of the stabilised step needs the
    fluid's response w to the area gradient g (one more fluid solve); it is reused from the step
    where it was solved while g and dt have changed since by at most this relative amount
    (``‖g − g_ref‖/‖g_ref‖`` and ``|dt/dt_ref − 1|``), and solved afresh otherwise; 0 solves it
    every step (:meth:`vesiflow.model.stepping.Stepper._constraint_response`). The multiplier
    satisfies the implicit area equation exactly with whichever response is used, so a stale
    response errs only by ``(x − x̃)(w − w̃)``, second order in the change of the multiplier
    over a step and in this tolerance. Default 0.1: on the default sweep's cases at 64³ it
    changes e, τ and the area drift by a few 1e-7 (relative; absolute for the drift), three
    orders below their 64³/128³ difference, and saves most of the response solves
    (docs/validation.md#speed-summary).

    Time accuracy (issue 18; :mod:`vesiflow.model.stepping`): ``stabiliser_symbol``
    ``"isotropic"`` (default: the term above at every wavenumber, which also slows the shape
    scale by ``1 + dt (s5 k³ + s3 k)``) or ``"selective"`` (the same term less its value at the
    cuts k_b, k_s below which the explicit step of that dt is stable, and zero there:
    ``dt (s5 λ (λ^{3/2} − k_b³)₊ + s3 λ (λ^{1/2} − k_s)₊)``,
    :func:`vesiflow.model.stepping.stabiliser_cut`); ``stabiliser_margin`` θ ∈ (0, 1] (default
    0.25): the cuts are where dt reaches θ times the explicit limit of that wavenumber.
    ``time_accuracy``: None (default; the step is the gain's) or a tolerance on ``dt · r``
    with r the estimated shape-scale relaxation rate
    (:func:`vesiflow.model.stepping.shape_rate`), which then also bounds the step; with
    ``stabiliser_symbol: selective`` it also bounds the symbol's fitted slowdown of the shape by
    ``1 + time_accuracy`` (:func:`vesiflow.model.stepping.selective_step`), except for a shape
    thinner than 4 ``eps_cells`` cells at its start (:func:`vesiflow.model.stepping.resolved_for_time`),
    which is unstable at such steps and keeps the first bound alone. Every run
    records what its stepping does to time scales in its attributes (``time_axis``,
    ``time_shape_slowdown``, ``time_dt_shape_rate``; :func:`vesiflow.model.stepping.time_scale_attrs`).
    ``semi_implicit`` (stabilised stepping only, default false): the bending force is evaluated
    on the predicted level set φ̃ = G φⁿ (:mod:`vesiflow.numerics.semi_implicit`, after Cottet &
    Maitre 2016) instead of being damped by the volume term, whose s5 is then 0 (s3, the
    stretching term, stays as configured); ``semi_implicit_bending`` (> 0, default 1) scales the
    filter's model rate; ``semi_implicit_stretching`` (≥ 0, default 0 = off) also predicts the
    stretch |∇φ|/r0 with the φ₁ filter of the longitudinal mode's rate times this factor.
    Experimental: on the default sweep's cases it raises the energy and moves τ (the filter acts
    on the whole level set, static geometry included; docs/validation.md, "The semi-implicit
    bending force"), so no configuration sets it.

    ``elastic_r0_transport`` (default false): the variational elastic force also takes the
    transport of r0, η(W − sW′) D r0 (:func:`vesiflow.numerics.forces.elastic_force`,
    ``advected_r0``), which makes it the exact gradient of the discrete stretching energy under the
    transport of φ and r0. Not the default: the part along the normal grows where r0 varies
    across the band, and the paper's parameters at 32³ then blow up or pinch; in redistanced runs
    of the paper's shapes it settles the dumbbell sooner (docs/validation.md#redistancing-summary
    and "The elastic force with the transport of r0").

    ``redistance_every``: every this many steps φ is replaced by the signed distance of its zero
    set and r0 is multiplied by |∇φ̃|/|∇φ| near the membrane, so that the stretch |∇φ|/r0 is
    carried over (:mod:`vesiflow.numerics.redistance`; needs ``elastic_form = "variational"``);
    φ is kept in sheets thinner than ~8 cells, and φ̃ is shifted to φ's marching-cubes volume.
    0 (default) = never: the paper's scheme (§3.1), in which |∇φ| carries the stretch.
    ``redistance_tolerance`` (≥ 0, default None: at every check): at each of those checks, φ is
    redistanced only when the band's distortion (:func:`vesiflow.numerics.redistance.band_distortion`,
    max | |∇φ| − 1 | on the delta band) exceeds its value right after the last redistancing by
    more than this. Each redistancing kicks the flow (the band's level sets move back to where
    their own eq-27 forces balance; docs/validation.md, "Redistancing"); once the shape is near
    rest its band hardly distorts, and the tolerance stops the kicks.
    ``redistance_spread`` (default false): a redistancing's correction φ̃ − φ (and the r0 factor)
    is applied in ``redistance_every`` equal parts, one in the step that computes it and one in
    each of the following steps (Eulerian increments; the membrane moves little in that time),
    instead of all at once. The kick of a redistancing is in proportion to the correction
    applied in one step, so spreading it removes the kicks.

    ``force_balance`` (default ``"cells"``): how the normal forces reach the fluid. ``"cells"``:
    the cell-centred force density f n δ_ε, averaged onto the faces by the fluid solver (the
    paper's scheme). ``"faces"``: the normal stress q = f_c/Wc − (the area constraint's tension)
    H, extended from the zero set along the normals (:func:`vesiflow.numerics.forces.normal_extension`),
    is put on the MAC faces as q̄ G H_ε (:func:`vesiflow.numerics.fluid.weighted_gradient_to_faces`,
    the balanced-force form): a constant q is then exactly a pressure gradient, and the steady
    circulation that the cell form leaves in a relaxed case decays instead. The elastic force
    stays cell-centred. Experimental: redistanced every 25 steps the total energy creeps by a
    few 1e-4 to the new balance (each redistancing moves the zero set, on which alone this balance depends); unredistanced it
    does not creep, but e drifts with the band's distortion and the paper's ellipsoid nearly
    blows up (docs/validation.md#redistancing-summary and "The balanced normal stresses").

    ``stationary_window`` (time, default None: off), ``stationary_velocity``, ``stationary_rate``:
    the run stops as stationary (``stop_reason`` "stationary") at the first diagnostics record
    where the records of the last ``stationary_window`` of time (at least 3, spanning the whole
    window) all have max|u| < ``stationary_velocity`` and both the reduced energy e and τ (the
    marching-cubes τ where finite, else the regularised one) vary over the window by less than
    ``stationary_rate`` per unit time, relative for e: ``(max e − min e) / (e · window)`` and
    ``(max τ − min τ) / window``. Else ``t_end`` is a time cap (``stop_reason`` "t_end").
    """

    Re: float = 0.01
    We: float = 1e-4
    Wc: float = 0.3
    alpha: float = 1.0
    lam: float = 1.0
    c0: float = 0.0
    eps_cells: float = 1.5
    delta_form: str = "renormalised"
    elastic_form: str = "variational"
    elastic_r0_transport: bool = False
    bending_form: str = "eq27"
    transport_scheme: str = "euler"
    weno_weights: str = "js"
    filter_order: int = 0
    filter_time: float = 2.0e-3
    boundary: str = "wall"
    time_stepping: str = "explicit"
    t_end: float = 4.5
    dt: float | None = None
    dt_safety: float = 0.5
    cfl: float = 0.5
    output_interval: float | None = None
    diagnostics_every: int = 10
    max_steps: int | None = None
    equilibrium_tol: float | None = None
    area_constraint: float = 0.0
    checkpoint_every_steps: int | None = None
    checkpoint_every_seconds: float | None = 300.0
    stabiliser_bending: float = 0.3
    stabiliser_stretching: float = 0.1
    dt_gain: float = 100.0
    pinch_cells: float = 1.0
    net_force: str = "removed"
    area_gradient: str = "shape"
    constraint_area: str = "regularised"
    # --- speed (issue 19): reuse of the implicit area constraint's fluid response ---
    constraint_response_tol: float = 0.1
    # --- timeacc (issue 18): time accuracy of the stabilised scheme -----------------------
    stabiliser_symbol: str = "isotropic"
    stabiliser_margin: float = 0.25
    time_accuracy: float | None = None
    semi_implicit: bool = False
    semi_implicit_bending: float = 1.0
    semi_implicit_stretching: float = 0.0
    # --- redistancing during the run (issue 17; vesiflow.numerics.redistance) ---
    redistance_every: int = 0
    redistance_tolerance: float | None = None
    redistance_spread: bool = False
    # --- the normal forces on the MAC faces (issue 17: the flow left at rest) ---
    force_balance: str = "cells"
    # --- stationarity stop (sweep helper; runs/simulate.py _stationary): off while the window is None ---
    stationary_window: float | None = None
    stationary_velocity: float = 1e-2
    stationary_rate: float = 1e-2

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "filter_order":
                if isinstance(value, bool) or value not in _FILTER_ORDERS:
                    raise ValueError(f"filter_order = {value!r} is not allowed; choose one of {_FILTER_ORDERS} (0: no filter)")
                object.__setattr__(self, f.name, int(value))
                continue
            if f.name in ("semi_implicit", "redistance_spread", "elastic_r0_transport"):
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name} must be true or false, got {value!r}")
                continue
            if f.name in _CHOICES:
                if value not in _CHOICES[f.name]:
                    raise ValueError(f"{f.name} = {value!r} is not allowed; choose one of {_CHOICES[f.name]}")
                continue
            if value is None:
                if f.default is not None and f.name not in _OPTIONAL:
                    raise ValueError(f"{f.name} must be set (no default of None)")
                continue
            lo, hi, lo_inc, hi_inc = _RANGES[f.name]
            integer = f.name in ("diagnostics_every", "max_steps", "checkpoint_every_steps", "redistance_every")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and int(value) != value):
                kind = "an integer" if integer else "a number"
                raise ValueError(f"{f.name} must be {kind}, got {value!r}")
            ok = math.isfinite(value)
            ok = ok and (lo is None or (value >= lo if lo_inc else value > lo))
            ok = ok and (hi is None or (value <= hi if hi_inc else value < hi))
            if not ok:
                raise ValueError(f"{f.name} = {value!r} is out of range; allowed {_range_text(lo, hi, lo_inc, hi_inc)}")
            object.__setattr__(self, f.name, int(value) if integer else float(value))
        if self.semi_implicit and self.time_stepping != "stabilised":
            raise ValueError(f"semi_implicit = true needs time_stepping = 'stabilised' (its step limit dt_gain, CFL "
                             f"rejection and implicit area constraint), got time_stepping = {self.time_stepping!r}")
        if self.semi_implicit and self.lam > 0 and self.elastic_form != "variational":
            raise ValueError(f"semi_implicit = true needs elastic_form = 'variational' (the stretch is carried into "
                             f"r0 on the predicted level set), got elastic_form = {self.elastic_form!r}")
        if self.elastic_r0_transport and self.elastic_form != "variational":
            raise ValueError(f"elastic_r0_transport = true needs elastic_form = 'variational' (the paper's form has "
                             f"no reference stretch field), got elastic_form = {self.elastic_form!r}")
        if (self.transport_scheme == "ab2" and self.time_stepping == "stabilised"
                and self.stabiliser_symbol == "selective" and self.stabiliser_margin >= AB2_MAX_MARGIN):
            raise ValueError(f"transport_scheme = 'ab2' needs stabiliser_margin < {AB2_MAX_MARGIN:g} with the selective "
                             f"symbol (the explicit modes below its cut reach dt*rate = 2*margin, and AB2 is stable "
                             f"only below 1), got stabiliser_margin = {self.stabiliser_margin:g}")
        if self.force_balance == "faces" and (self.semi_implicit or self.bending_form == "variational"):
            raise ValueError(f"force_balance = 'faces' needs a normal bending density (bending_form 'eq27' or 'eq2', "
                             f"not {self.bending_form!r}) and semi_implicit = false")
        if self.redistance_every and self.elastic_form != "variational":
            raise ValueError(f"redistance_every = {self.redistance_every} needs elastic_form = 'variational' "
                             f"(the stretch is carried over into its reference stretch r0), got elastic_form = "
                             f"{self.elastic_form!r}; set redistance_every = 0")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "Params":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; known parameters are {sorted(known)}")
        return cls(**d)
