"""The flow left in a relaxed case: how large, where, normal or tangential to the membrane, and how it scales with N.

A case of the default sweep's model (``config/config.yaml``'s ``model`` and ``run`` sections,
merged as the workflow merges them; ``--extra k=v,...`` sets Params fields over them, e.g.
``lam=0`` to take the elastic force out) relaxes from its initial shape for ``--steps`` steps at
the stepper's own step (``Stepper.stable_dt``, as a run takes it), one thread. Every ``--every``
steps one row: the largest cell-centred speed and the distance of that cell from the membrane
(cells: φ/(|∇φ| Δx); beyond the redistanced band φ is clamped at ±8 Δx and the figure only says
"far"), and on the delta band (|φ|/|∇φ| < 1.5 Δx) the rms and largest normal and tangential
speeds (n = ∇φ/|∇φ|, the forces' centred gradient), and the largest speed more than 8 cells from
the membrane. A shape at rest would have none; what is left once the rows stop changing is the
model's steady spurious flow at that resolution.

    python bench/late_flow.py --n 64 --shape prolate:0.9 --steps 420
    python bench/late_flow.py --n 64 --shape prolate:0.9 --steps 200 --extra lam=0
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import step as _step  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.model.stepping import Stepper  # noqa: E402
from vesiflow.numerics import _stencils, fluid  # noqa: E402


def row(state, grid) -> str:
    v = fluid.faces_to_centers(state.u)
    speed = np.sqrt(np.sum(v * v, axis=0))
    g = _stencils.gradient(state.phi, grid.spacing)
    norm = np.maximum(np.sqrt(np.sum(g * g, axis=0)), 1e-12)
    d = state.phi / norm / grid.dx
    band = np.abs(d) < 1.5
    un = np.sum(v * g / norm, axis=0)
    ut = np.sqrt(np.maximum(speed * speed - un * un, 0.0))
    i = np.unravel_index(np.argmax(speed), speed.shape)
    where = f"{d[i]:+6.2f}" if abs(d[i]) < 8 else "  far "
    far = np.abs(d) > 8
    return (f"{state.step:6d} {state.t:9.5f} {speed.max():9.3e} {where} {np.sqrt(np.mean(un[band] ** 2)):9.3e} "
            f"{np.abs(un[band]).max():9.3e} {np.sqrt(np.mean(ut[band] ** 2)):9.3e} {ut[band].max():9.3e} "
            f"{speed[far].max() if far.any() else 0.0:9.3e}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--shape", default="prolate:0.9", help="<family>:<tau> at R0 = 0.2 (bench/step.py)")
    ap.add_argument("--steps", type=int, default=420)
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--extra", default="", help="k=v,... Params fields over the config's")
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    cfg, _ = _step.sweep_config()
    params = Params(**{**cfg, **_step.parse_extra(a.extra)})
    grid = Grid(a.n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        phi = _step.initial_shape(grid, a.shape)
    st = Stepper(grid, params, threads=1)
    s = st.initial_state(phi)
    print(f"N = {a.n}, {a.shape}, {a.extra or 'the default model'}; speeds of the cell-centred velocity; "
          f"band: |phi|/|grad phi| < 1.5 cells; far: > 8 cells from the membrane")
    print("  step         t  max|u|  at d  rms u_n   max u_n   rms u_t   max u_t  max|u| far")
    for k in range(a.steps):
        s = st.step(s, st.stable_dt(s, speed=st.last_speed) if k else st.stable_dt(s))
        if (k + 1) % a.every == 0 or k + 1 == a.steps:
            print(row(s, grid), flush=True)


if __name__ == "__main__":
    main()
