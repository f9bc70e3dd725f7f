"""Transport of the level set, φ_t + u·∇φ = 0 (paper eq. (20) and §3.1).

Milcent 2011, §3.1: "The transport equation is discretized with fifth order WENO scheme in
space and explicit Euler scheme in time." This module provides

* :func:`advection_weno5` — the spatial operator ``A(φ) = u·∇φ`` in Hamilton–Jacobi
  (non-conservative) form, with the fifth-order WENO approximation of the one-sided
  derivatives of Jiang & Peng (2000), "Weighted ENO schemes for Hamilton–Jacobi equations",
  SIAM J. Sci. Comput. 21, 2126, built on the weights of Jiang & Shu (1996), "Efficient
  implementation of weighted ENO schemes", J. Comput. Phys. 126, 202;
* :func:`advect` — one time step: explicit Euler (the paper's choice) or the three-stage
  strong-stability-preserving Runge–Kutta scheme of Shu & Osher (1988), "ssp-rk3";
* :func:`advect_box` — an explicit Euler step of several fields by the same velocity on a box
  of the grid only, in one pass (the model's φ and r0 on the band box);
* :func:`adams_bashforth2` — the second-order Adams–Bashforth step that an Euler step becomes
  with the tendency of the step before (the model's ``transport_scheme="ab2"``, where the
  velocity changes from step to step with the shape);
* :func:`cfl_dt` — the advective time-step limit.

Both take ``weights="js"`` (default: the Jiang–Shu weights, the paper's scheme) or
``weights="z"``: the WENO-Z weights of Borges, Carmona, Costa & Don (2008), "An improved
weighted essentially non-oscillatory scheme for hyperbolic conservation laws",
J. Comput. Phys. 227, 3191 (see below).

Discretisation
--------------
Along axis ``a`` with spacing ``h`` the five first divided differences
``v_m = (φ_{i+m} − φ_{i+m−1}) / h`` feed the WENO5 combination of Jiang & Peng (see also
Osher & Fedkiw 2003, *Level Set Methods*, §3.4):

* ``D⁻φ_i`` from ``v = (D⁺φ_{i−3}, D⁺φ_{i−2}, D⁺φ_{i−1}, D⁺φ_i, D⁺φ_{i+1})``,
* ``D⁺φ_i`` from ``v = (D⁺φ_{i+2}, D⁺φ_{i+1}, D⁺φ_i, D⁺φ_{i−1}, D⁺φ_{i−2})``,

with ``φ_x ≈ ω₁(v₁/3 − 7v₂/6 + 11v₃/6) + ω₂(−v₂/6 + 5v₃/6 + v₄/3) + ω₃(v₃/3 + 5v₄/6 − v₅/6)``,
the Jiang–Shu smoothness indicators ``S₁ = 13/12 (v₁−2v₂+v₃)² + 1/4 (v₁−4v₂+3v₃)²``,
``S₂ = 13/12 (v₂−2v₃+v₄)² + 1/4 (v₂−v₄)²``, ``S₃ = 13/12 (v₃−2v₄+v₅)² + 1/4 (3v₃−4v₄+v₅)²``,
``α_k = d_k / (ε + S_k)²``, ``d = (1/10, 6/10, 3/10)``, ``ω_k = α_k / Σα`` and the absolute
``ε = 10⁻⁶`` (:data:`EPS_WENO`; the S_k are in units of (∂φ)², O(1) for the distance-like φ
of the model). Upwinding picks, per axis and per cell, ``D⁻`` where the cell-centre
velocity component is positive and ``D⁺`` otherwise.

WENO-Z weights (``weights="z"``): the same candidates and S_k, with ``τ₅ = |S₁ − S₃|``,
``α_k = d_k (1 + (τ₅ / (S_k + ε))^p)``, ``p = 2`` and ``ε = 10⁻⁶`` (:data:`EPS_WENO_Z`: the
same divided-difference units and value as for Jiang–Shu; the ε = 10⁻⁴⁰ of Borges et al.
gives the same errors). Where φ is smooth τ₅ ≪ S_k and the weights stay much closer to d than
the Jiang–Shu ones, whose deviation is O(h²), and O(h) where φ_xx = 0, which costs Jiang–Shu its fifth order
there (Henrick, Aslam & Powers 2005); p = 2 keeps WENO-Z fifth order at such points. Where
a stencil crosses a kink of φ, τ₅ is as large as that stencil's S_k and its weight still
vanishes (no overshoot). The measured errors of both weight rules are in docs/validation.md,
"Transport (WENO5)" (tests/numerics/test_transport.py). The default stays Jiang–Shu, the
paper's scheme.

Boundaries (3 ghost cells per side)
-----------------------------------
* walls (default): φ is extended by **linear extrapolation** from the two cells next to the
  wall, ghost ``m`` (m = 1, 2, 3) beyond the edge cell gets ``(1 + m)·φ_edge − m·φ_next``.
  With the model's zero wall velocity little information enters through the walls: the
  ghost values mainly keep the upwind stencils of the first three cells finite and smooth,
  and extrapolation (rather than a mirror) keeps a distance function's non-zero normal
  slope. Linear φ is reproduced exactly up to the walls;
* ``periodic=True`` (or a per-axis triple of bools): periodic ghost cells, as
  ``np.pad(phi, 3, mode="wrap")`` — for tests and the periodic fluid variant.

Arrays
------
``phi`` has shape ``grid.shape == (nx, ny, nz)``, the cell-centre velocity ``velocity`` has
shape ``(3, nx, ny, nz)`` (component first; the MAC face velocity must be averaged to the
centres by the caller). Both are used as C-contiguous float64 (converted if needed).

Notes on the time schemes
-------------------------
Explicit Euler with WENO5 is first order in time and, for pure advection, not stable at a
fixed CFL number: the eigenvalues of the WENO5 operator near the origin lie just outside
the Euler stability disc, so smooth modes grow slowly (docs/validation.md, "Transport"). It is
usable when other terms impose time steps far below the advective limit, as the elastic and
bending forces do in the vesicle model. For transport-dominated runs use "ssp-rk3" (third order, strong-stability
preserving; stable at ``cfl_dt(cfl=0.5)``). The velocity is frozen over the step in both
schemes, so in a coupled run, where the velocity is that of the shape at the start of the
step, either leaves the coupled step first order in time. :func:`adams_bashforth2` makes it
second order in a periodic box in the Stokes regime (with walls the projection's splitting keeps
it first order, with a smaller error; docs/validation.md, "Second order in time"): with ``Tⁿ = −uⁿ⁺¹·∇φⁿ`` (the Euler step's tendency, ``uⁿ⁺¹`` the fluid's answer
to the forces of φⁿ) and ``ω = dtₙ/dtₙ₋₁``,
``φⁿ⁺¹ = φⁿ + dtₙ ((1 + ω/2) Tⁿ − (ω/2) Tⁿ⁻¹)`` (variable-step AB2; Hairer, Nørsett & Wanner,
*Solving ODEs I*, §III.5). Its truncation error is ``(5/12) dt³ φ‴``; on a decaying mode
φ' = −rφ its rate is off by about ``(5/12)(r dt)²`` against ``r dt/2`` for Euler; it is stable
for ``0 < r dt < 1`` (Euler: < 2).

Threads
-------
The kernels are numba ``parallel=True`` loops over x-planes. Grids with fewer than
:data:`SERIAL_MAX_CELLS` cells run on the calling thread only.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Sequence

import numba
import numpy as np

from vesiflow._checks import positive_finite
from vesiflow.grid import Grid
from vesiflow.numerics import _weno_kernels as _k

__all__ = ["adams_bashforth2", "adams_bashforth2_correction", "advection_weno5", "advect", "advect_box", "cfl_dt", "SCHEMES", "WENO_WEIGHTS", "EPS_WENO",
           "EPS_WENO_Z", "GHOST"]

#: Time schemes accepted by :func:`advect`.
SCHEMES = ("euler", "ssp-rk3")

#: Nonlinear-weight rules accepted by :func:`advection_weno5` and :func:`advect`:
#: "js" (Jiang & Shu 1996, the default and the paper's scheme) and "z" (WENO-Z, Borges et
#: al. 2008).
WENO_WEIGHTS = ("js", "z")

_WEIGHT_CODES = {"js": _k.WEIGHTS_JS, "z": _k.WEIGHTS_Z}

#: ε of the Jiang–Shu nonlinear weights.
EPS_WENO = _k.EPS_WENO

#: ε of the WENO-Z nonlinear weights (p = 2).
EPS_WENO_Z = _k.EPS_WENO_Z

#: Ghost layers per side of the padded φ.
GHOST = _k.GHOST

#: Grids with fewer cells run the kernels on the calling thread only (the same compiled,
#: vectorised code with ``numba.set_num_threads(1)``): there a call costs ≲ 0.1 ms, and a
#: parallel region would only add thread wake-up — or, on a loaded machine, a stall of a
#: whole scheduler time slice waiting for a descheduled worker.
SERIAL_MAX_CELLS = 8192


@contextmanager
def _threads(grid: Grid):
    if math.prod(grid.shape) >= SERIAL_MAX_CELLS:
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# ----------------------------------------------------------------------------- validation
def _periodic_flags(periodic) -> tuple:
    if isinstance(periodic, (bool, np.bool_)):
        return (bool(periodic),) * 3
    try:
        flags = tuple(periodic)
    except TypeError:
        raise ValueError(f"periodic must be a bool or a sequence of 3 bools, got {periodic!r}") from None
    if len(flags) != 3 or not all(isinstance(f, (bool, np.bool_)) for f in flags):
        raise ValueError(f"periodic must be a bool or a sequence of 3 bools, got {periodic!r}")
    return tuple(bool(f) for f in flags)


def _weight_code(weights) -> int:
    if not isinstance(weights, str) or weights not in WENO_WEIGHTS:
        raise ValueError(f"weights must be one of {WENO_WEIGHTS}, got {weights!r}")
    return _WEIGHT_CODES[weights]


def _check_phi(phi, grid: Grid) -> np.ndarray:
    phi = np.asarray(phi)
    if phi.shape != grid.shape:
        raise ValueError(f"phi must have shape grid.shape = {grid.shape}, got {phi.shape}")
    if not np.issubdtype(phi.dtype, np.floating) and not np.issubdtype(phi.dtype, np.integer):
        raise ValueError(f"phi must be a real array, got dtype {phi.dtype}")
    return np.ascontiguousarray(phi, dtype=np.float64)


def _check_velocity(velocity, grid: Grid) -> np.ndarray:
    velocity = np.asarray(velocity)
    expected = (3,) + grid.shape
    if velocity.shape != expected:
        raise ValueError(f"velocity must have shape (3, *grid.shape) = {expected}, got {velocity.shape}")
    if not np.issubdtype(velocity.dtype, np.floating) and not np.issubdtype(velocity.dtype, np.integer):
        raise ValueError(f"velocity must be a real array, got dtype {velocity.dtype}")
    return np.ascontiguousarray(velocity, dtype=np.float64)


def _check_out(out, grid: Grid) -> np.ndarray:
    if out is None:
        return np.empty(grid.shape, dtype=np.float64)
    if not isinstance(out, np.ndarray) or out.shape != grid.shape or out.dtype != np.float64 \
            or not out.flags.c_contiguous or not out.flags.writeable:
        raise ValueError(
            f"out must be a writeable C-contiguous float64 array of shape {grid.shape}, got "
            f"{type(out).__name__} {getattr(out, 'shape', None)} {getattr(out, 'dtype', None)}"
        )
    return out


def _padded(phi: np.ndarray, flags: tuple, buf: np.ndarray | None = None) -> np.ndarray:
    if buf is None:
        buf = np.empty(tuple(n + 2 * GHOST for n in phi.shape), dtype=np.float64)
    return _k.fill_ghosts(phi, flags[0], flags[1], flags[2], buf)


def _inv_spacing(grid: Grid) -> tuple:
    return tuple(1.0 / h for h in grid.spacing)


# --------------------------------------------------------------------------------- public
def advection_weno5(phi: np.ndarray, velocity: np.ndarray, grid: Grid, *,
                    periodic: bool | Sequence[bool] = False,
                    out: np.ndarray | None = None,
                    weights: str = "js") -> np.ndarray:
    """The advection term ``u·∇φ`` with fifth-order upwind WENO derivatives.

    Paper §3.1 ("fifth order WENO scheme in space"); Jiang & Shu (1996) weights in the
    Hamilton–Jacobi form of Jiang & Peng (2000) — see the module docstring for the formulas.
    ``weights="z"`` selects the WENO-Z weights of Borges et al. (2008) instead.

    Parameters
    ----------
    phi : array, shape ``grid.shape``
        The level set at the cell centres.
    velocity : array, shape ``(3, *grid.shape)``
        Cell-centre velocity ``(u, v, w)``; its sign per component and cell selects the
        upwind one-sided derivative ``D⁻`` (positive) or ``D⁺`` (otherwise).
    grid : Grid
    periodic : bool or (bool, bool, bool)
        Periodic ghost cells per axis; otherwise (default) linear extrapolation at the walls.
    out : float64 C-contiguous array of shape ``grid.shape``, optional
        Where to write the result; may be ``phi`` itself (φ is copied to the padded buffer
        first).
    weights : "js" (default) or "z"
        Nonlinear WENO weights: Jiang & Shu (1996) — the paper's scheme, unchanged — or
        WENO-Z (Borges, Carmona, Costa & Don 2008, J. Comput. Phys. 227, 3191; p = 2,
        ε = :data:`EPS_WENO_Z`), closer to the optimal linear weights where φ is smooth.

    Returns
    -------
    array, shape ``grid.shape``
        ``u ∂φ/∂x + v ∂φ/∂y + w ∂φ/∂z`` at the cell centres, fifth-order accurate where φ is
        smooth. ``φ_t = −advection_weno5(φ, u, grid)`` is the semi-discrete transport.
    """
    code = _weight_code(weights)
    phi = _check_phi(phi, grid)
    velocity = _check_velocity(velocity, grid)
    flags = _periodic_flags(periodic)
    out = _check_out(out, grid)
    ihx, ihy, ihz = _inv_spacing(grid)
    with _threads(grid):
        p = _padded(phi, flags)
        _k.weno5_stage(p[None], velocity, ihx, ihy, ihz, out[None], 0.0, 0.0, 1.0, out[None], code, 0, 0, 0)
    return out


def advect(phi: np.ndarray, velocity: np.ndarray, grid: Grid, dt: float,
           scheme: str = "euler", *, periodic: bool | Sequence[bool] = False,
           out: np.ndarray | None = None, weights: str = "js") -> np.ndarray:
    """Advance ``φ_t + u·∇φ = 0`` by one step ``dt`` with WENO5 in space.

    Paper §3.1: WENO5 in space (Jiang & Shu 1996 / Jiang & Peng 2000) and explicit Euler in
    time; the three-stage SSP Runge–Kutta of Shu & Osher (1988) and the WENO-Z weights of
    Borges et al. (2008) are available as options::

        euler   : φⁿ⁺¹ = φⁿ − dt A(φⁿ)
        ssp-rk3 : φ⁽¹⁾ = φⁿ − dt A(φⁿ)
                  φ⁽²⁾ = ¾ φⁿ + ¼ (φ⁽¹⁾ − dt A(φ⁽¹⁾))
                  φⁿ⁺¹ = ⅓ φⁿ + ⅔ (φ⁽²⁾ − dt A(φ⁽²⁾))

    with ``A = u·∇φ`` from :func:`advection_weno5` and the velocity frozen over the step.

    Parameters
    ----------
    phi : array, shape ``grid.shape``
    velocity : array, shape ``(3, *grid.shape)``, cell-centre velocity
    grid : Grid
    dt : float, finite and > 0
        Time step; stability needs ``dt ≲ cfl_dt(velocity, grid)`` (see :func:`cfl_dt`).
    scheme : "euler" (default, the paper's) or "ssp-rk3"
    periodic : bool or (bool, bool, bool), see :func:`advection_weno5`
    out : float64 C-contiguous array of shape ``grid.shape``, optional
        Where to write φⁿ⁺¹; may be ``phi`` itself for an in-place update.
    weights : "js" (default, Jiang & Shu 1996: the paper's scheme) or "z" (WENO-Z, Borges
        et al. 2008), see :func:`advection_weno5`; used in every stage.

    Returns
    -------
    array, shape ``grid.shape``: φⁿ⁺¹.
    """
    if not isinstance(scheme, str) or scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    code = _weight_code(weights)
    dt_f = positive_finite("dt", dt)
    phi = _check_phi(phi, grid)
    velocity = _check_velocity(velocity, grid)
    flags = _periodic_flags(periodic)
    out = _check_out(out, grid)
    ihx, ihy, ihz = _inv_spacing(grid)
    def stage(p, vel, ihx, ihy, ihz, phi0, a, b, c, out, code):
        _k.weno5_stage(p[None], vel, ihx, ihy, ihz, phi0[None], a, b, c, out[None], code, 0, 0, 0)

    with _threads(grid):
        p = _padded(phi, flags)
        if scheme == "euler":
            stage(p, velocity, ihx, ihy, ihz, phi, 0.0, 1.0, -dt_f, out, code)
            return out
        # ssp-rk3: one padded buffer and one stage buffer; phi (= φⁿ) is only read, so out
        # may be phi.
        tmp = np.empty(grid.shape, dtype=np.float64)
        stage(p, velocity, ihx, ihy, ihz, phi, 0.0, 1.0, -dt_f, tmp, code)             # φ⁽¹⁾
        _padded(tmp, flags, p)
        stage(p, velocity, ihx, ihy, ihz, phi, 0.75, 0.25, -0.25 * dt_f, tmp, code)    # φ⁽²⁾
        _padded(tmp, flags, p)
        stage(p, velocity, ihx, ihy, ihz, phi, 1.0 / 3.0, 2.0 / 3.0, -2.0 / 3.0 * dt_f, out, code)
    return out


def advect_box(fields: Sequence[np.ndarray], velocity: np.ndarray, grid: Grid, dt: float,
               box: tuple, *, weights: str = "js") -> list:
    """One explicit Euler WENO5 step of several fields by the same velocity, on a box only.

    ``fields``: arrays of shape ``grid.shape`` (not modified); ``velocity``: the cell-centre
    velocity on the box, shape ``(3, *box_shape)``; ``box``: three slices with explicit
    bounds (``slice(lo, hi)``, ``0 ≤ lo < hi ≤ n``). Returns new full-grid arrays, one per
    field: the field advanced by :func:`advect` (``scheme="euler"``, walls) on the box
    cells, and unchanged outside the box.

    Inside the box the result is :func:`advect`'s to round-off: the stencils read the field's
    own values up to 3 cells beyond the box, and the wall extrapolation of :func:`advect`
    where the box (within 3 cells) meets a wall. The fields are advanced in one pass
    (:func:`vesiflow.numerics._weno_kernels.weno5_stage` on the stack). Walls only (the box
    does not wrap).
    """
    code = _weight_code(weights)
    dt_f = positive_finite("dt", dt)
    fields = [_check_phi(f, grid) for f in fields]
    lo, hi = [], []
    for a, sl in enumerate(box):
        n = grid.shape[a]
        if not isinstance(sl, slice) or sl.start is None or sl.stop is None or not 0 <= sl.start < sl.stop <= n:
            raise ValueError(f"box[{a}] must be a slice(lo, hi) with 0 <= lo < hi <= {n}, got {sl!r}")
        lo.append(int(sl.start))
        hi.append(int(sl.stop))
    shape = tuple(b - a for a, b in zip(lo, hi))
    velocity = np.asarray(velocity)
    if velocity.shape != (3,) + shape:
        raise ValueError(f"velocity must have shape (3, *box_shape) = {(3,) + shape}, got {velocity.shape}")
    velocity = np.ascontiguousarray(velocity, dtype=np.float64)
    # the box and 3 cells around it, clipped to the grid; fill_ghosts pads that block by 3
    # (the wall extrapolation where the block meets a wall, unused values elsewhere)
    ext = tuple(slice(max(a - GHOST, 0), min(b + GHOST, n)) for a, b, n in zip(lo, hi, grid.shape))
    ext_shape = tuple(e.stop - e.start for e in ext)
    m = len(fields)
    padded = np.empty((m,) + tuple(n + 2 * GHOST for n in ext_shape))
    for f, phi in enumerate(fields):
        _k.fill_ghosts(np.ascontiguousarray(phi[ext]), False, False, False, padded[f])
    out = np.empty((m,) + shape)
    ihx, ihy, ihz = _inv_spacing(grid)
    o = tuple(a - e.start for a, e in zip(lo, ext))
    with _threads(grid):
        _k.weno5_stage(padded, velocity, ihx, ihy, ihz, out, 0.0, 1.0, -dt_f, out, code, *o)
    result = []
    for f, phi in enumerate(fields):
        new = phi.copy()
        new[tuple(box)] = out[f]
        result.append(new)
    return result


def adams_bashforth2(euler: np.ndarray, old: np.ndarray, dt: float, previous: np.ndarray | None = None,
                     dt_previous: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(y⁺, Tⁿ)``: the second-order Adams–Bashforth step (variable steps) that an explicit
    Euler step ``euler = old + dt Tⁿ`` becomes with the tendency ``previous`` = Tⁿ⁻¹ of the step
    before, of size ``dt_previous``: ``y⁺ = euler + dt (ω/2)(Tⁿ − Tⁿ⁻¹)``, ω = dt/dt_previous,
    i.e. ``y⁺ = old + dt ((1 + ω/2) Tⁿ − (ω/2) Tⁿ⁻¹)``; and ``Tⁿ = (euler − old)/dt``, the
    history of the next step. Without ``previous`` (a first step) ``y⁺`` is ``euler``. Arrays of
    one shape (any), float64; ``dt``, ``dt_previous`` finite and > 0."""
    dt = positive_finite("dt", dt)
    euler = np.asarray(euler, dtype=np.float64)
    old = np.asarray(old, dtype=np.float64)
    if euler.shape != old.shape:
        raise ValueError(f"euler and old must have one shape, got {euler.shape} and {old.shape}")
    tendency = (euler - old) / dt
    if previous is None:
        return euler.copy(), tendency
    previous = np.asarray(previous, dtype=np.float64)
    if previous.shape != old.shape:
        raise ValueError(f"previous must have the shape {old.shape} of old, got {previous.shape}")
    return euler + adams_bashforth2_correction(tendency, previous, dt, dt_previous), tendency


def adams_bashforth2_correction(tendency: np.ndarray, previous: np.ndarray, dt: float,
                                dt_previous: float) -> np.ndarray:
    """``dt (ω/2)(Tⁿ − Tⁿ⁻¹)``, ω = dt/dt_previous: what :func:`adams_bashforth2` adds to the
    Euler step (for a caller that has the tendencies at hand, e.g. on part of a box only)."""
    half = 0.5 * positive_finite("dt", dt) ** 2 / positive_finite("dt_previous", dt_previous)
    return half * (tendency - previous)


def cfl_dt(velocity: np.ndarray, grid: Grid, cfl: float = 0.5) -> float:
    """Advective time-step limit ``cfl / max_cells(|u|/dx + |v|/dy + |w|/dz)``.

    The dimension-summed CFL condition (Osher & Fedkiw 2003, *Level Set Methods*, §3.2).
    With WENO5 in space, ``cfl = 0.5`` is stable for "ssp-rk3"; explicit Euler needs a much
    smaller step for pure advection (see the module notes).

    Parameters
    ----------
    velocity : array, shape ``(3, *grid.shape)``, cell-centre velocity, finite
    grid : Grid
    cfl : float, finite and > 0

    Returns
    -------
    float
        The time step; ``inf`` for a velocity that vanishes everywhere.
    """
    cfl_f = positive_finite("cfl", cfl)
    velocity = _check_velocity(velocity, grid)
    ihx, ihy, ihz = _inv_spacing(grid)
    with _threads(grid):
        rate = _k.max_rate(velocity, ihx, ihy, ihz)
    if rate < 0.0:
        raise ValueError("velocity must be finite everywhere")
    if rate == 0.0:
        return float("inf")
    return cfl_f / rate
