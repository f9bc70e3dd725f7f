"""Reference branches: the axisymmetric phase diagram of the spontaneous-curvature model.

The equilibrium shapes that the 3D relaxations are compared with (Seifert, Berndl &
Lipowsky, *Phys. Rev. A* **44**, 1182 (1991), "SBL"): for a reduced volume
``τ = V / ((4π/3)(S/4π)^{3/2})`` the axisymmetric closed surface of area ``4π`` (the
equivalent-sphere radius ``R0 = √(S/4π)`` is the unit of length) and volume ``(4π/3)τ``
that minimises the bending energy, within one of three families:

``prolate``
    up–down symmetric, elongated along the axis; becomes dumbbell-like (with a waist)
    at low ``τ``;
``oblate``
    up–down symmetric, flattened; becomes a biconcave discocyte below ``τ ≈ 0.65`` and
    ends where its two poles touch (self-contact) near ``τ ≈ 0.5``;
``stomatocyte``
    no up–down symmetry, a cup with an invagination; the branch ends at a fold near
    ``τ ≈ 0.66`` and continues to low ``τ`` (inner and outer spheres joined by a neck).

Energy: ``e = ∫(H - c0)² dS / (16π)``, ``H = κ1 + κ2`` with the outward normal
(``H = 2`` on the unit sphere, so ``e = 1`` for a sphere at ``c0 = 0``), ``c0`` in units of
``1/R0``. For ``c0 = 0`` SBL's ``F / 8πκ`` is the same number.

Method
------
The generating curve is parametrised by its arclength fraction ``t``; its tangent angle
is a sine series ``ψ(t) = πt + Σ_k b_k sin(kπt)`` (even ``k`` only for the symmetric
families), which makes both poles smooth and the curvatures regular there; integrals by
Gauss–Legendre quadrature, ``ρ = ∫cos ψ`` by spectral (Legendre) integration. The
reduced energy is minimised at fixed ``τ`` (and closure ``ρ(L) = 0``) by a feasible
trust-region SQP with exact gradients and Hessians (:mod:`vesiflow.model._axisym`), continued
along ``τ`` from the sphere (prolate, oblate) or from a cup-shaped seed (stomatocyte),
with a secant predictor in ``q = √(1 - τ)`` (the shape is analytic in ``q`` at the
sphere). When the last quarter of the spectrum exceeds ``tail_tol`` (default ``1e-8``)
the parameter is first re-chosen with a speed adapted to the curvature (a stomatocyte's
neck: ~2.5 times fewer modes than with arclength), then the number of modes grows (caps
128 symmetric / 384 general). Each step is accepted only if the solver converged to a
local minimum within its symmetry class, the energy change agrees with the multiplier
(``de/dτ``, trapezoidal rule) — a jump to another branch fails this test — the curve
does not intersect itself and (``c0 = 0``) the Willmore bound ``e ≥ 1`` holds; else the
step is halved, and a branch ends (NaN) where the step falls below ``1e-4``, or at once
where a shape stays under-resolved at the cap (a closing neck).

Results
-------
``python -m vesiflow.model.reference`` prints the branches and their crossings; the figures
(crossings against SBL's, branch ends, convergence of the energies) are in docs/validation.md,
"Axisymmetric reference branches". The tests recompute rather than assume them.

Diagnostics per shape: the KKT residual of the discrete problem, the spectral tail, the
smallest eigenvalue of the reduced Hessian, and the relative residual of the continuous
shape equation (its axisymmetric first integral, with the pressure ``p = 12 de/dτ`` and
the tension from the scaling identity — nothing fitted), see
:func:`vesiflow.model._axisym.euler_lagrange_residual`.

Public API
----------
:func:`equilibrium_shape`, :func:`trace_branch` → :class:`AxisymmetricShape`
(``energy``, ``profile()``, ``level_set(grid, scale)``, ``continue_to(tau)``,
``euler_lagrange()``, diagnostics); :func:`sphere_shape`;
:func:`tabulate_branches` → ``xarray.Dataset``; :func:`branch_energy` (interpolated
``e(τ)``); :func:`crossing` (τ where two branches have equal energy);
:func:`shape_from_table`; :func:`profile_level_set` (signed distance to any meridian
polyline). ``python -m vesiflow.model.reference`` tabulates and prints the branches.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import xarray as xr
from scipy import interpolate, optimize
from scipy.spatial import cKDTree

from vesiflow.grid import Grid
from vesiflow.model import _axisym, shapes

__all__ = [
    "BRANCHES",
    "DEFAULT_TAUS",
    "AxisymmetricShape",
    "equilibrium_shape",
    "trace_branch",
    "tabulate_branches",
    "branch_energy",
    "crossing",
    "shape_from_table",
    "profile_level_set",
    "sphere_shape",
]

BRANCHES = ("prolate", "oblate", "stomatocyte")
#: The default τ grid of :func:`tabulate_branches`: 0.50, 0.51, …, 1.00.
DEFAULT_TAUS = np.round(np.linspace(0.5, 1.0, 51), 12)

_SYMMETRIC = {"prolate": True, "oblate": True, "stomatocyte": False}
#: Initial number of modes (the adaptive resolution only grows from here) and the cap.
_DEFAULT_MODES = {"prolate": 32, "oblate": 32, "stomatocyte": 96}
_MAX_MODES = {True: 128, False: 384}
#: The stomatocyte seed: a cup (inner radius 0.5, rim at 0.5 rad above the equator,
#: τ ≈ 0.595), relaxed at this τ.
_STOMATOCYTE_SEED_TAU = 0.58
_STOMATOCYTE_CUP = (0.5, 0.5)
_SPEED_MODES = 16
#: A shape whose spectral tail stays above this multiple of ``tail_tol`` at the mode cap is
#: rejected (the branch ends there).
_UNRESOLVED = 100.0
_MAX_STEP = 0.01
_MIN_STEP = 1e-4


def _check_branch(branch: str) -> str:
    if branch not in BRANCHES:
        raise ValueError(f"unknown branch {branch!r}; expected one of {BRANCHES}")
    return branch


def _check_tau(tau) -> float:
    tau = float(tau)
    if not (np.isfinite(tau) and 0.0 < tau <= 1.0):
        raise ValueError(f"the reduced volume must lie in (0, 1], got {tau}")
    return tau


@functools.lru_cache(maxsize=32)
def _disc(modes: int, symmetric: bool) -> _axisym.Discretisation:
    return _axisym.Discretisation(modes, symmetric)


def _pad(b, modes: int) -> np.ndarray:
    out = np.zeros(modes)
    n = min(modes, len(b))
    out[:n] = np.asarray(b)[:n]
    return out


# =====================================================================================
# the shape object
# =====================================================================================
@dataclass(frozen=True, eq=False)
class AxisymmetricShape:
    """One axisymmetric equilibrium shape at area ``4π`` (``R0 = 1``).

    Attributes
    ----------
    branch, tau, c0 : the family, the reduced volume and the spontaneous curvature.
    coefficients : sine coefficients ``b_k`` of ``ψ(t) - πt`` (wave numbers ``k`` in
        :attr:`wavenumbers`).
    symmetric : up–down symmetric class (even ``k`` only).
    energy : reduced bending energy ``∫(H - c0)² dS / 16π``.
    pressure, tension : the Lagrange multipliers of ``F = W + σS - pV`` with
        ``W = ∫(H - c0)² dS`` (so ``p = ∂W/∂V`` at fixed area, ``σ = -∂W/∂S`` at fixed
        volume), in units of ``1/R0³`` and ``1/R0²`` (multiply by ``κ/2`` for the
        physical pressure difference and tension of ``(κ/2)∫(H - c0)² dS``);
        ``de/dτ = p/12``. NaN for the sphere, where they are undefined.
    multiplier : the slope ``de/dτ`` of the branch (KKT multiplier of the τ constraint).
    speed : cosine coefficients of the parametrisation speed σ (``None``: arclength).
    el_residual : relative residual of the first integral of the shape equation.
    full_el_residual : relative residual of the (third-order) shape equation itself.
    kkt_residual, spectral_tail, min_reduced_eig : solver diagnostics; ``stable`` is
        ``min_reduced_eig > 0`` (a local minimum within its symmetry class).
    """

    branch: str
    tau: float
    c0: float
    coefficients: np.ndarray
    symmetric: bool
    energy: float
    pressure: float = math.nan
    tension: float = math.nan
    el_residual: float = math.nan
    full_el_residual: float = math.nan
    kkt_residual: float = math.nan
    spectral_tail: float = math.nan
    min_reduced_eig: float = math.nan
    multiplier: float = math.nan   # de/dτ
    speed: np.ndarray | None = None  # cosine coefficients of the parametrisation speed σ
    _disc: _axisym.Discretisation = field(default=None, repr=False)

    def __post_init__(self):
        if self._disc is None:
            object.__setattr__(self, "_disc", _disc(len(self.coefficients), self.symmetric))
        if self.speed is not None and not np.any(np.asarray(self.speed) != 0):
            object.__setattr__(self, "speed", None)

    # ------------------------------------------------------------------ basics
    @property
    def modes(self) -> int:
        return len(self.coefficients)

    @property
    def nodes(self) -> int:
        return self._disc.nodes

    @property
    def wavenumbers(self) -> np.ndarray:
        return self._disc.k.astype(int)

    @property
    def stable(self) -> bool:
        return bool(self.min_reduced_eig > 0)

    @functools.cached_property
    def length_scale(self) -> float:
        return self._disc.curve(self.coefficients, np.array([0.5]), self.speed)["length_scale"]

    @property
    def length(self) -> float:
        """Length of the meridian from pole to pole (units of ``R0``)."""
        return self.length_scale

    def area_volume(self) -> tuple[float, float]:
        """``(S, V)`` recomputed from the profile (``S = 4π`` by construction)."""
        d, b = self._disc, self.coefficients
        sig = d.sigma_nodes(self.speed)
        psi = d.pi_t + d.A @ b
        c, s = np.cos(psi), np.sin(psi)
        rho = d.Q @ (sig * c) - (d.w @ (sig * c)) * d.beta
        lam = self.length_scale
        return (float(2 * np.pi * lam ** 2 * ((d.w * sig) @ rho)),
                float(np.pi * lam ** 3 * ((d.w * sig) @ (rho * rho * s))))

    def curve_at_arclength(self, n: int) -> tuple[np.ndarray, dict]:
        """``(s, curve)``: the arclength fractions ``s`` (``n`` points, 0 … 1, pole to pole) and
        the discretised curve there (:meth:`vesiflow.model._axisym` ``curve``: ``rho``, ``z``,
        ``psi``, ``dpsi``, ``sigma``, ``length_scale``; lengths in units of the scale)."""
        sfrac = np.linspace(0.0, 1.0, int(n))
        t = _axisym.parameter_of_arclength(self.speed, sfrac)
        t[0], t[-1] = 0.0, 1.0
        return sfrac, self._disc.curve(self.coefficients, t, self.speed)

    def profile(self, n: int = 257, centred: bool = True) -> dict:
        """The meridian at ``n`` points equally spaced in arclength, pole to pole.

        Returns a dict of arrays ``s`` (arclength from the first pole), ``rho``, ``z``
        (units of ``R0``; with ``centred`` the midpoint of the z-range is at 0, else the
        first pole), ``psi`` (tangent angle, rad) and the outward normal ``(n_rho, n_z)``
        ``= (sin ψ, -cos ψ)``. The curve runs anticlockwise around the interior.
        """
        n = int(n)
        if n < 2:
            raise ValueError(f"need at least 2 profile points, got {n}")
        sfrac, cv = self.curve_at_arclength(n)
        lam = cv["length_scale"]
        rho, z = lam * cv["rho"], lam * cv["z"]
        rho[0] = rho[-1] = 0.0
        if centred:
            z = z - 0.5 * (z.min() + z.max())
        psi = cv["psi"]
        return {"s": lam * sfrac, "rho": rho, "z": z, "psi": psi,
                "n_rho": np.sin(psi), "n_z": -np.cos(psi)}

    def extent(self) -> tuple[float, float]:
        """``(max ρ, half the z-range)`` in units of ``R0``, from a fine profile."""
        p = self.profile(4097)
        return float(p["rho"].max()), float(0.5 * (p["z"].max() - p["z"].min()))

    def euler_lagrange(self, s=None) -> dict:
        """The shape-equation residuals at arclength fractions ``s`` (see
        :func:`vesiflow.model._axisym.euler_lagrange_residual`)."""
        if not np.isfinite(self.multiplier):
            raise ValueError("the multipliers are undefined for the sphere")
        return _axisym.euler_lagrange_residual(self._disc, self.coefficients, self.multiplier,
                                               self.c0, self.speed, s)

    def continue_to(self, tau: float, tail_tol: float = 1e-8) -> AxisymmetricShape:
        """The shape of the same branch at another ``tau``, continued from this one (steps
        ≤ 0.01, same admissibility checks as :func:`trace_branch`). ``ValueError`` if the
        branch ends in between. Cheap from a nearby tabulated shape
        (:func:`shape_from_table`)."""
        tau = _check_tau(tau)
        if tau == self.tau:
            return self
        if self.tau == 1.0 or not np.isfinite(self.multiplier):
            return equilibrium_shape(self.branch, tau, self.c0, tail_tol=tail_tol)
        start = _State(self.tau, self.coefficients, self._disc, self.speed, self.energy,
                       self.multiplier,
                       _axisym.Solution(self.coefficients, self.energy, self.tau,
                                        np.array([self.multiplier]), self.kkt_residual,
                                        self.min_reduced_eig, self.spectral_tail, 0, True,
                                        "from table", self.speed))
        out, _ = _march(self.branch, start, [tau], self.c0, tail_tol)
        if out[tau] is None:
            raise ValueError(f"the {self.branch} branch ends between tau = {self.tau} and {tau}")
        return out[tau]

    def level_set(self, grid: Grid, scale: float, center=None, margin: float = 0.0,
                  points: int | None = None) -> np.ndarray:
        """Signed distance to this shape on ``grid`` (φ < 0 inside, grid length units).

        The axis of symmetry is along z through ``center`` (default the box centre), where
        the midpoint of the shape's z-range is placed; ``scale`` is the equivalent-sphere
        radius ``R0`` in grid units. The distance is taken to a polyline through the exact
        profile with spacing ``h ≤ min(dx)/16`` (at least 2049 points): the chord error
        ``κ h²/8`` is ~1e-6 Δx for shapes resolved by the grid. ``ValueError`` when the
        shape (plus ``margin``, grid units) leaves the box.
        """
        scale = float(scale)
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be finite and > 0, got {scale}")
        if points is None:
            h = min(grid.spacing) / 16.0 / scale
            points = int(min(max(2049, math.ceil(self.length / h) + 1), 200001))
        p = self.profile(points, centred=True)
        return profile_level_set(p["rho"], p["z"], grid, scale, center=center, margin=margin,
                                 normals=(p["n_rho"], p["n_z"]))


def sphere_shape(c0: float = 0.0, branch: str = "prolate") -> AxisymmetricShape:
    """The sphere (``τ = 1``), the common start of the prolate and oblate branches."""
    if _check_branch(branch) == "stomatocyte":
        raise ValueError("the sphere is not on the stomatocyte branch")
    symmetric = _SYMMETRIC[branch]
    d = _disc(_DEFAULT_MODES[branch], symmetric)
    b = np.zeros(d.modes)
    e, tau, *_ = d.evaluate(b, c0, grad=False)
    return AxisymmetricShape(branch, 1.0, float(c0), b, symmetric, float(e), kkt_residual=0.0,
                             spectral_tail=0.0, _disc=d)


# =====================================================================================
# solving and continuation
# =====================================================================================
@dataclass
class _State:
    tau: float
    b: np.ndarray
    disc: _axisym.Discretisation
    sigma: np.ndarray | None
    energy: float
    mu: float            # de/dτ (NaN at the sphere)
    sol: _axisym.Solution | None = None


def _same_sigma(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return len(a) == len(b) and bool(np.array_equal(a, b))


def _convert(state: _State, disc, sigma) -> np.ndarray:
    """``state``'s coefficients in the discretisation ``disc`` and speed ``sigma``."""
    if _same_sigma(state.sigma, sigma):
        return _pad(state.b, disc.modes)
    return _axisym.transform(state.disc, state.b, state.sigma, disc, sigma)


