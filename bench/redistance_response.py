"""What one redistancing does to the flow (issue 17): from a long run's checkpoint
(``bench/long_runs.py --checkpoint``; 64³, the default sweep's model: stabilised, gain 1000,
κ = 1e6), φ → φ + β (d − φ) once (d the redistanced φ; β = 1 is a redistancing; ``--keep-r0``
leaves r0 as it was instead of carrying the stretch), then ``--steps`` steps without
redistancing; prints max abs(u) of each step, without the redistancing first. Then the bending
force density f (eq 27, ``F = f δ_ε n``) across the band: for the band cells x (abs(φ) < 1.5Δx),
f(x) against f at the zero-set point x − φ ∇φ/|∇φ|² (trilinear), before and after the
redistancing: how much each level set's own force differs from the zero set's.

    python bench/redistance_response.py dumbbell.npz --case paper-dumbbell --beta 0.2 0.5 1
"""
import argparse
import dataclasses
import warnings

import numba
import numpy as np
from scipy import ndimage

from _paper_runs import add_checkpoint_arguments, load_checkpoint, stepper_for, sweep_model
from vesiflow.numerics import _stencils, forces, redistance

ap = argparse.ArgumentParser()
add_checkpoint_arguments(ap)
ap.add_argument("--beta", type=float, nargs="+", default=[1.0])
ap.add_argument("--keep-r0", action="store_true")
ap.add_argument("--steps", type=int, default=8)
a = ap.parse_args()
numba.set_num_threads(1)
warnings.simplefilter("ignore")
saved, grid = load_checkpoint(a.checkpoint)
params = sweep_model()
redistanced = redistance.redistance(saved.phi, grid, saved.r0)


def run(beta):
    stepper = stepper_for(a.case, grid, params)
    state = saved
    if beta > 0:
        phi = saved.phi + beta * (redistanced.phi - saved.phi)
        r0 = saved.r0 if a.keep_r0 else saved.r0 * redistance.stretch_factor(saved.phi, phi, grid)
        state = dataclasses.replace(saved, phi=np.ascontiguousarray(phi), r0=r0)
    speeds = []
    for _ in range(a.steps):
        state = stepper.step(state, stepper.stable_dt(state))
        speeds.append(stepper.last_speed)
    return speeds


def across(phi):
    f = forces.bending_density(phi, grid)
    f = np.where(np.abs(phi) < 3.5 * grid.dx, f, 0.0)     # f is a force only on the band
    g = _stencils.gradient(phi, grid.spacing)
    idx = np.nonzero(np.abs(phi) < 1.5 * grid.dx)
    gi = g[(slice(None),) + idx]
    cp = np.stack(idx) - phi[idx] * gi / np.maximum((gi * gi).sum(0), 1e-30) / grid.dx
    diff = f[idx] - ndimage.map_coordinates(f, cp, order=1, mode="nearest")
    return float(np.sqrt(np.mean(f[idx] ** 2))), float(np.sqrt(np.mean(diff ** 2)))


print(f"{a.checkpoint}: t = {saved.t:.4f}, step {saved.step}; zero set moved by "
      f"{redistanced.shift_max:.2e} cells (max){'; r0 kept' if a.keep_r0 else ''}\n")
print("| β | max abs(u) of the steps after |")
print("|---|---|")
for beta in [0.0] + list(a.beta):
    print(f"| {beta:g} | " + " ".join(f"{u:.3g}" for u in run(beta)) + " |")
print("\n| φ | rms f on the band | rms (f(x) − f(zero-set point)) |\n|---|---|---|")
for name, phi in (("the checkpoint's", saved.phi), ("redistanced", redistanced.phi)):
    rms, dev = across(phi)
    print(f"| {name} | {rms:.4g} | {dev:.4g} |")
