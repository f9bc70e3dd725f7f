"""Is the energy creep of a long run in the state or in the measure? (issue 17, target 1)

For each checkpoint of a ``bench/long_runs.py`` run, the diagnostics row of the state as the run
records it (regularised energies of the transported φ, r0 as advected) is set beside the row of
a freshly redistanced copy of the same state (φ → its signed distance, r0 carrying the stretch
over, u unchanged: :meth:`vesiflow.model.stepping.Stepper.redistance`, what the run itself does
every ``--redistance-every`` steps). The zero set, and so the membrane, moves by a few thousandths
of a cell; what changes is how the regularised integrals read it. If the total energy of the
redistanced copies still rises after the run's least value, the creep is in the state (the shape
or its stretch); if only the recorded one does, it is the measure of the distorting band.

Table: per checkpoint, t, step, steps since the last redistancing, total energy recorded /
redistanced and their relative difference, and the bending, stretching, area-constraint parts
of the difference, the marching-cubes area and volume (which redistancing keeps), and the zero
set's shift. Usage::

    python bench/creep_measure.py --case paper-ellipsoid --redistance-every 25 CK1.npz CK2.npz ...

``--case`` and ``--redistance-every`` as for the run (they rebuild its parameters and its
reference area from the initial shape); the checkpoints are read in time order.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from long_runs import CASES, SWEEP_RUN, initial  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.model.stepping import State, Stepper  # noqa: E402
from vesiflow.runs import checkpoint as ckpt  # noqa: E402
from vesiflow.runs.diagnostics import DRIFT_REFERENCE, measure  # noqa: E402


def rows(stepper, path):
    """(recorded row, redistanced row, state) of one checkpoint."""
    state, d, _ = ckpt.load(path)
    ref = {k: float(d["reference_" + k]) for k in DRIFT_REFERENCE if "reference_" + k in d}
    dt = float(d["dt"][-1]) if d["dt"].size else 0.0
    a = measure(stepper, state, dt, reference=ref, thickness=False)
    phi, r0, extras = stepper.redistance(state.phi, state.r0, dict(state.extras))
    copy = State(phi=phi, u=state.u, p=state.p, t=state.t, step=state.step, r0=r0, extras=extras)
    b = measure(stepper, copy, dt, reference=ref, thickness=False)
    b["shift"] = extras["redistance_shift"]
    return a, b, state


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--case", choices=sorted(CASES), default="paper-ellipsoid")
    ap.add_argument("--n", type=int)
    ap.add_argument("--gain", type=float)
    ap.add_argument("--kappa", type=float, default=1.0e6)
    ap.add_argument("--phi0")
    ap.add_argument("--redistance-every", type=int, default=0)
    a = ap.parse_args(argv)
    c = CASES[a.case]
    grid = Grid(a.n or c["n"])
    p = Params(t_end=c["t_end"], time_stepping="stabilised", dt_gain=a.gain or c["gain"], area_constraint=a.kappa,
               diagnostics_every=c["every"], redistance_every=a.redistance_every,
               **(SWEEP_RUN if a.case == "sweep" else {}))
    stepper = Stepper(grid, p, threads=1)
    stepper.initial_state(initial(a.case, grid, a.phi0))   # its reference area, as the run's
    found = []
    for path in a.checkpoints:
        rec, red, state = rows(stepper, path)
        found.append((state.t, state.step, rec, red))
    found.sort(key=lambda r: r[0])
    k = a.redistance_every
    print(f"{a.case} N={grid.shape[0]} redistance_every={k}, {len(found)} checkpoints")
    print("| t | step | steps since a redistancing | E recorded | E redistanced | (rec − red)/red | of it: bending / "
          "stretching / area constraint | mesh area, volume change | zero-set shift (cells) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for t, step, r, s in found:
        parts = [(r[n] - s[n]) * f / s["total_energy"] for n, f in
                 (("bending_energy", 1 / p.Wc), ("elastic_energy", 1 / p.We), ("area_constraint_energy", 1.0))]
        print(f"| {t:.4f} | {step} | {step % k if k else step} | {r['total_energy']:.6f} | {s['total_energy']:.6f} | "
              f"{(r['total_energy'] - s['total_energy']) / s['total_energy']:+.2e} | "
              f"{parts[0]:+.1e} / {parts[1]:+.1e} / {parts[2]:+.1e} | "
              f"{s['area_mesh'] / r['area_mesh'] - 1:+.1e}, {s['volume_mesh'] / r['volume_mesh'] - 1:+.1e} | "
              f"{s['shift']:.4f} |")
    if len(found) > 1:
        t0, _, r0, s0 = found[0]
        t1, _, r1, s1 = found[-1]
        print(f"from t = {t0:.4f} to {t1:.4f}: recorded E {(r1['total_energy'] / r0['total_energy'] - 1):+.3e}, "
              f"redistanced E {(s1['total_energy'] / s0['total_energy'] - 1):+.3e} (relative)")


if __name__ == "__main__":
    main()