def _solve_adaptive(tau, guess, disc, sigma, c0, tail_tol):
    """Solve; while the spectrum's tail exceeds ``tail_tol``, first adapt the speed σ to
    the curve (once), then grow the number of modes (by 1.25) up to the cap."""
    sol = _axisym.solve(disc, tau, _pad(guess, disc.modes), c0, sigma)
    if sol.success and sol.spectral_tail > tail_tol:
        try:
            b2, s2 = _axisym.reparametrise(disc, sol.b, sigma, n_sigma=_SPEED_MODES, ell=1.0)
            sol2 = _axisym.solve(disc, tau, b2, c0, s2)
            if sol2.success and sol2.spectral_tail < sol.spectral_tail:
                sol, sigma = sol2, s2
        except ValueError:
            pass
    cap = _MAX_MODES[disc.symmetric]
    while sol.success and sol.spectral_tail > tail_tol and disc.modes < cap:
        disc = _disc(min(cap, 8 * math.ceil(1.25 * disc.modes / 8)), disc.symmetric)
        sol = _axisym.solve(disc, tau, _pad(sol.b, disc.modes), c0, sigma)
    return sol, disc, sigma


def _admissible(branch, sol, disc, sigma, c0, prev: _State | None, tau,
                tail_tol: float = 1e-8) -> str | None:
    """None when the solution is an acceptable continuation of ``prev``, else the reason."""
    if not sol.success:
        return sol.message
    if sol.spectral_tail > _UNRESOLVED * tail_tol:
        # the mode cap was reached (a closing neck): not a trustworthy reference shape
        return f"under-resolved (spectral tail {sol.spectral_tail:.1e} with {disc.modes} modes)"
    if not sol.min_reduced_eig > 0:
        return f"not a local minimum (reduced Hessian eigenvalue {sol.min_reduced_eig:.2e})"
    if c0 == 0.0 and sol.energy < 1.0 - 1e-12:
        return f"violates the Willmore bound (e = {sol.energy})"
    if prev is not None and np.isfinite(prev.mu):
        dtau = tau - prev.tau
        mismatch = abs(sol.energy - prev.energy - 0.5 * (prev.mu + sol.multipliers[0]) * dtau)
        # trapezoidal error is O(Δτ³ d³e/dτ³); a jump to another branch gives O(Δe)
        if mismatch > 0.1 * abs(dtau):
            return f"energy jump ({mismatch:.2e} off the multiplier's prediction)"
    if branch == "prolate" and not sol.b[0] > 0:
        return "not prolate"
    if branch == "oblate" and not sol.b[0] < 0:
        return "not oblate"
    cv = disc.curve(sol.b, np.linspace(0.0, 1.0, 1025), sigma)
    if _axisym.self_intersects(cv["rho"], cv["z"]):
        return "the profile intersects itself"
    return None


