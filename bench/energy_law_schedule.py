"""Issue 17, target 4 for one case under other redistancing schedules: the energy law of its first records.

Runs the case whose initial level set is ``INIT`` (a workflow ``init.nc``, e.g.
``results/cases/dumbbell-tau0.600-n64/init.nc``) with the ``model`` and ``run`` sections of
``config/config.yaml`` to ``--t-end``, once per variant (``KEY=VALUE,...`` of Params fields;
``default`` for none), on one thread, and prints per variant the energy law after the transient
(:func:`vesiflow.analysis.energy_law.energy_law`: the largest rise per record, how many records
rose) with the three largest rises, their steps and max abs(u), and the final e.

    python bench/energy_law_schedule.py results/cases/dumbbell-tau0.600-n64/init.nc --t-end 0.003 \\
        --variants default redistance_every=0 redistance_every=10 redistance_every=15 \\
                   redistance_every=50 redistance_spread=false
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
import yaml  # noqa: E402

from vesiflow.analysis.energy_law import energy_law  # noqa: E402
from vesiflow.grid import Grid  # noqa: E402
from vesiflow.runs import simulate as sim  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "config" / "config.yaml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("init", help="a workflow init.nc (its phi)")
    ap.add_argument("--t-end", type=float, default=0.003)
    ap.add_argument("--variants", nargs="+", default=["default"])
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    cfg = yaml.safe_load(CONFIG.read_text())
    with xr.open_dataset(a.init) as init:
        phi = np.asarray(init.phi.values, dtype=float)
    grid = Grid(phi.shape[0])
    print("| variant | max rise per record | records rising / checked | three largest rises (step, max abs(u)) | final e | steps |")
    print("|---|---|---|---|---|---|")
    for variant in a.variants:
        params = {**cfg["model"], **cfg["run"], "t_end": a.t_end}
        if variant != "default":
            for kv in variant.split(","):
                key, value = kv.split("=")
                params[key] = yaml.safe_load(value)
        ds = sim.simulate(phi, grid, params, threads=1)
        law = energy_law(ds)
        e = ds.total_energy.values
        rise = np.diff(e) / np.abs(e[:-1])
        top = np.argsort(rise)[-3:][::-1]
        tops = ", ".join(f"{rise[i]:.2e} ({int(ds.step.values[i + 1])}, {float(ds.max_velocity.values[i + 1]):.2f})"
                         for i in top)
        print(f"| {variant} | {law.max_rise:.2e} | {law.rises} / {law.checked} | {tops} | "
              f"{float(ds.energy.values[-1]):.5f} | {int(ds.step.values[-1])} |", flush=True)


if __name__ == "__main__":
    main()
