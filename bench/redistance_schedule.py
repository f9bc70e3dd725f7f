"""When to redistance (issue 17): a long run's checkpoint (``bench/long_runs.py --checkpoint``;
64³, the default sweep's model: stabilised, gain 1000, κ = 1e6) stepped on with
``redistance_every`` = ``--k``, ``redistance_tolerance`` = ``--tolerance`` (none: at every
check) and ``redistance_spread`` (``--spread``); every ``--every`` steps a row with the largest
max abs(u) of the steps since the last row (the steps right after a redistancing included), the
last step's, the redistancings so far, the band distortion max | |∇φ| − 1 | and the total and
bending energies.

    python bench/redistance_schedule.py dumbbell.npz --k 25 --steps 1000
    python bench/redistance_schedule.py dumbbell.npz --k 25 --tolerance 0.005 --steps 1000
    python bench/redistance_schedule.py dumbbell.npz --k 25 --spread --steps 1000
"""
import argparse
import warnings

import numba

from _paper_runs import add_checkpoint_arguments, load_checkpoint, stepper_for, sweep_model
from vesiflow.numerics import redistance
from vesiflow.runs import diagnostics

ap = argparse.ArgumentParser()
add_checkpoint_arguments(ap)
ap.add_argument("--k", type=int, default=25)
ap.add_argument("--tolerance", type=float)
ap.add_argument("--spread", action="store_true", help="Params.redistance_spread")
ap.add_argument("--steps", type=int, default=1000)
ap.add_argument("--every", type=int, default=100)
a = ap.parse_args()
numba.set_num_threads(1)
warnings.simplefilter("ignore")
state, grid = load_checkpoint(a.checkpoint)
stepper = stepper_for(a.case, grid, sweep_model(redistance_every=a.k, redistance_tolerance=a.tolerance,
                                                         redistance_spread=a.spread))
count0 = int(state.extras.get("redistance_count", 0))
print(f"{a.checkpoint}: t = {state.t:.4f}, step {state.step}; redistance_every {a.k}, tolerance {a.tolerance}"
      f"{', spread' if a.spread else ''}\n")
print("| steps | t | max abs(u) of the steps | of the last | redistancings | band distortion | total energy | bending energy |")
print("|---|---|---|---|---|---|---|---|")
window = 0.0
for i in range(1, a.steps + 1):
    state = stepper.step(state, stepper.stable_dt(state))
    window = max(window, stepper.last_speed)
    if i % a.every == 0:
        row = diagnostics.measure(stepper, state, stepper.last_dt, None, thickness=False)
        print(f"| {i} | {state.t:.4f} | {window:.3g} | {stepper.last_speed:.3g} | "
              f"{int(state.extras.get('redistance_count', 0)) - count0} | "
              f"{redistance.band_distortion(state.phi, grid):.4f} | {row['total_energy']:.7g} | "
              f"{row['bending_energy']:.7g} |", flush=True)
        window = 0.0