def _make_shape(branch, sol, disc, sigma, c0) -> AxisymmetricShape:
    el = _axisym.euler_lagrange_residual(disc, sol.b, sol.multipliers[0], c0, sigma)
    return AxisymmetricShape(branch, float(sol.tau), float(c0), sol.b.copy(), disc.symmetric,
                             float(sol.energy), pressure=el["pressure"], tension=el["tension"],
                             el_residual=el["first_integral_relative"],
                             full_el_residual=el["full_relative"],
                             kkt_residual=sol.kkt_residual, spectral_tail=sol.spectral_tail,
                             min_reduced_eig=sol.min_reduced_eig,
                             multiplier=float(sol.multipliers[0]),
                             speed=None if sigma is None else np.array(sigma), _disc=disc)


def _sphere_guess(branch, disc, tau):
    """A single-mode guess b = δ e_1 with the target τ (sign: prolate +, oblate -)."""
    sign = 1.0 if branch == "prolate" else -1.0

    def f(delta):
        b = np.zeros(disc.modes)
        b[0] = sign * delta
        return disc.evaluate(b, grad=False)[1] - tau

    hi = 0.05
    while f(hi) > 0 and hi < 0.4:
        hi *= 2
    delta = optimize.brentq(f, 0.0, hi) if f(hi) < 0 else hi
    b = np.zeros(disc.modes)
    b[0] = sign * delta
    return b


