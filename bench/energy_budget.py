"""Energy budget of a run, step by step: is the change of each membrane energy paid for by the
work its force does on the fluid?

For a force that is the variation of its energy, E(φⁿ⁺¹) − E(φⁿ) = −dt ⟨F(φⁿ), vⁿ⁺¹⟩ + O(dt²),
with v the cell-centre velocity that transports φ. The script accumulates, separately for the
bending energy E_c/Wc and the stretching energy E_e/We, the residual
R = Σ [ΔE + dt ⟨F, v⟩] (the energy that appeared without being paid for) and the work W =
Σ dt ⟨F, v⟩, and prints them every ``--every`` steps. A residual that grows is an energy source
of the discretisation: it is what breaks the energy law. Also printed, summed over the steps
since the last print: the gross power of the bending force P_c = Σ dt Σ_cells |F_c·v| Δx³ and
the viscous dissipation D = Σ dt ∫|∇v|² (centred differences of the cell-centre velocity, an
estimate): the energy law needs the residual's growth to stay below D.

Measured (prolate τ = 0.9, R0 = 0.2, 32³, the paper's parameters, stabilised dt_gain 100, one
thread, ``python bench/energy_budget.py``): over the first transient R_c = +1.7 and R_e = +0.43
for a work of 36; then both creep (R_c ≈ 2, R_e 0.9 by t = 0.64), and from t ≈ 0.65, when the
relaxed near-sphere (area −6 %, in compression) deforms again, R_c jumps to +25 by t = 1 while
R_e reaches +2.0: the bending energy rises from 165 to 180 although the bending force does
positive work on the fluid. The marching-cubes τ confirms that the shape itself changes
(0.997 at t = 0.3 → 0.981 at t = 1, :mod:`vesiflow.numerics.mesh`).

The paper's ellipsoid at 64³ (``--shape paper --n 64 --gain 1000 --t-end 0.8 --every 175``,
174 s on two threads): R_c = +30 after the first transient (t = 0.05), then it grows steadily
to +129 by t = 0.55 and +217 by t = 0.8, for a bending work W_c = +387; R_e reaches +28. The
viscous dissipation per print is 0.4–4.6 while the gross bending power is 60–300. At 64³ the
residual is the eq-27 force's inconsistency, not the grid-scale roughening that
``filter_order`` removes at 32³ (the zero set's closest-point bending energy stays within
2.4 % of E_h there, and its near-grid-scale spectrum does not grow).

``--split K`` splits the bending residual of the K steps before each print
(:func:`bending_split`). Over 50 steps (``--every 400 --split 50``): up to t = 0.6 all three
parts are ≤ 0.08; from t = 0.73 on the time error stays ≤ 7e-2 (6e-4 before t = 0.9) while
the transport part (WENO − centred transport of φ) is +0.06, +0.46, +0.31 and the force part
(eq-27 force − gradient of the discrete energy) +0.46, +0.39, +0.15 at t = 0.73, 0.82, 0.92:
the energy appears in space, about half through the upwind transport, half through the force;
not in the time step.

Why no discretisation detail fixes it (``--every 400``, P_c and D per 400 steps): after the
first transient the vesicle is nearly at rest but pre-stressed (compressed; the bending and
elastic forces are large and balanced by the pressure), so the dissipation is tiny, D =
0.008–0.05 for t = 0.18–0.64, 0.17 and 0.07 at t = 0.73 and 0.82, while the bending force's
gross power P_c is 0.5–3 and then 30 and 27. Against that, R_c grows by −0.8…+0.6 and then
+6.5 and +9.4 per 400 steps: an inconsistency of ~1 % of the gross power already exceeds the
dissipation, and the measured one is 20–95 % of it (the cell-wise powers cancel along the
membrane, the discretisation errors do not). A step-by-step energy law in this regime needs
forces that are the exact gradient of the energy for the transport actually used — the exact
gradient at ε = 1.5Δx is rough and far worse (below) — or a much better resolved band.

Refining the grid at the production ε = 1.5Δx makes it worse, not better (``--n 24 --every
185``, ``--n 48 --every 1470``; the same physical print times): R_c / R_e at t = 1 are
+4.1 / +1.9 at 24³, +25 / +2.0 at 32³ and +48 / +9.5 at 48³, and the rise starts earlier
(t ≈ 0.9, 0.65 and 0.3); E_c/Wc at t = 1 is 167, 180 and 185. This fits the force–energy
consistency of :mod:`vesiflow.numerics.forces`, which at a fixed ε/Δx does not improve with N.

Variants, R_c / R_e at t = 1 (same case; one trajectory each, and these trajectories are
sensitive to round-off, so differences of a factor < 2 are not significant):

==========================================  =========  =========  ===========
run                                         R_c        R_e        E_c/Wc, t=1
==========================================  =========  =========  ===========
default (above)                             +25        +2.0       180
``--delta eq21``                            +10        +0.56      175
``--transport ssp-rk3``                     +24        +2.5       176
``--weights z`` (WENO-Z)                    +22        +0.85      178
linear (optimal) WENO weights (scratch)     +9.4       +0.44      167
``--bending eq2``                           +12 (0.92) +2.3       176
``--elastic paper``                         +6.1       +8.7       175
``--eps-cells 3``                           +1.1       +0.55      167
``--eps-cells 3 --t-end 2.5``               +14 (1.8)  +1.2       176
``--bending variational``                   +670 (0.64) −16       149
==========================================  =========  =========  ===========

Every variant shows the late rise; a wider band (ε = 3Δx) delays it to t ≈ 1.1. The exactly
variational bending force is far worse (see :mod:`vesiflow.numerics.forces`). The regularised energies
average over the level sets of the band, which the flow distorts (no redistancing, §3.1:
|∇φ| spans 0.33–1.14 on the band by t = 0.6); a PDE redistancing (Sussman with the Russo–Smereka
subcell fix, tried in a scratch script) raises the bending energy of an exact distance
function by 3 % at 32³ (interface shifts of 0.1 cell), so it is no cure either.

Usage: ``python bench/energy_budget.py [--n 32] [--t-end 1.0] [--gain 100] [--every 200]
[--split K] [--delta …] [--bending …] [--elastic …] [--transport …] [--weights …]
[--eps-cells …] [--scheme explicit]``.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.model.stepping import BandGeometry, Stepper  # noqa: E402
from vesiflow.numerics import _stencils, fluid, forces, transport  # noqa: E402


def membrane_parts(state, grid, params):
    """(E_c/Wc, E_e/We, F_c/Wc, F_e/We) of a state, forces on the full grid."""
    bg = BandGeometry(state.phi, grid, params, state.r0)
    bending, elastic = bg.membrane_forces()
    f_c, f_e = bg.scatter(bending), bg.scatter(elastic)
    en = bg.energies()
    return en["bending"] / params.Wc, en["elastic"] / params.We, f_c, f_e


def bending_split(state, new, grid, params, d_energy, work):
    """Split one step's bending residual ``d_energy + work`` (the change of E_c/Wc and the work
    dt⟨F_c/Wc, v⟩ of the run loop) into (time error, transport, force) parts.

    ΔE + dt⟨F, v⟩ = [ΔE − ΔE_W] + [ΔE_W − ΔE_D] + [ΔE_D + dt⟨F, v⟩], with ΔE_W the change
    linearised along the WENO transport (a finite difference with a step 1e-3 dt) and ΔE_D =
    −dt Σ (∂E_h/∂φ)(v·Dφ) Δx³ the exact linear change along the centred transport
    (:func:`vesiflow.numerics.forces.bending_variation`). The first bracket is the time error, the
    second the difference between the WENO and the centred transport, the third the
    difference between the eq-27 force and the gradient of the discrete energy; the three
    sum to the residual exactly."""
    dt = new.t - state.t
    v = fluid.faces_to_centers(new.u)
    eps = params.eps_cells * grid.dx

    def energy(phi):
        return forces.bending_energy(phi, grid, params.alpha, params.c0, delta=params.delta_form, eps=eps) / params.Wc

    h = 1e-3 * dt
    moved = transport.advect(state.phi, v, grid, h, params.transport_scheme, weights=params.weno_weights)
    de_weno = (energy(moved) - energy(state.phi)) / h * dt
    var = forces.bending_variation(state.phi, grid, params.alpha, params.c0, delta=params.delta_form, eps=eps)
    de_centred = -dt * float(np.sum(var * np.einsum("i...,i...->...", v, _stencils.gradient(state.phi, grid.spacing))))
    de_centred *= grid.cell_volume / params.Wc
    return np.array([d_energy - de_weno, de_weno - de_centred, de_centred + work])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--gain", type=float, default=100.0)
    ap.add_argument("--every", type=int, default=200)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--delta", choices=("renormalised", "eq21"), default="renormalised",
                    help="delta_form of the run (default: the paper's renormalised delta)")
    ap.add_argument("--bending", choices=("eq27", "eq2", "variational"), default="eq27",
                    help="bending_form (default: the paper's eq 27)")
    ap.add_argument("--elastic", choices=("variational", "paper"), default="variational",
                    help="elastic_form (default: the variational force with the advected r0)")
    ap.add_argument("--scheme", choices=("stabilised", "explicit"), default="stabilised",
                    help="time_stepping (explicit: the paper's scheme, dt ∝ Δx³; --gain is then ignored)")
    ap.add_argument("--eps-cells", type=float, default=1.5, help="eps_cells (default: the paper's 1.5)")
    ap.add_argument("--weights", choices=("js", "z"), default="js",
                    help="weno_weights of the transport (default: the paper's Jiang-Shu)")
    ap.add_argument("--transport", choices=("euler", "ssp-rk3"), default="euler",
                    help="transport_scheme of φ (default: the paper's explicit Euler)")
    ap.add_argument("--shape", choices=("prolate", "paper"), default="prolate",
                    help="prolate tau = 0.9, R0 = 0.2 (default) or the paper's ellipsoid (a = b = 0.35, c = 0.1)")
    ap.add_argument("--filter-order", type=int, default=0,
                    help="Params.filter_order (0: off, the default); its change of the energy counts in R")
    ap.add_argument("--split", type=int, default=0, metavar="K",
                    help="also split the bending residual of the K steps before each print into its time, "
                         "transport and force parts (bending_split; costs ~4 energy evaluations per step)")
    a = ap.parse_args(argv)
    grid = Grid(a.n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        phi = (shapes.prolate(grid, 0.9, R0=0.2) if a.shape == "prolate"
               else shapes.ellipsoid(grid, **shapes.PAPER_ELLIPSOID))
    params = Params(time_stepping=a.scheme, dt_gain=a.gain, delta_form=a.delta,
                    transport_scheme=a.transport, bending_form=a.bending,
                    weno_weights=a.weights, elastic_form=a.elastic,
                    eps_cells=a.eps_cells, filter_order=a.filter_order)
    stepper = Stepper(grid, params, threads=a.threads)
    state = stepper.initial_state(phi)
    e_c, e_e, f_c, f_e = membrane_parts(state, grid, params)
    r_c = r_e = w_c = w_e = 0.0
    gross = dissipation = 0.0
    split = np.zeros(3)
    wall = time.perf_counter()
    print(f"{'prolate tau=0.9 R0=0.2' if a.shape == 'prolate' else 'paper ellipsoid'}, N={a.n}, paper parameters, {a.scheme} dt_gain={a.gain:g}, delta {a.delta}, "
          f"transport {a.transport} ({a.weights}), bending {a.bending}, elastic {a.elastic}, "
          f"eps {a.eps_cells:g} dx, filter order {a.filter_order}")
    print(f"{'t':>7s} {'E_c/Wc':>9s} {'E_e/We':>8s} {'R_c':>10s} {'R_e':>10s} {'W_c':>10s} {'W_e':>10s} {'max|u|':>8s}"
          f" {'P_c':>9s} {'D':>9s}")
    while state.t < a.t_end:
        new = stepper.step(state, stepper.stable_dt(state))
        dt = new.t - state.t
        v = fluid.faces_to_centers(new.u)
        dw_c = dt * float(np.sum(f_c * v)) * grid.cell_volume
        dw_e = dt * float(np.sum(f_e * v)) * grid.cell_volume
        gross += dt * float(np.abs(np.einsum("i...,i...->...", f_c, v)).sum()) * grid.cell_volume
        grad_v = np.stack(np.gradient(v, *grid.spacing, axis=(1, 2, 3)), axis=1)
        dissipation += dt * float(np.sum(grad_v * grad_v)) * grid.cell_volume
        e_c1, e_e1, f_c, f_e = membrane_parts(new, grid, params)
        if a.split and a.every - state.step % a.every <= a.split:
            split += bending_split(state, new, grid, params, e_c1 - e_c, dw_c)
        r_c += e_c1 - e_c + dw_c
        r_e += e_e1 - e_e + dw_e
        w_c += dw_c
        w_e += dw_e
        e_c, e_e, state = e_c1, e_e1, new
        if state.step % a.every == 0 or state.t >= a.t_end:
            speed = max(float(np.abs(c).max()) for c in state.u)
            print(f"{state.t:7.4f} {e_c:9.3f} {e_e:8.3f} {r_c:+10.3e} {r_e:+10.3e} {w_c:+10.3e} {w_e:+10.3e} "
                  f"{speed:8.2e} {gross:9.3e} {dissipation:9.3e}", flush=True)
            gross = dissipation = 0.0
            if a.split:
                print(f"        bending residual of the last {a.split} steps: time {split[0]:+.3e}, "
                      f"transport (WENO - centred) {split[1]:+.3e}, force (eq 27 - gradient) {split[2]:+.3e}")
                split[:] = 0.0
    print(f"wall {time.perf_counter() - wall:.0f} s")
    print(f"N={a.n} residual_bending={r_c:.4g} residual_stretching={r_e:.4g}")


if __name__ == "__main__":
    main()
