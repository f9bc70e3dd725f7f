"""Every step of one of the paper's runs from t = 0 (issue 17): max abs(u) of the new velocity,
dt, the held area's bias and its rate (``constraint_area: corrected``), the spread
redistancing's remaining increments, printed for the steps ``--first`` … ``--last``; with
``--dump F.npz`` the state after ``--last`` (φ, the three face velocities, r0) and where each
velocity component is largest (index, and φ there in cells).

The model is the default sweep's at its step (``_paper_runs.sweep_model``) with the redistancing
and constraint options given. Usage:
``python bench/step_trace.py --case paper-ellipsoid --redistance-every 25 --redistance-spread --constraint-area corrected --first 2375 --last 2410``
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _paper_runs import PAPER_CASES, paper_shape, stepper_for, sweep_model

from vesiflow.grid import Grid


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=PAPER_CASES, default="paper-ellipsoid")
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--redistance-every", type=int, default=0)
    ap.add_argument("--redistance-spread", action="store_true")
    ap.add_argument("--constraint-area", choices=("regularised", "corrected"), default="regularised")
    ap.add_argument("--first", type=int, required=True, help="first step printed")
    ap.add_argument("--last", type=int, required=True, help="last step taken")
    ap.add_argument("--dump", help="write the state after --last here (.npz)")
    a = ap.parse_args(argv)
    grid = Grid(a.n)
    params = sweep_model(redistance_every=a.redistance_every, redistance_spread=a.redistance_spread,
                         constraint_area=a.constraint_area)
    stepper = stepper_for(a.case, grid, params)
    state = stepper.initial_state(paper_shape(a.case, grid))
    t0 = time.perf_counter()
    print("step t max|u| dt bias bias_rate spread_left")
    while state.step < a.last:
        state = stepper.step(state, stepper.stable_dt(state))
        if state.step >= a.first:
            bias = state.extras.get("area_bias", (np.nan, np.nan))
            print(f"{state.step} {state.t:.5f} {stepper.last_speed:.4e} {stepper.last_dt:.3e} {bias[0]:.4e} "
                  f"{bias[1]:.2e} {state.extras.get('redistance_left', '-')}", flush=True)
    print(f"{a.last} steps in {time.perf_counter() - t0:.0f} s")
    if a.dump:
        np.savez(a.dump, phi=state.phi, ux=state.u[0], uy=state.u[1], uz=state.u[2],
                 r0=state.r0 if state.r0 is not None else np.array([]))
        for name, u in zip("xyz", state.u):
            i = np.unravel_index(np.abs(u).argmax(), u.shape)
            cell = tuple(min(j, n - 1) for j, n in zip(i, grid.shape))
            print(f"max |u_{name}| {np.abs(u).max():.3e} at face {tuple(int(j) for j in i)}, "
                  f"phi there {state.phi[cell] / grid.dx:.2f} cells")


if __name__ == "__main__":
    main()