def _predict(hist: list[_State], tau):
    """Secant predictor in q = √(1 - τ), in the last state's discretisation and speed."""
    last = hist[-1]
    bb = _pad(last.b, last.disc.modes)
    if len(hist) == 1:
        return bb
    prev = hist[-2]
    ba = _convert(prev, last.disc, last.sigma)
    qa, qb, q = (math.sqrt(1.0 - x) for x in (prev.tau, last.tau, tau))
    return bb + (bb - ba) * (q - qb) / (qb - qa)


def _march(branch, start: _State, targets, c0, tail_tol, log=None):
    """Continue from ``start`` through the sorted ``targets`` (monotone away from it)."""
    out = {}
    hist = [start]
    step = _MAX_STEP
    for i, target in enumerate(targets):
        while hist[-1].tau != target:
            cur = hist[-1]
            direction = 1.0 if target > cur.tau else -1.0
            tau = cur.tau + direction * min(step, abs(target - cur.tau))
            if abs(target - tau) < 1e-9:
                tau = target
            if cur.sol is None and cur.tau == 1.0:
                guess = _sphere_guess(branch, cur.disc, tau)
            else:
                guess = _predict(hist, tau)
            sol, disc, sigma = _solve_adaptive(tau, guess, cur.disc, cur.sigma, c0, tail_tol)
            reason = _admissible(branch, sol, disc, sigma, c0, cur, tau, tail_tol)
            if reason is None:
                hist = hist[-1:] + [_State(tau, sol.b, disc, sigma, sol.energy,
                                           float(sol.multipliers[0]), sol)]
                step = min(_MAX_STEP, 2.0 * step)
            else:
                # under-resolution is a property of the shape (a closing neck), not of the
                # step: end there; otherwise halve the step
                step = 0.0 if reason.startswith("under-resolved") else 0.5 * step
                if log:
                    log(f"{branch}: step to tau={tau:.6f} rejected ({reason}); step -> {step:.2e}")
                if step < _MIN_STEP:
                    if log:
                        log(f"{branch}: branch ends near tau={cur.tau:.6f}")
                    for t in targets[i:]:
                        out[t] = None
                    return out, cur.tau
        st = hist[-1]
        out[target] = (_make_shape(branch, st.sol, st.disc, st.sigma, c0) if st.sol is not None
                       else sphere_shape(c0, branch))
    return out, None


def _stomatocyte_seed(disc, c0, tail_tol, log=None):
    """The stomatocyte at τ = 0.58 relaxed from a cup; for ``c0 ≠ 0`` continued in ``c0``
    from the ``c0 = 0`` solution (steps ≤ 0.1, halved on failure). Returns
    ``(sol, disc, sigma, reason)``, ``reason`` None on success."""
    tau = _STOMATOCYTE_SEED_TAU

    def check(sol, d, sg, c):
        reason = _admissible("stomatocyte", sol, d, sg, c, None, tau, tail_tol)
        if reason is None and not np.max(d.psi(sol.b, np.linspace(0, 1, 513))) > 1.25 * np.pi:
            reason = "the seed relaxed to a non-invaginated shape"
        return reason

    b0 = _axisym.fit_coefficients(disc, _axisym.cup_angle(*_STOMATOCYTE_CUP))
    sol, d, sg = _solve_adaptive(tau, b0, disc, None, 0.0, tail_tol)
    reason = check(sol, d, sg, 0.0)
    c, step = 0.0, 0.1
    while reason is None and c != c0:
        c_new = c + math.copysign(min(step, abs(c0 - c)), c0 - c)
        if abs(c_new - c0) < 1e-12:
            c_new = c0
        sol_new, d_new, sg_new = _solve_adaptive(tau, sol.b, d, sg, c_new, tail_tol)
        why = check(sol_new, d_new, sg_new, c_new)
        if why is None:
            sol, d, sg, c = sol_new, d_new, sg_new, c_new
            step = min(0.1, 2 * step)
        else:
            step *= 0.5
            if log:
                log(f"stomatocyte seed: c0 step to {c_new:.4f} rejected ({why})")
            if step < 1e-3:
                reason = f"no stomatocyte at tau = {tau} beyond c0 = {c:.4f} ({why})"
    return sol, d, sg, reason


def trace_branch(branch: str, taus: Iterable[float], c0: float = 0.0, *,
                 modes: int | None = None, tail_tol: float = 1e-8, log=None,
                 return_limits: bool = False):
    """Equilibrium shapes of ``branch`` at each of ``taus`` by continuation.

    Returns a list aligned with ``taus``: an :class:`AxisymmetricShape`, or ``None`` where
    the branch does not exist (beyond its end, a fold or a self-contact, or where the
    continuation failed). With ``return_limits``, also ``(tau_low, tau_high)``: the last
    τ reached on each side before the branch ended (NaN where it did not end within the
    requested range), accurate to the minimal step ``1e-4``.

    prolate/oblate start at the sphere (τ = 1) and march down; the stomatocyte starts from
    a relaxed cup at τ = 0.58 (continued in ``c0`` from 0 for ``c0 ≠ 0``) and marches both
    ways. Steps are at most 0.01. A shape that stays under-resolved at the mode cap (a
    closing neck, seen for ``c0 < 0`` stomatocytes) ends the branch.
    """
    _check_branch(branch)
    c0 = float(c0)
    if not np.isfinite(c0):
        raise ValueError(f"c0 must be finite, got {c0}")
    taus_in = [_check_tau(t) for t in np.atleast_1d(np.asarray(taus, dtype=float))]
    uniq = sorted(set(taus_in))
    symmetric = _SYMMETRIC[branch]
    disc = _disc(int(modes or _DEFAULT_MODES[branch]), symmetric)
    results = {}
    lo_end = hi_end = math.nan
    if branch in ("prolate", "oblate"):
        start = _State(1.0, np.zeros(disc.modes), disc, None,
                       float(disc.evaluate(np.zeros(disc.modes), c0, grad=False)[0]), math.nan)
        down = [t for t in reversed(uniq) if t < 1.0]
        res, lo_end = _march(branch, start, down, c0, tail_tol, log)
        results.update(res)
        if 1.0 in uniq:
            results[1.0] = sphere_shape(c0, branch)
        lo_end = math.nan if lo_end is None else lo_end
    else:
        seed_tau = _STOMATOCYTE_SEED_TAU
        sol, d, sg, reason = _stomatocyte_seed(disc, c0, tail_tol, log)
        if reason is not None:
            if log:
                log(f"stomatocyte seed failed at tau={seed_tau}: {reason}")
            results = {t: None for t in uniq}
        else:
            start = _State(seed_tau, sol.b, d, sg, sol.energy, float(sol.multipliers[0]), sol)
            up = [t for t in uniq if t >= seed_tau]
            down = [t for t in reversed(uniq) if t < seed_tau]
            res_up, hi = _march(branch, start, up, c0, tail_tol, log)
            res_dn, lo = _march(branch, start, down, c0, tail_tol, log)
            results.update(res_up)
            results.update(res_dn)
            hi_end = math.nan if hi is None else hi
            lo_end = math.nan if lo is None else lo
    shapes = [results[t] for t in taus_in]
    if return_limits:
        return shapes, (lo_end, hi_end)
    return shapes


