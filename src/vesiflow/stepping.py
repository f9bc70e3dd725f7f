"""Coupled time stepping of the fluid–membrane model (paper §3.1) and its time-step control.

One explicit step from (φⁿ, uⁿ, pⁿ) — the paper's scheme:

1. membrane geometry and forces at φⁿ: ``F = F_c/Wc + F_e/We`` (+ the optional global area
   constraint), cell-centred (:mod:`vesiflow.forces`, renormalised delta of §3.1);
2. fluid: ``uⁿ⁺¹, pⁿ⁺¹`` from the projection step of :class:`vesiflow.fluid.FluidSolver`
   (implicit diffusion, FFT pressure);
3. transport: ``φⁿ⁺¹ = φⁿ − dt uⁿ⁺¹·∇φⁿ`` by WENO5 with explicit Euler (§3.1; SSP-RK3 as an
   option), with uⁿ⁺¹ averaged from the faces to the cell centres. The reference stretch r0
   (variational elastic force) is advected alike. No redistancing.

Time-step limits (explicit membrane forces)
-------------------------------------------
``dt = dt_safety · min(dt_bending, dt_stretching, dt_cfl)`` with

* bending:     ``dt_bending    = C_BENDING · Δx³ · Wc / α``
* stretching:  ``dt_stretching = C_STRETCHING · Δx · We / λ``
* advection:   ``dt_cfl = cfl · Δx / max|u|`` (WENO5 + Euler).

The viscosity is 1, so the membrane limits do not depend on Re. The constants are the
largest stable values measured on this scheme (``bench/dt_limits.py``; see its table) rounded
down; a configured ``dt`` above ``dt_safety·min(dt_bending, dt_stretching)`` is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vesiflow import forces, fluid, integrals, transport
from vesiflow.grid import Grid
from vesiflow.params import Params

__all__ = ["C_BENDING", "C_STRETCHING", "State", "Stepper", "membrane_force", "time_step_limits"]

#: Measured explicit stability constants (see the module docstring and bench/dt_limits.py).
C_BENDING = 2.0
C_STRETCHING = 10.0


@dataclass
class State:
    """The full state of a run. ``u``: three face arrays (see :mod:`vesiflow.fluid`);
    ``phi``, ``p``, ``r0``: ``grid.shape``; ``r0`` is None unless the elastic force uses an
    advected reference stretch."""

    phi: np.ndarray
    u: tuple
    p: np.ndarray
    t: float = 0.0
    step: int = 0
    r0: np.ndarray | None = None
    extras: dict = field(default_factory=dict)


def time_step_limits(grid: Grid, params: Params, max_speed: float = 0.0) -> dict:
    """The explicit limits ``{"bending", "stretching", "cfl"}`` (before ``dt_safety``)."""
    h = grid.dx
    out = {
        "bending": C_BENDING * h ** 3 * params.Wc / params.alpha,
        "stretching": C_STRETCHING * h * params.We / params.lam if params.lam > 0 else math.inf,
        "cfl": params.cfl * h / max_speed if max_speed > 0 else math.inf,
    }
    return out


def membrane_force(phi: np.ndarray, grid: Grid, params: Params, r0=None,
                   reference_area: float | None = None) -> tuple[np.ndarray, forces.MembraneGeometry]:
    """``F = F_c/Wc + F_e/We`` (+ area constraint), shape ``(3, *grid.shape)``, and the geometry used.

    Area constraint (``params.area_constraint = κ > 0``, needs ``reference_area`` S0): the
    global energy ``(κ/2) S0 (S/S0 − 1)²`` with S = ∫δ_ε, whose force is the uniform tension
    ``−κ (S/S0 − 1) H n δ_ε`` (shape derivative of the area, ∫H u·n ds).
    """
    geo = forces.MembraneGeometry(phi, grid, eps=params.eps_cells * grid.dx, delta=params.delta_form)
    total = forces.bending_force(None, grid, params.alpha, params.c0, geometry=geo) / params.Wc
    if params.lam > 0:
        total += forces.elastic_force(None, grid, params.lam, form=params.elastic_form, r0=r0,
                                      geometry=geo) / params.We
    if params.area_constraint > 0:
        if reference_area is None:
            raise ValueError("area_constraint needs the reference area S0")
        s = float(geo.delta_field.sum() * grid.cell_volume)
        total -= (params.area_constraint * (s / reference_area - 1.0)) * (geo.H * geo.delta_field) * geo.n
    return total, geo


class Stepper:
    """Advances a :class:`State` by the explicit scheme of the module docstring.

    Holds the :class:`~vesiflow.fluid.FluidSolver` (FFTW plans made once here).
    """

    def __init__(self, grid: Grid, params: Params, threads: int | None = None, reference_area: float | None = None):
        self.grid = grid
        self.params = params
        self.fluid = fluid.FluidSolver(grid, params.Re, boundary=params.boundary, threads=threads)
        self.periodic = params.boundary == "periodic"
        self.reference_area = reference_area
        self.last_geometry: forces.MembraneGeometry | None = None
        self.last_force: np.ndarray | None = None

    def initial_state(self, phi: np.ndarray) -> State:
        phi = np.ascontiguousarray(phi, dtype=np.float64)
        r0 = None
        if self.params.elastic_form == "variational":
            r0 = forces.MembraneGeometry(phi, self.grid).norm.copy()
        if self.reference_area is None:
            self.reference_area = integrals.area(phi, self.grid, corrected=False)
        return State(phi=phi, u=self.fluid.zeros_velocity(), p=np.zeros(self.grid.shape), r0=r0)

    def stable_dt(self, state: State) -> float:
        """``dt_safety · min`` of the limits (:func:`time_step_limits`) at the current velocity."""
        speed = float(max(np.abs(c).max() for c in state.u))
        return self.params.dt_safety * min(time_step_limits(self.grid, self.params, speed).values())

    def check_dt(self, dt: float) -> None:
        """Refuse a fixed ``dt`` above the membrane stability limit, naming the limit."""
        lim = time_step_limits(self.grid, self.params)
        bound = self.params.dt_safety * min(lim["bending"], lim["stretching"])
        if dt > bound:
            raise ValueError(
                f"dt = {dt:.3e} exceeds the explicit stability limit {bound:.3e} "
                f"(dt_safety {self.params.dt_safety} x min(bending {lim['bending']:.3e}, "
                f"stretching {lim['stretching']:.3e})) for N = {self.grid.shape}")

    def step(self, state: State, dt: float) -> State:
        """One step of size ``dt``; returns the new state (the old arrays are not modified)."""
        force, geo = membrane_force(state.phi, self.grid, self.params, state.r0, self.reference_area)
        self.last_geometry, self.last_force = geo, force
        u, p = self.fluid.step(state.u, force, dt, p=state.p)
        v = fluid.faces_to_centers(u)
        phi = transport.advect(state.phi, v, self.grid, dt, self.params.transport_scheme, periodic=self.periodic)
        r0 = None
        if state.r0 is not None:
            r0 = transport.advect(state.r0, v, self.grid, dt, self.params.transport_scheme, periodic=self.periodic)
        return State(phi=phi, u=u, p=p, t=state.t + dt, step=state.step + 1, r0=r0, extras=state.extras)