def equilibrium_shape(branch: str, tau: float, c0: float = 0.0, *,
                      table: xr.Dataset | str | Path | None = None, **kwargs) -> AxisymmetricShape:
    """The equilibrium shape of ``branch`` at reduced volume ``tau`` (by continuation).

    With ``table`` (a dataset of :func:`tabulate_branches` for the same ``c0``, or its
    path) the continuation starts from the nearest tabulated shape of the branch, else
    from the branch's start (the sphere or the stomatocyte seed). ``ValueError`` when the
    branch has no admissible shape at ``tau``.
    """
    tau = _check_tau(tau)
    _check_branch(branch)
    if table is not None:
        tb = _table(table, c0)
        if float(tb.attrs.get("c0", 0.0)) != float(c0):
            raise ValueError(f"the table is for c0 = {tb.attrs.get('c0')}, not {c0}")
        row = tb["energy"].sel(branch=branch)
        taus = np.asarray(row.tau.values, float)
        ok = np.isfinite(row.values)
        if ok.any():
            nearest = taus[ok][np.argmin(np.abs(taus[ok] - tau))]
            return shape_from_table(tb, branch, nearest).continue_to(tau, **kwargs)
    shape = trace_branch(branch, [tau], c0, **kwargs)[0]
    if shape is None:
        raise ValueError(f"no {branch} equilibrium shape at tau = {tau} (c0 = {c0}): the branch "
                         f"ends before (fold or self-contact) or the continuation failed")
    return shape


# =====================================================================================
# tabulation and interpolation
# =====================================================================================
_FLAG_ATTRS = {"flag_values": np.array([0, 1], dtype=np.int8),
               "flag_meanings": "saddle_or_unknown local_minimum_in_class"}


def tabulate_branches(taus: Sequence[float] = DEFAULT_TAUS, branches: Sequence[str] = BRANCHES,
                      c0: float = 0.0, *, n_profile: int = 129, tail_tol: float = 1e-8,
                      log=None) -> xr.Dataset:
    """The branches on a τ grid as an ``xarray.Dataset`` with dims ``(branch, tau)``.

    Variables: ``energy`` and the diagnostics on ``(branch, tau)``; the profile
    ``rho, z, psi`` on ``(branch, tau, s)`` (``n_profile`` points equally spaced in
    arclength, z centred); the spectral ``coefficients`` on ``(branch, tau, mode)`` (zero
    padded; :func:`shape_from_table` rebuilds the exact shape); ``tau_low_end``,
    ``tau_high_end`` on ``(branch,)``. NaN where a branch does not exist.
    """
    taus = np.asarray([_check_tau(t) for t in np.atleast_1d(taus)])
    branches = [_check_branch(b) for b in branches]
    c0 = float(c0)
    t_start = time.perf_counter()
    traced, limits, times = {}, {}, {}
    for br in branches:
        t0 = time.perf_counter()
        traced[br], limits[br] = trace_branch(br, taus, c0, tail_tol=tail_tol, log=log,
                                              return_limits=True)
        times[br] = time.perf_counter() - t0
    nb, nt = len(branches), len(taus)
    kmax = max((int(s.wavenumbers[-1]) for br in branches for s in traced[br] if s is not None),
               default=1)
    nan2 = lambda: np.full((nb, nt), np.nan)  # noqa: E731
    fields = {k: nan2() for k in ("energy", "pressure", "tension", "multiplier", "length",
                                  "el_residual", "full_el_residual", "kkt_residual",
                                  "spectral_tail", "min_reduced_eig")}
    modes_used = np.zeros((nb, nt), dtype=np.int32)
    stable = np.zeros((nb, nt), dtype=np.int8)
    prof = {k: np.full((nb, nt, n_profile), np.nan) for k in ("rho", "z", "psi")}
    coef = np.zeros((nb, nt, kmax))
    speed = np.zeros((nb, nt, _SPEED_MODES))
    for i, br in enumerate(branches):
        for j, s in enumerate(traced[br]):
            if s is None:
                continue
            fields["energy"][i, j] = s.energy
            fields["pressure"][i, j] = s.pressure
            fields["tension"][i, j] = s.tension
            fields["multiplier"][i, j] = s.multiplier
            fields["length"][i, j] = s.length
            fields["el_residual"][i, j] = s.el_residual
            fields["full_el_residual"][i, j] = s.full_el_residual
            fields["kkt_residual"][i, j] = s.kkt_residual
            fields["spectral_tail"][i, j] = s.spectral_tail
            fields["min_reduced_eig"][i, j] = s.min_reduced_eig
            modes_used[i, j] = s.modes
            stable[i, j] = 1 if s.stable else 0
            p = s.profile(n_profile)
            for k in prof:
                prof[k][i, j] = p[k]
            coef[i, j, s.wavenumbers - 1] = s.coefficients
            if s.speed is not None:
                speed[i, j, :len(s.speed)] = s.speed
    bt, bts = ("branch", "tau"), ("branch", "tau", "s")

    def var(dims, data, long_name, units="1", **extra):
        return (dims, data, {"long_name": long_name, "units": units, **extra})

    data_vars = {
        "energy": var(bt, fields["energy"],
                      "reduced bending energy integral((H - c0)^2 dS) / (16 pi)"),
        "pressure": var(bt, fields["pressure"],
                        "multiplier p = dW/dV at fixed area, W = integral((H - c0)^2 dS), "
                        "in units of 1/R0^3 (times kappa/2: pressure difference)"),
        "tension": var(bt, fields["tension"],
                       "multiplier sigma = -dW/dS at fixed volume, in units of 1/R0^2 "
                       "(times kappa/2: membrane tension)"),
        "multiplier": var(bt, fields["multiplier"], "slope de/dtau of the branch (pressure / 12)"),
        "length": var(bt, fields["length"], "meridian length pole to pole, in units of R0"),
        "el_residual": var(bt, fields["el_residual"],
                           "relative max residual of the first integral of the shape equation"),
        "full_el_residual": var(bt, fields["full_el_residual"],
                                "relative max residual of the (third-order) shape equation"),
        "kkt_residual": var(bt, fields["kkt_residual"], "KKT residual of the discrete minimisation"),
        "spectral_tail": var(bt, fields["spectral_tail"],
                             "largest |b_k| in the top quarter of the modes over max(1, max |b_k|)"),
        "min_reduced_eig": var(bt, fields["min_reduced_eig"],
                               "smallest eigenvalue of the reduced Hessian of the Lagrangian "
                               "(> 0: local minimum within the symmetry class)"),
        "modes": var(bt, modes_used, "number of sine modes used (0: no shape)"),
        "stable": var(bt, stable, "local minimum of the energy within the symmetry class",
                      **_FLAG_ATTRS),
        "rho": var(bts, prof["rho"], "distance from the symmetry axis, in units of R0"),
        "z": var(bts, prof["z"], "axial coordinate (midpoint of the z-range at 0), in units of R0"),
        "psi": var(bts, prof["psi"], "tangent angle of the meridian to the radial direction", "rad"),
        "coefficients": var(bt + ("mode",), coef, "sine coefficients b_k of psi(t) - pi t", "rad"),
        "speed_coefficients": var(bt + ("speed_mode",), speed,
                                  "cosine coefficients a_j of the parametrisation speed "
                                  "ds/dt / L = 1 + sum_j a_j cos(j pi t) (all 0: arclength)"),
        "symmetric": var(("branch",), np.array([1 if _SYMMETRIC[b] else 0 for b in branches], np.int8),
                         "up-down symmetric class (even wave numbers only)",
                         flag_values=np.array([0, 1], np.int8), flag_meanings="general symmetric"),
        "tau_low_end": var(("branch",), np.array([limits[b][0] for b in branches]),
                           "lowest reduced volume reached where the branch ended inside the "
                           "requested range (NaN: it did not end)"),
        "tau_high_end": var(("branch",), np.array([limits[b][1] for b in branches]),
                            "highest reduced volume reached where the branch ended inside the "
                            "requested range (NaN: it did not end)"),
        "compute_time": var(("branch",), np.array([times[b] for b in branches]),
                            "wall-clock time to trace the branch", "s"),
    }
    coords = {
        "branch": var(("branch",), np.array(branches, dtype=object), "family of axisymmetric shapes"),
        "tau": var(("tau",), taus, "reduced volume V / ((4 pi / 3) (S / 4 pi)^(3/2))"),
        "s": var(("s",), np.linspace(0.0, 1.0, n_profile),
                 "arclength fraction along the meridian from the first pole"),
        "mode": var(("mode",), np.arange(1, kmax + 1), "wave number k of sin(k pi t)"),
        "speed_mode": var(("speed_mode",), np.arange(1, _SPEED_MODES + 1),
                          "wave number j of cos(j pi t) in the speed"),
    }
    ds = xr.Dataset(data_vars, coords)
    try:
        from vesiflow.runs.io import provenance
        ds.attrs.update(provenance({"taus": taus, "branches": branches, "c0": c0,
                                    "n_profile": n_profile, "tail_tol": tail_tol}))
    except Exception:  # noqa: BLE001 - provenance is decoration, never a reason to fail
        pass
    ds.attrs.update({
        "title": "Axisymmetric equilibrium branches of the spontaneous-curvature model",
        "references": "U. Seifert, K. Berndl, R. Lipowsky, Phys. Rev. A 44, 1182 (1991)",
        "method": ("tangent angle psi(t) = pi t + sum_k b_k sin(k pi t) of the meridian, t the "
                   "arclength fraction or a parameter of adapted speed (stomatocytes); "
                   "Gauss-Legendre quadrature (nodes = 2 k_max + 48), Legendre spectral integration "
                   "of rho; minimisation of e at fixed tau (and closure) by a feasible trust-region "
                   "SQP with exact Hessians; continuation in tau (secant predictor in "
                   "sqrt(1 - tau)), steps <= 0.01 halved on rejection down to 1e-4"),
        "resolution": (f"modes grown until the top quarter of the spectrum is below {tail_tol:g} "
                       f"(after adapting the speed); initial {dict(_DEFAULT_MODES)}, caps "
                       f"symmetric {_MAX_MODES[True]} / general {_MAX_MODES[False]}; see the "
                       f"modes variable"),
        "c0": c0,
        "c0_units": "1/R0",
        "energy_convention": ("H = k1 + k2 with the outward normal (H = 2/R on a sphere); "
                              "e = 1 for a sphere at c0 = 0"),
        "length_unit": "R0 = sqrt(S / 4 pi); area 4 pi",
        "compute_time_total_s": time.perf_counter() - t_start,
    })
    return ds


def shape_from_table(table: xr.Dataset, branch: str, tau: float) -> AxisymmetricShape:
    """Rebuild the exact shape stored in ``table`` at a tabulated ``tau``."""
    _check_branch(branch)
    row = table.sel(branch=branch).sel(tau=float(tau), method="nearest")
    if abs(float(row.tau) - float(tau)) > 1e-9:
        raise ValueError(f"tau = {tau} is not tabulated (nearest {float(row.tau)})")
    modes = int(row.modes)
    if modes == 0:
        raise ValueError(f"no {branch} shape at tau = {tau} in the table")
    symmetric = bool(int(row.symmetric))
    d = _disc(modes, symmetric)
    b = np.asarray(row.coefficients.values)[d.k.astype(int) - 1]
    val = lambda name: float(row[name])  # noqa: E731
    return AxisymmetricShape(branch, float(row.tau), float(table.attrs.get("c0", 0.0)), b,
                             symmetric, val("energy"), pressure=val("pressure"),
                             tension=val("tension"), el_residual=val("el_residual"),
                             full_el_residual=val("full_el_residual"),
                             kkt_residual=val("kkt_residual"), spectral_tail=val("spectral_tail"),
                             min_reduced_eig=val("min_reduced_eig"), multiplier=val("multiplier"),
                             speed=np.asarray(row.speed_coefficients.values, dtype=float), _disc=d)


@functools.lru_cache(maxsize=4)
def _default_table(c0: float) -> xr.Dataset:
    return tabulate_branches(DEFAULT_TAUS, BRANCHES, c0)


def _table(table, c0=0.0) -> xr.Dataset:
    if table is None:
        return _default_table(float(c0))
    if isinstance(table, (str, Path)):
        with xr.open_dataset(table) as ds:
            return ds.load()
    return table


def _tabulated_run(table: xr.Dataset, branch: str):
    """τ and e of the longest run of consecutive finite energies of ``branch``."""
    e = table["energy"].sel(branch=branch)
    tau = np.asarray(e.tau.values, dtype=float)
    val = np.asarray(e.values, dtype=float)
    order = np.argsort(tau)
    tau, val = tau[order], val[order]
    idx = np.flatnonzero(np.isfinite(val))
    if idx.size == 0:
        return tau[:0], val[:0]
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    run = max(runs, key=len)
    return tau[run], val[run]


def _branch_spline(table: xr.Dataset, branch: str):
    """Interpolant of e in the signed variable ``q = ±√(1 - τ)``.

    e is analytic in q at the sphere (``e - 1 ∝ q² + c q³ …``), not in τ, and the prolate
    (q > 0) and oblate (q < 0) branches are the two halves of one analytic curve through
    the sphere: when both reach τ = 1 in the table they are interpolated together, so the
    sphere is an interior point. Quintic interpolating spline (cubic below 6 points).
    """
    tau, val = _tabulated_run(table, branch)
    if tau.size < 4:
        raise ValueError(f"fewer than 4 consecutive tabulated {branch} energies")
    sign = -1.0 if branch == "oblate" else 1.0
    q, e = sign * np.sqrt(1.0 - tau), val
    other = {"prolate": "oblate", "oblate": "prolate"}.get(branch)
    if other is not None and other in list(table.branch.values) and tau[-1] == 1.0:
        t2, v2 = _tabulated_run(table, other)
        if t2.size and t2[-1] == 1.0:
            keep = t2 < 1.0
            q = np.concatenate([q, -sign * np.sqrt(1.0 - t2[keep])])
            e = np.concatenate([e, v2[keep]])
    order = np.argsort(q)
    q, e = q[order], e[order]
    spline = interpolate.make_interp_spline(q, e, k=5 if q.size >= 6 else 3)
    return spline, sign, float(tau.min()), float(tau.max())


def branch_energy(branch: str, tau, table: xr.Dataset | str | Path | None = None,
                  c0: float = 0.0):
    """Reduced energy ``e(τ)`` on ``branch``, interpolated from a table.

    ``table``: a dataset from :func:`tabulate_branches` or a path to its netCDF file (the
    workflow's cached ``results/`` file); ``None`` computes the default table (τ = 0.50 …
    1.00 for ``c0``) once per process. A quintic spline in ``q = ±√(1 - τ)`` (in which
    ``e`` is analytic at the sphere, see :func:`_branch_spline`) through the tabulated
    values; ``ValueError`` outside the tabulated range of the branch (the longest run of
    consecutive finite values). Near the stomatocyte's fold e has a square-root singularity,
    so the interpolation is less accurate there (errors against direct solves:
    docs/validation.md, "Axisymmetric reference branches").
    """
    _check_branch(branch)
    tb = _table(table, c0)
    spline, sign, lo, hi = _branch_spline(tb, branch)
    tau_arr = np.asarray(tau, dtype=float)
    if np.any(tau_arr < lo - 1e-12) or np.any(tau_arr > hi + 1e-12):
        raise ValueError(f"tau outside the tabulated {branch} range [{lo}, {hi}]")
    out = spline(sign * np.sqrt(np.clip(1.0 - tau_arr, 0.0, None)))
    return float(out) if np.ndim(out) == 0 else out


def crossing(branch_a: str, branch_b: str, table: xr.Dataset | str | Path | None = None,
             c0: float = 0.0, refine: bool = True, xtol: float = 1e-7,
             tail_tol: float = 1e-8) -> float:
    """The reduced volume where the energies of two branches are equal.

    Bracketed from the tabulated energies (the first sign change of ``e_a - e_b`` from
    high τ); with ``refine`` the root is then found by Brent's method on directly solved
    shapes (continued from the nearest tabulated shapes), else on the interpolants.
    """
    _check_branch(branch_a)
    _check_branch(branch_b)
    tb = _table(table, c0)
    c0 = float(tb.attrs.get("c0", c0))
    d = (tb["energy"].sel(branch=branch_a) - tb["energy"].sel(branch=branch_b)).values
    tau = np.asarray(tb.tau.values, float)
    order = np.argsort(tau)[::-1]
    d, tau = d[order], tau[order]
    ok = np.isfinite(d)
    idx = np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(d[:-1]) * np.sign(d[1:]) < 0))
    if idx.size == 0:
        raise ValueError(f"the {branch_a} and {branch_b} energies do not cross in the table")
    hi_t, lo_t = tau[idx[0]], tau[idx[0] + 1]
    if not refine:
        fa = lambda t: branch_energy(branch_a, t, tb) - branch_energy(branch_b, t, tb)  # noqa: E731
        return float(optimize.brentq(fa, lo_t, hi_t, xtol=xtol))
    starts = {br: shape_from_table(tb, br, hi_t) for br in (branch_a, branch_b)}

    def energy(br, t):
        s0 = starts[br]
        sol, disc, sg = _solve_adaptive(t, s0.coefficients, s0._disc, s0.speed, float(c0),
                                        tail_tol)
        reason = _admissible(br, sol, disc, sg, float(c0),
                             _State(s0.tau, s0.coefficients, s0._disc, s0.speed, s0.energy,
                                    s0.multiplier), t, tail_tol)
        if reason is not None:
            raise RuntimeError(f"{br} at tau = {t}: {reason}")
        return sol.energy

    return float(optimize.brentq(lambda t: energy(branch_a, t) - energy(branch_b, t), lo_t, hi_t,
                                 xtol=xtol))


# =====================================================================================
# level set
# =====================================================================================
def profile_level_set(rho, z, grid: Grid, scale: float = 1.0, center=None, margin: float = 0.0,
                      normals=None, chunk: int = 1 << 18) -> np.ndarray:
    """Signed distance on ``grid`` to the surface of revolution of a meridian polyline.

    ``rho, z``: the meridian from pole to pole (``ρ ≥ 0``, ends on the axis), in units of
    ``scale``; the axis of symmetry is along z through ``center`` (default the box centre),
    and the midpoint of the z-range of the profile is placed at ``center[2]``. The distance
    of a point to a surface of revolution is the distance, in its meridian half plane, to
    the generating curve: nearest vertices by a k-d tree, then exact projection onto the
    adjacent segments. The sign (φ < 0 inside) is that of ``(p - q)·n`` with ``q`` the
    nearest point and ``n`` the outward normal interpolated along the segment (``normals``
    = ``(n_rho, n_z)`` at the vertices, default from the polyline). The polyline may run
    either way. ``ValueError`` when the shape plus ``margin`` (grid units) leaves the box.
    """
    rho = np.asarray(rho, dtype=float)
    z = np.asarray(z, dtype=float)
    if rho.ndim != 1 or rho.shape != z.shape or rho.size < 3:
        raise ValueError("rho and z must be 1-D arrays of the same length >= 3")
    if not (np.all(np.isfinite(rho)) and np.all(np.isfinite(z))):
        raise ValueError("the profile contains non-finite values")
    if np.any(rho < -1e-12) or abs(rho[0]) > 1e-9 * max(1.0, rho.max()) or \
            abs(rho[-1]) > 1e-9 * max(1.0, rho.max()):
        raise ValueError("the profile must lie in rho >= 0 and start and end on the axis")
    scale = float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be finite and > 0, got {scale}")
    if normals is None:
        tz = np.gradient(z)
        tr = np.gradient(rho)
        nrm = np.hypot(tr, tz)
        n_rho, n_z = tz / nrm, -tr / nrm
    else:
        n_rho, n_z = (np.asarray(v, dtype=float) for v in normals)
    # orientation: anticlockwise (interior on the left); signed area of the polygon closed
    # along the axis
    area2 = np.sum(rho[:-1] * z[1:] - rho[1:] * z[:-1]) + (rho[-1] * z[0] - rho[0] * z[-1])
    if area2 < 0 and normals is None:
        n_rho, n_z = -n_rho, -n_z
    c = np.asarray(grid.center if center is None else center, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"center must be 3 finite numbers, got {center!r}")
    zmid = 0.5 * (z.min() + z.max())
    r_max = scale * rho.max()
    half_z = scale * 0.5 * (z.max() - z.min())
    ext = (r_max, r_max, half_z)
    shapes.check_fit(grid, c, ext, margin)
    P = np.stack([rho, z - zmid], axis=1)
    N = np.stack([n_rho, n_z], axis=1)
    tree = cKDTree(P)
    nseg = len(P) - 1
    X, Y, Z = (np.ravel(a) for a in grid.mesh())
    phi = np.empty(X.size)
    k = 4
    for i0 in range(0, X.size, chunk):
        sl = slice(i0, i0 + chunk)
        p = np.stack([np.hypot(X[sl] - c[0], Y[sl] - c[1]) / scale, (Z[sl] - c[2]) / scale], axis=1)
        _, idx = tree.query(p, k=k)
        seg = np.concatenate([np.clip(idx - 1, 0, nseg - 1), np.clip(idx, 0, nseg - 1)], axis=1)
        a = P[seg]
        d = P[seg + 1] - a
        rel = p[:, None, :] - a
        dd = np.einsum("ijk,ijk->ij", d, d)
        u = np.clip(np.einsum("ijk,ijk->ij", rel, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        q = a + u[..., None] * d
        dist2 = np.einsum("ijk,ijk->ij", p[:, None, :] - q, p[:, None, :] - q)
        best = np.argmin(dist2, axis=1)
        rows = np.arange(len(p))
        sb, ub = seg[rows, best], u[rows, best]
        qb = q[rows, best]
        nb = (1.0 - ub)[:, None] * N[sb] + ub[:, None] * N[sb + 1]
        side = np.einsum("ij,ij->i", p - qb, nb)
        phi[sl] = np.sqrt(dist2[rows, best]) * np.where(side < 0, -1.0, 1.0) * scale
    return phi.reshape(grid.shape)


# =====================================================================================
# command line
# =====================================================================================
def _format_table(ds: xr.Dataset) -> str:
    branches = [str(b) for b in ds.branch.values]
    head = "  tau  " + "".join(f"{b:>15s}" for b in branches)
    lines = [head, "-" * len(head)]
    for j, t in enumerate(ds.tau.values):
        row = f"{t:6.3f} "
        for i in range(len(branches)):
            e = float(ds.energy.values[i, j])
            row += f"{e:15.9f}" if np.isfinite(e) else f"{'-':>15s}"
        lines.append(row)
    return "\n".join(lines)


def write_table(path, c0: float = 0.0, taus: Sequence[float] = DEFAULT_TAUS,
                branches: Sequence[str] = BRANCHES) -> None:
    """Tabulate the branches (:func:`tabulate_branches`) and write them atomically to ``path``."""
    from vesiflow.runs.io import provenance, write_netcdf

    ds = tabulate_branches(taus, branches, c0)
    ds.attrs.update({k: v for k, v in provenance({"c0": c0}).items() if k not in ds.attrs})
    write_netcdf(ds, path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vesiflow.model.reference",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--tau-min", type=float, default=0.5)
    parser.add_argument("--tau-max", type=float, default=1.0)
    parser.add_argument("--num", type=int, default=51, help="number of tau values")
    parser.add_argument("--c0", type=float, default=0.0)
    parser.add_argument("--branches", nargs="+", default=list(BRANCHES), choices=BRANCHES)
    parser.add_argument("--output", type=Path, default=None, help="write the table to this netCDF file")
    parser.add_argument("--no-crossings", action="store_true")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    taus = np.round(np.linspace(args.tau_min, args.tau_max, args.num), 12)
    log = (lambda msg: print(msg, file=sys.stderr)) if args.verbose else None
    t0 = time.perf_counter()
    ds = tabulate_branches(taus, args.branches, args.c0, log=log)
    print(f"reduced bending energy e = integral((H - c0)^2 dS)/(16 pi), c0 = {args.c0:g}")
    print(_format_table(ds))
    for br in ds.branch.values:
        br = str(br)
        row = ds.sel(branch=br)
        ok = np.isfinite(row.energy.values)
        if not ok.any():
            print(f"{br:12s} not found")
            continue
        taus_ok = row.tau.values[ok]
        ends = [f"{side} end near tau = {float(row[name]):.4f}"
                for side, name in (("low", "tau_low_end"), ("high", "tau_high_end"))
                if np.isfinite(float(row[name]))]
        print(f"{br:12s} tau in [{taus_ok.min():.3f}, {taus_ok.max():.3f}]"
              + (f" ({', '.join(ends)})" if ends else "")
              + f"; modes {int(row.modes.values[ok].min())}-{int(row.modes.values[ok].max())}, "
              f"max relative EL residual {np.nanmax(row.el_residual.values):.1e}, "
              f"{float(row.compute_time):.1f} s")
    if not args.no_crossings:
        for a, b in (("prolate", "oblate"), ("oblate", "stomatocyte")):
            if a in args.branches and b in args.branches:
                try:
                    print(f"crossing {a}/{b}: tau = {crossing(a, b, ds, args.c0):.5f}")
                except (ValueError, RuntimeError) as exc:
                    print(f"crossing {a}/{b}: {exc}")
    print(f"total {time.perf_counter() - t0:.1f} s")
    if args.output is not None:
        from vesiflow.runs.io import write_netcdf
        write_netcdf(ds, args.output)
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
